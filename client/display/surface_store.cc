#include "client/display/surface_store.h"

#include <algorithm>
#include <chrono>
#include <set>

namespace kwsim::display {

using volume::TissueMask;
using volume::TriangleMesh;

const char* ToString(Surface s) {
  switch (s) {
    case Surface::kBone: return "bone";
    case Surface::kSkin: return "skin";
    case Surface::kTendon: return "tendon";
    case Surface::kNerve: return "nerve";
    case Surface::kVessel: return "vessel";
  }
  return "?";
}

TissueMask MaskOf(Surface s) {
  using volume::Tissue;
  switch (s) {
    case Surface::kBone: return volume::kBoneMask;
    case Surface::kSkin: return volume::kAnyTissueMask;
    case Surface::kTendon: return volume::MaskOf(Tissue::kTendon);
    case Surface::kNerve: return volume::MaskOf(Tissue::kNerve);
    case Surface::kVessel: return volume::MaskOf(Tissue::kVessel);
  }
  return 0;
}

namespace {
double MsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

SurfaceStore::SurfaceStore(SurfaceOptions options) : options_(options) {
  for (int s : options_.stride_vox) {
    if (s < 1 || s > 16) throw std::invalid_argument("SurfaceOptions.stride_vox: " + std::to_string(s) + " is outside [1, 16]");
  }
  if (options_.chunk_bricks < 1 || options_.chunk_bricks > 64) {
    throw std::invalid_argument("SurfaceOptions.chunk_bricks: " + std::to_string(options_.chunk_bricks) +
                                " is outside [1, 64]");
  }
}

int32_t SurfaceStore::ChunkOf(int32_t brick) const {
  const Eigen::Vector3i b(brick % brick_dims_.x(), (brick / brick_dims_.x()) % brick_dims_.y(),
                          brick / (brick_dims_.x() * brick_dims_.y()));
  const Eigen::Vector3i c = b / options_.chunk_bricks;
  return c.x() + chunk_dims_.x() * (c.y() + chunk_dims_.y() * c.z());
}

void SurfaceStore::MeshBrick(const volume::Volume& volume, int32_t brick, UpdateStats* stats) {
  const Eigen::Vector3i b = volume.BrickCoords(brick);
  for (int s = 0; s < kSurfaceCount; ++s) {
    TriangleMesh m = volume::ExtractSurfaceInBricks(volume, MaskOf(static_cast<Surface>(s)),
                                                    options_.stride_vox[static_cast<size_t>(s)], b, b, true);
    auto& slot = bricks_[static_cast<size_t>(s)];
    if (m.indices.empty()) {
      slot.erase(brick);
    } else {
      slot[brick] = std::move(m);
    }
    ++stats->bricks_remeshed;
  }
}

UpdateStats SurfaceStore::Rebuild(const volume::Volume& volume) {
  for (auto& m : bricks_) m.clear();
  pending_.clear();
  snapshot_.clear();
  brick_dims_ = volume.brick_dims();
  chunk_dims_ = (brick_dims_.array() + options_.chunk_bricks - 1) / options_.chunk_bricks;
  // Every brick whose cells can read a stored brick: air bricks next to
  // tissue hold surface cells too.
  std::vector<int32_t> stored;
  for (int32_t id = 0; id < volume.brick_count(); ++id) {
    if (volume.BrickStored(id)) stored.push_back(id);
  }
  UpdateStats stats;
  MeshAround(volume, stored, /*all=*/true, &stats);
  // Every chunk is new to the renderer, with triangles or not.
  const auto t0 = std::chrono::steady_clock::now();
  const int32_t chunks = chunk_dims_.prod();
  for (int32_t c = 0; c < chunks; ++c) PackChunk(c);
  stats.chunks_rebuilt = static_cast<size_t>(chunks);
  stats.pack_ms = MsSince(t0);
  return stats;
}

UpdateStats SurfaceStore::Update(const volume::Volume& volume, std::span<const int32_t> changed_bricks) {
  if (volume.brick_dims() != brick_dims_) return Rebuild(volume);
  UpdateStats stats;
  const std::set<int32_t> chunks = MeshAround(volume, changed_bricks, /*all=*/false, &stats);
  const auto t0 = std::chrono::steady_clock::now();
  for (int32_t c : chunks) PackChunk(c);
  stats.chunks_rebuilt = chunks.size();
  stats.pack_ms = MsSince(t0);
  return stats;
}

std::set<int32_t> SurfaceStore::MeshAround(const volume::Volume& volume, std::span<const int32_t> changed_bricks,
                                           bool all, UpdateStats* stats) {
  using volume::kBrickEdge;
  // A cell at lattice point a (voxel a·s) reads voxels a·s − 1 … a·s + s + 1,
  // so the cells reading a changed voxel box [lo, hi] have their lowest
  // lattice point in [lo − s − 1, hi + 1] (widest stride), and belong to the
  // bricks holding those points.
  const int stride = *std::max_element(options_.stride_vox.begin(), options_.stride_vox.end());
  const Eigen::Vector3i last = brick_dims_ - Eigen::Vector3i::Ones();
  std::set<int32_t> redo;
  std::array<volume::Voxel, volume::kBrickVoxels> now;
  for (int32_t id : changed_bricks) {
    if (id < 0 || id >= volume.brick_count()) continue;
    const Eigen::Vector3i b = volume.BrickCoords(id);
    if (volume.BrickStored(id)) {
      volume.CopyBrick(id, now);
    } else {
      now.fill(0);
    }
    Eigen::Vector3i lo = Eigen::Vector3i::Constant(kBrickEdge), hi = Eigen::Vector3i::Constant(-1);
    const auto old = snapshot_.find(id);
    for (int z = 0; z < kBrickEdge; ++z) {
      for (int y = 0; y < kBrickEdge; ++y) {
        for (int x = 0; x < kBrickEdge; ++x) {
          const size_t k = static_cast<size_t>(volume::BrickVoxelOffset(x, y, z));
          const volume::Voxel before = old == snapshot_.end() ? 0 : old->second[k];
          if (all || before != now[k]) {
            lo = lo.cwiseMin(Eigen::Vector3i(x, y, z));
            hi = hi.cwiseMax(Eigen::Vector3i(x, y, z));
          }
        }
      }
    }
    if (volume.BrickStored(id)) {
      snapshot_[id] = now;
    } else {
      snapshot_.erase(id);
    }
    if ((hi.array() < 0).any()) continue;  // rewritten with the same voxels
    const Eigen::Vector3i lo_v = b * kBrickEdge + lo, hi_v = b * kBrickEdge + hi;
    const Eigen::Vector3i from =
        ((lo_v.array() - stride - 1).max(0) / kBrickEdge).min(last.array()).matrix();
    const Eigen::Vector3i to = ((hi_v.array() + 1).max(0) / kBrickEdge).min(last.array()).matrix();
    for (int z = from.z(); z <= to.z(); ++z)
      for (int y = from.y(); y <= to.y(); ++y)
        for (int x = from.x(); x <= to.x(); ++x) redo.insert(volume.BrickId({x, y, z}));
  }
  const auto t0 = std::chrono::steady_clock::now();
  std::set<int32_t> chunks;
  for (int32_t id : redo) {
    MeshBrick(volume, id, stats);
    chunks.insert(ChunkOf(id));
  }
  stats->mesh_ms = MsSince(t0);
  return chunks;
}

void SurfaceStore::PackChunk(int32_t chunk) {
  const Eigen::Vector3i c(chunk % chunk_dims_.x(), (chunk / chunk_dims_.x()) % chunk_dims_.y(),
                          chunk / (chunk_dims_.x() * chunk_dims_.y()));
  const Eigen::Vector3i lo = c * options_.chunk_bricks;
  const Eigen::Vector3i hi = (lo.array() + options_.chunk_bricks).min(brick_dims_.array()) - 1;
  auto& version = versions_[chunk];
  for (int s = 0; s < kSurfaceCount; ++s) {
    ChunkMesh out;
    out.chunk_id = chunk;
    out.surface = static_cast<Surface>(s);
    out.version = ++version[static_cast<size_t>(s)];
    const auto& slot = bricks_[static_cast<size_t>(s)];
    // Bricks in id order (z, then y, then x), so a chunk's arrays depend
    // only on the meshes, not on the order in which they were made.
    for (int z = lo.z(); z <= hi.z(); ++z) {
      for (int y = lo.y(); y <= hi.y(); ++y) {
        for (int x = lo.x(); x <= hi.x(); ++x) {
          const auto it = slot.find(x + brick_dims_.x() * (y + brick_dims_.y() * z));
          if (it == slot.end()) continue;
          const TriangleMesh& m = it->second;
          const auto base = static_cast<uint32_t>(out.vertices.size() / 6);
          for (size_t i = 0; i < m.vertices_m.size(); ++i) {
            const Vec3& p = m.vertices_m[i];
            const Vec3& n = m.normals[i];
            out.vertices.insert(out.vertices.end(), {static_cast<float>(p.x()), static_cast<float>(p.y()),
                                                     static_cast<float>(p.z()), static_cast<float>(n.x()),
                                                     static_cast<float>(n.y()), static_cast<float>(n.z())});
          }
          for (uint32_t idx : m.indices) out.indices.push_back(base + idx);
        }
      }
    }
    // Replaces a pending chunk of the same surface not yet taken.
    pending_[{chunk, s}] = std::move(out);
  }
}

std::vector<ChunkMesh> SurfaceStore::TakeDirtyChunks() {
  std::vector<ChunkMesh> out;
  out.reserve(pending_.size());
  for (auto& [key, mesh] : pending_) out.push_back(std::move(mesh));
  pending_.clear();
  return out;
}

TriangleMesh SurfaceStore::Merged(Surface s) const {
  TriangleMesh out;
  for (const auto& [id, m] : bricks_[static_cast<size_t>(s)]) {
    const auto base = static_cast<uint32_t>(out.vertices_m.size());
    out.vertices_m.insert(out.vertices_m.end(), m.vertices_m.begin(), m.vertices_m.end());
    out.normals.insert(out.normals.end(), m.normals.begin(), m.normals.end());
    for (uint32_t idx : m.indices) out.indices.push_back(base + idx);
  }
  return out;
}

size_t SurfaceStore::triangle_count(Surface s) const {
  size_t n = 0;
  for (const auto& [id, m] : bricks_[static_cast<size_t>(s)]) n += m.triangle_count();
  return n;
}

}  // namespace kwsim::display
