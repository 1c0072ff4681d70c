// The display's pure parts (no GL): the camera and off-axis eye definitions
// of camera.h against values worked out by hand, the presets, mouse
// navigation, the stereo layouts and the option parsers.
#include <gtest/gtest.h>

#include <cmath>

#include "client/display/camera.h"
#include "client/display/scene.h"
#include "client/display/stereo.h"

namespace kwsim::display {
namespace {

// Eye 1 m above the origin looking down −z, up +y, fovy 90° (t = 1),
// 200 × 100 pixels: H/(2t) = 50 px per unit of x/z, r = +x, u = +y.
Camera Down() {
  Camera c;
  c.eye_W = Vec3(0, 0, 1);
  c.target_W = Vec3::Zero();
  c.up_W = Vec3::UnitY();
  c.fovy_rad = M_PI / 2;
  return c;
}

TEST(DisplayCamera, MonoPixelsFollowTheDefinition) {
  const EyeView e = MakeEyeView(Down(), 0.0, 1.0, 200, 100);
  double z = 0;
  // (0.5, 0.2, 0): x/z = 0.5, y/z = 0.2 → (100 + 25, 50 − 10).
  const auto p = e.ToPixel(Vec3(0.5, 0.2, 0.0), &z);
  ASSERT_TRUE(p);
  EXPECT_NEAR(p->x(), 125.0, 1e-9);
  EXPECT_NEAR(p->y(), 40.0, 1e-9);
  EXPECT_NEAR(z, 1.0, 1e-12);
  // Depth 2 (z = −1): half the offset.
  const auto q = e.ToPixel(Vec3(0.5, 0.2, -1.0));
  EXPECT_NEAR(q->x(), 112.5, 1e-9);
  EXPECT_NEAR(q->y(), 45.0, 1e-9);
  EXPECT_FALSE(e.ToPixel(Vec3(0, 0, 2.0)));  // behind the eye
  EXPECT_NEAR(Down().near_m(), 0.02, 1e-12);
  EXPECT_NEAR(Down().far_m(), 21.0, 1e-12);
}

TEST(DisplayCamera, OffAxisEyesShareTheZeroParallaxPlaneAndGiveTheStatedDisparity) {
  const double e = 0.1, c = 2.0;
  const EyeView l = MakeEyeView(Down(), -e / 2, c, 200, 100), r = MakeEyeView(Down(), +e / 2, c, 200, 100);
  EXPECT_NEAR(l.position_W.x(), -0.05, 1e-12);  // along r = +x
  EXPECT_NEAR(r.position_W.x(), +0.05, 1e-12);
  // On the plane at c (z = −1 in world): both eyes see (0.3, 0, −1) at
  // 100 + 0.3/2 · 50 = 107.5.
  EXPECT_NEAR(l.ToPixel(Vec3(0.3, 0, -1))->x(), 107.5, 1e-9);
  EXPECT_NEAR(r.ToPixel(Vec3(0.3, 0, -1))->x(), 107.5, 1e-9);
  // At depth 1: px_k = 100 + ((0.3 − δ)/1 + δ/2)·50: left 116.25, right 113.75;
  // disparity e(1 − c/z)·H/(2ct) = 0.1·(1 − 2)·100/4 = −2.5.
  const double pl = l.ToPixel(Vec3(0.3, 0, 0))->x(), pr = r.ToPixel(Vec3(0.3, 0, 0))->x();
  EXPECT_NEAR(pl, 116.25, 1e-9);
  EXPECT_NEAR(pr, 113.75, 1e-9);
  EXPECT_NEAR(pr - pl, -2.5, 1e-9);
  // At depth 4: 0.1·(1 − 0.5)·100/4 = +1.25, beyond the plane.
  EXPECT_NEAR(r.ToPixel(Vec3(0, 0, -3))->x() - l.ToPixel(Vec3(0, 0, -3))->x(), 1.25, 1e-9);
  EXPECT_NEAR(l.ToPixel(Vec3(0.3, 0.4, 0))->y(), 30.0, 1e-9);  // no vertical parallax
  EXPECT_NEAR(r.ToPixel(Vec3(0.3, 0.4, 0))->y(), 30.0, 1e-9);
}

TEST(DisplayCamera, PresetsLookWhereTheHeaderSays) {
  PresetFrame f;
  f.X_W_hand = {Vec3(0.1, 0.2, 0.3), Quat(Eigen::AngleAxisd(M_PI / 2, Vec3::UnitZ()))};  // x_H = +y_W, y_H = −x_W
  f.entry_W = Vec3(0.1, 0.25, 0.3);
  f.target_W = Vec3(0.1, 0.24, 0.3);
  f.direction_W = Vec3(0, -1, 0);
  const double fov = 0.6;
  const Camera ap = PresetCamera(CameraPreset::kAp, f, fov);
  EXPECT_TRUE(ap.eye_W.isApprox(f.target_W + Vec3(0, 0, 0.30), 1e-12));
  EXPECT_TRUE(ap.right().isApprox(Vec3(0, 1, 0), 1e-12));  // columns along +x_H, as the X-ray AP
  EXPECT_TRUE(ap.up().isApprox(Vec3(-1, 0, 0), 1e-12));    // up +y_H
  const Camera lat = PresetCamera(CameraPreset::kLateral, f, fov);
  EXPECT_TRUE(lat.eye_W.isApprox(f.target_W + Vec3(0, 0.30, 0), 1e-12));
  EXPECT_TRUE(lat.right().isApprox(Vec3(0, 0, -1), 1e-12));  // columns along −z_H (LAO90)
  const Camera axis = PresetCamera(CameraPreset::kPlanAxis, f, fov);
  EXPECT_TRUE(axis.eye_W.isApprox(f.entry_W + Vec3(0, 0.15, 0), 1e-12));
  EXPECT_TRUE(axis.forward().isApprox(Vec3(0, -1, 0), 1e-12));
  EXPECT_TRUE(axis.up().isApprox(Vec3(0, 0, 1), 1e-12));
  const Camera s = PresetCamera(CameraPreset::kSurgeon, f, fov);
  EXPECT_NEAR(s.distance_m(), 0.25, 1e-12);
  EXPECT_GT(s.eye_W.z(), f.entry_W.z() + 0.15);  // over the hand
  EXPECT_GT(s.eye_W.y(), f.entry_W.y());         // on the side the wire comes from (−d)
  EXPECT_DOUBLE_EQ(s.fovy_rad, fov);
  EXPECT_EQ(ParseCameraPreset("plan-axis"), CameraPreset::kPlanAxis);
  EXPECT_THROW(ParseCameraPreset("top"), std::invalid_argument);
}

TEST(DisplayCamera, OrbitKeepsTheDistancePanMovesTheTargetWithTheMouseZoomIsClamped) {
  Camera c = Down();
  c.up_W = Vec3::UnitY();
  c.eye_W = Vec3(0, -0.5, 0.5);
  Orbit(&c, 0.3, 0.2);
  EXPECT_NEAR(c.distance_m(), std::sqrt(0.5), 1e-12);
  EXPECT_TRUE(c.target_W.isZero());
  Camera p = Down();
  Pan(&p, 10, 0, 100);  // 10 px right of a 100 px tall view at distance 1, t = 1: 0.2 m
  EXPECT_NEAR(p.target_W.x(), -0.2, 1e-12);  // the scene follows the mouse: the camera moves left
  EXPECT_NEAR(p.distance_m(), 1.0, 1e-12);
  Zoom(&p, 1e-6);
  EXPECT_NEAR(p.distance_m(), 0.02, 1e-12);
  Zoom(&p, 1e9);
  EXPECT_NEAR(p.distance_m(), 5.0, 1e-9);
}

TEST(DisplayStereoLayout, EyeLayoutsAndParsers) {
  StereoOptions o;
  o.eye_separation_m = 0.06;
  o.mode = StereoMode::kSideBySide;
  auto eyes = EyesOf(o, 321, 240);
  ASSERT_EQ(eyes.size(), 2u);
  EXPECT_EQ(eyes[0].width_px, 160);
  EXPECT_EQ(eyes[1].width_px, 161);
  EXPECT_DOUBLE_EQ(eyes[0].offset_m, -0.03);
  EXPECT_DOUBLE_EQ(eyes[1].offset_m, +0.03);
  o.mode = StereoMode::kTopBottom;
  eyes = EyesOf(o, 320, 241);
  EXPECT_EQ(eyes[0].height_px, 120);
  EXPECT_EQ(eyes[1].height_px, 121);
  o.swap_eyes = true;
  o.mode = StereoMode::kLeft;
  eyes = EyesOf(o, 64, 48);
  ASSERT_EQ(eyes.size(), 1u);
  EXPECT_DOUBLE_EQ(eyes[0].offset_m, +0.03);
  o.mode = StereoMode::kMono;
  EXPECT_DOUBLE_EQ(EyesOf(o, 64, 48)[0].offset_m, 0.0);
  for (const char* m : {"mono", "left", "right", "side-by-side", "top-bottom", "anaglyph", "columns", "rows"})
    EXPECT_STREQ(ToString(ParseStereoMode(m)), m);
  EXPECT_THROW(ParseStereoMode("interlaced"), std::invalid_argument);
  o.interleave_phase = 2;
  EXPECT_THROW(o.ValidateOrThrow(), std::invalid_argument);

  const HideFlags h = ParseHide("skin,plan,overlay");
  EXPECT_TRUE(h.skin && h.plan && h.overlay);
  EXPECT_FALSE(h.risk || h.tool || h.wires);
  try {
    ParseHide("skin,bones");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'bones'"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ParseVec3("1,2", "--camera-eye-mm"), std::invalid_argument);
  EXPECT_TRUE(ParseVec3("1,-2.5,3e1", "x").isApprox(Vec3(1, -2.5, 30)));
}

TEST(DisplayScene, TheWireInTheChuckRunsFromTheChuckToTheTipWithTheCatalogueDiameter) {
  client::SceneInfo scene;
  scene.wires.push_back({2, 0, 1.6e-3, 0.12, kwsim_WIRE_MOUNTED, Vec3::Zero(), Vec3::Zero()});
  kwsim_ToolState t{};
  t.wire_id = 2;
  t.wire_free_length_m = 0.05;
  t.wire_tip_m = {0.1, 0.0, 0.0};
  t.wire_axis = {1.0, 0.0, 0.0};
  const auto c = WireInChuck(scene, t);
  ASSERT_TRUE(c);
  EXPECT_TRUE(c->a_W.isApprox(Vec3(0.05, 0, 0)));
  EXPECT_TRUE(c->b_W.isApprox(Vec3(0.1, 0, 0)));
  EXPECT_DOUBLE_EQ(c->radius_m, 0.8e-3);
  t.wire_id = 0;
  EXPECT_FALSE(WireInChuck(scene, t));

  // Placed wires and the plan follow the hand (fixed in H).
  MirrorSnapshot s;
  scene.wires.push_back({2, 1, 1.6e-3, 0.12, kwsim_WIRE_DISCARDED, Vec3(0.01, 0, 0), Vec3(-0.09, 0, 0)});
  scene.plan.entry_m = Vec3(0.02, 0, 0);
  scene.plan.target_m = Vec3(0.01, 0, 0);
  s.scene = scene;
  s.X_W_hand = {Vec3(0, 0.5, 0), Quat::Identity()};  // moved 0.5 m along y since the Scene
  s.surfaces_built = true;
  const DrawList d = BuildDrawList(s, HideFlags{});
  ASSERT_EQ(d.cylinders.size(), 1u);
  EXPECT_TRUE(d.cylinders[0].b_W.isApprox(Vec3(0.01, 0.5, 0)));
  EXPECT_TRUE(d.entry_W.isApprox(Vec3(0.02, 0.5, 0)));
  EXPECT_TRUE(d.volume);
  HideFlags hide;
  hide.wires = hide.plan = true;
  const DrawList none = BuildDrawList(s, hide);
  EXPECT_TRUE(none.cylinders.empty());
  EXPECT_FALSE(none.plan);
}

}  // namespace
}  // namespace kwsim::display
