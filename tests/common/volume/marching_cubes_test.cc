// Marching cubes: a voxel sphere's area, closedness and outward winding;
// watertight on random noise (exercises the generated case table); region
// meshes partition the full mesh; re-meshing after erosion.
#include "common/volume/marching_cubes.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <random>
#include <set>
#include <tuple>
#include <vector>

namespace kwsim::volume {
namespace {

constexpr double kMm = 1e-3;

// Every directed edge once, its reverse once: closed, consistently wound,
// edge-manifold.
int BadEdges(const TriangleMesh& m) {
  std::map<std::pair<uint32_t, uint32_t>, int> n;
  for (size_t i = 0; i < m.indices.size(); i += 3) {
    for (int k = 0; k < 3; ++k) ++n[{m.indices[i + k], m.indices[i + (k + 1) % 3]}];
  }
  int bad = 0;
  for (const auto& [e, c] : n) {
    const auto r = n.find({e.second, e.first});
    if (c != 1 || r == n.end() || r->second != 1) ++bad;
  }
  return bad;
}

Volume Sphere(const Vec3& centre_V, double r, double h, int n, Tissue t = Tissue::kCortical) {
  Volume v({n, n, n}, h);
  for (int z = 0; z < n; ++z)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x)
        if ((v.VoxelCentre_V({x, y, z}) - centre_V).norm() <= r) v.Set({x, y, z}, MakeVoxel(t, 1.5));
  return v;
}

// Triangles as position triples, rotated to start at the smallest vertex
// (winding kept), for comparing meshes extracted in pieces.
using Tri = std::array<std::tuple<double, double, double>, 3>;
std::vector<Tri> Triangles(const TriangleMesh& m) {
  std::vector<Tri> out;
  for (size_t i = 0; i < m.indices.size(); i += 3) {
    Tri t;
    for (int k = 0; k < 3; ++k) {
      const Vec3& p = m.vertices_m[m.indices[i + k]];
      t[static_cast<size_t>(k)] = {p.x(), p.y(), p.z()};
    }
    std::rotate(t.begin(), std::min_element(t.begin(), t.end()), t.end());
    out.push_back(t);
  }
  std::sort(out.begin(), out.end());
  return out;
}

TEST(MarchingCubes, SphereAreaClosedAndOutward) {
  // r = 10.3 voxels of 1 mm: 4πr² = 1333.2 mm², (4/3)πr³ = 4577.2 mm³.
  const double r = 10.3 * kMm;
  const Vec3 c = Vec3(16.2, 15.9, 16.1) * kMm;
  const Volume v = Sphere(c, r, 1e-3, 32);
  for (int stride : {1, 2, 4}) {
    const TriangleMesh m = ExtractSurface(v, kBoneMask, stride);
    ASSERT_GT(m.triangle_count(), 100u);
    EXPECT_EQ(BadEdges(m), 0) << "stride " << stride;
    const double area = MeshArea_m2(m), want = 4 * M_PI * r * r;
    EXPECT_NEAR(area / want, 1.0, stride == 1 ? 0.02 : 0.04) << "stride " << stride;
    EXPECT_NEAR(MeshVolume_m3(m) / (4.0 / 3.0 * M_PI * r * r * r), 1.0, 0.07) << "stride " << stride;
    for (size_t i = 0; i < m.indices.size(); i += 3) {
      const Vec3& a = m.vertices_m[m.indices[i]];
      const Vec3& b = m.vertices_m[m.indices[i + 1]];
      const Vec3& d = m.vertices_m[m.indices[i + 2]];
      const Vec3 n = (b - a).cross(d - a);
      ASSERT_GT(n.dot((a + b + d) / 3.0 - c), 0.0) << "inward triangle " << i / 3;
    }
    // Vertices lie near the sphere (within a voxel).
    for (const Vec3& p : m.vertices_m) ASSERT_NEAR((p - c).norm(), r, 1.0 * kMm);
  }
  // Fewer triangles at a coarser stride: 4× fewer per halving of detail.
  EXPECT_LT(ExtractSurface(v, kBoneMask, 4).triangle_count() * 8, ExtractSurface(v, kBoneMask, 1).triangle_count());
}

TEST(MarchingCubes, WatertightOnRandomNoise) {
  std::mt19937 rng(5);
  for (int trial = 0; trial < 3; ++trial) {
    Volume v({19, 18, 17}, 1e-3);
    for (int z = 0; z < 17; ++z)
      for (int y = 0; y < 18; ++y)
        for (int x = 0; x < 19; ++x)
          if (rng() % 2) v.Set({x, y, z}, MakeVoxel(Tissue::kCancellous, 0.4));
    for (int stride : {1, 2, 3}) {
      const TriangleMesh m = ExtractSurface(v, kBoneMask, stride);
      EXPECT_GT(m.triangle_count(), 0u);
      EXPECT_EQ(BadEdges(m), 0) << "trial " << trial << " stride " << stride;
      EXPECT_GT(MeshVolume_m3(m), 0.0);
    }
  }
}

TEST(MarchingCubes, LabelSetsAndEdgeCases) {
  // Soft tissue ball (r 9 mm) around a bone ball (r 4 mm): the skin
  // surface is the outer one, the bone surface the inner one.
  const Vec3 c = Vec3(12.1, 11.8, 12.3) * kMm;
  Volume v({24, 24, 24}, 1e-3);
  for (int z = 0; z < 24; ++z)
    for (int y = 0; y < 24; ++y)
      for (int x = 0; x < 24; ++x) {
        const double d = (v.VoxelCentre_V({x, y, z}) - c).norm();
        if (d <= 4 * kMm) {
          v.Set({x, y, z}, MakeVoxel(Tissue::kCortical, 2));
        } else if (d <= 9 * kMm) {
          v.Set({x, y, z}, MakeVoxel(Tissue::kSoftTissue, 1));
        }
      }
  const double skin = MeshArea_m2(ExtractSurface(v, kAnyTissueMask, 1));
  const double bone = MeshArea_m2(ExtractSurface(v, kBoneMask, 1));
  EXPECT_NEAR(skin / (4 * M_PI * 81e-6), 1.0, 0.03);
  // A 4-voxel ball comes out small (measured −8.5 % area): the 1-2-1 filter
  // pulls strongly curved surfaces in by ~0.2 voxel.
  EXPECT_NEAR(bone / (4 * M_PI * 16e-6), 0.92, 0.04);
  // Nothing of a label → no triangles; bad strides throw.
  EXPECT_EQ(ExtractSurface(v, MaskOf(Tissue::kNerve), 1).triangle_count(), 0u);
  EXPECT_THROW(ExtractSurface(v, kBoneMask, 0), std::invalid_argument);
  EXPECT_THROW(ExtractSurface(v, kBoneMask, 17), std::invalid_argument);
  EXPECT_THROW(ExtractSurfaceInBricks(v, kBoneMask, 1, {0, 0, 0}, {3, 0, 0}), std::invalid_argument);
  // A set touching the grid faces is closed by the grid boundary.
  Volume full({9, 10, 11}, 1e-3);
  for (int z = 0; z < 11; ++z)
    for (int y = 0; y < 10; ++y)
      for (int x = 0; x < 9; ++x) full.Set({x, y, z}, MakeVoxel(Tissue::kCortical, 2));
  const TriangleMesh box = ExtractSurface(full, kBoneMask, 1);
  EXPECT_EQ(BadEdges(box), 0);
  // 9×10×11 mm box, 2(90 + 110 + 99) = 598 mm²: the faces come out flat
  // where the voxel faces are, the filter rounds edges and corners (about a
  // voxel), so somewhat less (measured 86 %).
  EXPECT_GT(MeshArea_m2(box), 0.8 * 598e-6);
  EXPECT_LT(MeshArea_m2(box), 0.95 * 598e-6);
  EXPECT_NEAR(MeshVolume_m3(box) / 990e-9, 1.0, 0.1);
  // Transformed maps vertices, keeps triangles.
  const Pose X{Vec3(1, 2, 3), Quat(Eigen::AngleAxisd(0.5, Vec3::UnitX()))};
  const TriangleMesh w = Transformed(box, X);
  EXPECT_EQ(w.indices, box.indices);
  EXPECT_TRUE(w.vertices_m[7].isApprox(X.Apply(box.vertices_m[7])));
  EXPECT_NEAR(MeshArea_m2(w), MeshArea_m2(box), 1e-12);
}

TEST(MarchingCubes, BrickRegionsPartitionTheMeshAndRemeshAfterErosion) {
  const Vec3 c = Vec3(11.7, 12.2, 10.9) * kMm;
  Volume v = Sphere(c, 8.2 * kMm, 1e-3, 23);  // 3×3×3 bricks, the last ones overhang
  const Eigen::Vector3i nb = v.brick_dims();
  for (int stride : {1, 3}) {
    std::vector<TriangleMesh> chunk(static_cast<size_t>(v.brick_count()));
    std::vector<Tri> pieces;
    for (int32_t id = 0; id < v.brick_count(); ++id) {
      const Eigen::Vector3i b = v.BrickCoords(id);
      chunk[static_cast<size_t>(id)] = ExtractSurfaceInBricks(v, kBoneMask, stride, b, b);
      const auto t = Triangles(chunk[static_cast<size_t>(id)]);
      pieces.insert(pieces.end(), t.begin(), t.end());
    }
    std::sort(pieces.begin(), pieces.end());
    EXPECT_EQ(pieces, Triangles(ExtractSurface(v, kBoneMask, stride))) << "stride " << stride;
    // A two-brick slab equals its two chunks.
    const auto slab = Triangles(ExtractSurfaceInBricks(v, kBoneMask, stride, {0, 1, 1}, {1, 1, 1}));
    auto two = Triangles(chunk[static_cast<size_t>(v.BrickId({0, 1, 1}))]);
    const auto other = Triangles(chunk[static_cast<size_t>(v.BrickId({1, 1, 1}))]);
    two.insert(two.end(), other.begin(), other.end());
    std::sort(two.begin(), two.end());
    EXPECT_EQ(slab, two);
  }
  EXPECT_EQ(nb, Eigen::Vector3i(3, 3, 3));

  // Which bricks read a brick: stride 1 its neighbours (clipped at the
  // grid); from stride 8 on, cells two bricks below may reach it (stride 9:
  // the cell at voxel 54 in brick 6 reads up to voxel 64, brick 8).
  const BrickBox one = BricksReading(v, 1, {1, 0, 2});
  EXPECT_EQ(one.min, Eigen::Vector3i(0, 0, 1));
  EXPECT_EQ(one.max, Eigen::Vector3i(2, 1, 2));
  EXPECT_EQ(BricksReading(v, 9, {2, 2, 2}).min, Eigen::Vector3i(0, 0, 0));
  EXPECT_EQ(BricksReading(v, 7, {2, 2, 2}).min, Eigen::Vector3i(1, 1, 1));

  // Erode a blind tunnel; re-mesh the bricks that read an edited brick:
  // stitched with the old chunks of the others it equals a fresh full
  // extraction, and stays closed.
  for (int stride : {1, 7, 9}) {
    Volume w = Sphere(c, 8.2 * kMm, 1e-3, 23);
    std::vector<TriangleMesh> chunk(static_cast<size_t>(w.brick_count()));
    for (int32_t id = 0; id < w.brick_count(); ++id) {
      const Eigen::Vector3i b = w.BrickCoords(id);
      chunk[static_cast<size_t>(id)] = ExtractSurfaceInBricks(w, kBoneMask, stride, b, b);
    }
    std::array<int32_t, 27> ids{};
    BrickIdSink sink(ids);
    const ErodeResult r =
        w.ErodeCapsule(Vec3(2, 12.2, 10.9) * kMm, Vec3(15, 12.2, 10.9) * kMm, 1.1 * kMm, kBoneMask, sink);
    ASSERT_GT(r.voxels_removed, 0);
    std::set<int32_t> redo;
    for (int32_t id : sink.ids()) {
      const BrickBox box = BricksReading(w, stride, w.BrickCoords(id));
      for (int z = box.min.z(); z <= box.max.z(); ++z)
        for (int y = box.min.y(); y <= box.max.y(); ++y)
          for (int x = box.min.x(); x <= box.max.x(); ++x) redo.insert(w.BrickId({x, y, z}));
    }
    std::vector<Tri> stitched;
    for (int32_t id = 0; id < w.brick_count(); ++id) {
      if (redo.count(id)) {
        const Eigen::Vector3i b = w.BrickCoords(id);
        chunk[static_cast<size_t>(id)] = ExtractSurfaceInBricks(w, kBoneMask, stride, b, b);
      }
      const auto t = Triangles(chunk[static_cast<size_t>(id)]);
      stitched.insert(stitched.end(), t.begin(), t.end());
    }
    std::sort(stitched.begin(), stitched.end());
    const TriangleMesh fresh = ExtractSurface(w, kBoneMask, stride);
    EXPECT_EQ(stitched, Triangles(fresh)) << "stride " << stride;
    EXPECT_EQ(BadEdges(fresh), 0) << "stride " << stride;
    if (stride == 1) {
      // The tunnel adds its wall: more area than the intact sphere.
      EXPECT_GT(MeshArea_m2(fresh), 4 * M_PI * 8.2 * 8.2 * 1e-6);
    }
  }
}

TEST(MarchingCubes, NormalsPointOutOfTheSetAndAgreeAcrossBrickSeams) {
  // A ball: the outward normal at a surface point is its radial direction.
  const double r = 8.2 * kMm;
  const Vec3 c = Vec3(11.7, 12.2, 10.9) * kMm;
  const Volume v = Sphere(c, r, 1e-3, 23);
  const TriangleMesh m = ExtractSurface(v, kBoneMask, 1, /*with_normals=*/true);
  ASSERT_EQ(m.normals.size(), m.vertices_m.size());
  EXPECT_TRUE(ExtractSurface(v, kBoneMask, 1).normals.empty());
  double worst = 1.0, sum = 0.0;
  for (size_t i = 0; i < m.vertices_m.size(); ++i) {
    ASSERT_NEAR(m.normals[i].norm(), 1.0, 1e-12) << "vertex " << i;
    const double cosine = m.normals[i].dot((m.vertices_m[i] - c).normalized());
    worst = std::min(worst, cosine);
    sum += cosine;
  }
  // A voxelised ball of 8 voxels' radius (staircase faces): within 25°
  // everywhere, 10° on average (measured 18.7° and 7.4°).
  std::printf("normals vs radius: worst cos %.3f, mean cos %.4f\n", worst, sum / m.vertices_m.size());
  EXPECT_GT(worst, std::cos(25.0 * M_PI / 180.0));
  EXPECT_GT(sum / m.vertices_m.size(), std::cos(10.0 * M_PI / 180.0));
  // Extracted per brick, a vertex on a seam gets the same normal from both
  // chunks as from the whole-volume extraction.
  std::map<std::tuple<double, double, double>, Vec3> whole;
  for (size_t i = 0; i < m.vertices_m.size(); ++i) {
    whole[{m.vertices_m[i].x(), m.vertices_m[i].y(), m.vertices_m[i].z()}] = m.normals[i];
  }
  size_t compared = 0;
  for (int32_t id = 0; id < v.brick_count(); ++id) {
    const Eigen::Vector3i b = v.BrickCoords(id);
    const TriangleMesh chunk = ExtractSurfaceInBricks(v, kBoneMask, 1, b, b, true);
    ASSERT_EQ(chunk.normals.size(), chunk.vertices_m.size());
    for (size_t i = 0; i < chunk.vertices_m.size(); ++i) {
      const auto it = whole.find({chunk.vertices_m[i].x(), chunk.vertices_m[i].y(), chunk.vertices_m[i].z()});
      ASSERT_NE(it, whole.end());
      ASSERT_EQ(it->second, chunk.normals[i]) << "brick " << id << " vertex " << i;
      ++compared;
    }
  }
  EXPECT_GT(compared, m.vertices_m.size());  // seam vertices counted twice
  // Transformed rotates the normals with the vertices.
  const Pose X{Vec3(0.1, 0.0, 0.0), Quat(Eigen::AngleAxisd(M_PI / 2, Vec3::UnitZ()))};
  const TriangleMesh t = Transformed(m, X);
  ASSERT_EQ(t.normals.size(), m.normals.size());
  EXPECT_NEAR((t.normals[0] - X.q * m.normals[0]).norm(), 0.0, 1e-12);
}

}  // namespace
}  // namespace kwsim::volume
