// Surfaces of a set of labels (bone = cortical|cancellous, skin = every
// non-air label, ...) extracted from a Volume by marching cubes: coarse
// collision meshes for Bullet (stride 2–4) and display meshes (stride 1),
// re-meshed per box of bricks after erosion. DESIGN section 5.
//
// Thread: any (reads the volume; the caller keeps writers away meanwhile).
// Real-time safe: no (allocates the mesh).
//
// Method: a scalar field on a lattice of voxel centres every `stride`
// voxels, f = the 1-2-1 weighted share (of 64) of in-set voxels in the 3×3×3
// neighbourhood of the lattice point, iso-level 32.5/64 (never equal to a
// lattice value, so no vertex sits on a lattice point and triangles do not
// collapse there); vertices interpolate linearly along lattice
// edges (a flat voxel face comes out within h/64 of where it is). The case
// table is generated from its definition, not typed in: per cube face the
// iso-segments separate inside corners (a face with two diagonal inside
// corners cuts each off on its own), the segments chain into loops on the
// cube's surface, and each loop is fanned into triangles without chords
// along a face. Both cells that share a face derive the same segments, so
// the mesh is closed (the lattice extends one step beyond the grid, where
// everything is outside) and every edge is shared by exactly two triangles
// with opposite directions.
//
// Output: vertices in the volume frame V (metres; the mesh moves with
// X_WV), triangles counter-clockwise seen from outside the label set, i.e.
// (b − a) × (c − a) points out of the set. Vertices are shared within one
// extraction. The filter pulls strongly curved surfaces in a little
// (measured on voxel balls: area −1 % at a 10-voxel radius, −8 % at 4).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "common/math/spatial.h"
#include "common/volume/volume.h"

namespace kwsim::volume {

struct TriangleMesh {
  std::vector<Vec3> vertices_m;   // volume frame V
  std::vector<uint32_t> indices;  // 3 per triangle
  // With with_normals: per vertex, the unit outward normal −∇f (a Sobel of
  // the voxels the field reads, interpolated along the edge like the
  // vertex), so it depends on the voxels alone and is the same on both
  // sides of a brick seam; zero where the gradient vanishes. Else empty.
  std::vector<Vec3> normals;
  size_t triangle_count() const { return indices.size() / 3; }
};

// The whole volume. Throws std::invalid_argument unless 1 <= stride_vox <= 16.
TriangleMesh ExtractSurface(const Volume& volume, TissueMask labels, int stride_vox, bool with_normals = false);

// The cells owned by the bricks in [brick_min, brick_max] (inclusive brick
// coordinates; a cell belongs to the brick holding its lowest lattice point).
// The union over any partition of the bricks into boxes has exactly the
// triangles of ExtractSurface, with identical vertex positions along the
// seams, so a client replaces the chunks whose bricks a VoxelEdit names.
// Throws std::invalid_argument for a bad stride or an empty/outside box.
TriangleMesh ExtractSurfaceInBricks(const Volume& volume, TissueMask labels, int stride_vox,
                                    const Eigen::Vector3i& brick_min, const Eigen::Vector3i& brick_max,
                                    bool with_normals = false);

// The bricks whose cells read a voxel of `brick` (a cell reads up to
// stride + 1 voxels past its lowest lattice point and one before it): the
// chunks to re-extract after that brick was edited (a safe bound: one brick
// above, 1 + stride/8 below). Clipped to the grid.
struct BrickBox {
  Eigen::Vector3i min, max;  // inclusive
};
BrickBox BricksReading(const Volume& volume, int stride_vox, const Eigen::Vector3i& brick);

// Σ triangle areas.
double MeshArea_m2(const TriangleMesh& mesh);
// Enclosed volume by the divergence theorem (positive for outward winding;
// meaningful for closed meshes).
double MeshVolume_m3(const TriangleMesh& mesh);
// The mesh with its vertices mapped by X (e.g. X_WV to world).
TriangleMesh Transformed(const TriangleMesh& mesh, const Pose& X);

}  // namespace kwsim::volume
