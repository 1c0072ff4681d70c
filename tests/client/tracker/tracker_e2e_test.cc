// kwsim-tracker as a process on real Cyclone DDS (loopback), fed a video
// file this test writes (cv::VideoWriter, MJPG .avi) of the rendered phantom
// moving along a known path: the HandPose stream a subscriber here receives
// has no gaps, follows the path, is smooth (step and jerk bounds), and says
// tracked=false with the last pose once the markers leave the picture; and a
// real kwsim-server's hand (Scene.hand_pose, and the volume with it) follows
// the video's phantom. Expected poses: the ones rendered into the video.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "client/core/command_client.h"
#include "client/tracker/synthetic.h"
#include "client/tracker/tracker.h"
#include "common/dds/endpoint.h"
#include "common/dds/participant.h"
#include "common/dds/topics.h"
#include "tests/client/tracker/phantom_scene.h"
#include "tests/server/app/server_fixture.h"
#include "tests/support/subprocess.h"

namespace kwsim {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;
using test::Subprocess;
using tracker::AngleBetween;

constexpr double kFps = 30.0;

Pose FromIdl(const kwsim_Pose& p) {
  return {Vec3(p.position_m.x, p.position_m.y, p.position_m.z),
          Quat(p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z)};
}

// The hand in world for the phantom at X_CM, from the frames the test's
// markers.json states (by hand, not the tracker's parser).
Pose WorldHand(const Pose& X_CM) { return test::TruthX_WC() * X_CM * test::TruthX_MH(); }

class TrackerE2E : public test::ServerFixture {
 protected:
  void SetUp() override {
    ServerFixture::SetUp();
    set_ = tracker::ParseMarkerSet(test::MarkersJson(), "markers.json");
    test::WriteText(dir_ / "markers.json", test::MarkersJson());
    test::WriteCameraYaml(test::TestCamera(), (dir_ / "camera.yaml").string());
  }

  // Writes the video: one frame per pose; an empty optional is a frame
  // without the phantom (markers lost).
  std::string WriteVideo(const std::string& name, const std::vector<std::optional<Pose>>& path) {
    const std::string file = (dir_ / name).string();
    cv::VideoWriter w(file, cv::CAP_OPENCV_MJPEG, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), kFps, cv::Size(640, 480));
    EXPECT_TRUE(w.isOpened());
    w.set(cv::VIDEOWRITER_PROP_QUALITY, 95);
    const tracker::CameraModel cam = test::TestCamera();
    tracker::RenderOptions ro;
    ro.supersample = 3;
    const tracker::MarkerSet empty{set_.name, set_.dictionary, {}, {}, {}, -1.0};
    for (size_t i = 0; i < path.size(); ++i) {
      ro.seed = 1000 + i;
      const cv::Mat grey =
          path[i] ? tracker::RenderMarkerSet(set_, cam, *path[i], ro) : tracker::RenderMarkerSet(empty, cam, Pose{}, ro);
      cv::Mat bgr;  // OpenCV's own MJPEG encoder takes colour frames
      cv::cvtColor(grey, bgr, cv::COLOR_GRAY2BGR);
      w.write(bgr);
    }
    w.release();
    return file;
  }

  std::vector<std::string> Tracker(const std::string& video, std::vector<std::string> extra) {
    std::vector<std::string> a = {test::BinPath("kwsim-tracker"), "track", "--camera-file", (dir_ / "camera.yaml").string(),
                                  "--markers", (dir_ / "markers.json").string(), "--video", video};
    a.insert(a.end(), extra.begin(), extra.end());
    return a;
  }

  tracker::MarkerSet set_;
};

// A smooth path at about 30 cm: up to ~75 mm/s and ~40°/s.
Pose PathAt(double t) {
  const double w = 2 * M_PI;
  return test::PhantomInCamera(0.03 * std::sin(w * 0.4 * t), 0.012 * std::sin(w * 0.3 * t), 0.30 + 0.015 * std::sin(w * 0.25 * t),
                               15 * std::sin(w * 0.35 * t), 10 * std::sin(w * 0.2 * t), 20 * t);
}

TEST_F(TrackerE2E, AVideoOfTheMovingPhantomGivesASmoothGaplessHandPoseStream) {
  constexpr int kTracked = 75, kLost = 10;
  std::vector<std::optional<Pose>> path;
  for (int i = 0; i < kTracked; ++i) path.push_back(PathAt(i / kFps));
  for (int i = 0; i < kLost; ++i) path.push_back(std::nullopt);
  const std::string video = WriteVideo("moving.avi", path);

  dds::Participant p({domain_, "", "tracker-test-subscriber", ""});
  // The topic's QoS (best effort), with a deeper reader history so that a
  // busy CI core that takes late loses nothing here: gaps are the tracker's.
  dds::QosOverrides deep;
  deep.history_depth = 256;
  dds::Reader<kwsim_HandPose> reader(p, dds::TopicTraits<kwsim_HandPose>::kProfile, dds::TopicTraits<kwsim_HandPose>::kName,
                                     deep);
  Subprocess tracker(Tracker(video, {"--wait-readers", "1", "--realtime"}));
  std::vector<kwsim_HandPose> got;
  const auto end = Clock::now() + 30s;
  while (Clock::now() < end && got.size() < path.size())
    reader.WaitTakeEach([&](const kwsim_HandPose& h, const dds::SampleInfo&) { got.push_back(h); }, 50ms);
  const int rc = tracker.Wait(10s);
  reader.TakeEach([&](const kwsim_HandPose& h, const dds::SampleInfo&) { got.push_back(h); });
  EXPECT_EQ(rc, 0) << tracker.output();
  ASSERT_EQ(got.size(), path.size()) << tracker.output();

  double worst_mm = 0, worst_deg = 0, max_step_mm = 0, max_true_step_mm = 0, max_jerk_mm = 0, max_residual_mm = 0;
  double max_dt_err_ms = 0;
  for (size_t i = 0; i < got.size(); ++i) {
    const auto& h = got[i];
    EXPECT_EQ(h.seq, i + 1) << "a gap or reordering at sample " << i;
    EXPECT_STREQ(h.marker_set, "phantom");
    if (i > 0) {
      const double dt_ms = static_cast<double>(h.stamp_ns - got[i - 1].stamp_ns) * 1e-6;
      max_dt_err_ms = std::max(max_dt_err_ms, std::abs(dt_ms - 1e3 / kFps));
    }
    const Pose X = FromIdl(h.pose);
    if (i < static_cast<size_t>(kTracked)) {
      EXPECT_TRUE(h.tracked) << "frame " << i;
      const Pose truth = WorldHand(*path[i]);
      worst_mm = std::max(worst_mm, (X.p_m - truth.p_m).norm() * 1e3);
      worst_deg = std::max(worst_deg, AngleBetween(X.q, truth.q) / test::kDegT);
      max_residual_mm = std::max(max_residual_mm, h.residual_m * 1e3);
      EXPECT_GT(h.residual_m, 0.0);
      if (i > 0) {
        max_step_mm = std::max(max_step_mm, (X.p_m - FromIdl(got[i - 1].pose).p_m).norm() * 1e3);
        max_true_step_mm = std::max(max_true_step_mm, (truth.p_m - WorldHand(*path[i - 1]).p_m).norm() * 1e3);
      }
      if (i >= 3) {
        const Vec3 j = X.p_m - 3 * FromIdl(got[i - 1].pose).p_m + 3 * FromIdl(got[i - 2].pose).p_m -
                       FromIdl(got[i - 3].pose).p_m;
        max_jerk_mm = std::max(max_jerk_mm, j.norm() * 1e3);
      }
    } else {
      // Lost: tracked false, the last tracked pose kept.
      EXPECT_FALSE(h.tracked) << "frame " << i;
      const Pose last = FromIdl(got[kTracked - 1].pose);
      EXPECT_EQ(X.p_m, last.p_m);
      EXPECT_EQ(h.residual_m, 0.0);
    }
  }
  std::printf("[tracker] video %d+%d frames at 30 fps over DDS: %zu samples, worst %.2f mm %.2f deg off the path, "
              "max step %.2f mm (path %.2f), max jerk (3rd difference) %.3f mm, residual <= %.3f mm, stamp spacing "
              "within %.3f ms of 33.333\n",
              kTracked, kLost, got.size(), worst_mm, worst_deg, max_step_mm, max_true_step_mm, max_jerk_mm,
              max_residual_mm, max_dt_err_ms);
  // The filter lags by about v·τ (75 mm/s × 30 ms ≈ 2.3 mm at the fastest).
  EXPECT_LT(worst_mm, 4.0);
  EXPECT_LT(worst_deg, 2.0);
  EXPECT_LT(max_step_mm, max_true_step_mm + 1.0);
  EXPECT_LT(max_jerk_mm, 0.5);  // unfiltered: 0.64
  EXPECT_LT(max_residual_mm, 0.5);
  EXPECT_LT(max_dt_err_ms, 0.01);  // the video's own time line
  EXPECT_NE(tracker.output().find("75 tracked, 10 lost"), std::string::npos) << tracker.output();
}

// The server (remote device, real-time clock) takes the tracker's HandPose:
// its Scene's hand pose goes where the video's phantom goes, and the volume
// keeps its place in the hand.
TEST_F(TrackerE2E, TheServersHandFollowsThePhantomInTheVideo) {
  const Pose A = test::PhantomInCamera(0, 0, 0.30, 0, 0, 0);
  const Pose B = test::PhantomInCamera(0.04, 0.02, 0.29, 10, -12, 30);
  std::vector<std::optional<Pose>> path;
  auto lerp = [&](double s) {
    const double e = s * s * (3 - 2 * s);  // smoothstep
    return Pose{A.p_m + e * (B.p_m - A.p_m), A.q.slerp(e, B.q).normalized()};
  };
  for (int i = 0; i < 36; ++i) path.push_back(A);
  for (int i = 0; i < 30; ++i) path.push_back(lerp((i + 1) / 30.0));
  for (int i = 0; i < 45; ++i) path.push_back(B);
  const std::string video = WriteVideo("step.avi", path);
  const Pose W_A = WorldHand(A), W_B = WorldHand(B);
  ASSERT_GT((W_A.p_m - W_B.p_m).norm(), 0.04);

  auto server = Server({"--device", "remote", "--clock", "realtime"});
  dds::Participant p({domain_, "", "tracker-e2e", ""});
  client::CommandClient commands(p, "tracker-e2e");
  dds::Reader<kwsim_Scene> scenes(p);
  ASSERT_TRUE(commands.WaitForServer(20s));
  struct Seen {
    double t_s;
    Pose hand, volume;
  };
  std::vector<Seen> seen;
  double thrust_scale = 0;
  const auto t0 = Clock::now();
  auto take = [&] {
    scenes.TakeEach([&](const kwsim_Scene& s, const dds::SampleInfo&) {
      thrust_scale = s.thrust_scale;
      seen.push_back({std::chrono::duration<double>(Clock::now() - t0).count(), FromIdl(s.hand_pose),
                      FromIdl(s.volume.volume_pose)});
    });
  };
  // A parameter set to its own value makes the server publish its Scene anew.
  auto poke = [&] {
    const auto r = commands.Send(client::CommandClient::SetParameter("thrust_scale", thrust_scale), 5s);
    EXPECT_TRUE(r.ok()) << r.error << (r.reply ? r.reply->reason : "");
    std::this_thread::sleep_for(20ms);
    take();
  };
  const auto until = Clock::now() + 10s;
  while (seen.empty() && Clock::now() < until) {
    scenes.Wait(50ms);
    take();
  }
  ASSERT_FALSE(seen.empty()) << "no Scene from the server";
  poke();
  const Pose X_WH0 = seen.back().hand;
  const Pose X_HV = X_WH0.Inverse() * seen.back().volume;
  EXPECT_GT((X_WH0.p_m - W_A.p_m).norm(), 0.05) << "the scenario's hand starts where the video's is";

  Subprocess tracker(Tracker(video, {"--wait-readers", "1", "--realtime"}));
  ASSERT_TRUE(tracker.WaitForLine("publishing HandPose", 15s)) << tracker.output();
  const auto started = Clock::now();
  double best_a_mm = 1e9, best_a_deg = 1e9;
  while (Clock::now() - started < 1s) {  // the hold at A lasts 1.2 s
    poke();
    const Pose& h = seen.back().hand;
    if ((h.p_m - W_A.p_m).norm() * 1e3 < best_a_mm) best_a_mm = (h.p_m - W_A.p_m).norm() * 1e3, best_a_deg = AngleBetween(h.q, W_A.q) / test::kDegT;
    std::this_thread::sleep_for(100ms);
  }
  EXPECT_EQ(tracker.Wait(15s), 0) << tracker.output();
  poke();
  const Pose end_hand = seen.back().hand;
  const double b_mm = (end_hand.p_m - W_B.p_m).norm() * 1e3, b_deg = AngleBetween(end_hand.q, W_B.q) / test::kDegT;
  double worst_volume_m = 0;
  for (const Seen& s : seen) {
    const Pose want = s.hand * X_HV;
    worst_volume_m = std::max(worst_volume_m, (s.volume.p_m - want.p_m).norm());
  }
  std::printf("[tracker] server hand: starts %.1f mm from the video's A; during A %.2f mm %.2f deg off; after the move "
              "%.2f mm %.2f deg off B (A->B %.1f mm); %zu Scenes, volume off the hand by <= %.2g m\n",
              (X_WH0.p_m - W_A.p_m).norm() * 1e3, best_a_mm, best_a_deg, b_mm, b_deg, (W_A.p_m - W_B.p_m).norm() * 1e3,
              seen.size(), worst_volume_m);
  EXPECT_LT(best_a_mm, 1.5);
  EXPECT_LT(best_a_deg, 1.0);
  EXPECT_LT(b_mm, 1.5);
  EXPECT_LT(b_deg, 1.0);
  EXPECT_LT(worst_volume_m, 1e-9);
  server->Kill(SIGTERM);
  EXPECT_EQ(server->Wait(20s), 0) << server->output();
}

}  // namespace
}  // namespace kwsim
