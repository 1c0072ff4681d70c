// The fluoroscopy frame cache against a fresh render of the same volume:
// after an edit it re-traces only the rays that can cross an edited brick,
// and the image is the full render's, bit for bit; wires added afterwards
// give RenderLineIntegrals' sums.
#include "client/xray/frame_cache.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "common/volume/phantom.h"

namespace kwsim::xray {
namespace {

struct Fixture {
  volume::Volume vol = volume::BuildHandPhantom([] {
    volume::PhantomParams p;
    p.voxel_size_m = 0.5e-3;  // the same anatomy, faster to build and trace
    return p;
  }());
  Projector pr = [this] {
    CArmGeometry g;
    g.columns = g.rows = 160;
    g.angles = ParsePose("LAO20,CRAN10");
    g.isocentre_W = vol.ToWorld(0.5 * vol.extent_m());
    return MakeProjector(g, vol.X_WV());
  }();
};

// Drills a 2 mm bore along z (to air) through the densest column of the
// middle row (a bone), and returns the bricks it wrote.
std::vector<int32_t> Drill(volume::Volume* vol) {
  std::vector<int32_t> bricks;
  const Eigen::Vector3i n = vol->dims_vox();
  const double r_vox = 1e-3 / vol->voxel_size_m();
  const int yc = n.y() / 2;
  int xc = 0, best = -1;
  for (int x = 0; x < n.x(); ++x) {
    int bone = 0;
    for (int z = 0; z < n.z(); ++z) {
      const auto t = volume::LabelOf(vol->Get({x, yc, z}));
      bone += t == volume::Tissue::kCortical || t == volume::Tissue::kCancellous;
    }
    if (bone > best) {
      best = bone;
      xc = x;
    }
  }
  for (int z = 0; z < n.z(); ++z)
    for (int y = yc - 4; y <= yc + 4; ++y)
      for (int x = xc - 4; x <= xc + 4; ++x) {
        if (x < 0 || x >= n.x() || std::hypot(x - xc, y - yc) > r_vox) continue;
        const Eigen::Vector3i ijk(x, y, z);
        if (vol->Get(ijk) == 0) continue;
        vol->Set(ijk, 0);
        const int32_t id = vol->BrickId(ijk / volume::kBrickEdge);
        if (bricks.empty() || bricks.back() != id) bricks.push_back(id);
      }
  // And one whole brick beside it, to air: its change fills its footprint
  // on the detector to the edges (a box one pixel short misses some).
  const Eigen::Vector3i b0 = Eigen::Vector3i(xc + 12, yc, n.z() / 2) / volume::kBrickEdge;
  for (int z = b0.z() * volume::kBrickEdge; z < (b0.z() + 1) * volume::kBrickEdge && z < n.z(); ++z)
    for (int y = b0.y() * volume::kBrickEdge; y < (b0.y() + 1) * volume::kBrickEdge; ++y)
      for (int x = b0.x() * volume::kBrickEdge; x < (b0.x() + 1) * volume::kBrickEdge && x < n.x(); ++x) {
        const Eigen::Vector3i ijk(x, y, z);
        if (vol->Get(ijk) == 0) continue;
        vol->Set(ijk, 0);
        const int32_t id = vol->BrickId(ijk / volume::kBrickEdge);
        if (bricks.empty() || bricks.back() != id) bricks.push_back(id);
      }
  return bricks;
}

TEST(FrameCache, AfterAnEditOnlyTheRaysThroughEditedBricksAreTracedAndTheImageIsTheFullRenders) {
  Fixture f;
  FrameCache cache;
  const LineIntegralImage& first = cache.Update(f.pr, f.vol, {}, 2);
  EXPECT_TRUE(cache.last().full);
  const LineIntegralImage fresh0 = RenderLineIntegrals(f.pr, f.vol, {}, AttenuationModel{}, 2);
  EXPECT_EQ(first.value, fresh0.value);
  const LineIntegralImage before = first;

  const std::vector<int32_t> bricks = Drill(&f.vol);
  ASSERT_FALSE(bricks.empty());
  const LineIntegralImage& after = cache.Update(f.pr, f.vol, bricks, 2);
  const FrameCacheStats s = cache.last();
  const LineIntegralImage fresh = RenderLineIntegrals(f.pr, f.vol, {}, AttenuationModel{}, 2);
  size_t differ = 0, changed = 0;
  for (size_t k = 0; k < fresh.value.size(); ++k) {
    differ += after.value[k] != fresh.value[k];
    changed += fresh.value[k] != before.value[k];
  }
  std::printf("[frame-cache] %zu edited bricks: %zu of %zu rays traced again (%.1f %%), %zu pixels changed by the bore, "
              "%zu differ from a fresh render\n",
              bricks.size(), s.retraced_pixels, fresh.value.size(), 100.0 * s.retraced_pixels / fresh.value.size(), changed,
              differ);
  EXPECT_FALSE(s.full);
  EXPECT_GT(changed, 10u);                                // the bore shows (the bore and the block)
  EXPECT_LT(s.retraced_pixels, fresh.value.size() / 5);   // a small part of the image
  EXPECT_EQ(differ, 0u);                                  // and it is the full render's

  // Nothing new: nothing traced. A new view: in full.
  cache.Update(f.pr, f.vol, {}, 2);
  EXPECT_EQ(cache.last().retraced_pixels, 0u);
  CArmGeometry g;
  g.columns = g.rows = 160;
  g.isocentre_W = f.vol.ToWorld(0.5 * f.vol.extent_m());
  cache.Update(MakeProjector(g, f.vol.X_WV()), f.vol, {}, 2);
  EXPECT_TRUE(cache.last().full);
}

TEST(FrameCache, WiresAddedAfterwardsGiveTheSumsOfARenderWithThem) {
  Fixture f;
  FrameCache cache;
  const Vec3 c = f.vol.ToWorld(0.5 * f.vol.extent_m());
  const std::vector<WireCylinder> wires = {{c + Vec3(-0.03, -0.01, 0.02), c + Vec3(0.01, 0.005, -0.004), 0.8e-3},
                                           {c + Vec3(0.0, 0.03, 0.03), c + Vec3(0.0, 0.02, 0.0), 0.55e-3}};
  const LineIntegralImage composed = WithWires(cache.Update(f.pr, f.vol, {}, 2), f.pr, f.vol, wires, AttenuationModel{}, cache.mu_table());
  const LineIntegralImage fresh = RenderLineIntegrals(f.pr, f.vol, wires, AttenuationModel{}, 2);
  double worst = 0.0, steel = 0.0;
  for (size_t k = 0; k < fresh.value.size(); ++k) {
    worst = std::max(worst, static_cast<double>(std::abs(composed.value[k] - fresh.value[k])));
    steel = std::max(steel, static_cast<double>(fresh.value[k]));
  }
  std::printf("[frame-cache] two wires added afterwards: worst difference %.2e nepers (image max %.3f)\n", worst, steel);
  EXPECT_GT(steel, 1.0);     // the wires are in the image (1.6 mm of steel: 1.5 nepers)
  EXPECT_LT(worst, 1e-5);    // float rounding only
}

}  // namespace
}  // namespace kwsim::xray
