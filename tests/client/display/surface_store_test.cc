// The display's surfaces: after an erosion batch the re-meshed bricks equal
// a from-scratch mesh of the same volume — per surface the same triangles
// (as position triples), vertex and triangle counts and bounds — only the
// bricks that read an edited brick are re-meshed, only their chunks handed
// to the renderer, and the chunks' arrays hold exactly the store's meshes.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <map>
#include <set>
#include <tuple>
#include <vector>

#include "client/display/surface_store.h"
#include "common/volume/phantom.h"

namespace kwsim::display {
namespace {

using volume::TriangleMesh;
using Tri = std::array<std::tuple<float, float, float>, 3>;

// Triangles as sorted position triples (rotated to their smallest vertex,
// winding kept), in float like the GPU arrays.
std::vector<Tri> Triangles(const TriangleMesh& m) {
  std::vector<Tri> out;
  for (size_t i = 0; i < m.indices.size(); i += 3) {
    Tri t;
    for (int k = 0; k < 3; ++k) {
      const Vec3& p = m.vertices_m[m.indices[i + static_cast<size_t>(k)]];
      t[static_cast<size_t>(k)] = {static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z())};
    }
    std::rotate(t.begin(), std::min_element(t.begin(), t.end()), t.end());
    out.push_back(t);
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<Tri> Triangles(const std::vector<ChunkMesh>& chunks, Surface s) {
  std::vector<Tri> out;
  for (const ChunkMesh& c : chunks) {
    if (c.surface != s) continue;
    for (size_t i = 0; i < c.indices.size(); i += 3) {
      Tri t;
      for (int k = 0; k < 3; ++k) {
        const float* v = &c.vertices[6 * c.indices[i + static_cast<size_t>(k)]];
        t[static_cast<size_t>(k)] = {v[0], v[1], v[2]};
      }
      std::rotate(t.begin(), std::min_element(t.begin(), t.end()), t.end());
      out.push_back(t);
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

Eigen::AlignedBox3d Bounds(const TriangleMesh& m) {
  Eigen::AlignedBox3d b;
  for (const Vec3& p : m.vertices_m) b.extend(p);
  return b;
}

// The 4th metacarpal region of the hand phantom (bone, soft tissue, the
// tendons, nerves and vessels near it), 0.5 mm voxels (the 0.25 mm default
// takes a minute under ASan here; the bricks and cells are the same code).
volume::Volume Phantom() {
  volume::PhantomParams p;
  p.voxel_size_m = 0.5e-3;
  p.region_H = volume::BoneBox_H(volume::FindBone("metacarpal_4"), 4e-3);
  return volume::BuildHandPhantom(p);
}

TEST(SurfaceStore, RemeshedBricksAfterAnErosionBatchEqualAFromScratchMesh) {
  volume::Volume vol = Phantom();
  const size_t intact_bone_triangles = volume::ExtractSurface(vol, volume::kBoneMask, 1).triangle_count();
  SurfaceStore store;
  const UpdateStats first = store.Rebuild(vol);
  std::vector<ChunkMesh> uploaded = store.TakeDirtyChunks();
  EXPECT_EQ(uploaded.size(), static_cast<size_t>(kSurfaceCount) * first.chunks_rebuilt);
  for (Surface s : {Surface::kBone, Surface::kSkin}) ASSERT_GT(store.triangle_count(s), 1000u) << ToString(s);

  // A drilling batch: a 1.6 mm bore 3 mm into the shaft from the dorsal side.
  const auto& bone = volume::FindBone("metacarpal_4");
  const Vec3 axis_H = volume::PointOnBoneAxis_H(bone, 0.5 * bone.length_m());
  const Vec3 entry_H = volume::BoneSurfacePoint_H(bone, 0.5 * bone.length_m(), Vec3::UnitZ());
  // The phantom's hand frame is the world (PhantomParams::X_WH identity).
  const Vec3 outward = (entry_H - axis_H).normalized();
  const Vec3 out_W = entry_H + 2e-3 * outward, in_W = entry_H - 3e-3 * outward;
  std::array<int32_t, 512> ids{};
  volume::BrickIdSink sink(ids);
  const volume::ErodeResult r = vol.ErodeCapsule(out_W, in_W, 0.8e-3, volume::kBoneMask, sink);
  ASSERT_GT(r.voxels_removed, 20);
  ASSERT_FALSE(sink.overflowed());
  std::vector<int32_t> changed(sink.ids().begin(), sink.ids().end());

  const UpdateStats upd = store.Update(vol, changed);
  const std::vector<ChunkMesh> dirty = store.TakeDirtyChunks();
  std::set<int32_t> reading;  // the bricks whose cells read an edited brick
  for (int32_t id : changed) {
    const auto box = volume::BricksReading(vol, 2, vol.BrickCoords(id));
    for (int z = box.min.z(); z <= box.max.z(); ++z)
      for (int y = box.min.y(); y <= box.max.y(); ++y)
        for (int x = box.min.x(); x <= box.max.x(); ++x) reading.insert(vol.BrickId({x, y, z}));
  }
  std::printf("erosion batch: %zu bricks edited (read by %zu), %zu bricks re-meshed per surface of %d, %zu chunks "
              "rebuilt of %zu\n",
              changed.size(), reading.size(), upd.bricks_remeshed / kSurfaceCount, vol.brick_count(), upd.chunks_rebuilt,
              first.chunks_rebuilt);
  // Only where a changed voxel is read: at least the edited bricks, at most
  // every brick that reads an edited brick.
  EXPECT_GE(upd.bricks_remeshed, changed.size() * kSurfaceCount);
  EXPECT_LE(upd.bricks_remeshed, reading.size() * kSurfaceCount);
  EXPECT_LT(upd.chunks_rebuilt, first.chunks_rebuilt / 4);
  EXPECT_EQ(dirty.size(), upd.chunks_rebuilt * kSurfaceCount);

  // The renderer's view: the first upload with the dirty chunks replacing theirs.
  std::map<std::pair<int32_t, int>, ChunkMesh> gpu;
  for (auto& c : uploaded) gpu[{c.chunk_id, static_cast<int>(c.surface)}] = std::move(c);
  for (const ChunkMesh& c : dirty) {
    auto& slot = gpu[{c.chunk_id, static_cast<int>(c.surface)}];
    EXPECT_GT(c.version, slot.version);
    slot = c;
  }
  std::vector<ChunkMesh> now;
  for (auto& [k, c] : gpu) now.push_back(c);

  SurfaceStore fresh;
  fresh.Rebuild(vol);
  for (int si = 0; si < kSurfaceCount; ++si) {
    const Surface s = static_cast<Surface>(si);
    const TriangleMesh a = store.Merged(s), b = fresh.Merged(s);
    EXPECT_EQ(a.vertices_m.size(), b.vertices_m.size()) << ToString(s);
    EXPECT_EQ(a.triangle_count(), b.triangle_count()) << ToString(s);
    if (!a.vertices_m.empty()) {
      EXPECT_TRUE(Bounds(a).min().isApprox(Bounds(b).min()) && Bounds(a).max().isApprox(Bounds(b).max())) << ToString(s);
    }
    EXPECT_EQ(Triangles(a), Triangles(b)) << ToString(s);
    EXPECT_EQ(Triangles(now, s), Triangles(b)) << ToString(s) << ": the renderer's chunks";
    // Against the whole-volume extraction (one vertex per lattice edge):
    // the same triangles; per-brick meshes repeat the seam vertices.
    const TriangleMesh whole =
        volume::ExtractSurface(vol, MaskOf(s), fresh.options().stride_vox[static_cast<size_t>(si)]);
    EXPECT_EQ(a.triangle_count(), whole.triangle_count()) << ToString(s);
    EXPECT_EQ(Triangles(a), Triangles(whole)) << ToString(s);
    EXPECT_GE(a.vertices_m.size(), whole.vertices_m.size()) << ToString(s);
  }
  // A brick sent again with the same voxels (a VolumeChunk repeated)
  // re-meshes nothing.
  const UpdateStats again = store.Update(vol, changed);
  EXPECT_EQ(again.bricks_remeshed, 0u);
  EXPECT_TRUE(store.TakeDirtyChunks().empty());
  // The bore shows: more bone triangles than before the erosion.
  EXPECT_GT(store.triangle_count(Surface::kBone), intact_bone_triangles);
}

TEST(SurfaceStore, BadOptionsAreRejectedByName) {
  SurfaceOptions o;
  o.stride_vox[1] = 0;
  EXPECT_THROW({ SurfaceStore s(o); }, std::invalid_argument);
  o = {};
  o.chunk_bricks = 0;
  EXPECT_THROW({ SurfaceStore s(o); }, std::invalid_argument);
}

}  // namespace
}  // namespace kwsim::display
