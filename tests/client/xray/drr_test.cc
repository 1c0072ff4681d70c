// The X-ray client's geometry and line integrals against hand-computed
// values: points projected for each preset, the analytic chords of a sphere
// and a steel cylinder, a drilled hole, and the same image on any number of
// threads.
#include "client/xray/drr.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "client/xray/carm.h"
#include "client/xray/look.h"

namespace kwsim::xray {
namespace {

// SDD 1000 mm, SID 750 mm (magnification 4/3), 200 mm / 512 px: a point
// 10 mm from the isocentre in the plane through it lands 13.333 mm from the
// detector's centre = 34.133 px.
constexpr double kPx = 10e-3 * (1000.0 / 750.0) / (0.2 / 512);

CArmGeometry Default(const char* pose) {
  CArmGeometry g;
  g.angles = ParsePose(pose);
  g.isocentre_W = Vec3(0.01, 0.02, 0.03);
  return g;
}

TEST(CArm, PresetsProjectKnownPointsWhereTheyShould) {
  const Pose X_WH{};  // hand frame = world
  const Vec3 c = Default("ap").isocentre_W;
  // AP: source on +z; columns along +x, rows along -y.
  auto ap = MakeProjector(Default("ap"), X_WH);
  EXPECT_NEAR((ap.source_W - (c + Vec3(0, 0, 0.75))).norm(), 0.0, 1e-12);
  auto p = ap.Project(c + Vec3(0.01, 0, 0));
  ASSERT_TRUE(p);
  EXPECT_NEAR(p->x(), 256 + kPx, 1e-9);
  EXPECT_NEAR(p->y(), 256, 1e-9);
  p = ap.Project(c + Vec3(0, 0.01, 0));
  EXPECT_NEAR(p->x(), 256, 1e-9);
  EXPECT_NEAR(p->y(), 256 - kPx, 1e-9);
  // Out of the isocentre's plane: 50 mm nearer the source magnifies by
  // 1000 / 700 instead of 1000 / 750.
  p = ap.Project(c + Vec3(0.01, 0, 0.05));
  EXPECT_NEAR(p->x(), 256 + 10e-3 * (1000.0 / 700.0) / (0.2 / 512), 1e-9);
  EXPECT_FALSE(ap.Project(c + Vec3(0, 0, 0.8)));  // behind the source
  // Lateral (LAO90): Rot(y, 90°) takes z to x: the source on +x, columns
  // along Rot(y,90°)·x = -z, rows along -y.
  auto lat = MakeProjector(Default("lateral"), X_WH);
  EXPECT_NEAR((lat.source_W - (c + Vec3(0.75, 0, 0))).norm(), 0.0, 1e-12);
  p = lat.Project(c + Vec3(0, 0, -0.01));
  EXPECT_NEAR(p->x(), 256 + kPx, 1e-9);
  EXPECT_NEAR(p->y(), 256, 1e-9);
  // LAO30,CRAN10: R = Rot(y,30°)·Rot(x,10°); d = R z, u = R x.
  const double a = 30 * M_PI / 180, b = 10 * M_PI / 180;
  const Vec3 d(std::sin(a) * std::cos(b), -std::sin(b), std::cos(a) * std::cos(b));
  const Vec3 u(std::cos(a), 0, -std::sin(a));
  auto obl = MakeProjector(Default("LAO30,CRAN10"), X_WH);
  EXPECT_NEAR((obl.d_W - d).norm(), 0.0, 1e-12);
  p = obl.Project(c + 0.01 * u);
  EXPECT_NEAR(p->x(), 256 + kPx, 1e-9);
  EXPECT_NEAR(p->y(), 256, 1e-9);
  // The hand's pose carries the C-arm with it.
  const Pose X_WH2{Vec3(0.1, 0, 0), Quat(Eigen::AngleAxisd(M_PI / 2, Vec3::UnitZ()))};
  auto ap2 = MakeProjector(Default("ap"), X_WH2);
  EXPECT_NEAR((ap2.u_W - Vec3::UnitY()).norm(), 0.0, 1e-12);  // x_H is world +y now
}

TEST(CArm, PosesParseAndBadOnesAreNamed) {
  EXPECT_DOUBLE_EQ(ParsePose("RAO15,CAUD20").primary_deg, -15.0);
  EXPECT_DOUBLE_EQ(ParsePose("rao15,caud20").secondary_deg, -20.0);
  EXPECT_DOUBLE_EQ(ParsePose("CRAN5").secondary_deg, 5.0);
  EXPECT_DOUBLE_EQ(ParsePose("oblique").primary_deg, 45.0);
  EXPECT_EQ(FormatPose(ParsePose("LAO30,CRAN10")), "LAO30.0,CRAN10.0");
  for (const char* bad : {"", "LAO", "LAO30,RAO10", "XYZ10", "LAO200", "LAO3x", "LAO30,"}) {
    try {
      ParsePose(bad);
      ADD_FAILURE() << bad;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(std::string("'") + bad + "'"), std::string::npos) << e.what();
    }
  }
  CArmGeometry g;
  g.source_isocentre_m = 2.0;  // beyond the detector
  EXPECT_THROW(g.ValidateOrThrow(), std::invalid_argument);
}

// A ball of soft tissue (1.0 g/cc: μ = 0.205 cm²/g · 1 g/cc = 20.5 /m) of
// radius 20 mm on 0.25 mm voxels (80 voxels: a chord of the voxelised ball
// is within about h / chord of the true one).
volume::Volume Ball(double radius_m, volume::Voxel v) {
  const double h = 0.25e-3;
  const int n = static_cast<int>(std::ceil(2 * radius_m / h)) + 8;
  volume::Volume vol(Eigen::Vector3i(n, n, n), h);
  const Vec3 c = 0.5 * vol.extent_m();
  for (int z = 0; z < n; ++z)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x)
        if ((vol.VoxelCentre_V({x, y, z}) - c).norm() <= radius_m) vol.Set({x, y, z}, v);
  return vol;
}

TEST(Drr, ABallGivesTheAnalyticChordsWithinOnePercent) {
  const double R = 20e-3;
  const volume::Volume vol = Ball(R, volume::MakeVoxel(volume::Tissue::kSoftTissue, 1.0));
  const AttenuationModel m;
  const double mu = 0.205 * 1.0 * 100.0;
  EXPECT_NEAR(m.MuOf(volume::MakeVoxel(volume::Tissue::kSoftTissue, 1.0)), mu, 1e-9);
  const auto table = MuTable(m);
  const Vec3 c = 0.5 * vol.extent_m();
  for (double r : {0.0, 0.3 * R, 0.6 * R, 0.8 * R}) {
    // A slightly oblique ray through the ball at distance r from its centre
    // (off the voxel grid's planes).
    const Vec3 dir = Vec3(0.05, 0.03, 1.0).normalized();
    const Vec3 off = dir.cross(Vec3::UnitX()).normalized() * r;
    const double got = LineIntegral(vol, {}, m, table, c + off - 0.05 * dir, c + off + 0.05 * dir);
    const double want = 2.0 * std::sqrt(R * R - r * r) * mu;
    std::printf("[drr] ball chord at r = %.1f mm: %.5f, analytic %.5f (%.2f %%)\n", r * 1e3, got, want,
                100 * (got - want) / want);
    EXPECT_NEAR(got, want, 0.01 * want) << r;
  }
  // Outside the ball: nothing.
  EXPECT_EQ(LineIntegral(vol, {}, m, table, c + Vec3(0.0205, 0, -0.05), c + Vec3(0.0205, 0, 0.05)), 0.0);
}

TEST(Drr, CrossingUniformBricksInOneStepGivesTheVoxelByVoxelSum) {
  // A 20 mm ball: its inside is bricks of one value, its rim mixed ones.
  const double R = 20e-3;
  const volume::Volume vol = Ball(R, volume::MakeVoxel(volume::Tissue::kCortical, 1.9));
  const AttenuationModel m;
  const auto table = MuTable(m);
  const std::vector<float> brick_mu = UniformBrickMu(vol, table);
  int uniform = 0, mixed = 0;
  for (float b : brick_mu) {
    if (b > 0.0f) ++uniform;  // stored, one value (0: air, unstored)
    if (b < 0.0f) ++mixed;
  }
  const Vec3 c = 0.5 * vol.extent_m();
  double worst = 0.0;
  for (int k = 0; k < 50; ++k) {
    const Vec3 dir = Vec3(0.07 * std::sin(k), 0.05 * std::cos(3 * k), 1.0).normalized();
    const Vec3 off = dir.cross(Vec3::UnitX()).normalized() * (0.4e-3 * k);
    const double slow = LineIntegral(vol, {}, m, table, nullptr, c + off - 0.05 * dir, c + off + 0.05 * dir);
    const double fast = LineIntegral(vol, {}, m, table, brick_mu.data(), c + off - 0.05 * dir, c + off + 0.05 * dir);
    worst = std::max(worst, std::abs(fast - slow));
    EXPECT_NEAR(fast, slow, 1e-9 * std::max(1.0, slow)) << k;
  }
  std::printf("[drr] one step per uniform brick: %d uniform and %d mixed stored bricks, 50 rays, worst difference %.2e\n",
              uniform, mixed, worst);
  EXPECT_GT(uniform, 10);
  EXPECT_GT(mixed, 10);
}

// A volume with every case the run traversal meets: dims not a multiple of
// the brick edge, unstored bricks, stacks of bricks of one value (the slab),
// mixed bricks with columns of one, two and many runs (a ball, and speckle of
// random tissue), in a rotated pose.
volume::Volume Speckled() {
  const Pose X_WV{Vec3(0.01, -0.02, 0.005), Quat(Eigen::AngleAxisd(0.3, Vec3(1, 2, 3).normalized()))};
  volume::Volume vol(Eigen::Vector3i(45, 37, 29), 0.5e-3, X_WV);
  const Vec3 c(11e-3, 9e-3, 7e-3);
  uint32_t rng = 12345;
  auto next = [&] {
    rng = rng * 1664525u + 1013904223u;
    return rng >> 8;
  };
  for (int z = 0; z < 29; ++z)
    for (int y = 0; y < 37; ++y)
      for (int x = 0; x < 45; ++x) {
        const Vec3 q = vol.VoxelCentre_V({x, y, z});
        volume::Voxel v = 0;
        if (x >= 24 && x < 40 && y < 32) v = volume::MakeVoxel(volume::Tissue::kSoftTissue, 1.05);  // the slab
        if ((q - c).norm() < 6e-3) v = volume::MakeVoxel(volume::Tissue::kCortical, 1.9);
        if ((q - c).norm() < 4e-3) v = volume::MakeVoxel(volume::Tissue::kCancellous, 0.45);
        if (x < 24 && z >= 16 && next() % 5 == 0)
          v = volume::MakeVoxel(static_cast<volume::Tissue>(1 + next() % 6), 0.5 + 1e-3 * (next() % 1500));
        if (v != 0) vol.Set({x, y, z}, v);
      }
  return vol;
}

TEST(Drr, TheRunTraversalGivesTheVoxelByVoxelSumOnManyRays) {
  const volume::Volume vol = Speckled();
  const AttenuationModel m;
  const auto table = MuTable(m);
  const Vec3 centre = vol.ToWorld(0.5 * vol.extent_m());
  const Quat R = vol.X_WV().q;  // the volume's axes in world
  uint32_t rng = 777;
  auto uniform = [&] {
    rng = rng * 1664525u + 1013904223u;
    return (rng >> 8) / 16777216.0;
  };
  int rays = 0, hits = 0, mixed = 0, one = 0;
  double worst = 0.0;
  for (int axis = 0; axis < 3; ++axis) {
    const DrrIndex ix = BuildDrrIndex(vol, table, axis, 2);
    EXPECT_EQ(ix.main_axis, axis);
    for (const DrrIndex::Brick& b : ix.bricks) (b.mu < 0.0f ? mixed : one) += axis == 0;
    for (int k = 0; k < 600; ++k) {
      // Along the main axis (either way) within 40°, some across it
      // (perpendicular: no runs to follow), some exactly along a voxel face.
      Vec3 dir_V = Vec3::Zero();
      dir_V[axis] = k % 2 ? 1.0 : -1.0;
      const double spread = k % 10 == 9 ? 3.0 : 0.85;
      dir_V[(axis + 1) % 3] = spread * (2 * uniform() - 1);
      dir_V[(axis + 2) % 3] = spread * (2 * uniform() - 1);
      if (k % 50 == 7) dir_V[axis] = 0.0;
      if (k % 50 == 13) dir_V[(axis + 1) % 3] = 0.0;
      Vec3 off_V = 12e-3 * Vec3(2 * uniform() - 1, 2 * uniform() - 1, 2 * uniform() - 1);
      if (k % 50 == 21) off_V = Vec3(0.0, 0.0, 0.0);  // through voxel corners of the centre
      const Vec3 dir = R * dir_V.normalized(), off = R * off_V;
      const Vec3 from = centre + off - 0.1 * dir, to = centre + off + 0.1 * dir;
      const double slow = LineIntegral(vol, {}, m, table, nullptr, from, to);
      const double fast = LineIntegral(vol, {}, m, table, ix, from, to);
      // Ends inside the volume too.
      const Vec3 a = centre + off - 0.004 * dir, b = centre + off + 0.003 * dir;
      const double slow_in = LineIntegral(vol, {}, m, table, nullptr, a, b);
      const double fast_in = LineIntegral(vol, {}, m, table, ix, a, b);
      ++rays;
      hits += slow > 0.0;
      worst = std::max({worst, std::abs(fast - slow) / std::max(slow, 1e-3), std::abs(fast_in - slow_in) / std::max(slow_in, 1e-3)});
      EXPECT_NEAR(fast, slow, 1e-6 * std::max(slow, 1e-3)) << "axis " << axis << " ray " << k;
      EXPECT_NEAR(fast_in, slow_in, 1e-6 * std::max(slow_in, 1e-3)) << "axis " << axis << " ray " << k;
    }
  }
  std::printf("[drr] run traversal: %d rays x 2 (%d through tissue), %d mixed and %d other bricks, worst relative "
              "difference %.2e\n",
              rays, hits, mixed, one, worst);
  EXPECT_GT(hits, rays / 2);
  EXPECT_GT(mixed, 10);
}

// Bricks of one value in runs of two along every axis, the runs of
// neighbouring columns of bricks a brick apart (the value is that of
// (bx + by + bz) / 2, bx, by, bz a brick's indices), some with a voxel of
// another value (a mixed brick inside a run), some air: steep rays leave a
// run's column of bricks between two of its faces across the main axis,
// where the run traversal moves on to the next column without a cut of its
// own.
volume::Volume Staggered() {
  volume::Volume vol(Eigen::Vector3i(64, 56, 48), 0.5e-3);
  for (int z = 0; z < 48; ++z)
    for (int y = 0; y < 56; ++y)
      for (int x = 0; x < 64; ++x) {
        const int bx = x / 8, by = y / 8, bz = z / 8, block = (bx + by + bz) / 2;
        if (block % 5 == 3) continue;  // air
        volume::Voxel v = volume::MakeVoxel(block % 2 ? volume::Tissue::kSoftTissue : volume::Tissue::kCortical,
                                            1.0 + 0.01 * (block % 7));
        if ((7 * bx + 3 * by + bz) % 4 == 0 && x % 8 == 3 && y % 8 == 5 && z % 8 == 6)
          v = volume::MakeVoxel(volume::Tissue::kCancellous, 0.4);
        vol.Set({x, y, z}, v);
      }
  return vol;
}

TEST(Drr, SteepRaysThroughRunsOfBricksGiveTheVoxelByVoxelSum) {
  const volume::Volume vol = Staggered();
  const AttenuationModel m;
  const auto table = MuTable(m);
  const Vec3 centre = vol.ToWorld(0.5 * vol.extent_m());
  uint32_t rng = 4242;
  auto uniform = [&] {
    rng = rng * 1664525u + 1013904223u;
    return (rng >> 8) / 16777216.0;
  };
  int mixed = 0, runs = 0, hits = 0;
  for (int axis = 0; axis < 3; ++axis) {
    const DrrIndex ix = BuildDrrIndex(vol, table, axis, 3);
    for (const DrrIndex::Brick& b : ix.bricks) {
      mixed += b.mu < 0.0f;
      runs += b.mu > 0.0f && (b.aux & 0xFFu) > 1;
    }
    for (int k = 0; k < 400; ++k) {
      Vec3 dir = Vec3::Zero();
      dir[axis] = k % 2 ? 1.0 : -1.0;
      dir[(axis + 1) % 3] = 0.99 * (2 * uniform() - 1);  // up to 45°: many columns of bricks a run
      dir[(axis + 2) % 3] = 0.99 * (2 * uniform() - 1);
      const Vec3 off = 10e-3 * Vec3(2 * uniform() - 1, 2 * uniform() - 1, 2 * uniform() - 1);
      const Vec3 from = centre + off - 0.1 * dir.normalized(), to = centre + off + 0.1 * dir.normalized();
      const double slow = LineIntegral(vol, {}, m, table, nullptr, from, to);
      const double fast = LineIntegral(vol, {}, m, table, ix, from, to);
      hits += slow > 0.0;
      EXPECT_NEAR(fast, slow, 1e-6 * std::max(slow, 1e-3)) << "axis " << axis << " ray " << k;
    }
  }
  EXPECT_GT(mixed, 10);
  EXPECT_GT(runs, 10);
  EXPECT_GT(hits, 1000);
  // An image, rows handed out to 1 and 3 workers: the same floats, each its
  // pixel's LineIntegral.
  CArmGeometry g;
  g.angles = ParsePose("RAO40,CRAN30");
  g.columns = 72;
  g.rows = 64;
  g.detector_width_m = g.detector_height_m = 0.08;
  g.isocentre_W = centre;
  const Projector pr = MakeProjector(g, vol.X_WV());
  const LineIntegralImage one = RenderLineIntegrals(pr, vol, {}, m, 1);
  const LineIntegralImage three = RenderLineIntegrals(pr, vol, {}, m, 3);
  EXPECT_EQ(one.value, three.value);
  const DrrIndex ix = BuildDrrIndex(vol, table, MainAxis(vol, pr.d_W));
  int bit_equal = 0, nonzero = 0;
  for (int j = 0; j < pr.rows; ++j)
    for (int i = 0; i < pr.columns; ++i) {
      const Vec3 to = pr.DetectorPoint_W(i + 0.5, j + 0.5);
      const double slow = LineIntegral(vol, {}, m, table, nullptr, pr.source_W, to);
      EXPECT_NEAR(three.at(i, j), slow, 1e-6 * std::max(slow, 1e-3)) << i << " " << j;
      bit_equal += three.at(i, j) == static_cast<float>(LineIntegral(vol, {}, m, table, ix, pr.source_W, to));
      nonzero += three.at(i, j) > 0.0f;
    }
  EXPECT_EQ(bit_equal, pr.columns * pr.rows);
  EXPECT_GT(nonzero, pr.columns * pr.rows / 4);
}

TEST(Drr, AnImageIsTheVoxelByVoxelOnesAndEachPixelItsLineIntegral) {
  const volume::Volume vol = Speckled();
  const AttenuationModel m;
  const auto table = MuTable(m);
  const Vec3 c = vol.ToWorld(0.5 * vol.extent_m());
  const std::vector<WireCylinder> wires = {{c + Vec3(-0.02, -0.005, 0.01), c + Vec3(0.004, 0.002, -0.003), 0.8e-3}};
  for (const char* pose : {"ap", "lateral", "LAO30,CRAN10", "RAO60,CAUD20"}) {
    CArmGeometry g;
    g.angles = ParsePose(pose);
    g.columns = 96;
    g.rows = 80;
    g.detector_width_m = g.detector_height_m = 0.06;
    g.isocentre_W = c;
    const Projector pr = MakeProjector(g, vol.X_WV());
    const LineIntegralImage img = RenderLineIntegrals(pr, vol, wires, m, 2);
    const DrrIndex ix = BuildDrrIndex(vol, table, MainAxis(vol, pr.d_W));
    double worst = 0.0;
    int nonzero = 0, bit_equal = 0;
    for (int j = 0; j < pr.rows; ++j)
      for (int i = 0; i < pr.columns; ++i) {
        const Vec3 to = pr.DetectorPoint_W(i + 0.5, j + 0.5);
        const double slow = LineIntegral(vol, wires, m, table, nullptr, pr.source_W, to);
        const float got = img.at(i, j);
        worst = std::max(worst, std::abs(got - slow) / std::max(slow, 1e-3));
        EXPECT_NEAR(got, slow, 1e-6 * std::max(slow, 1e-3)) << pose << " " << i << " " << j;
        nonzero += got > 0.0f;
        bit_equal += got == static_cast<float>(LineIntegral(vol, wires, m, table, ix, pr.source_W, to));
      }
    std::printf("[drr] %s image %dx%d against voxel by voxel: worst relative difference %.2e, %d pixels > 0\n", pose,
                pr.columns, pr.rows, worst, nonzero);
    EXPECT_GT(nonzero, pr.columns * pr.rows / 10);
    EXPECT_EQ(bit_equal, pr.columns * pr.rows) << pose;
  }
}

TEST(Drr, ASteelCylinderGivesItsChordTimesSteelLessWhatItDisplaces) {
  const AttenuationModel m;
  const auto table = MuTable(m);
  volume::Volume air(Eigen::Vector3i(16, 16, 16), 1e-3);
  const WireCylinder w{Vec3(0.008, 0.008, 0.0), Vec3(0.008, 0.008, 0.016), 0.8e-3};
  // Perpendicular through the axis: 2 r of steel = 1.6 mm × 0.95 /mm.
  const Vec3 from(0.008, -0.05, 0.008), to(0.008, 0.05, 0.008);
  EXPECT_NEAR(CylinderChord_m(w, from, to), 1.6e-3, 1e-12);
  EXPECT_NEAR(LineIntegral(air, std::span(&w, 1), m, table, from, to), 1.52, 1e-9);
  // At 0.5 r off the axis: 2 r sin(60°).
  const Vec3 o(0.4e-3, 0, 0);
  EXPECT_NEAR(CylinderChord_m(w, from + o, to + o), 2 * 0.8e-3 * std::sqrt(0.75), 1e-12);
  // At 45° to the axis through it: the chord is 2 r / sin 45°; beyond the
  // end caps nothing.
  EXPECT_NEAR(CylinderChord_m(w, Vec3(0.008, -0.042, -0.042), Vec3(0.008, 0.058, 0.058)) , 2 * 0.8e-3 / std::sqrt(0.5), 1e-12);
  EXPECT_EQ(CylinderChord_m(w, Vec3(0.008, -0.05, 0.02), Vec3(0.008, 0.05, 0.02)), 0.0);
  // In bone, the wire displaces the bone it occupies: steel less bone.
  volume::Volume bone(Eigen::Vector3i(16, 16, 16), 1e-3);
  for (int z = 0; z < 16; ++z)
    for (int y = 0; y < 16; ++y)
      for (int x = 0; x < 16; ++x) bone.Set({x, y, z}, volume::MakeVoxel(volume::Tissue::kCortical, 1.9));
  const double mu_bone = 0.315 * 1.9 * 100;  // 59.85 /m: 0.060 /mm
  const Vec3 in_from(0.008, 0.0, 0.008), in_to(0.008, 0.016, 0.008);
  EXPECT_NEAR(LineIntegral(bone, std::span(&w, 1), m, table, in_from, in_to), 0.016 * mu_bone + 1.6e-3 * (950 - mu_bone),
              1e-6);
}

TEST(Drr, ADrilledHoleShowsAsLessAttenuationWhereItProjects) {
  // A cortical plate 4 mm thick (z in [4, 8) mm) with a 2 mm hole along z
  // at (10, 10) mm, seen AP about the plate's centre.
  volume::Volume vol(Eigen::Vector3i(80, 80, 48), 0.25e-3);
  const Vec3 hole(10e-3, 10e-3, 0);
  for (int z = 16; z < 32; ++z)
    for (int y = 0; y < 80; ++y)
      for (int x = 0; x < 80; ++x)
        if ((vol.VoxelCentre_V({x, y, z}) - hole).head<2>().norm() > 1.0e-3)
          vol.Set({x, y, z}, volume::MakeVoxel(volume::Tissue::kCortical, 1.9));
  CArmGeometry g;
  g.columns = g.rows = 128;
  g.detector_width_m = g.detector_height_m = 0.04;
  g.isocentre_W = Vec3(10e-3, 10e-3, 6e-3);
  const Projector pr = MakeProjector(g, Pose{});
  const LineIntegralImage img = RenderLineIntegrals(pr, vol, {}, AttenuationModel{}, 2);
  const auto at_hole = pr.Project(Vec3(10e-3, 10e-3, 6e-3));
  const auto beside = pr.Project(Vec3(14e-3, 10e-3, 6e-3));
  ASSERT_TRUE(at_hole && beside);
  const float in = img.at(static_cast<int>(at_hole->x()), static_cast<int>(at_hole->y()));
  const float out = img.at(static_cast<int>(beside->x()), static_cast<int>(beside->y()));
  std::printf("[drr] drilled plate: %.4f in the hole's projection, %.4f beside it (4 mm x 0.060 /mm = 0.239)\n", in, out);
  EXPECT_LT(in, 0.01);
  EXPECT_NEAR(out, 4e-3 * 0.315 * 1.9 * 100 * std::sqrt(1.0 + 0.0), 0.01);
  // Same image whatever the number of threads.
  const LineIntegralImage one = RenderLineIntegrals(pr, vol, {}, AttenuationModel{}, 1);
  EXPECT_EQ(one.value, img.value);
  // The 8-bit look: the plate bright, the hole dark; inverted the other way.
  const cv::Mat png = Fluoroscopy8(img, LookOptions{});
  EXPECT_GT(png.at<uint8_t>(static_cast<int>(beside->y()), static_cast<int>(beside->x())),
            png.at<uint8_t>(static_cast<int>(at_hole->y()), static_cast<int>(at_hole->x())));
  LookOptions inv;
  inv.invert = true;
  const cv::Mat png_inv = Fluoroscopy8(img, inv);
  EXPECT_LT(png_inv.at<uint8_t>(static_cast<int>(beside->y()), static_cast<int>(beside->x())),
            png_inv.at<uint8_t>(static_cast<int>(at_hole->y()), static_cast<int>(at_hole->x())));
}

}  // namespace
}  // namespace kwsim::xray
