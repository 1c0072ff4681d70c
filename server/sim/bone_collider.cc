#include "server/sim/bone_collider.h"

#include <algorithm>
#include <cmath>

namespace kwsim::sim {

ColliderStrides BoneColliderStrides(double voxel_size_m) {
  ColliderStrides s;
  s.coarse = std::clamp(static_cast<int>(std::lround(1.0e-3 / voxel_size_m)), 1, 16);
  s.fine = std::clamp(static_cast<int>(std::lround(0.25e-3 / voxel_size_m)), 1, 16);
  return s;
}

contact::ContactMesh FarSpeckMesh() {
  contact::ContactMesh mesh;
  mesh.vertices_m = {Vec3(4, 4, 4), Vec3(4.001, 4, 4), Vec3(4, 4.001, 4)};  // 4 m away
  mesh.indices = {0, 1, 2};
  return mesh;
}

BoneColliderMesher::BoneColliderMesher(const volume::Volume& volume, const contact::ContactMesh& pristine_base)
    : volume_(volume), pristine_base_(pristine_base), strides_(BoneColliderStrides(volume.voxel_size_m())) {
  chunk_dims_ = (volume_.brick_dims().array() + (kChunkBricks - 1)) / kChunkBricks;
  const double brick_m = volume::kBrickEdge * volume_.voxel_size_m();
  const size_t n = pristine_base_.indices.size() / 3;
  base_triangle_chunk_.resize(n);
  for (size_t t = 0; t < n; ++t) {
    const Vec3 c = (pristine_base_.vertices_m[pristine_base_.indices[3 * t]] +
                    pristine_base_.vertices_m[pristine_base_.indices[3 * t + 1]] +
                    pristine_base_.vertices_m[pristine_base_.indices[3 * t + 2]]) /
                   3.0;
    const Eigen::Vector3i brick = (c / brick_m).array().floor().cast<int>().matrix();
    base_triangle_chunk_[t] = ChunkOfBrick(brick);
  }
}

int BoneColliderMesher::ChunkOfBrick(const Eigen::Vector3i& brick) const {
  const Eigen::Vector3i c = (brick.array().max(0) / kChunkBricks).min(chunk_dims_.array() - 1).matrix();
  return c.x() + chunk_dims_.x() * (c.y() + chunk_dims_.y() * c.z());
}

void BoneColliderMesher::SetBrick(int32_t id, std::span<const volume::Voxel, volume::kBrickVoxels> voxels) {
  volume_.SetBrick(id, voxels);
  // Every chunk with a cell that reads this brick's voxels.
  const volume::BrickBox box = volume::BricksReading(volume_, strides_.fine, volume_.BrickCoords(id));
  for (int z = box.min.z() / kChunkBricks; z <= box.max.z() / kChunkBricks; ++z)
    for (int y = box.min.y() / kChunkBricks; y <= box.max.y() / kChunkBricks; ++y)
      for (int x = box.min.x() / kChunkBricks; x <= box.max.x() / kChunkBricks; ++x) {
        const int chunk = ChunkOfBrick(Eigen::Vector3i(x, y, z) * kChunkBricks);
        if (!fine_.contains(chunk)) base_dirty_ = true;  // it leaves the base
        dirty_chunks_.insert(chunk);
      }
}

BoneColliderUpdate BoneColliderMesher::Rebuild() {
  BoneColliderUpdate u;
  for (int chunk : dirty_chunks_) {
    const Eigen::Vector3i c(chunk % chunk_dims_.x(), (chunk / chunk_dims_.x()) % chunk_dims_.y(),
                            chunk / (chunk_dims_.x() * chunk_dims_.y()));
    const Eigen::Vector3i lo = c * kChunkBricks;
    const Eigen::Vector3i hi = (lo.array() + (kChunkBricks - 1)).min(volume_.brick_dims().array() - 1).matrix();
    fine_[chunk] = volume::ExtractSurfaceInBricks(volume_, volume::kBoneMask, strides_.fine, lo, hi);
    ++u.chunks_extracted;
  }
  dirty_chunks_.clear();
  u.fine_chunks = fine_.size();
  for (const auto& [chunk, m] : fine_) {
    const auto base = static_cast<uint32_t>(u.bores.vertices_m.size());
    u.bores.vertices_m.insert(u.bores.vertices_m.end(), m.vertices_m.begin(), m.vertices_m.end());
    for (uint32_t i : m.indices) u.bores.indices.push_back(base + i);
  }
  if (u.bores.indices.empty()) u.bores = FarSpeckMesh();
  if (base_dirty_) {
    u.base_changed = true;
    base_dirty_ = false;
    // The pristine triangles outside the fine chunks, on all the pristine
    // vertices (unreferenced ones cost a little memory, nothing else: the
    // BVH is over triangles).
    u.base.vertices_m = pristine_base_.vertices_m;
    u.base.indices.reserve(pristine_base_.indices.size());
    for (size_t t = 0; t < base_triangle_chunk_.size(); ++t)
      if (!fine_.contains(base_triangle_chunk_[t]))
        u.base.indices.insert(u.base.indices.end(), pristine_base_.indices.begin() + static_cast<std::ptrdiff_t>(3 * t),
                              pristine_base_.indices.begin() + static_cast<std::ptrdiff_t>(3 * t + 3));
    if (u.base.indices.empty()) u.base = FarSpeckMesh();
  }
  return u;
}

}  // namespace kwsim::sim
