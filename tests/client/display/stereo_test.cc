// kwsim-display's stereo against the real kwsim-server:
// - the left and right eyes (--stereo left / right, as two instances drive a
//   passive-stereo wall) put the entry marker where the off-axis eye
//   definition puts it, so their difference is the disparity
//   e·(1 − c/z)·H/(2·c·tan(fovy/2)) for the entry's depth z, positive with
//   the zero-parallax plane before the point and negative beyond it;
// - every composed mode is made of exactly the eye images: anaglyph's red is
//   the left eye's, its green and blue the right eye's; side-by-side and
//   top-bottom halves are the eyes rendered at the half size; columns and
//   rows take each column / row from the eye the phase says.
#include "tests/client/display/display_e2e.h"

namespace kwsim {
namespace {

using test::At;
using test::Rgb8;

constexpr int kW = 320, kH = 240;
constexpr double kSeparation = 0.063;

class DisplayStereo : public test::DisplayE2E {
 protected:
  // Over the hand at an angle, looking at the plan's target.
  test::TestCamera Camera(const client::SceneInfo& scene) const {
    test::TestCamera cam;
    cam.target = scene.plan.target_m;
    cam.eye = cam.target + scene.X_W_hand.q * Vec3(0.030, -0.060, 0.240);
    cam.up = scene.X_W_hand.q * Vec3::UnitY();
    return cam;
  }
  std::vector<std::string> Args(const test::TestCamera& cam, const std::string& mode, double c_m, int w, int h,
                                std::vector<std::string> more = {}) const {
    auto a = cam.Args();
    char c[32];
    std::snprintf(c, sizeof c, "%.6f", c_m * 1e3);
    a.insert(a.end(), {"--stereo", mode, "--convergence-mm", c, "--eye-separation-mm", "63", "--width",
                       std::to_string(w), "--height", std::to_string(h), "--hide", "risk,tool,wires,overlay"});
    a.insert(a.end(), more.begin(), more.end());
    return a;
  }
};

TEST_F(DisplayStereo, TheEntryMarkerMovesBetweenTheEyesByTheDisparityOfItsDepth) {
  StartServer(1.0);
  ASSERT_FALSE(HasFatalFailure());
  const client::SceneInfo scene = WaitForScene();
  const test::TestCamera cam = Camera(scene);
  const Vec3 entry = scene.plan.entry_m;
  const double z = cam.Depth(entry);
  // The zero-parallax plane before the entry, then beyond it.
  const double c_before = 0.6 * z, c_beyond = 1.6 * z;
  const auto images = Take({{"l_before.png", Args(cam, "left", c_before, kW, kH)},
                            {"r_before.png", Args(cam, "right", c_before, kW, kH)},
                            {"l_beyond.png", Args(cam, "left", c_beyond, kW, kH)},
                            {"r_beyond.png", Args(cam, "right", c_beyond, kW, kH)}},
                           4);
  ASSERT_FALSE(HasFailure());
  const double t = std::tan(0.5 * cam.fovy_deg * M_PI / 180.0);
  struct Case {
    const char* name;
    double c;
    const cv::Mat &left, &right;
  };
  for (const Case& k : {Case{"before", c_before, images[0], images[1]}, Case{"beyond", c_beyond, images[2], images[3]}}) {
    const test::Blob l = test::FindColour(k.left, 255, 0, 255), r = test::FindColour(k.right, 255, 0, 255);
    ASSERT_GT(l.count, 20) << k.name;
    ASSERT_GT(r.count, 20) << k.name;
    const double expected = kSeparation * (1.0 - k.c / z) * kH / (2.0 * k.c * t);
    const double measured = r.centroid.x() - l.centroid.x();
    const Eigen::Vector2d l_expected = cam.Pixel(entry, kW, kH, -0.5 * kSeparation, k.c);
    const Eigen::Vector2d r_expected = cam.Pixel(entry, kW, kH, +0.5 * kSeparation, k.c);
    std::printf("[display-stereo] convergence %.1f mm, entry depth %.1f mm: disparity %.2f px, expected %.2f px; "
                "left eye (%.2f, %.2f) expected (%.2f, %.2f), right eye (%.2f, %.2f) expected (%.2f, %.2f)\n",
                k.c * 1e3, z * 1e3, measured, expected, l.centroid.x(), l.centroid.y(), l_expected.x(), l_expected.y(),
                r.centroid.x(), r.centroid.y(), r_expected.x(), r_expected.y());
    EXPECT_NEAR(measured, expected, 1.0) << k.name;
    EXPECT_LT((l.centroid - l_expected).norm(), 1.0) << k.name;
    EXPECT_LT((r.centroid - r_expected).norm(), 1.0) << k.name;
    EXPECT_NEAR(l.centroid.y(), r.centroid.y(), 0.5) << k.name;  // parallel axes: no vertical parallax
    EXPECT_GT(std::abs(expected), 10.0) << k.name;               // a disparity worth measuring
    if (k.c < z) EXPECT_GT(measured, 0.0) << "beyond the zero-parallax plane: uncrossed";
    else EXPECT_LT(measured, 0.0) << "before the zero-parallax plane: crossed";
  }
}

TEST_F(DisplayStereo, EveryComposedModeIsMadeOfExactlyTheEyeImages) {
  StartServer(1.0);
  ASSERT_FALSE(HasFatalFailure());
  const client::SceneInfo scene = WaitForScene();
  const test::TestCamera cam = Camera(scene);
  const double c = 0.8 * cam.Depth(scene.plan.entry_m);
  std::vector<test::Shot> shots{{"left.png", Args(cam, "left", c, kW, kH)},
                                {"right.png", Args(cam, "right", c, kW, kH)},
                                {"anaglyph.png", Args(cam, "anaglyph", c, kW, kH)},
                                {"columns0.png", Args(cam, "columns", c, kW, kH, {"--interleave-phase", "0"})},
                                {"columns1.png", Args(cam, "columns", c, kW, kH, {"--interleave-phase", "1"})},
                                {"rows0.png", Args(cam, "rows", c, kW, kH, {"--interleave-phase", "0"})},
                                {"rows1.png", Args(cam, "rows", c, kW, kH, {"--interleave-phase", "1"})},
                                {"sbs.png", Args(cam, "side-by-side", c, kW, kH)},
                                {"left_half_w.png", Args(cam, "left", c, kW / 2, kH)},
                                {"right_half_w.png", Args(cam, "right", c, kW / 2, kH)},
                                {"tb.png", Args(cam, "top-bottom", c, kW, kH)},
                                {"left_half_h.png", Args(cam, "left", c, kW, kH / 2)},
                                {"right_half_h.png", Args(cam, "right", c, kW, kH / 2)}};
  const auto im = Take(shots, 4);
  ASSERT_FALSE(HasFailure());
  const cv::Mat &left = im[0], &right = im[1];
  for (const cv::Mat& m : im) ASSERT_FALSE(m.empty());

  // The eyes differ (else the checks below would prove nothing).
  int eyes_differ = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) eyes_differ += At(left, x, y).sum() != At(right, x, y).sum();

  int anaglyph_bad = 0, anaglyph_max = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      const Rgb8 a = At(im[2], x, y), l = At(left, x, y), r = At(right, x, y);
      const int d = std::max({std::abs(a.r - l.r), std::abs(a.g - r.g), std::abs(a.b - r.b)});
      anaglyph_bad += d != 0;
      anaglyph_max = std::max(anaglyph_max, d);
    }
  // Column / row k from the left eye where (k + phase) % 2 == 0.
  auto interleave_bad = [&](const cv::Mat& out, int phase, bool columns) {
    int bad = 0;
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x) {
        const int k = columns ? x : y;
        const cv::Mat& eye = (k + phase) % 2 == 0 ? left : right;
        bad += out.at<cv::Vec3b>(y, x) != eye.at<cv::Vec3b>(y, x);
      }
    return bad;
  };
  const int columns0 = interleave_bad(im[3], 0, true), columns1 = interleave_bad(im[4], 1, true);
  const int rows0 = interleave_bad(im[5], 0, false), rows1 = interleave_bad(im[6], 1, false);
  auto region_bad = [](const cv::Mat& out, const cv::Rect& r, const cv::Mat& eye) {
    if (eye.cols != r.width || eye.rows != r.height) return r.area();
    int bad = 0;
    for (int y = 0; y < r.height; ++y)
      for (int x = 0; x < r.width; ++x) bad += out.at<cv::Vec3b>(r.y + y, r.x + x) != eye.at<cv::Vec3b>(y, x);
    return bad;
  };
  const int sbs = region_bad(im[7], {0, 0, kW / 2, kH}, im[8]) + region_bad(im[7], {kW / 2, 0, kW / 2, kH}, im[9]);
  const int tb = region_bad(im[10], {0, 0, kW, kH / 2}, im[11]) + region_bad(im[10], {0, kH / 2, kW, kH / 2}, im[12]);
  std::printf("[display-stereo] %d of %d pixels differ between the eyes; pixels not made of the eyes: anaglyph %d "
              "(max channel difference %d), columns phase 0: %d, phase 1: %d, rows phase 0: %d, phase 1: %d, "
              "side-by-side %d, top-bottom %d\n",
              eyes_differ, kW * kH, anaglyph_bad, anaglyph_max, columns0, columns1, rows0, rows1, sbs, tb);
  EXPECT_GT(eyes_differ, 2000);
  EXPECT_EQ(anaglyph_bad, 0);
  EXPECT_EQ(columns0, 0);
  EXPECT_EQ(columns1, 0);
  EXPECT_EQ(rows0, 0);
  EXPECT_EQ(rows1, 0);
  EXPECT_EQ(sbs, 0);
  EXPECT_EQ(tb, 0);
  for (size_t i = 2; i < 8; ++i) {
    EXPECT_EQ(im[i].cols, kW) << shots[i].name;
    EXPECT_EQ(im[i].rows, kH) << shots[i].name;
  }
}

}  // namespace
}  // namespace kwsim
