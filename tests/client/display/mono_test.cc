// kwsim-display in mono against the real kwsim-server: the bones are drawn
// where the Scene's bones project through the camera definition, the
// background everywhere else; the translucent skin tints the bones but
// leaves them visible; the entry marker sits on the entry's pixel and the
// planned axis along its projection. Plus the exit codes for a bad option
// and for no server.
#include <algorithm>
#include <chrono>

#include "tests/client/display/display_e2e.h"

namespace kwsim {
namespace {

using namespace std::chrono_literals;
using test::At;
using test::Rgb8;

constexpr int kW = 320, kH = 240;

// Lit ivory (1, 1, 0.94): red and green equal, blue a little lower, bright
// enough to be lit (the ambient term alone gives 38).
bool BoneColoured(const Rgb8& c) {
  return std::abs(c.r - c.g) <= 3 && c.b <= c.r + 3 && c.b >= 0.85 * c.r - 3 && c.r >= 60;
}

double Luminance(const Rgb8& c) { return 0.299 * c.r + 0.587 * c.g + 0.114 * c.b; }

class DisplayMono : public test::DisplayE2E {};

TEST_F(DisplayMono, BonesWhereTheSceneProjectsThemBackgroundElsewhereSkinTranslucentMarkerOnTheEntry) {
  StartServer(1.0);
  ASSERT_FALSE(HasFatalFailure());
  const client::SceneInfo scene = WaitForScene();
  ASSERT_FALSE(scene.bones.empty());
  // Over the back of the hand, tilted: target the plan's target, eye 250 mm
  // above it and 40 mm proximal (world = hand frame rotated by hand_pose).
  const Pose& X_WH = scene.X_W_hand;
  test::TestCamera cam;
  cam.target = scene.plan.target_m;
  cam.eye = cam.target + X_WH.q * Vec3(0.0, -0.040, 0.250);
  cam.up = X_WH.q * Vec3::UnitY();
  auto with = [&](std::vector<std::string> more) {
    auto a = cam.Args();
    a.insert(a.end(), {"--width", std::to_string(kW), "--height", std::to_string(kH)});
    a.insert(a.end(), more.begin(), more.end());
    return a;
  };
  const auto images = Take({{"bones.png", with({"--hide", "skin,risk,tool,wires,plan,overlay"})},
                            {"skin.png", with({"--hide", "risk,tool,wires,plan,overlay"})},
                            {"plan.png", with({"--hide", "skin,risk,tool,wires,overlay"})}});
  ASSERT_FALSE(HasFailure());
  const cv::Mat &bones = images[0], &skin = images[1], &plan = images[2];
  ASSERT_EQ(bones.cols, kW);
  ASSERT_EQ(bones.rows, kH);

  // Points on each bone's axis (inside the bone) and, per bone, the
  // projected capsule that holds all of it (heads up to 1.4× the shaft).
  std::vector<Eigen::Vector2d> axis_px;
  struct Capsule {
    Eigen::Vector2d a, b;
    double radius_px;
  };
  std::vector<Capsule> capsules;
  for (const client::BoneInfo& b : scene.bones) {
    const Vec3 base = X_WH.Apply(b.base_m), head = X_WH.Apply(b.head_m);
    for (double t : {0.2, 0.35, 0.5, 0.65, 0.8}) {
      const Eigen::Vector2d p = cam.Pixel(base + t * (head - base), kW, kH);
      if (p.x() >= 2 && p.y() >= 2 && p.x() < kW - 2 && p.y() < kH - 2) axis_px.push_back(p);
    }
    const double rho = 1.6 * b.shaft_radius_m;
    const double z = std::min(cam.Depth(base), cam.Depth(head)) - rho;
    capsules.push_back({cam.Pixel(base, kW, kH), cam.Pixel(head, kW, kH), rho * cam.FocalPx(kH) / z + 3.0});
  }
  ASSERT_GT(axis_px.size(), 40u);

  int bone_ok = 0;
  double tint_bones = 0.0, tint_skin = 0.0;
  int changed_by_skin = 0;
  for (const auto& p : axis_px) {
    const int x = static_cast<int>(p.x()), y = static_cast<int>(p.y());
    const Rgb8 a = At(bones, x, y), s = At(skin, x, y);
    bone_ok += BoneColoured(a);
    EXPECT_TRUE(BoneColoured(a)) << "bone point (" << x << ", " << y << "): " << a.r << " " << a.g << " " << a.b;
    tint_bones += a.r - a.b;
    tint_skin += s.r - s.b;
    changed_by_skin += std::abs(a.r - s.r) + std::abs(a.g - s.g) + std::abs(a.b - s.b) > 15;
  }
  const double n = static_cast<double>(axis_px.size());
  tint_bones /= n;
  tint_skin /= n;

  // Away from every capsule: exactly the background, in the bones-only image.
  int far = 0, far_not_background = 0, skin_only = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      const Eigen::Vector2d c(x + 0.5, y + 0.5);
      bool near_bone = false;
      for (const Capsule& k : capsules) near_bone |= test::DistanceToSegment(c, k.a, k.b) <= k.radius_px;
      if (!near_bone) {
        ++far;
        far_not_background += !test::IsBackground(At(bones, x, y));
      }
      // The skin over soft tissue and air only (no bone behind it).
      skin_only += test::IsBackground(At(bones, x, y)) && !test::IsBackground(At(skin, x, y));
    }

  // Translucency: along the shafts of neighbouring metacarpals and midway
  // between them (soft tissue only), the same dorsal skin is in front;
  // only where it is translucent does the bone behind make a difference.
  std::vector<const client::BoneInfo*> metacarpals;
  for (const client::BoneInfo& b : scene.bones)
    if (b.name.rfind("metacarpal", 0) == 0) metacarpals.push_back(&b);
  std::sort(metacarpals.begin(), metacarpals.end(),
            [](const client::BoneInfo* a, const client::BoneInfo* b) { return a->base_m.x() < b->base_m.x(); });
  ASSERT_EQ(metacarpals.size(), 4u);
  double lum_bone = 0.0, lum_gap = 0.0;
  int pairs = 0, gap_not_background = 0;
  for (size_t i = 0; i + 1 < metacarpals.size(); ++i)
    for (double t : {0.4, 0.5, 0.6}) {
      auto on_axis = [&](const client::BoneInfo& b) { return X_WH.Apply(b.base_m + t * (b.head_m - b.base_m)); };
      const Vec3 p0 = on_axis(*metacarpals[i]), p1 = on_axis(*metacarpals[i + 1]);
      const Eigen::Vector2d b0 = cam.Pixel(p0, kW, kH), b1 = cam.Pixel(p1, kW, kH), gap = cam.Pixel(0.5 * (p0 + p1), kW, kH);
      auto lum = [&](const Eigen::Vector2d& q) { return Luminance(At(skin, static_cast<int>(q.x()), static_cast<int>(q.y()))); };
      lum_bone += 0.5 * (lum(b0) + lum(b1));
      lum_gap += lum(gap);
      gap_not_background += !test::IsBackground(At(bones, static_cast<int>(gap.x()), static_cast<int>(gap.y())));
      ++pairs;
    }
  lum_bone /= pairs;
  lum_gap /= pairs;
  std::printf("[display-mono] %d of %zu bone axis points bone-coloured; %d of %d pixels away from the bones "
              "not background\n",
              bone_ok, axis_px.size(), far_not_background, far);
  std::printf("[display-mono] skin: %d of %zu bone points changed, red-blue %.1f -> %.1f, %d pixels of skin alone; "
              "luminance through the skin over the metacarpal shafts %.1f, between them %.1f (%d points, %d of them "
              "not background without the skin)\n",
              changed_by_skin, axis_px.size(), tint_bones, tint_skin, skin_only, lum_bone, lum_gap, pairs,
              gap_not_background);
  EXPECT_EQ(bone_ok, static_cast<int>(axis_px.size()));
  EXPECT_GT(far, kW * kH / 4);
  EXPECT_EQ(far_not_background, 0);
  EXPECT_EQ(changed_by_skin, static_cast<int>(axis_px.size()));  // the skin tints every bone pixel
  EXPECT_GT(tint_skin, tint_bones + 5.0);                        // toward the skin's colour
  EXPECT_GT(skin_only, 2000);                                    // the hand's outline
  EXPECT_EQ(gap_not_background, 0);                              // nothing but skin between the shafts
  EXPECT_GT(lum_bone, lum_gap + 40.0);                           // the bones still show through

  // The entry marker: pure magenta, centred on the entry's pixel; the axis
  // (0, 255, 128) along entry → target.
  const Eigen::Vector2d entry_px = cam.Pixel(scene.plan.entry_m, kW, kH);
  const Eigen::Vector2d target_px = cam.Pixel(scene.plan.target_m, kW, kH);
  const test::Blob marker = test::FindColour(plan, 255, 0, 255);
  const test::Blob magenta_elsewhere = test::FindColour(bones, 255, 0, 255);
  int axis_pixels = 0;
  double axis_far = 0.0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      const Rgb8 c = At(plan, x, y);
      if (c.r == 0 && c.g == 255 && c.b == 128) {
        ++axis_pixels;
        axis_far = std::max(axis_far, test::DistanceToSegment({x + 0.5, y + 0.5}, entry_px, target_px));
      }
    }
  const double marker_error = (marker.centroid - entry_px).norm();
  std::printf("[display-mono] entry marker: %d pixels, centroid (%.2f, %.2f), expected (%.2f, %.2f), off %.2f px; "
              "axis: %d pixels, all within %.2f px of entry -> target (%.1f px long)\n",
              marker.count, marker.centroid.x(), marker.centroid.y(), entry_px.x(), entry_px.y(), marker_error,
              axis_pixels, axis_far, (target_px - entry_px).norm());
  EXPECT_GE(marker.count, 30);  // a disc of radius 4 px
  EXPECT_LE(marker.count, 70);
  EXPECT_LT(marker_error, 0.5);
  EXPECT_EQ(magenta_elsewhere.count, 0);
  EXPECT_GT((target_px - entry_px).norm(), 8.0);  // longer than the marker's radius: the axis shows
  EXPECT_GT(axis_pixels, 5);
  EXPECT_LT(axis_far, 2.0);
}

TEST(DisplayCli, ABadOptionExits2NamingItAndNoServerExits3) {
  test::IsolatedDomain();
  // stderr into the captured stdout, to read the message.
  auto run = [](const std::string& args, std::string* out) {
    test::Subprocess p({"/bin/sh", "-c", test::BinPath("kwsim-display") + " " + args + " 2>&1"});
    const int rc = p.Wait(10s);
    *out = p.output();
    return rc;
  };
  std::string out;
  EXPECT_EQ(run("--stereo wobble", &out), 2);
  EXPECT_NE(out.find("--stereo 'wobble'"), std::string::npos) << out;
  EXPECT_EQ(run("--hide skin,bones", &out), 2);
  EXPECT_NE(out.find("unknown item 'bones'"), std::string::npos) << out;
  EXPECT_EQ(run("--interleave-phase 2", &out), 2);
  EXPECT_NE(out.find("--interleave-phase"), std::string::npos) << out;
  EXPECT_EQ(run("--camera-eye-mm 1,2 --camera-target-mm 0,0,0", &out), 2);
  EXPECT_NE(out.find("--camera-eye-mm '1,2'"), std::string::npos) << out;
  test::Xvfb xvfb;
  (void)xvfb;
  const auto t0 = std::chrono::steady_clock::now();
  test::Subprocess lonely({test::BinPath("kwsim-display"), "--headless", "--width", "64", "--height", "48", "--wait-s",
                           "1.5", "--screenshot", "/nonexistent/never.png"});
  const int rc = lonely.Wait(20s);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("[display-cli] without a server: exit %d after %.1f s\n", rc, s);
  EXPECT_EQ(rc, 3) << lonely.output();
  EXPECT_GE(s, 1.5);
  EXPECT_LT(s, 10.0);
}

}  // namespace
}  // namespace kwsim
