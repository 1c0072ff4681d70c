// The Free state's bone collider follows the drilled volume (DESIGN section
// 5: surfaces re-meshed locally after erosion; issue: the bores must be felt
// where they are, not the pristine surface over them).
//
// Two contact meshes in the volume frame V:
//  - the base: the pristine bone surface on the coarse lattice
//    (SimModel::bone_meshes[0]) less the chunks drilled into;
//  - the bores: those chunks on the fine lattice, where a bore shows.
// A chunk is kChunkBricks³ bricks. After an erosion only the chunks whose
// cells read an edited brick are extracted again; the base changes only when
// a chunk turns fine (a bore reaching a new chunk). Where a fine chunk meets
// a coarse one the seam is open: the two lattices cut the shared face
// differently, by less than the coarse lattice's own error.
//
// Non-RT, no threads: the server runs it on its mesher thread and swaps the
// geometry into the servo's contact world between ticks (server/app/servo.h);
// RunProcedure runs it inline when asked.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <unordered_map>
#include <unordered_set>
#include <vector>

#include "common/volume/marching_cubes.h"
#include "common/volume/volume.h"
#include "server/contact/contact_model.h"

namespace kwsim::sim {

inline constexpr int kChunkBricks = 4;

struct ColliderStrides {
  int coarse = 4;  // the base: a 1 mm lattice (shaft and driller are millimetres wide)
  int fine = 1;    // the bores: a 0.25 mm lattice, at most the voxel
};
ColliderStrides BoneColliderStrides(double voxel_size_m);

// A mesh nothing reaches (a contact world mesh must have a triangle).
contact::ContactMesh FarSpeckMesh();

struct BoneColliderUpdate {
  bool base_changed = false;
  contact::ContactMesh base;   // set when base_changed
  contact::ContactMesh bores;  // always (FarSpeckMesh when none)
  size_t fine_chunks = 0;
  size_t chunks_extracted = 0;  // this rebuild
};

class BoneColliderMesher {
 public:
  // Copies `volume` (the one being drilled, as it is now) and keeps a
  // reference to `pristine_base`, which must outlive the mesher.
  BoneColliderMesher(const volume::Volume& volume, const contact::ContactMesh& pristine_base);

  // A brick's voxels as they are now (the servo's BrickMessage). Throws as
  // Volume::SetBrick does for a bad id or voxel.
  void SetBrick(int32_t id, std::span<const volume::Voxel, volume::kBrickVoxels> voxels);
  bool dirty() const { return !dirty_chunks_.empty(); }
  BoneColliderUpdate Rebuild();

  const volume::Volume& volume() const { return volume_; }
  ColliderStrides strides() const { return strides_; }

 private:
  int ChunkOfBrick(const Eigen::Vector3i& brick) const;

  volume::Volume volume_;
  const contact::ContactMesh& pristine_base_;
  ColliderStrides strides_;
  Eigen::Vector3i chunk_dims_;
  std::vector<int32_t> base_triangle_chunk_;  // chunk of each pristine base triangle (its centroid)
  std::unordered_map<int, volume::TriangleMesh> fine_;
  std::unordered_set<int> dirty_chunks_;
  bool base_dirty_ = false;
};

}  // namespace kwsim::sim
