// kwsim-display through the server's scripted drilling (the default
// scenario drills the planned hole through the 5th metacarpal): from a
// camera near the planned axis, the pixels that change between a shot of
// the intact bone and one after the run lie around the projection of the
// planned entry → target segment and cover at least the wire's cross
// section there; a display that watched the drilling (re-meshing the edited
// bricks as they came) and one that joined after it (meshing the final
// volume from scratch) write the same image; the watcher wrote one PNG per
// FsmTransition and its --stats-json figures; and the wire in the chuck is
// drawn where the last ToolState puts it (tip, axis, free length).
#include <filesystem>
#include <set>

#include "client/core/command_client.h"
#include "tests/client/display/display_e2e.h"

namespace kwsim {
namespace {

using namespace std::chrono_literals;
using test::At;
using test::Rgb8;

constexpr int kW = 320, kH = 240;

class DisplayDrilling : public test::DisplayE2E {};

TEST_F(DisplayDrilling, TheHoleAppearsOnThePlannedAxisAndALateJoinerSeesTheSameImage) {
  StartServer(0.5);
  ASSERT_FALSE(HasFatalFailure());
  const client::SceneInfo scene = WaitForScene();
  const Vec3 entry = scene.plan.entry_m, target = scene.plan.target_m, d = scene.plan.direction;
  const Vec3 z_H = scene.X_W_hand.q * Vec3::UnitZ();
  // 60 mm out along the planned axis, 15 mm to the dorsum: the opening and
  // the bore's wall in view.
  test::TestCamera cam;
  cam.eye = entry - 0.060 * d + 0.015 * z_H;
  cam.target = entry + 0.003 * d;
  cam.up = z_H;
  auto args = cam.Args();
  // Wires hidden too: one left in the hole would cover it.
  args.insert(args.end(), {"--width", std::to_string(kW), "--height", std::to_string(kH), "--hide",
                           "skin,risk,tool,wires,plan,overlay"});
  auto with = [&](std::vector<std::string> more) {
    auto a = args;
    a.insert(a.end(), more.begin(), more.end());
    return a;
  };
  const std::filesystem::path shots_dir = dir_ / "transitions";
  const std::string stats = (dir_ / "watch.json").string();

  // The intact bone, and a display that stays to watch the drilling.
  test::Subprocess watcher(DisplayArgs({"watch.png", with({"--screenshot-when", "finished", "--transition-shots",
                                                            shots_dir.string(), "--stats-json", stats})}));
  const auto before = Take({{"before.png", args}});
  ASSERT_FALSE(HasFailure());
  ASSERT_TRUE(watcher.WaitForLine("surfaces built", 60s)) << watcher.output();

  client::CommandClient cc(*participant_, "test-display");
  const auto started = cc.Send(client::CommandClient::StartSession("display-test"), 20s);
  ASSERT_TRUE(started.ok()) << started.error;
  ASSERT_TRUE(server_->WaitForLine("run done", 120s)) << server_->output();

  // A display that joins now, while the server lingers.
  const std::string late_stats = (dir_ / "late.json").string();
  const auto late = Take({{"late.png", with({"--screenshot-when", "finished", "--stats-json", late_stats})}});
  ASSERT_EQ(watcher.Wait(90s), 0) << watcher.output();
  const cv::Mat after = cv::imread((dir_ / "watch.png").string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(after.empty());
  ASSERT_FALSE(late[0].empty());
  ASSERT_EQ(after.cols, kW);
  ASSERT_EQ(after.rows, kH);

  // The watcher and the late joiner.
  int differ = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) differ += after.at<cv::Vec3b>(y, x) != late[0].at<cv::Vec3b>(y, x);

  // Before → after, against the planned segment.
  double wire_d = 0.0;
  for (const client::WireInfo& w : scene.wires)
    if (w.instance == 0 && w.status == kwsim_WIRE_MOUNTED) wire_d = w.diameter_m;
  ASSERT_GT(wire_d, 0.0);
  const double px_per_m = cam.FocalPx(kH) / cam.Depth(entry);
  const Eigen::Vector2d entry_px = cam.Pixel(entry, kW, kH), target_px = cam.Pixel(target, kW, kH);
  const double near_px = (0.5 * wire_d + 1.5e-3) * px_per_m + 2.0;  // the bore, a voxel's smoothing, a margin
  int changed = 0, changed_far = 0;
  double farthest = 0.0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      const Rgb8 a = At(before[0], x, y), b = At(after, x, y);
      if (std::abs(a.r - b.r) + std::abs(a.g - b.g) + std::abs(a.b - b.b) <= 12) continue;
      ++changed;
      const double dist = test::DistanceToSegment({x + 0.5, y + 0.5}, entry_px, target_px);
      farthest = std::max(farthest, dist);
      changed_far += dist > near_px;
    }
  const double bore_px = M_PI * std::pow(0.5 * wire_d * px_per_m, 2);
  std::printf("[display-drilling] %d pixels changed by the drilling (the wire's cross section at the entry is %.1f "
              "px), %d farther than %.1f px from the planned segment (farthest %.1f px; segment (%.1f, %.1f) -> "
              "(%.1f, %.1f)); watcher vs late joiner: %d of %d pixels differ\n",
              changed, bore_px, changed_far, near_px, farthest, entry_px.x(), entry_px.y(), target_px.x(),
              target_px.y(), differ, kW * kH);
  EXPECT_GE(changed, bore_px);
  EXPECT_EQ(changed_far, 0);
  EXPECT_LE(farthest, near_px);
  EXPECT_EQ(differ, 0);

  // One PNG per transition of the run, named by seq and number.
  const auto end = std::chrono::steady_clock::now() + 10s;
  while (std::chrono::steady_clock::now() < end && !(mirror_->status() && mirror_->status()->phase == kwsim_SERVO_FINISHED))
    mirror_->Poll(100ms);
  for (const auto until = std::chrono::steady_clock::now() + 500ms; std::chrono::steady_clock::now() < until;)
    mirror_->Poll(50ms);
  std::set<std::string> expected, written;
  for (const client::Transition& t : mirror_->transitions()) {
    char name[64];
    std::snprintf(name, sizeof name, "transition-%04llu-n%02d.png", static_cast<unsigned long long>(t.seq), t.number);
    expected.insert(name);
  }
  for (const auto& f : std::filesystem::directory_iterator(shots_dir)) written.insert(f.path().filename().string());
  std::printf("[display-drilling] %zu transitions, %zu transition shots\n", expected.size(), written.size());
  EXPECT_GE(expected.size(), 5u);
  EXPECT_EQ(written, expected);

  // The watcher re-meshed the edits as they came; the late joiner meshed once.
  std::ifstream f(stats), fl(late_stats);
  const nlohmann::json j = nlohmann::json::parse(f), jl = nlohmann::json::parse(fl);
  std::printf("[display-drilling] watcher: %d frames, frame p50 %.2f ms p95 %.2f ms; %d re-mesh batches (mean %.1f ms, "
              "max %.1f ms, up to %d bricks), %d chunks uploaded (the late joiner %d, in %d re-mesh batches), %d bone triangles; %s\n",
              j["frames"].get<int>(), j["frame_ms"]["p50"].get<double>(), j["frame_ms"]["p95"].get<double>(),
              j["remesh"]["batches"].get<int>(), j["remesh"]["mean_ms"].get<double>(), j["remesh"]["max_ms"].get<double>(),
              j["remesh"]["bricks_per_batch_max"].get<int>(), j["chunks_uploaded"].get<int>(), jl["chunks_uploaded"].get<int>(),
              jl["remesh"]["batches"].get<int>(),
              j["triangles"]["bone"].get<int>(), j["renderer"].get<std::string>().c_str());
  // Both saw the server throughout and hold the last Scene (a liveliness
  // lease that lapsed under load makes the mirror hold status and
  // transitions until a new Scene: a stale picture, not a display fault).
  std::printf("[display-drilling] server seen gone: watcher %d times, late joiner %d times; Scene revision: test %u, "
              "watcher %d, late joiner %d\n",
              j["server_gone_events"].get<int>(), jl["server_gone_events"].get<int>(), mirror_->scene()->revision,
              j["scene_revision"].get<int>(), jl["scene_revision"].get<int>());
  EXPECT_EQ(j["server_gone_events"].get<int>(), 0);
  EXPECT_EQ(jl["server_gone_events"].get<int>(), 0);
  EXPECT_EQ(j["scene_revision"].get<int>(), static_cast<int>(mirror_->scene()->revision));
  EXPECT_EQ(jl["scene_revision"].get<int>(), static_cast<int>(mirror_->scene()->revision));
  EXPECT_GE(j["remesh"]["batches"].get<int>(), 1);
  EXPECT_GE(j["remesh"]["bricks_per_batch_max"].get<int>(), 1);
  EXPECT_EQ(j["remesh"]["rebuilds"].get<int>(), 1);  // meshed once in full, then only the edits
  EXPECT_GT(j["triangles"]["bone"].get<int>(), 1000);
  EXPECT_GE(j["frames"].get<int>(), 3);
  EXPECT_GT(j["frame_ms"]["p50"].get<double>(), 0.0);
  EXPECT_GE(j["frame_ms"]["p95"].get<double>(), j["frame_ms"]["p50"].get<double>());

  // The wire in the chuck (the server lingers, repeating its last ToolState),
  // from above: shots with and without the tool differ along the wire from
  // the tip back to the chuck, and nowhere beyond the tip.
  for (const auto until = std::chrono::steady_clock::now() + 5s;
       std::chrono::steady_clock::now() < until && !mirror_->latest_tool();)
    mirror_->Poll(100ms);
  ASSERT_TRUE(mirror_->latest_tool().has_value());
  const kwsim_ToolState tool = *mirror_->latest_tool();
  const Vec3 tip(tool.wire_tip_m.x, tool.wire_tip_m.y, tool.wire_tip_m.z);
  const Vec3 axis(tool.wire_axis.x, tool.wire_axis.y, tool.wire_axis.z);
  const Vec3 chuck = tip - tool.wire_free_length_m * axis;
  ASSERT_GT(tool.wire_free_length_m, 0.02);
  test::TestCamera top;
  top.target = 0.5 * (tip + chuck);
  top.eye = top.target + 0.30 * z_H;
  top.up = scene.X_W_hand.q * Vec3::UnitY();
  auto top_args = top.Args();
  top_args.insert(top_args.end(), {"--width", std::to_string(kW), "--height", std::to_string(kH)});
  auto hiding = [&](const char* hide) {
    auto a = top_args;
    a.insert(a.end(), {"--hide", hide});
    return a;
  };
  const auto tool_shots = Take({{"tool.png", hiding("skin,risk,wires,plan,overlay")},
                                {"no_tool.png", hiding("skin,risk,tool,wires,plan,overlay")}});
  ASSERT_FALSE(HasFailure());
  auto changed_at = [&](int x, int y) {
    const Rgb8 a = At(tool_shots[0], x, y), b = At(tool_shots[1], x, y);
    return std::abs(a.r - b.r) + std::abs(a.g - b.g) + std::abs(a.b - b.b) > 12;
  };
  int samples = 0, samples_changed = 0;
  for (double t = 0.02; t <= 0.98; t += 0.02) {
    const Eigen::Vector2d q = top.Pixel(tip - t * tool.wire_free_length_m * axis, kW, kH);
    if (q.x() < 0 || q.y() < 0 || q.x() >= kW || q.y() >= kH) continue;
    ++samples;
    samples_changed += changed_at(static_cast<int>(q.x()), static_cast<int>(q.y()));
  }
  const Eigen::Vector2d tip_px = top.Pixel(tip, kW, kH), chuck_px = top.Pixel(chuck, kW, kH);
  const Eigen::Vector2d along = (tip_px - chuck_px).normalized();
  const double wire_px = 0.5 * wire_d * top.FocalPx(kH) / top.Depth(tip);
  int beyond_tip = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x)
      if ((Eigen::Vector2d(x + 0.5, y + 0.5) - tip_px).dot(along) > wire_px + 2.0) beyond_tip += changed_at(x, y);
  std::printf("[display-drilling] wire in the chuck (free length %.1f mm): %d of %d points along it drawn; %d pixels "
              "changed beyond its tip\n",
              tool.wire_free_length_m * 1e3, samples_changed, samples, beyond_tip);
  EXPECT_GE(samples, 20);
  EXPECT_GE(samples_changed, samples - 1);
  EXPECT_EQ(beyond_tip, 0);
  EXPECT_GT(j["remesh"]["mean_ms"].get<double>(), 0.0);
  EXPECT_GE(j["remesh"]["max_ms"].get<double>(), j["remesh"]["mean_ms"].get<double>());
  EXPECT_GT(j["chunks_uploaded"].get<int>(), jl["chunks_uploaded"].get<int>());  // the rebuilt chunks on top
  EXPECT_EQ(jl["remesh"]["batches"].get<int>(), 0);
  EXPECT_EQ(jl["triangles"], j["triangles"]);  // the same surfaces
  EXPECT_NE(j["renderer"].get<std::string>().find("llvmpipe"), std::string::npos);  // Mesa under Xvfb
}

}  // namespace
}  // namespace kwsim
