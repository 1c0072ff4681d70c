// The Free-state contact world (paper sections 2.2 and 2.3.1, DESIGN section
// 4): driller and whole K-wire as one rigid body, coupled to the haptic
// device's control point by a 6-DoF spring-damper, colliding (in Bullet) with
// static bone and skin triangle meshes. The coupling wrench is what the user
// feels: exactly zero in free space (Eq 1), pushing back where shaft or
// driller press on a mesh. The wire's tip is left out of the collision shape
// (ContactModel::tip_exclusion_m): its contact with bone is found on the voxels
// and fires FSM transition #1.
//
// Thread: one owner. Construction, AddMesh, ReplaceMesh and SetTool are
// non-real-time (they allocate, build BVHs, may throw). Step, SetMeshPose,
// Reset and the accessors are for the servo thread: real-time safe — after
// construction they allocate nothing (pools and arrays are sized and warmed
// up by the non-real-time calls) and never throw. Nothing here is
// thread-safe: do not call the non-real-time functions while Step may run.
//
// How a tick works (Step): the body is in one of two modes.
//  - Carried (free space): the body rides the device's pose path, substep by
//    substep, with Bullet's contact detection on; if nothing is touched it
//    ends the tick exactly on the device pose and the wrench is exactly zero.
//    (Near a mesh, a device faster than max_substeps × the substep travel
//    per tick — 2.6 m/s with a 0.8 mm wire — is followed at that speed, still
//    with zero wrench, and caught up with over the next ticks.)
//  - Coupled (in contact): each substep the body's twist is an implicit
//    spring-damper update toward the device pose (interpolated across the
//    tick), then Bullet's sequential-impulse solver enforces the contacts
//    (split impulse, no restitution, Coulomb friction); the wrench is the
//    coupling's pull between device and body.
//  A contact push during a carried substep (an impulse, or a penetration
//  being resolved) switches to Coupled; once nothing touches and the
//  coupling has relaxed below the snap thresholds the body snaps back onto
//  the device (Carried, zero wrench). Substeps are sized so that no tool
//  point moves more than a fraction of the wire radius per substep, meshes
//  moved by SetMeshPose included (no tunnelling at 0.5 m/s); far from every
//  mesh (bounding boxes apart) a carried tick skips Bullet altogether.
//
// Geometry: the tool is a chain of capsules (driller, then wire) in one
// Bullet compound; meshes are btBvhTriangleMeshShape. The narrow phase is
// ours (capsule_triangle.h: face contacts clipped to each triangle's prism,
// edge contacts only at sharp or open edges), registered with Bullet's
// dispatcher for (capsule, triangle mesh); Bullet provides broad phase, BVH
// midphase, persistent manifolds and the sequential-impulse solver. Lengths
// inside Bullet are in ContactModel::bullet_units_per_m (1 unit = 1 mm).
//
// Allocation: Step allocates nothing from the first call on. What it takes:
// the tool's broadphase box spans the workspace so the (tool, mesh) pairs
// exist from AddMesh on (a new pair allocates in Bullet's compound
// algorithm); AddMesh / SetTool run the pipeline once against each mesh
// (warm-up) and size the dispatcher's manifold list and the solver's scratch
// arrays for every (tool capsule, mesh) pair; manifolds and algorithms come
// from Bullet's pools (4096 each). tests/server/contact/no_alloc_test.cc
// proves it, counting operator new and Bullet's btAlignedAlloc.
#pragma once

#include <memory>
#include <string>

#include "common/math/spatial.h"
#include "server/contact/contact_model.h"
#include "server/contact/mesh_prep.h"

namespace kwsim::contact {

struct ContactOutput {
  // Coupling wrench to apply to the device, about its control point, in W.
  Wrench coupling_wrench;
  // Pose of the tool body (for display; equals the device pose when free).
  Pose X_W_body;
  // Something touches (a contact point within contact_tolerance_m, or a
  // contact impulse in the tick's last substep).
  bool in_contact = false;
  int contact_count = 0;
  // Deepest penetration among the contact points (0 when none penetrates).
  double max_penetration_m = 0.0;
  // The closest contact point (on the mesh surface) and the mesh normal there
  // (pointing from the mesh toward the tool); meaningful when in_contact.
  Vec3 p_W_contact_m = Vec3::Zero();
  Vec3 n_W_contact = Vec3::Zero();
  // Substeps run this tick (0: the free-space shortcut, Bullet not run).
  int substeps = 0;
};

enum class BodyMode { kCarried, kCoupled };

// Which parts of the tool a mesh stops. The wire goes through the skin (a
// K-wire is placed percutaneously), the driller does not (DESIGN section 4).
enum class MeshStops { kWholeTool, kDrillerOnly };

// A mesh's triangles ready for the contact world (welded, oriented, BVH
// built), made by BuildMeshGeometry on any thread and installed on the servo
// thread by ContactWorld::SwapMeshGeometry. Opaque; free it off the servo
// thread (its arrays are large).
struct MeshGeometry;
struct MeshGeometryDeleter {
  void operator()(MeshGeometry* g) const;
};
using MeshGeometryPtr = std::unique_ptr<MeshGeometry, MeshGeometryDeleter>;

// Non-RT, any thread (reads only `model`). Throws like ContactWorld::AddMesh.
MeshGeometryPtr BuildMeshGeometry(const ContactModel& model, const TriangleMeshView& mesh, const std::string& name);
// What PrepareMesh made of it.
const MeshInfo& GeometryInfo(const MeshGeometry& geometry);

struct ContactState {
  BodyMode mode = BodyMode::kCarried;
  Pose X_W_body;
  Twist V_W_body;
  // The device pose of the previous tick (start of the interpolation).
  Pose X_W_device_prev;
  bool has_device_pose = false;
};

class ContactWorld {
 public:
  // Non-RT. Validates the model and the wire (std::invalid_argument naming
  // the field) and builds the tool; add meshes with AddMesh.
  ContactWorld(const ContactModel& model, double wire_length_m, double wire_diameter_m);
  ~ContactWorld();
  ContactWorld(const ContactWorld&) = delete;
  ContactWorld& operator=(const ContactWorld&) = delete;

  // Non-RT. Copies a mesh (vertices in the mesh frame) placed at X_W_mesh and
  // returns its id (0, 1, ...), after PrepareMesh (mesh_prep.h): welded,
  // degenerate triangles dropped, closed parts turned to face outward. Meshes
  // are one-sided: the tool is pushed out along the face normal, so an open
  // mesh must be wound counter-clockwise seen from where the tool comes.
  // Throws std::invalid_argument naming `name` for: index count not a
  // multiple of 3 or zero, an index out of range (position and value),
  // non-finite vertices, no triangle with area left, or a mesh beyond ±5 m of
  // the world origin.
  // `stops`: which tool parts it stops (the rest passes through).
  int AddMesh(const TriangleMeshView& mesh, const Pose& X_W_mesh, const std::string& name = "mesh",
              MeshStops stops = MeshStops::kWholeTool);
  int AddMesh(const ContactMesh& mesh, const Pose& X_W_mesh, const std::string& name = "mesh",
              MeshStops stops = MeshStops::kWholeTool) {
    return AddMesh(ViewOf(mesh), X_W_mesh, name, stops);
  }
  // Non-RT. Swaps a mesh's triangles (e.g. after local re-meshing of an
  // eroded region), keeping its id and pose. Throws like AddMesh, or
  // std::out_of_range for an unknown id.
  void ReplaceMesh(int id, const TriangleMeshView& mesh);

  // RT. Installs `next` as mesh `id`'s triangles, keeping its id, pose and
  // what it stops, and forgets its contact points; returns the geometry it
  // replaced, for the caller to free off the servo thread. O(contact
  // manifolds), allocates nothing: the (tool, mesh) pairs and their
  // algorithms stay, only the shape under the mesh's collision object
  // changes. An unknown id or a null `next` changes nothing and returns
  // `next`.
  MeshGeometryPtr SwapMeshGeometry(int id, MeshGeometryPtr next);

  // RT. Moves a mesh (the tracked hand moved). An unknown id is ignored.
  void SetMeshPose(int id, const Pose& X_W_mesh);

  // Non-RT. Rebuilds the tool for another wire (ValidateWireOrThrow); keeps
  // the body's pose.
  void SetTool(double wire_length_m, double wire_diameter_m);

  // RT. Puts the body on the device pose, at rest, carried; forgets contacts.
  // The pose should be clear of the meshes (a body started inside a mesh is
  // pushed out the short way, which may be the wrong side).
  void Reset(const Pose& X_W_device);

  // RT, once per servo tick. X_W_device / V_W_device: the device control
  // point's pose and twist now; dt_s: time since the previous call. The first
  // call (or the first after Reset) starts with the body on the device pose.
  // Non-finite input or dt_s outside (0, max_dt_s] returns a zero wrench and
  // changes nothing.
  ContactOutput Step(const Pose& X_W_device, const Twist& V_W_device, double dt_s);

  const ContactModel& model() const;
  const ContactState& state() const;
  int mesh_count() const;
  // What AddMesh / ReplaceMesh made of a mesh (welding, winding, sharp
  // edges). Non-RT use; std::out_of_range for an unknown id.
  const MeshInfo& mesh_info(int id) const;
  double wire_length_m() const;
  double wire_diameter_m() const;
  // Farthest point of the collision shape from the control point.
  double bounding_radius_m() const;
  // Largest travel of any tool point per substep (see ContactModel).
  double max_substep_travel_m() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace kwsim::contact
