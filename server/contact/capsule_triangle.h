// Contact points between a capsule (a core segment with a radius: the
// K-wire's pieces and the driller) and one triangle of a one-sided mesh.
// The narrow phase of the Free-state contact, replacing Bullet's generic
// GJK/EPA per triangle, which was slow (~0.4 µs per triangle, ~80 µs per
// step for a wire lying over a 0.5 mm tessellation) and chose the push-out
// direction by shortest escape, not by which side of the surface the tool is.
//
// Thread: any. Real-time safe: yes — pure, noexcept, no allocation.
//
// Contacts, in the triangle's (mesh) frame:
//  - Face contacts: the core segment is clipped to the triangle's prism (the
//    triangle extruded along its normal); each end of the clipped part
//    gives a contact along the face normal, distance = height above the
//    face plane − radius. A capsule lying on a face gets two (a line
//    contact); one standing on it, one.
//  - Edge contacts, only at sharp convex or open (boundary) edges: between
//    the core segment and the edge, when the direction from the edge to the
//    core lies outside the prisms of the faces meeting there (the edge's
//    Voronoi region). Smoothly tessellated surfaces then never report an
//    edge-tilted normal (no catching on edges between near-coplanar faces).
// Faces are one-sided: contacts are made only on the side the normal
// (v1 − v0) × (v2 − v0) points to; the core may lie at most max_depth_m
// below a face, beyond that the face is taken to belong to the far side of a
// solid and ignored.
#pragma once

#include <cstdint>

#include "common/math/segment.h"
#include "common/math/spatial.h"

namespace kwsim::contact {

// What one triangle knows about its three edges (edge k runs from vertex k
// to vertex k+1 mod 3). Filled once per mesh (BuildEdgeInfo in
// contact_world.cc); read per contact query.
struct TriangleEdgeInfo {
  // Bit k: edge k is sharp (convex with a dihedral beyond the threshold) or
  // open (no neighbour); only these make edge contacts.
  uint8_t sharp_mask = 0;
  // Bit k: edge k has a neighbour face (for the Voronoi test).
  uint8_t neighbour_mask = 0;
  // For an edge with a neighbour: unit vector in the neighbour's plane,
  // perpendicular to the edge, pointing into the neighbour.
  float into_neighbour[3][3] = {};
};

struct CapsuleContact {
  Vec3 p_surface = Vec3::Zero();  // on the triangle
  Vec3 normal = Vec3::Zero();     // from the surface toward the capsule, unit
  double distance = 0.0;          // > 0 apart, < 0 penetrating
};

inline constexpr int kMaxCapsuleTriangleContacts = 5;  // 2 face + 3 edges

// Appends to out[] (room for kMaxCapsuleTriangleContacts) the contacts of the
// capsule (core segment a–b, radius) with triangle v[0..2] closer than
// max_distance_m, and returns how many. Degenerate triangles give none.
int CapsuleTriangleContacts(const Vec3& a, const Vec3& b, double radius_m, const Vec3 v[3],
                            const TriangleEdgeInfo& edges, double max_distance_m, double max_depth_m,
                            CapsuleContact* out) noexcept;

// ClosestSegmentParameters: common/math/segment.h.
using kwsim::ClosestSegmentParameters;

}  // namespace kwsim::contact
