// The display's surfaces from the live volume: bone, skin and each risk
// structure (tendon, nerve, vessel) by marching cubes
// (common/volume/marching_cubes.h), kept per brick so that after an erosion
// only the bricks whose cells read an edited brick are re-meshed
// (BricksReading), and handed to the renderer as GPU-ready chunks — boxes
// of chunk_bricks³ bricks, one interleaved vertex array per surface — of
// which only the changed ones are rebuilt. The per-brick meshes are the
// partition ExtractSurfaceInBricks guarantees, so the union of the chunks
// has exactly the triangles of a from-scratch extraction.
//
// Thread: one thread (the display's mirror thread, off the render thread).
// Not real-time. TakeDirtyChunks' result is moved to the render thread.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <set>
#include <utility>
#include <span>
#include <vector>

#include "common/volume/marching_cubes.h"
#include "common/volume/volume.h"

namespace kwsim::display {

enum class Surface : uint8_t { kBone = 0, kSkin, kTendon, kNerve, kVessel };
inline constexpr int kSurfaceCount = 5;
const char* ToString(Surface s);  // "bone", "skin", "tendon", "nerve", "vessel"
// Bone: cortical | cancellous; skin: every tissue (the outer surface of the
// hand); the risk structures their own label.
volume::TissueMask MaskOf(Surface s);

struct SurfaceOptions {
  std::array<int, kSurfaceCount> stride_vox = {1, 2, 1, 1, 1};  // per Surface
  int chunk_bricks = 4;  // chunk edge in bricks
};

// One chunk of one surface, ready for a VBO: per vertex x y z nx ny nz
// (float, volume frame V, metres; unit outward normals), 3 indices per
// triangle. Empty vertices: the chunk has no triangles of this surface now.
struct ChunkMesh {
  int32_t chunk_id = 0;  // cx + ncx·(cy + ncy·cz) over the chunk grid
  Surface surface = Surface::kBone;
  uint64_t version = 0;  // increases each time this chunk is rebuilt
  std::vector<float> vertices;
  std::vector<uint32_t> indices;
  size_t triangle_count() const { return indices.size() / 3; }
};

struct UpdateStats {
  size_t bricks_remeshed = 0;  // per surface summed
  size_t chunks_rebuilt = 0;
  double mesh_ms = 0.0;        // marching cubes
  double pack_ms = 0.0;        // chunk arrays
};

class SurfaceStore {
 public:
  explicit SurfaceStore(SurfaceOptions options = {});

  // Meshes everything of `volume` (a new session or attempt): every chunk
  // becomes dirty.
  UpdateStats Rebuild(const volume::Volume& volume);
  // After the bricks in `changed_bricks` were rewritten (MirrorChanges::
  // changed_bricks): compares each with the voxels it had when last meshed,
  // re-meshes the bricks whose cells read a voxel that changed (a drilling
  // batch inside one brick re-meshes that brick, not its 26 neighbours),
  // rebuilds the chunks holding those.
  UpdateStats Update(const volume::Volume& volume, std::span<const int32_t> changed_bricks);
  // The chunks rebuilt since the last call (moved out).
  std::vector<ChunkMesh> TakeDirtyChunks();

  // The current surface as one mesh: every brick's triangles, in brick id
  // order (vertices not shared across bricks), with normals.
  volume::TriangleMesh Merged(Surface s) const;
  size_t triangle_count(Surface s) const;
  const SurfaceOptions& options() const { return options_; }

 private:
  void MeshBrick(const volume::Volume& volume, int32_t brick, UpdateStats* stats);
  // Re-meshes the bricks whose cells read a voxel of `changed` that differs
  // from the snapshot (all of them with `all`); returns their chunks.
  std::set<int32_t> MeshAround(const volume::Volume& volume, std::span<const int32_t> changed, bool all,
                               UpdateStats* stats);
  void PackChunk(int32_t chunk);
  int32_t ChunkOf(int32_t brick) const;

  SurfaceOptions options_;
  Eigen::Vector3i brick_dims_ = Eigen::Vector3i::Zero();
  Eigen::Vector3i chunk_dims_ = Eigen::Vector3i::Zero();
  // Per surface, per brick id with triangles: its mesh.
  std::array<std::map<int32_t, volume::TriangleMesh>, kSurfaceCount> bricks_;
  std::map<int32_t, std::array<uint64_t, kSurfaceCount>> versions_;
  // The voxels of each stored brick as last meshed (absent: all air).
  std::map<int32_t, std::array<volume::Voxel, volume::kBrickVoxels>> snapshot_;
  std::vector<int32_t> dirty_chunks_;
  std::map<std::pair<int32_t, int>, ChunkMesh> pending_;  // (chunk, surface)
};

}  // namespace kwsim::display
