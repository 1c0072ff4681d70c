// What the kwsim-display end-to-end suites share: Xvfb (Mesa llvmpipe), the
// real kwsim-server on an isolated DDS domain holding its servo until told
// (--wait-for-start) or lingering after the run, the test's own session
// mirror for the Scene, headless kwsim-display runs that write screenshots,
// and the camera definition of client/display/camera.h written out here, so
// expected pixels come from the definition and the Scene, not from the
// display's projection code. Test-only.
#pragma once

#include <gtest/gtest.h>
#include <signal.h>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "client/core/session_mirror.h"
#include "common/dds/participant.h"
#include "server/sim/scenario.h"
#include "tests/support/subprocess.h"
#include "tests/support/xvfb.h"

namespace kwsim::test {

using namespace std::chrono_literals;

// The display's camera (client/display/camera.h), restated:
//   f = normalize(target − eye), r = normalize(f × up), u = r × f;
//   x = r·(p − eye), y = u·(p − eye), z = f·(p − eye); t = tan(fovy/2);
//   eye k at eye + δ·r with the zero-parallax plane at c:
//   px = W/2 + ((x − δ)/z + δ/c)·H/(2t),  py = H/2 − (y/z)·H/(2t).
struct TestCamera {
  Vec3 eye = Vec3::Zero(), target = Vec3::Zero(), up = Vec3::UnitY();
  double fovy_deg = 35.0;

  double Depth(const Vec3& p) const { return (target - eye).normalized().dot(p - eye); }
  double FocalPx(int H) const { return H / (2.0 * std::tan(0.5 * fovy_deg * M_PI / 180.0)); }
  // δ = 0: the mono camera. c = 0: the distance eye → target.
  Eigen::Vector2d Pixel(const Vec3& p, int W, int H, double delta_m = 0.0, double c_m = 0.0) const {
    const Vec3 f = (target - eye).normalized(), r = f.cross(up).normalized(), u = r.cross(f);
    const Vec3 d = p - eye;
    const double x = r.dot(d), y = u.dot(d), z = f.dot(d);
    const double c = c_m > 0.0 ? c_m : (target - eye).norm();
    return {0.5 * W + ((x - delta_m) / z + delta_m / c) * FocalPx(H), 0.5 * H - (y / z) * FocalPx(H)};
  }
  // The display's --camera-* options for this camera (world, mm).
  std::vector<std::string> Args() const {
    auto mm = [](const Vec3& v, double scale) {
      char b[128];
      std::snprintf(b, sizeof b, "%.6f,%.6f,%.6f", v.x() * scale, v.y() * scale, v.z() * scale);
      return std::string(b);
    };
    char fov[32];
    std::snprintf(fov, sizeof fov, "%.6f", fovy_deg);
    return {"--camera-eye-mm", mm(eye, 1e3), "--camera-target-mm", mm(target, 1e3), "--camera-up", mm(up, 1.0),
            "--fov-deg", fov};
  }
};

// The display's background (kPalette.background, RGB bytes).
inline constexpr int kBackground[3] = {30, 33, 41};

struct Rgb8 {
  int r = 0, g = 0, b = 0;
  int sum() const { return r + g + b; }
};
inline Rgb8 At(const cv::Mat& bgr, int x, int y) {
  const cv::Vec3b& v = bgr.at<cv::Vec3b>(y, x);
  return {v[2], v[1], v[0]};
}
inline bool IsBackground(const Rgb8& c) { return c.r == kBackground[0] && c.g == kBackground[1] && c.b == kBackground[2]; }

// Centroid of the pixels of exactly one colour; count 0 when none.
struct Blob {
  int count = 0;
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();  // pixel centres, (x + 0.5, y + 0.5)
};
inline Blob FindColour(const cv::Mat& bgr, int r, int g, int b) {
  Blob out;
  for (int y = 0; y < bgr.rows; ++y)
    for (int x = 0; x < bgr.cols; ++x) {
      const Rgb8 c = At(bgr, x, y);
      if (c.r == r && c.g == g && c.b == b) {
        ++out.count;
        out.centroid += Eigen::Vector2d(x + 0.5, y + 0.5);
      }
    }
  if (out.count) out.centroid /= out.count;
  return out;
}

inline double DistanceToSegment(const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  const Eigen::Vector2d ab = b - a;
  const double t = ab.squaredNorm() > 0 ? std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0) : 0.0;
  return (a + t * ab - p).norm();
}

// One headless kwsim-display run writing a screenshot.
struct Shot {
  std::string name;               // the PNG's file name in the scratch folder
  std::vector<std::string> args;  // besides --headless and --screenshot
};

class DisplayE2E : public ::testing::Test {
 protected:
  void SetUp() override {
    domain_ = IsolatedDomain();
    dir_ = std::filesystem::temp_directory_path() / ("kwsim-display-test-" + std::to_string(getpid()));
    std::filesystem::create_directories(dir_);
    xvfb_ = std::make_unique<Xvfb>();
  }
  void TearDown() override {
    if (server_) {
      server_->Kill(SIGTERM);
      server_->Wait(30s);
    }
    xvfb_.reset();
    // Kept when a test failed, or on request (KWSIM_KEEP_SHOTS=1), to look at.
    if (!HasFailure() && !std::getenv("KWSIM_KEEP_SHOTS")) std::filesystem::remove_all(dir_);
    else std::printf("[display] screenshots kept in %s\n", dir_.c_str());
  }

  // kwsim-server on the default scenario at `voxel_mm`, serving DDS with the
  // servo held until StartServo() (--wait-for-start), lingering after the run.
  void StartServer(double voxel_mm) {
    auto j = nlohmann::json::parse(sim::DefaultScenarioJson());
    j["volume"]["phantom"]["voxel_size_mm"] = voxel_mm;
    const std::string scenario = (dir_ / "scenario.json").string();
    std::ofstream(scenario) << j.dump(2);
    server_ = std::make_unique<Subprocess>(std::vector<std::string>{BinPath("kwsim-server"), "--scenario", scenario,
                                                                    "--clock", "virtual", "--wait-for-start",
                                                                    "--linger", "120"});
    ASSERT_TRUE(server_->WaitForLine("serving DDS", 60s)) << server_->output();
  }

  // The Scene as the test's own mirror has it.
  client::SceneInfo WaitForScene() {
    participant_ = std::make_unique<dds::Participant>(dds::ParticipantOptions{domain_, "", "test"});
    mirror_ = std::make_unique<client::SessionMirror>(*participant_);
    const auto end = std::chrono::steady_clock::now() + 30s;
    while (std::chrono::steady_clock::now() < end && !mirror_->scene()) mirror_->Poll(100ms);
    EXPECT_TRUE(mirror_->scene().has_value());
    return mirror_->scene() ? *mirror_->scene() : client::SceneInfo{};
  }

  std::vector<std::string> DisplayArgs(const Shot& s) const {
    std::vector<std::string> a{BinPath("kwsim-display"), "--headless", "--wait-s", "30", "--duration", "120",
                               "--screenshot", (dir_ / s.name).string()};
    a.insert(a.end(), s.args.begin(), s.args.end());
    return a;
  }

  // Runs the shots, `parallel` at a time; returns the images (empty on failure).
  std::vector<cv::Mat> Take(const std::vector<Shot>& shots, size_t parallel = 3) {
    std::vector<cv::Mat> out(shots.size());
    for (size_t first = 0; first < shots.size(); first += parallel) {
      std::vector<std::unique_ptr<Subprocess>> running;
      const size_t last = std::min(shots.size(), first + parallel);
      for (size_t i = first; i < last; ++i) running.push_back(std::make_unique<Subprocess>(DisplayArgs(shots[i])));
      for (size_t i = first; i < last; ++i) {
        Subprocess& p = *running[i - first];
        const int rc = p.Wait(90s);
        EXPECT_EQ(rc, 0) << shots[i].name << ":\n" << p.output();
        out[i] = cv::imread((dir_ / shots[i].name).string(), cv::IMREAD_COLOR);
        EXPECT_FALSE(out[i].empty()) << shots[i].name;
      }
    }
    return out;
  }

  unsigned domain_ = 0;
  std::filesystem::path dir_;
  std::unique_ptr<Xvfb> xvfb_;
  std::unique_ptr<Subprocess> server_;
  std::unique_ptr<dds::Participant> participant_;
  std::unique_ptr<client::SessionMirror> mirror_;
};

}  // namespace kwsim::test
