// kwsim-xray --live against a real kwsim-server over loopback DDS: images
// before and after drilling show the hole and the wire where the scene puts
// them, a client that joins after the drilling renders the very same image,
// shots and the held pedal count exposure, and a released or silent pedal
// stops the beam.
//
// Expected pixel positions are computed here from the C-arm's definition
// (client/xray/carm.h: source on +d above the isocentre, u = columns along
// x_H, v = rows along -y_H, detector centre at (columns/2, rows/2)), not by
// the client's projector.
#include <gtest/gtest.h>
#include <signal.h>

#include <Eigen/Eigenvalues>
#include <opencv2/imgcodecs.hpp>

#include <chrono>
#include <cmath>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "client/core/command_client.h"
#include "client/core/session_mirror.h"
#include "common/dds/endpoint.h"
#include "common/dds/topics.h"
#include "tests/server/app/server_fixture.h"
#include "tests/support/subprocess.h"

namespace kwsim {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;
using test::Subprocess;

constexpr int kPx = 256;
constexpr double kSdd = 1.0, kSid = 0.75, kDetector = 0.2;  // the client's defaults, m

struct Image {
  kwsim_XrayImage meta{};
  cv::Mat pixels;  // CV_16UC1 line integrals (1e-4 nepers) or CV_8UC1
  double at(int i, int j) const { return pixels.at<uint16_t>(j, i) * 1e-4; }
};

// AP pixel of a world point, from the definition (hand frame X_WH).
Eigen::Vector2d ProjectAp(const Pose& X_WH, const Vec3& iso, const Vec3& p) {
  const Vec3 d = X_WH.q * Vec3::UnitZ(), u = X_WH.q * Vec3::UnitX(), v = X_WH.q * (-Vec3::UnitY());
  const Vec3 s = iso + kSid * d, c = iso - (kSdd - kSid) * d;
  const Vec3 w = p - s;
  const Vec3 q = s + (-kSdd / w.dot(d)) * w;  // on the detector plane
  const double pitch = kDetector / kPx;
  return {(q - c).dot(u) / pitch + 0.5 * kPx, (q - c).dot(v) / pitch + 0.5 * kPx};
}

double DistanceToSegment(const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  const Eigen::Vector2d ab = b - a;
  const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  return (a + t * ab - p).norm();
}

class LiveXrayE2E : public test::ServerFixture {
 protected:
  std::unique_ptr<Subprocess> Xray(const std::string& id, std::vector<std::string> extra = {}) {
    std::vector<std::string> args{test::BinPath("kwsim-xray"), "--live", "--source-id", id, "--threads", "2"};
    args.insert(args.end(), extra.begin(), extra.end());
    return std::make_unique<Subprocess>(args);
  }
  // Every image that arrives within `timeout` for which `want` holds, until `n` of them.
  template <typename Want>
  std::vector<Image> Collect(dds::Reader<kwsim_XrayImage>& r, size_t n, std::chrono::milliseconds timeout, Want want) {
    std::vector<Image> out;
    const auto end = Clock::now() + timeout;
    while (out.size() < n && Clock::now() < end)
      r.WaitTakeEach([&](const kwsim_XrayImage& m, const dds::SampleInfo&) {
        if (!want(m)) return;
        Image im;
        im.meta = m;
        im.meta.png = {};
        const cv::Mat buf(1, static_cast<int>(m.png._length), CV_8UC1, m.png._buffer);
        im.pixels = cv::imdecode(buf, cv::IMREAD_UNCHANGED);
        out.push_back(std::move(im));
      }, 100ms);
    return out;
  }
  static kwsim_XrayRequest ApRequest(uint64_t id) {
    kwsim_XrayRequest q{};
    std::snprintf(q.client_id, sizeof q.client_id, "test-dataset");
    q.request_id = id;
    q.view = kwsim_XRAY_AP;
    q.geometry = {kSdd, kSid, kDetector, kDetector, kPx, kPx, false, {0, 0, 0}};
    q.line_integrals = true;
    return q;
  }
};

TEST_F(LiveXrayE2E, TheHoleAndTheWireShowWhereTheSceneHasThemAndALateJoinerRendersTheSameImage) {
  auto a = Xray("xray-a");
  ASSERT_TRUE(a->WaitForLine("live as", 20s)) << a->output();
  // The servo waits 10 s: the first image is of the pristine hand (room for
  // a sanitizer build on a loaded 2-core machine to mirror the volume first).
  auto server = std::make_unique<Subprocess>(std::vector<std::string>{
      test::BinPath("kwsim-server"), "--scenario", scenario_, "--clock", "virtual", "--start-after", "10", "--linger", "60"});
  ASSERT_TRUE(server->WaitForLine("serving DDS; the servo starts", 30s)) << server->output();
  dds::Participant p({domain_, "", "test"});
  client::SessionMirror mirror(p);
  dds::Writer<kwsim_XrayRequest> req_w(p);
  dds::Reader<kwsim_XrayImage> img_r(p);
  ASSERT_TRUE(req_w.WaitForReaders(1, 20s));
  auto mine = [](uint64_t id, const char* source) {
    return [id, source](const kwsim_XrayImage& m) {
      return std::string(m.requester_id) == "test-dataset" && m.request_id == id && std::string(m.source_id) == source;
    };
  };
  // Bad requests are dropped, each named; the next good one is answered.
  kwsim_XrayRequest bad = ApRequest(101);
  bad.carm_angles_rad[0] = std::nan("");
  bad.view = kwsim_XRAY_CUSTOM;
  req_w.Write(bad);
  bad = ApRequest(102);
  bad.geometry.rows = 100;  // 2 mm x 0.78 mm pixels
  req_w.Write(bad);
  req_w.Write(ApRequest(1));
  const auto before = Collect(img_r, 1, 10s, mine(1, "xray-a"));
  ASSERT_EQ(before.size(), 1u) << a->output();
  EXPECT_EQ(before[0].meta.volume_edit_seq, 0u);  // pristine: no edit yet
  EXPECT_EQ(before[0].meta.wires, 0u);            // no ToolState yet: the servo has not started
  EXPECT_EQ(before[0].meta.mode, kwsim_XRAY_MODE_REQUEST);
  EXPECT_EQ(before[0].meta.bits, 16u);
  ASSERT_EQ(before[0].pixels.type(), CV_16UC1);
  ASSERT_EQ(before[0].pixels.cols, kPx);

  ASSERT_TRUE(server->WaitForLine("run done", 120s)) << server->output();
  // A client that joins now, after the drilling.
  auto b = Xray("xray-b");
  ASSERT_TRUE(b->WaitForLine("server up", 20s)) << b->output();
  // The test's mirror: the final scene, volume hash and (repeated while the
  // server lingers) the last ToolState.
  const auto end = Clock::now() + 20s;
  while (Clock::now() < end && !(mirror.volume_complete() && mirror.latest_tool() && mirror.status() &&
                                 mirror.last_hash_check().done && mirror.last_hash_check().matched))
    mirror.Poll(100ms);
  ASSERT_TRUE(mirror.latest_tool().has_value());
  ASSERT_TRUE(mirror.status().has_value());
  // b hears the repeated ToolState too; the status catches up with the last edit.
  for (const auto until = Clock::now() + 1500ms; Clock::now() < until;) mirror.Poll(50ms);
  ASSERT_EQ(mirror.status()->edit_seq, mirror.newest_edit_seq());
  ASSERT_TRUE(req_w.WaitForReaders(2, 20s));
  req_w.Write(ApRequest(2));
  // Both answers in one collection: either may come first (Collect drops
  // what it does not want).
  const auto after = Collect(img_r, 2, 40s, [](const kwsim_XrayImage& m) {
    return std::string(m.requester_id) == "test-dataset" && m.request_id == 2;
  });
  std::vector<Image> after_a, after_b;
  for (const Image& im : after) (std::string(im.meta.source_id) == "xray-a" ? after_a : after_b).push_back(im);
  ASSERT_EQ(after_a.size(), 1u) << a->output();
  ASSERT_EQ(after_b.size(), 1u) << b->output();
  const uint64_t server_hash = mirror.status()->volume_hash;
  EXPECT_EQ(mirror.volume_hash(), server_hash);
  EXPECT_EQ(after_a[0].meta.volume_edit_seq, mirror.newest_edit_seq());
  EXPECT_EQ(after_a[0].meta.volume_hash, server_hash);
  EXPECT_EQ(after_b[0].meta.volume_hash, server_hash);
  EXPECT_EQ(after_a[0].meta.session_id, mirror.scene()->session_id);
  EXPECT_EQ(after_a[0].meta.wires, 1u);  // the wire in the chuck
  EXPECT_EQ(after_b[0].meta.wires, 1u);

  // The late joiner's image is the same image.
  const cv::Mat diff_ab = after_a[0].pixels != after_b[0].pixels;
  std::printf("[xray-live] late joiner: %d of %d pixels differ\n", cv::countNonZero(diff_ab), kPx * kPx);
  EXPECT_EQ(cv::countNonZero(diff_ab), 0);

  // Where the scene puts the hole (the plan's entry → target) and the wire
  // in the chuck (ToolState: tip, axis, free length).
  const client::SceneInfo& scene = *mirror.scene();
  const Vec3 iso = scene.plan.target_m;
  const auto entry_px = ProjectAp(scene.X_W_hand, iso, scene.plan.entry_m);
  const auto target_px = ProjectAp(scene.X_W_hand, iso, scene.plan.target_m);
  const kwsim_ToolState& t = *mirror.latest_tool();
  const Vec3 tip(t.wire_tip_m.x, t.wire_tip_m.y, t.wire_tip_m.z), axis(t.wire_axis.x, t.wire_axis.y, t.wire_axis.z);
  const auto tip_px = ProjectAp(scene.X_W_hand, iso, tip);
  const auto rear_px = ProjectAp(scene.X_W_hand, iso, tip - t.wire_free_length_m * axis);
  double deepest = 0.0, hole_far = 0.0, wire_far = 0.0;
  Eigen::Vector2d deepest_px(0, 0);
  int wire_pixels = 0;
  Eigen::Vector2d wire_mean(0, 0);
  Eigen::Matrix2d wire_cov = Eigen::Matrix2d::Zero();
  std::vector<Eigen::Vector2d> wire_pts;
  for (int j = 0; j < kPx; ++j)
    for (int i = 0; i < kPx; ++i) {
      const Eigen::Vector2d c(i + 0.5, j + 0.5);
      const double change = after_a[0].at(i, j) - before[0].at(i, j);
      if (change < deepest) {
        deepest = change;
        deepest_px = c;
      }
      const double to_hole = DistanceToSegment(c, entry_px, target_px), to_wire = DistanceToSegment(c, tip_px, rear_px);
      if (change > 0.5) {  // steel: 0.95 /mm against bone's 0.06 /mm
        ++wire_pixels;
        wire_pts.push_back(c);
        wire_far = std::max(wire_far, to_wire);
      }
      if (to_hole > 8.0 && to_wire > 8.0) hole_far = std::max(hole_far, std::abs(change));
    }
  for (const auto& q : wire_pts) wire_mean += q / wire_pts.size();
  for (const auto& q : wire_pts) wire_cov += (q - wire_mean) * (q - wire_mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(wire_cov);
  const Eigen::Vector2d wire_dir = es.eigenvectors().col(1), expected_dir = (tip_px - rear_px).normalized();
  const double wire_angle_deg = std::acos(std::min(1.0, std::abs(wire_dir.dot(expected_dir)))) * 180.0 / M_PI;
  const double deepest_to_hole = DistanceToSegment(deepest_px, entry_px, target_px);
  std::printf("[xray-live] hole: deepest change %.3f nepers at (%.1f, %.1f), %.2f px from the planned path; "
              "elsewhere at most %.4f; wire: %d pixels, all within %.2f px of the ToolState's wire, axis off by %.2f deg\n",
              deepest, deepest_px.x(), deepest_px.y(), deepest_to_hole, hole_far, wire_pixels, wire_far, wire_angle_deg);
  EXPECT_LT(deepest, -0.05);             // bone drilled away: less attenuation
  EXPECT_LT(deepest_to_hole, 4.0);       // on the planned path (the wire may deviate within the plan's tolerance)
  EXPECT_LT(hole_far, 1e-3);             // nothing else changed
  EXPECT_GT(wire_pixels, 20);
  EXPECT_LT(wire_far, 2.0);
  EXPECT_LT(wire_angle_deg, 2.0);

  server->Kill(SIGTERM);
  EXPECT_EQ(server->Wait(30s), 0);
  a->Kill(SIGTERM);
  b->Kill(SIGTERM);
  EXPECT_EQ(a->Wait(10s), 0);
  EXPECT_EQ(b->Wait(10s), 0);
  // a answered requests 1 and 2 and dropped the two bad ones (b joined after them).
  EXPECT_NE(a->output().find("2 requests, 2 rejected"), std::string::npos) << a->output();
  EXPECT_NE(b->output().find("1 requests, 0 rejected"), std::string::npos) << b->output();
}

TEST_F(LiveXrayE2E, ShotsAndTheHeldPedalCountExposureAndAReleasedOrSilentPedalStopsTheBeam) {
  auto server = Server({"--clock", "realtime", "--duration", "40"});
  auto x = Xray("xray-a", {"--size", "256", "--fluoro-rate", "15"});
  ASSERT_TRUE(x->WaitForLine("server up", 20s)) << x->output();
  dds::Participant p({domain_, "", "test"});
  client::CommandClient cc(p, "test-gui");
  dds::Reader<kwsim_XrayImage> img_r(p);
  ASSERT_TRUE(cc.WaitForServer(20s));
  ASSERT_TRUE(dds::PollUntil([&] { return cc.MatchedCommandReaders() >= 2 && img_r.MatchedWriters() >= 1; }, 20s));

  const auto shot = cc.Send(client::CommandClient::XrayShot(kwsim_XRAY_LATERAL), 10s);
  ASSERT_TRUE(shot.ok()) << shot.error;
  const auto shots = Collect(img_r, 1, 20s, [&](const kwsim_XrayImage& m) {
    return m.mode == kwsim_XRAY_MODE_SHOT && m.request_id == shot.reply->command_id && std::string(m.requester_id) == "test-gui";
  });
  ASSERT_EQ(shots.size(), 1u) << x->output();
  EXPECT_EQ(shots[0].meta.shots_total, 1u);
  EXPECT_NEAR(shots[0].meta.exposure_time_s, 0.05, 1e-12);  // one 50 ms shot
  EXPECT_EQ(shots[0].meta.bits, 8u);
  EXPECT_NEAR(shots[0].meta.carm.primary_angle_rad, M_PI / 2, 1e-12);  // lateral = LAO90
  ASSERT_EQ(shots[0].pixels.type(), CV_8UC1);

  // The pedal held 3 s (pressed every 0.5 s), then released.
  auto fluoro = [](const kwsim_XrayImage& m) { return m.mode == kwsim_XRAY_MODE_FLUORO; };
  const auto t_press = Clock::now();
  std::vector<Image> frames;
  while (Clock::now() - t_press < 3s) {
    ASSERT_TRUE(cc.Send(client::CommandClient::FluoroPedal(true), 5s).ok());
    auto got = Collect(img_r, 1000, 500ms, fluoro);
    frames.insert(frames.end(), std::make_move_iterator(got.begin()), std::make_move_iterator(got.end()));
  }
  ASSERT_TRUE(cc.Send(client::CommandClient::FluoroPedal(false), 5s).ok());
  const double held_s = std::chrono::duration<double>(Clock::now() - t_press).count();
  auto tail = Collect(img_r, 1000, 300ms, fluoro);  // frames in flight at the release
  frames.insert(frames.end(), std::make_move_iterator(tail.begin()), std::make_move_iterator(tail.end()));
  const auto after_release = Collect(img_r, 1000, 1500ms, fluoro);
  ASSERT_FALSE(frames.empty()) << x->output();
  const auto& last = frames.back().meta;
  const double rate = static_cast<double>(frames.size()) / held_s;
  std::printf("[xray-live] pedal held %.2f s: %zu frames (%.1f /s), counters: frames %u, fluoroscopy %.2f s, "
              "exposure %.3f s; after the release: %zu frames\n",
              held_s, frames.size(), rate, last.fluoro_frames_total, last.fluoro_time_s, last.exposure_time_s,
              after_release.size());
  EXPECT_GE(rate, 10.0);  // 15 /s asked; the bench measures it against the target
  EXPECT_LE(rate, 16.0);
  EXPECT_EQ(last.fluoro_frames_total, frames.size());  // every frame reached us and was counted
  EXPECT_EQ(last.shots_total, 1u);
  EXPECT_NEAR(last.exposure_time_s, 0.05 + 0.01 * last.fluoro_frames_total, 1e-9);  // 50 ms shot + 10 ms pulses
  EXPECT_NEAR(last.fluoro_time_s, held_s, 0.3);
  EXPECT_TRUE(after_release.empty());
  for (size_t k = 1; k < frames.size(); ++k) EXPECT_EQ(frames[k].meta.image_seq, frames[k - 1].meta.image_seq + 1);

  // Pressed once and never again (a GUI that died): the beam stops by itself.
  ASSERT_TRUE(cc.Send(client::CommandClient::FluoroPedal(true), 5s).ok());
  const auto t_silent = Clock::now();
  const auto silent = Collect(img_r, 1000, 2500ms, fluoro);
  ASSERT_FALSE(silent.empty());
  double last_frame_s = 0.0;
  for (const auto& f : silent) last_frame_s = f.meta.fluoro_time_s - last.fluoro_time_s;
  std::printf("[xray-live] a pedal pressed once: %zu frames, fluoroscopy time counted %.2f s\n", silent.size(), last_frame_s);
  EXPECT_LE(silent.size(), 20u);  // 1 s hold timeout at 15 /s, plus the frame in flight
  EXPECT_LE(last_frame_s, 1.1);
  (void)t_silent;

  server->Kill(SIGTERM);
  EXPECT_EQ(server->Wait(30s), 0);
  x->Kill(SIGTERM);
  EXPECT_EQ(x->Wait(10s), 0);
}

}  // namespace
}  // namespace kwsim
