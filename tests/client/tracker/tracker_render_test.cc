// kwsim-tracker render (the dry run the demo uses): a video of the marker set
// with the hand at a given world pose, which kwsim-tracker track then finds
// there; and a pose behind the camera is refused. Real processes; the
// expected poses are the ones asked for, written out by hand.
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "tests/support/subprocess.h"

namespace kwsim {
namespace {

using namespace std::chrono_literals;
using test::Subprocess;

class TrackerRender : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / ("kwsim-tracker-render-" + std::to_string(getpid()));
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  static std::string Deploy(const char* name) { return std::string(KWSIM_SOURCE_DIR) + "/deploy/" + name; }
  std::filesystem::path dir_;
};

TEST_F(TrackerRender, TheTrackerFindsTheHandWhereTheVideoWasRenderedWithIt) {
  const std::string video = (dir_ / "hand.avi").string();
  // The hand 12 mm along x, 5 mm down and turned 10° about z.
  Subprocess render({test::BinPath("kwsim-tracker"), "render", "--camera-file", Deploy("demo-camera.yaml"), "--markers",
                     Deploy("demo-markers.json"), "--hand-mm", "12", "0", "-5", "--hand-rpy-deg", "0", "0", "10",
                     "--frames", "5", "-o", video});
  ASSERT_EQ(render.Wait(60s), 0) << render.output();
  Subprocess track({"/usr/bin/env", "KWSIM_DOMAIN=" + std::to_string(test::IsolatedDomain()), test::BinPath("kwsim-tracker"),
                    "track", "--camera-file", Deploy("demo-camera.yaml"), "--markers", Deploy("demo-markers.json"),
                    "--video", video, "--once", "--no-filter"});
  ASSERT_EQ(track.Wait(60s), 0) << track.output();
  const std::string out = track.output();
  const nlohmann::json j = nlohmann::json::parse(out.substr(out.find('{'), out.find('\n', out.find('{')) - out.find('{')));
  const double x = j["position_m"][0], y = j["position_m"][1], z = j["position_m"][2];
  // A yaw of 10°: w = cos 5°, z = sin 5° (or both negated: the same rotation).
  const double w = j["wxyz"][0], qz = j["wxyz"][3];
  const double sign = w < 0 ? -1.0 : 1.0;
  std::printf("[render] hand found at (%.2f, %.2f, %.2f) mm, w %.5f z %.5f (asked (12, 0, -5) mm, 10 deg about z)\n",
              x * 1e3, y * 1e3, z * 1e3, sign * w, sign * qz);
  EXPECT_NEAR(x, 0.012, 1e-3);
  EXPECT_NEAR(y, 0.0, 1e-3);
  EXPECT_NEAR(z, -0.005, 1e-3);
  EXPECT_NEAR(sign * w, 0.996195, 2e-4);  // cos 5°
  EXPECT_NEAR(sign * qz, 0.087156, 2e-3);  // sin 5°: about 0.2° of yaw
}

TEST_F(TrackerRender, AHandBehindTheCameraIsRefusedNamingIt) {
  // The error goes to stderr: through a shell to read it.
  Subprocess render({"/bin/sh", "-c",
                     test::BinPath("kwsim-tracker") + " render --camera-file " + Deploy("demo-camera.yaml") +
                         " --markers " + Deploy("demo-markers.json") + " --hand-mm 0 0 500 -o " +
                         (dir_ / "x.avi").string() + " 2>&1"});
  EXPECT_EQ(render.Wait(30s), 2);
  EXPECT_NE(render.output().find("behind the camera"), std::string::npos) << render.output();
  EXPECT_FALSE(std::filesystem::exists(dir_ / "x.avi"));
}

}  // namespace
}  // namespace kwsim
