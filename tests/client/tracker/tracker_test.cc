// kwsim-tracker's estimation on synthetic camera images: the markers drawn
// at known poses by a known camera (supersampled, blurred, noisy) are
// recovered within 1 mm and 1° at 30 cm; a marker moved off its place is
// rejected; ChArUco views rendered with a known camera calibrate back to it;
// the one-euro filter smooths without lagging; paired-point registration.
// The expected values are the poses and intrinsics rendered.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <string>
#include <unistd.h>
#include <vector>

#include "client/tracker/calibrate.h"
#include "client/tracker/pose_filter.h"
#include "client/tracker/synthetic.h"
#include "client/tracker/tracker.h"
#include "tests/client/tracker/phantom_scene.h"
#include "tests/support/subprocess.h"

namespace kwsim {
namespace {

using namespace tracker;
using test::kDegT;

class TrackerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / ("kwsim-tracker-test-" + std::to_string(getpid()));
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::filesystem::path dir_;
};

struct PoseError {
  double mm, deg;
};
PoseError ErrorOf(const Pose& got, const Pose& want) {
  return {(got.p_m - want.p_m).norm() * 1e3, AngleBetween(got.q, want.q) / kDegT};
}

const MarkerSet& Set() {
  static const MarkerSet s = ParseMarkerSet(test::MarkersJson(), "test markers.json");
  return s;
}

// Poses around 30 cm: frontal, shifted, tilted up to 35°, turned.
std::vector<Pose> PosesAt30cm() {
  return {test::PhantomInCamera(0, 0, 0.30, 0, 0, 0),        test::PhantomInCamera(0.04, -0.02, 0.30, 15, -10, 30),
          test::PhantomInCamera(-0.05, 0.03, 0.31, -25, 20, -60), test::PhantomInCamera(0.02, 0.04, 0.29, 35, 5, 120),
          test::PhantomInCamera(-0.03, -0.03, 0.30, 10, 30, 200), test::PhantomInCamera(0.0, 0.0, 0.32, -30, -25, 300)};
}

TEST_F(TrackerTest, RecoversTheRenderedPoseWithin1mmAnd1DegAt30cm) {
  const CameraModel cam = test::TestCamera();
  const MarkerSetEstimator est(Set(), cam);
  RenderOptions ro;
  ro.noise_sigma = 3.0;
  ro.blur_sigma_px = 0.8;
  double worst_mm = 0, worst_deg = 0;
  int i = 0;
  size_t rejected = 0;
  for (const Pose& truth : PosesAt30cm()) {
    ro.seed = static_cast<uint64_t>(++i);
    const cv::Mat img = RenderMarkerSet(Set(), cam, truth, ro);
    const Estimate e = est.Process(img);
    ASSERT_TRUE(e.ok) << "pose " << i << ": " << e.detected << " markers detected";
    // At the steepest tilts the raised marker 4 covers a corner of a plate
    // marker, which is then (rightly) rejected; never more than that one.
    EXPECT_GE(e.used_ids.size(), 4u) << "pose " << i;
    EXPECT_LE(e.rejected_ids.size(), i == 1 ? 0u : 1u) << "pose " << i;
    rejected += e.rejected_ids.size();
    const PoseError err = ErrorOf(e.X_CM, truth);
    EXPECT_LT(err.mm, 1.0) << "pose " << i;
    EXPECT_LT(err.deg, 1.0) << "pose " << i;
    EXPECT_GT(e.residual_m, 0.0);
    EXPECT_LT(e.residual_m, 0.5e-3) << "pose " << i;
    worst_mm = std::max(worst_mm, err.mm);
    worst_deg = std::max(worst_deg, err.deg);
  }
  std::printf("[tracker] %d poses at 30 cm (noise 3, blur 0.8 px): worst error %.3f mm, %.3f deg (bounds 1 mm, 1 deg); "
              "%zu partly covered marker(s) rejected\n",
              i, worst_mm, worst_deg, rejected);
  EXPECT_LE(rejected, 2u);
  EXPECT_LT(worst_mm, 1.0);
  EXPECT_LT(worst_deg, 1.0);
}

TEST_F(TrackerTest, AMarkerMovedOffItsPlaceIsRejectedAndThePoseStaysRight) {
  const CameraModel cam = test::TestCamera();
  RenderOptions ro;
  const Pose truth = test::PhantomInCamera(0.01, -0.01, 0.30, 15, -10, 30);
  // Marker 3 peeled off and stuck back 6 mm away, turned 10°.
  const Pose moved{Vec3(0.006, 0.002, 0.0), Quat(Eigen::AngleAxisd(10 * kDegT, Vec3::UnitZ()))};
  const cv::Mat img = RenderMarkerSet(Set(), cam, truth, ro, {{3, moved}});
  const Estimate e = MarkerSetEstimator(Set(), cam).Process(img);
  ASSERT_TRUE(e.ok);
  EXPECT_EQ(e.rejected_ids, std::vector<int>{3});
  const PoseError err = ErrorOf(e.X_CM, truth);
  // A tracker that kept marker 3 is visibly off: the rejection is what keeps it in bounds.
  EstimatorOptions keep_all;
  keep_all.max_marker_error_px = 1e3;
  keep_all.hypothesis_inlier_px = 1e3;
  const Estimate naive = MarkerSetEstimator(Set(), cam, keep_all).Process(img);
  ASSERT_TRUE(naive.ok);
  const PoseError naive_err = ErrorOf(naive.X_CM, truth);
  std::printf("[tracker] marker 3 moved 6.3 mm: rejected %zu marker(s); error %.3f mm %.3f deg (kept: %.3f mm %.3f deg, "
              "rms %.2f px)\n",
              e.rejected_ids.size(), err.mm, err.deg, naive_err.mm, naive_err.deg, naive.rms_px);
  EXPECT_LT(err.mm, 1.0);
  EXPECT_LT(err.deg, 1.0);
  EXPECT_GT(naive.rms_px, 3.0 * e.rms_px);

  // A corrupted detection (two corners of marker 1 off by 9 px, as from a
  // reflection): rejected from the detections themselves.
  auto dets = MarkerSetEstimator(Set(), cam).Detect(RenderMarkerSet(Set(), cam, truth, ro));
  ASSERT_EQ(dets.size(), Set().markers.size());
  for (auto& d : dets)
    if (d.id == 1) d.corners[0] += cv::Point2f(9, 0), d.corners[1] += cv::Point2f(0, 9);
  const Estimate c = MarkerSetEstimator(Set(), cam).Solve(dets);
  ASSERT_TRUE(c.ok);
  EXPECT_EQ(c.rejected_ids, std::vector<int>{1});
  EXPECT_LT(ErrorOf(c.X_CM, truth).mm, 1.0);
  EXPECT_LT(ErrorOf(c.X_CM, truth).deg, 1.0);
}

TEST_F(TrackerTest, NoMarkersInViewIsNoFix) {
  const CameraModel cam = test::TestCamera();
  // Turned away: the camera sees the back of the plate.
  const cv::Mat img = RenderMarkerSet(Set(), cam, test::PhantomInCamera(0, 0, 0.3, 180, 0, 0), RenderOptions{});
  const Estimate e = MarkerSetEstimator(Set(), cam).Process(img);
  EXPECT_FALSE(e.ok);
  EXPECT_EQ(e.detected, 0);
}

// ChArUco views rendered by a camera with f = 700 px and the centre at
// (331, 229): calibration recovers them. Markers 0.6 of the square: at 0.73
// (22 of 30 mm) the chessboard corners' sub-pixel windows reach the marker
// edges and f came out 0.5 % short.
TEST_F(TrackerTest, CalibrationFromRenderedCharucoViewsRecoversTheFocalLengthAndCentre) {
  const CameraModel truth = PinholeCamera(700.0, 331.0, 229.0, cv::Size(640, 480));
  BoardSpec spec;
  spec.squares_x = 7, spec.squares_y = 5, spec.square_m = 0.03, spec.marker_m = 0.018;
  const auto board = MakeBoard(spec);
  const Vec3 front = CharucoFrontNormal(board);
  // The board's centre, and its front turned towards the camera (-z of C).
  const Vec3 centre(0.5 * spec.squares_x * spec.square_m, 0.5 * spec.squares_y * spec.square_m, 0);
  const Quat face = Quat::FromTwoVectors(front, -Vec3::UnitZ());
  const std::filesystem::path views = dir_ / "views";
  std::filesystem::create_directories(views);
  const double tilts[][3] = {{0, 0, 0},    {30, 0, 0},   {-30, 0, 0},  {0, 30, 0},   {0, -30, 0},  {25, 25, 10},
                             {-25, 20, -10}, {20, -25, 30}, {-20, -20, -30}, {35, 10, 60}, {10, -35, 90}, {-35, 5, 0}};
  int n = 0;
  for (const auto& t : tilts) {
    const Quat tilt = Quat(Eigen::AngleAxisd(t[2] * kDegT, Vec3::UnitZ())) *
                      Quat(Eigen::AngleAxisd(t[1] * kDegT, Vec3::UnitY())) *
                      Quat(Eigen::AngleAxisd(t[0] * kDegT, Vec3::UnitX()));
    const Quat q = (tilt * face).normalized();
    const double z = 0.27 + 0.03 * (n % 3);  // the board fills most of the picture
    const Vec3 offset(0.04 * ((n % 3) - 1), 0.03 * (((n / 3) % 3) - 1), z);
    const Pose X_CB{offset - q * centre, q};  // the board's centre at `offset`
    RenderOptions ro;
    ro.seed = static_cast<uint64_t>(100 + n);
    const cv::Mat img = RenderCharuco(board, truth, X_CB, ro);
    char name[32];
    std::snprintf(name, sizeof name, "view%02d.png", n++);
    ASSERT_TRUE(cv::imwrite((views / name).string(), img));
  }
  const std::string out = (dir_ / "camera.yaml").string();
  test::Subprocess cal({test::BinPath("kwsim-tracker"), "calibrate", "--board", "7x5", "--square-mm", "30", "--marker-mm",
                        "18", "--dict", "DICT_4X4_50", "--images", views.string(), "-o", out});
  ASSERT_EQ(cal.Wait(std::chrono::seconds(60)), 0) << cal.output();
  EXPECT_NE(cal.output().find("RMS reprojection error"), std::string::npos) << cal.output();
  std::printf("%s", cal.output().substr(cal.output().rfind("kwsim-tracker: calibrated")).c_str());
  // Read back with OpenCV directly, not the tracker's loader.
  cv::FileStorage fs(out, cv::FileStorage::READ);
  ASSERT_TRUE(fs.isOpened());
  cv::Mat K;
  fs["camera_matrix"] >> K;
  const double rms = static_cast<double>(fs["rms_reprojection_error_px"]);
  const int used = static_cast<int>(fs["views"]);
  const double fx = K.at<double>(0, 0), fy = K.at<double>(1, 1), cx = K.at<double>(0, 2), cy = K.at<double>(1, 2);
  std::printf("[tracker] calibration from %d rendered views: fx %.2f fy %.2f (700), cx %.2f (331) cy %.2f (229), "
              "RMS %.3f px\n",
              used, fx, fy, cx, cy, rms);
  EXPECT_EQ(used, n);
  EXPECT_NEAR(fx, 700.0, 1.4);  // 0.2 %
  EXPECT_NEAR(fy, 700.0, 1.4);
  EXPECT_NEAR(cx, 331.0, 1.5);
  EXPECT_NEAR(cy, 229.0, 1.5);
  cv::Mat dist;
  fs["distortion_coefficients"] >> dist;
  EXPECT_LT(std::abs(dist.at<double>(0, 0)), 0.02);  // k1: the render has none
  EXPECT_LT(std::abs(dist.at<double>(0, 1)), 0.02);  // k2
  EXPECT_LT(rms, 0.2);
  EXPECT_GT(rms, 0.0);

  // Too few views: refused, naming the count.
  const std::filesystem::path few = dir_ / "few";
  std::filesystem::create_directories(few);
  for (int i = 0; i < 3; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "view%02d.png", i);
    std::filesystem::copy_file(views / name, few / name);
  }
  test::Subprocess refused({test::BinPath("kwsim-tracker"), "calibrate", "--board", "7x5", "--square-mm", "30",
                            "--marker-mm", "18", "--images", few.string(), "-o", (dir_ / "few.yaml").string()});
  EXPECT_EQ(refused.Wait(std::chrono::seconds(30)), 2);
  EXPECT_FALSE(std::filesystem::exists(dir_ / "few.yaml"));
  CharucoCollector c(spec);
  for (int i = 0; i < 3; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "view%02d.png", i);
    ASSERT_TRUE(c.Add(cv::imread((few / name).string(), cv::IMREAD_GRAYSCALE)));
  }
  try {
    CalibrateCharuco(c, CalibrationOptions{});
    ADD_FAILURE() << "3 views were accepted";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("3 usable view(s)"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("at least 8"), std::string::npos) << e.what();
  }
}

TEST_F(TrackerTest, OneEuroFilterCutsJitterAtRestAndFollowsARamp) {
  PoseFilter f;
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 0.3e-3);  // 0.3 mm, ~0.1° jitter
  double raw_sd = 0, filt_sd = 0;
  const Vec3 rest(0.1, 0.2, 0.3);
  for (int i = 0; i < 300; ++i) {
    const Vec3 n(noise(rng), noise(rng), noise(rng));
    const Quat qn(Eigen::AngleAxisd(n.norm() * 6.0, n.normalized()));
    const Pose out = f.Update({rest + n, qn}, i / 30.0);
    if (i < 30) continue;
    raw_sd += n.squaredNorm();
    filt_sd += (out.p_m - rest).squaredNorm();
  }
  raw_sd = std::sqrt(raw_sd / 270), filt_sd = std::sqrt(filt_sd / 270);
  // A ramp at 50 mm/s: the lag after settling.
  PoseFilter g;
  double lag = 0;
  for (int i = 0; i < 60; ++i) {
    const Vec3 p(0.05 * i / 30.0, 0, 0);
    const Pose out = g.Update({p, Quat::Identity()}, i / 30.0);
    if (i > 30) lag = std::max(lag, (out.p_m - p).norm());
  }
  std::printf("[tracker] one-euro: jitter %.3f -> %.3f mm at rest; lag %.2f mm at 50 mm/s\n", raw_sd * 1e3, filt_sd * 1e3,
              lag * 1e3);
  EXPECT_LT(filt_sd, 0.6 * raw_sd);
  EXPECT_LT(lag, 2.5e-3);
  // A gap longer than reset_after_s: no smoothing across it.
  g.Update({Vec3(0, 0, 0), Quat::Identity()}, 10.0);
  EXPECT_EQ(g.Update({Vec3(0.1, 0, 0), Quat::Identity()}, 11.0).p_m, Vec3(0.1, 0, 0));
}

TEST_F(TrackerTest, MarkersJsonRegistrationFromPairedPointsAndClearErrors) {
  const MarkerSet& s = Set();
  EXPECT_EQ(s.name, "phantom");
  ASSERT_EQ(s.markers.size(), 6u);
  EXPECT_LT((s.X_MH.p_m - test::TruthX_MH().p_m).norm(), 1e-12);
  EXPECT_LT(AngleBetween(s.X_MH.q, test::TruthX_MH().q), 1e-12);
  EXPECT_LT(AngleBetween(s.X_WC.q, test::TruthX_WC().q), 1e-12);
  EXPECT_NEAR(s.markers[5].size_m, 0.016, 1e-9);
  // The same X_MH from four landmarks given in both frames (by hand: a point
  // p_H is at X_MH p_H in M; X_MH = translate (0,0,-40 mm) · Rz(90°):
  // (x, y, z)_H -> (-y, x, z - 40)_M).
  const std::string reg = R"({"markers": [{"id": 0, "size_mm": 20, "centre_mm": [0, 0, 0]}],
    "registration": {"points_hand_mm": [[10, 0, 0], [0, 20, 0], [0, 0, 30], [5, 5, 5]],
                     "points_markers_mm": [[0, 10, -40], [-20, 0, -40], [0, 0, -10], [-5, 5, -35]]}})";
  const MarkerSet r = ParseMarkerSet(reg, "reg.json");
  EXPECT_LT((r.X_MH.p_m - test::TruthX_MH().p_m).norm(), 1e-9);
  EXPECT_LT(AngleBetween(r.X_MH.q, test::TruthX_MH().q), 1e-9);
  EXPECT_LT(r.registration_rms_m, 1e-9);
  auto error_of = [](const std::string& text) {
    try {
      ParseMarkerSet(text, "bad.json");
    } catch (const std::exception& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_NE(error_of(R"({"markers": [{"id": 0, "size_mm": 20, "centre_mm": [0, 0]}]})").find("/markers/0/centre_mm"),
            std::string::npos);
  EXPECT_NE(error_of(R"({"markers": [{"id": 1, "size_mm": 20, "centre_mm": [0, 0, 0]},
                                     {"id": 1, "size_mm": 20, "centre_mm": [50, 0, 0]}]})").find("duplicate"),
            std::string::npos);
  EXPECT_NE(error_of(R"({"dictionary": "DICT_9X9", "markers": [{"id": 0, "size_mm": 20, "centre_mm": [0, 0, 0]}]})")
                .find("DICT_9X9"),
            std::string::npos);
  EXPECT_NE(error_of(R"({"markers": [{"id": 0, "size_mm": 20, "centre_mm": [0, 0, 0]}],
    "registration": {"points_hand_mm": [[0, 0, 0], [1, 0, 0], [2, 0, 0]],
                     "points_markers_mm": [[0, 0, 0], [1, 0, 0], [2, 0, 0]]}})").find("collinear"),
            std::string::npos);
  EXPECT_NE(error_of(R"({"markers": [], "bogus": 1})").find("bogus"), std::string::npos);
  EXPECT_THROW(LoadCamera((dir_ / "missing.yaml").string()), std::invalid_argument);
  test::WriteText(dir_ / "bad.yaml", "%YAML:1.0\nimage_width: 640\n");
  try {
    LoadCamera((dir_ / "bad.yaml").string());
    ADD_FAILURE() << "a camera file without camera_matrix was accepted";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("camera_matrix: missing"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace kwsim
