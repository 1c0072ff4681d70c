// The Free state's bone collider follows the drilled bores (bone_collider.h):
// on the pristine collider a wire lowered onto a bore's mouth stops on the
// surface; on the rebuilt one it goes down the bore without a touch and
// meets the bore's wall when pushed sideways. Only the chunks the edited
// bricks touch are extracted again.
//
// Geometry: a cortical plate z in [4, 12) mm, 24 × 24 mm, 0.25 mm voxels;
// a bore of radius 1 mm along z through it at (12, 12) mm, cut by hand
// here (not by the erosion code); a wire of 1.0 mm diameter (radius 0.5 mm).
#include "server/sim/bone_collider.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <set>

#include "common/volume/marching_cubes.h"
#include "server/contact/contact_world.h"
#include "server/contact/coupling.h"

namespace kwsim::sim {
namespace {

constexpr double kH = 0.25e-3;
constexpr double kBoreRadius = 1.0e-3;
const Vec3 kBoreAxis_V(12e-3, 12e-3, 0.0);
constexpr double kWireLength = 0.06, kWireDiameter = 1.0e-3;

volume::Volume Plate() {
  volume::Volume v(Eigen::Vector3i(96, 96, 64), kH);
  for (int z = 16; z < 48; ++z)
    for (int y = 0; y < 96; ++y)
      for (int x = 0; x < 96; ++x) v.Set({x, y, z}, volume::MakeVoxel(volume::Tissue::kCortical, 1.85));
  return v;
}

// The bore, cut by hand; returns the bricks it changed.
std::set<int32_t> CutBore(volume::Volume* v) {
  std::set<int32_t> bricks;
  for (int z = 0; z < 64; ++z)
    for (int y = 0; y < 96; ++y)
      for (int x = 0; x < 96; ++x) {
        const Vec3 c = v->VoxelCentre_V({x, y, z});
        if ((c - kBoreAxis_V).head<2>().norm() > kBoreRadius || v->Get({x, y, z}) == 0) continue;
        v->Set({x, y, z}, 0);
        bricks.insert(v->BrickId(Eigen::Vector3i(x, y, z) / volume::kBrickEdge));
      }
  return bricks;
}

contact::ContactMesh ToContact(const volume::TriangleMesh& m) { return {m.vertices_m, m.indices}; }

Quat WireDown() { return Quat(Eigen::AngleAxisd(M_PI, Vec3::UnitX())); }

// The wire lowered along the bore's axis until its collision shape ends
// 4 mm under the plate's top (12 mm), then pushed 1 mm sideways there.
struct Probe {
  double max_force_lowering_N = 0.0;  // while lowering
  double body_lag_m = 0.0;            // how far the body stayed above the device at the bottom
  double wall_force_N = 0.0;          // lateral, after the sideways push
  double wall_force_x = 0.0;          // its x component (the push is along +x)
};

Probe LowerIntoTheBore(const contact::ContactMesh& a, const contact::ContactMesh& b) {
  const contact::ContactModel m;
  contact::ContactWorld w(m, kWireLength, kWireDiameter);
  w.AddMesh(a, Pose{}, "a");
  w.AddMesh(b, Pose{}, "b");
  const double lc = kWireLength - m.tip_exclusion_m;  // control point to the shape's end
  const Pose top{Vec3(kBoreAxis_V.x(), kBoreAxis_V.y(), 16e-3 + lc), WireDown()};
  const Pose bottom{Vec3(kBoreAxis_V.x(), kBoreAxis_V.y(), 8e-3 + lc), WireDown()};
  const Pose side{bottom.p_m + Vec3(1e-3, 0, 0), WireDown()};
  w.Reset(top);
  Probe p;
  const int n = 400;  // 8 mm at 20 mm/s
  const Twist V = contact::GeodesicTwist(top, bottom, n * 1e-3);
  contact::ContactOutput o;
  for (int k = 1; k <= n; ++k) {
    o = w.Step(contact::InterpolatePose(top, bottom, double(k) / n), V, 1e-3);
    p.max_force_lowering_N = std::max(p.max_force_lowering_N, o.coupling_wrench.force_N.norm());
  }
  for (int k = 0; k < 100; ++k) o = w.Step(bottom, Twist{}, 1e-3);
  p.body_lag_m = o.X_W_body.p_m.z() - bottom.p_m.z();
  const Twist Vs = contact::GeodesicTwist(bottom, side, 0.1);
  for (int k = 1; k <= 100; ++k) o = w.Step(contact::InterpolatePose(bottom, side, k / 100.0), Vs, 1e-3);
  for (int k = 0; k < 200; ++k) o = w.Step(side, Twist{}, 1e-3);
  p.wall_force_N = o.coupling_wrench.force_N.head<2>().norm();
  p.wall_force_x = o.coupling_wrench.force_N.x();
  return p;
}

TEST(BoneCollider, TheRebuiltColliderHasTheBoreAndThePristineOneDoesNot) {
  const volume::Volume pristine = Plate();
  const ColliderStrides strides = BoneColliderStrides(kH);
  ASSERT_EQ(strides.coarse, 4);
  ASSERT_EQ(strides.fine, 1);
  const contact::ContactMesh base = ToContact(volume::ExtractSurface(pristine, volume::kBoneMask, strides.coarse));
  volume::Volume drilled = pristine;
  const std::set<int32_t> edited = CutBore(&drilled);
  ASSERT_FALSE(edited.empty());

  BoneColliderMesher mesher(pristine, base);
  EXPECT_FALSE(mesher.dirty());
  std::array<volume::Voxel, volume::kBrickVoxels> voxels;
  for (int32_t id : edited) {
    drilled.CopyBrick(id, voxels);
    mesher.SetBrick(id, voxels);
  }
  EXPECT_TRUE(mesher.dirty());
  const BoneColliderUpdate u = mesher.Rebuild();
  EXPECT_FALSE(mesher.dirty());
  ASSERT_TRUE(u.base_changed);
  // The bore (a 2 mm column through 2 x 2 bricks) touches the chunks round
  // (12, 12) mm only: of the 3 x 3 x 2 chunks of this volume, at most the
  // 2 x 2 x 2 that meet at the axis, never all of them.
  EXPECT_GE(u.fine_chunks, 1u);
  EXPECT_LE(u.fine_chunks, 8u);
  EXPECT_EQ(u.chunks_extracted, u.fine_chunks);
  EXPECT_LT(u.base.indices.size(), base.indices.size());
  EXPECT_GT(u.bores.indices.size(), 3u);  // more than the far speck

  const Probe before = LowerIntoTheBore(base, FarSpeckMesh());
  const Probe after = LowerIntoTheBore(u.base, u.bores);
  std::printf("[collider] pristine: %.2f N while lowering, body held %.2f mm above the device; rebuilt (%zu fine "
              "chunks, %zu + %zu triangles): %.3f N while lowering, held %.3f mm; pushed 1 mm sideways in the bore: "
              "%.2f N back\n",
              before.max_force_lowering_N, before.body_lag_m * 1e3, u.fine_chunks, u.base.indices.size() / 3,
              u.bores.indices.size() / 3, after.max_force_lowering_N, after.body_lag_m * 1e3, after.wall_force_N);
  // Pristine: the shaft's end stops on the top face, 4 mm above the device's
  // path end: the coupling pulls with K x 4 mm (8 N).
  EXPECT_NEAR(before.body_lag_m, 4e-3, 0.3e-3);
  EXPECT_GT(before.max_force_lowering_N, 6.0);
  // Rebuilt: down the bore (clearance 0.5 mm, less the lattice's) untouched.
  EXPECT_EQ(after.max_force_lowering_N, 0.0);
  EXPECT_NEAR(after.body_lag_m, 0.0, 1e-9);
  // The wall is there: 1 mm sideways against 0.5 mm clearance pushes back
  // with about K x 0.5 mm = 1 N, along -x.
  EXPECT_GT(after.wall_force_N, 0.4);
  EXPECT_LT(after.wall_force_x, 0.0);

  // A second edit in the same chunks extracts only those again and keeps the base.
  drilled.CopyBrick(*edited.begin(), voxels);
  mesher.SetBrick(*edited.begin(), voxels);
  const BoneColliderUpdate again = mesher.Rebuild();
  EXPECT_FALSE(again.base_changed);
  EXPECT_LE(again.chunks_extracted, u.fine_chunks);
  EXPECT_EQ(again.bores.indices.size(), u.bores.indices.size());
}

TEST(BoneCollider, StridesFollowTheVoxelSize) {
  EXPECT_EQ(BoneColliderStrides(0.25e-3).coarse, 4);
  EXPECT_EQ(BoneColliderStrides(0.5e-3).coarse, 2);
  EXPECT_EQ(BoneColliderStrides(0.5e-3).fine, 1);
  EXPECT_EQ(BoneColliderStrides(0.05e-3).coarse, 16);  // capped
  EXPECT_EQ(BoneColliderStrides(0.05e-3).fine, 5);
}

}  // namespace
}  // namespace kwsim::sim
