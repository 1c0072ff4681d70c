// kwsim-desk-device --headless --script against the real kwsim-server
// --device remote --clock realtime --scenario default on an isolated DDS
// domain, under Xvfb.
// The script is written here from the scenario's plan geometry and the
// device's speeds: home above the planned entry, advance until the tip
// touches the bone (#1), push on with the drill running until the tip is
// immersed past the cutting tip (#2), release the drill (#3). The test
// checks the FsmTransition log (#1, #2, #3 in that order), the DeviceInput
// rate the server saw (DeviceWrench.input_seq over the server's clock,
// within 5 % of 1 kHz), that the server never called the device stale
// (ServerStatus.device_faults, ToolState.device_health) unless the machine
// itself stalled a thread of the publisher's or the server's receiver's
// class past 3 ms meanwhile (measured beside them), that the device's own
// stream never gapped past 5 ms unless a sleeper of its class stalled, that
// the wrench rendered never exceeded the device's peak, and that the
// screenshot's force arrows point where the definition of the two views
// puts them, as long as it makes them.
#include <gtest/gtest.h>
#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <time.h>
#include <unistd.h>

#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <chrono>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <atomic>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "common/dds/endpoint.h"
#include "server/physics/feed_model.h"
#include "server/sim/scenario.h"
#include "tests/server/app/server_fixture.h"
#include "tests/support/subprocess.h"
#include "tests/support/xvfb.h"

namespace kwsim {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;
using test::Subprocess;

Vec3 FromIdl(const kwsim_Vec3& v) { return {v.x, v.y, v.z}; }

const char* StateName(int s) {
  static const char* kNames[] = {"Free", "Point locked", "Axis locked", "Fully locked", "Shift wire", "Align wire"};
  return s >= 0 && s < 6 ? kNames[s] : "?";
}

// The device's speeds for this test (passed on its command line).
constexpr double kAdvanceMps = 0.002;  // the procedure test's approach speed: 2 µm per servo tick
constexpr double kHomeMm = 5.0, kParkMm = 30.0;
constexpr double kDrillRpm = 1500.0;   // the default scenario's drilling speed
constexpr double kSpinupS = 0.5;
constexpr int kWidth = 960, kHeight = 560;

int64_t MonoNs() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

// The machine's own stalls, seen the way the two threads a stale sample
// depends on see them: 1 ms sleepers scheduled as the desk publisher
// (SCHED_FIFO 70, or nice 0 where refused) and as the server's DDS receive
// thread (nice 5, kServerBackgroundNice), one of each pinned to every CPU
// (the host stalls one vCPU at a time, and those threads may run on any).
// A stall of one of them longer than 3 ms can starve the server's 5 ms
// watchdog whatever the device does; on a quiet machine none has one, and
// then no fault is allowed.
class Sleepers {
 public:
  Sleepers(bool fifo, int nice) {
    cpu_set_t allowed;
    CPU_ZERO(&allowed);
    sched_getaffinity(0, sizeof allowed, &allowed);
    for (int cpu = 0; cpu < CPU_SETSIZE; ++cpu)
      if (CPU_ISSET(cpu, &allowed)) cpus_.push_back(std::make_unique<Cpu>());
    int i = 0;
    for (int cpu = 0; cpu < CPU_SETSIZE; ++cpu) {
      if (!CPU_ISSET(cpu, &allowed)) continue;
      Cpu* c = cpus_[static_cast<size_t>(i++)].get();
      c->wakes.reserve(200000);
      c->thread = std::thread([this, c, cpu, fifo, nice] { Run(c, cpu, fifo, nice); });
    }
  }
  ~Sleepers() { Stop(); }
  void Stop() {
    stop_ = true;
    for (auto& c : cpus_)
      if (c->thread.joinable()) c->thread.join();
  }
  // After Stop: wake-ups later than `late_ns` with their deadline in [begin, end], all CPUs.
  int Stalls(int64_t begin_ns, int64_t end_ns, int64_t late_ns) const {
    int n = 0;
    for (const auto& c : cpus_)
      for (const auto& [d, l] : c->wakes) n += d >= begin_ns && d <= end_ns && l > late_ns;
    return n;
  }
  double MaxMs(int64_t begin_ns, int64_t end_ns) const {
    int64_t m = 0;
    for (const auto& c : cpus_)
      for (const auto& [d, l] : c->wakes)
        if (d >= begin_ns && d <= end_ns) m = std::max(m, l);
    return static_cast<double>(m) * 1e-6;
  }
  bool fifo() const { return !cpus_.empty() && cpus_[0]->fifo; }
  size_t cpus() const { return cpus_.size(); }

 private:
  struct Cpu {
    std::vector<std::pair<int64_t, int64_t>> wakes;  // deadline, lateness; reserved up front
    bool fifo = false;
    std::thread thread;
  };
  void Run(Cpu* c, int cpu, bool fifo, int nice) {
    cpu_set_t one;
    CPU_ZERO(&one);
    CPU_SET(cpu, &one);
    pthread_setaffinity_np(pthread_self(), sizeof one, &one);
    if (fifo) {
      sched_param sp{};
      sp.sched_priority = 70;
      c->fifo = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
    }
    if (!c->fifo) setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)), nice);
    int64_t deadline = MonoNs();
    while (!stop_ && c->wakes.size() < c->wakes.capacity()) {
      deadline += 1000000;
      const timespec ts{static_cast<time_t>(deadline / 1000000000), static_cast<long>(deadline % 1000000000)};
      while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
      }
      const int64_t now = MonoNs();
      c->wakes.push_back({deadline, now - deadline});
      if (now - deadline > 1000000) deadline = now;
    }
  }
  std::vector<std::unique_ptr<Cpu>> cpus_;
  std::atomic<bool> stop_{false};
};

class DeskDeviceE2E : public test::ServerFixture {};

// Pixels of the force arrow's colour (ui.cc: 255, 60, 60) inside a view.
struct ArrowPixels {
  int n = 0;
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();  // from the view's centre, pixels (y down)
  double reach_px = 0;                                  // the farthest one from the centre
};
ArrowPixels FindArrow(const cv::Mat& bgr, double x, double y, double side) {
  ArrowPixels a;
  const Eigen::Vector2d c(x + 0.5 * side, y + 0.5 * side);
  for (int j = static_cast<int>(y); j < static_cast<int>(y + side); ++j)
    for (int i = static_cast<int>(x); i < static_cast<int>(x + side); ++i) {
      const cv::Vec3b p = bgr.at<cv::Vec3b>(j, i);
      if (std::abs(p[2] - 255) > 8 || std::abs(p[1] - 60) > 8 || std::abs(p[0] - 60) > 8) continue;
      const Eigen::Vector2d d = Eigen::Vector2d(i + 0.5, j + 0.5) - c;
      a.centroid += d;
      a.reach_px = std::max(a.reach_px, d.norm());
      ++a.n;
    }
  if (a.n > 0) a.centroid /= a.n;
  return a;
}

double AngleDeg(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180.0 / M_PI;
}

TEST_F(DeskDeviceE2E, DrivesTheServerThroughTouchImmersionAndStopAtOneKilohertz) {
  test::Xvfb xvfb;
  const sim::Scenario sc = sim::LoadScenario("default");
  const sim::WireSpec* wire = sc.FindWire(sc.initial_wire_id);
  ASSERT_NE(wire, nullptr);
  std::vector<std::string> server_args{test::BinPath("kwsim-server"), "--scenario", "default", "--device", "remote",
                                       "--clock", "realtime", "--summary-json", (dir_ / "summary.json").string()};
  auto server = std::make_unique<Subprocess>(server_args);
  ASSERT_TRUE(server->WaitForLine("kwsim-server: ready", 60s)) << server->output();

  dds::Participant p({domain_, "", "desk-test"});
  dds::Reader<kwsim_Scene> scene_r(p);
  dds::Reader<kwsim_FsmTransition> fsm_r(p);
  dds::Reader<kwsim_ServerStatus> status_r(p);
  const dds::QosOverrides deep{.history_depth = 1024, .liveliness_lease_ns = 0};
  dds::Reader<kwsim_DeviceWrench> wrench_r(p, dds::TopicTraits<kwsim_DeviceWrench>::kProfile,
                                           dds::TopicTraits<kwsim_DeviceWrench>::kName, deep);
  dds::Reader<kwsim_ToolState> tool_r(p, dds::TopicTraits<kwsim_ToolState>::kProfile,
                                      dds::TopicTraits<kwsim_ToolState>::kName, deep);
  std::optional<kwsim_Scene> scene;
  for (const auto until = Clock::now() + 20s; !scene && Clock::now() < until;)
    scene_r.WaitTakeEach([&](const kwsim_Scene& s, const dds::SampleInfo&) { scene = s; }, 100ms);
  ASSERT_TRUE(scene.has_value()) << "no Scene";
  const Vec3 entry = FromIdl(scene->plan.entry_m);
  const Vec3 dir = FromIdl(scene->plan.direction).normalized();
  const double peak_N = scene->device_max_force_N, peak_Nm = scene->device_max_torque_Nm;
  ASSERT_DOUBLE_EQ(peak_N, sc.fixtures.device.peak_force_N);

  // ---- the script, from the plan and the speeds -----------------------------
  // Touch: the tip starts kHomeMm before the entry; the bone surface lies
  // within 1.5 mm of the planned entry (the remote-procedure test's bound,
  // on a grid twice as coarse), so 2 mm past the entry the tip is surely on bone.
  const double overshoot_m = 2e-3;
  const double touch_s = (kHomeMm * 1e-3 + overshoot_m) / kAdvanceMps;
  // Push: Point locked holds the tip with K_T^max axially, so the rendered
  // force saturates at the peak once the device tip is peak/K_T^max past the
  // wire tip; keep it so until the wire tip is a cutting tip deep (+1 mm).
  const double saturate_m = peak_N / sc.fixtures.k_trans_max_Npm;
  const double device_depth_m = saturate_m + wire->cutting_tip_m + 1e-3;
  const double push_s = (device_depth_m - overshoot_m) / kAdvanceMps;
  // Eq 12 at the saturated thrust through cortex: the drilling time the wait allows for (x3, plus the gain ramp's 3 tau).
  const double thrust_N = scene->thrust_scale * peak_N;
  const double feed_mps = physics::FeedRate_mps(thrust_N, kDrillRpm, sc.phantom.cortical_density_gcc);
  const double drill_s = wire->cutting_tip_m / feed_mps;
  const double immersed_timeout_s = push_s + 3.0 * drill_s + 3.0 * sc.fixtures.gain_ramp_time_constant_s;
  const double stop_timeout_s = kSpinupS + 3.0;
  const nlohmann::json steps = nlohmann::json::array({
      {{"wait_for", "scene"}, {"timeout_s", 30}},
      {{"wait_for", "trusted"}, {"timeout_s", 10}},
      {{"press", "home"}},
      {{"wait_for", "home"}, {"timeout_s", 10}},
      {{"hold", "advance"}, {"for_s", touch_s}},
      {{"wait_for_state", "Point locked"}, {"timeout_s", 2}},
      {{"press", "drill"}},
      {{"hold", "advance"}, {"for_s", push_s}},
      {{"wait_for_state", "Axis locked"}, {"timeout_s", immersed_timeout_s}},
      {{"release", "drill"}},
      {{"wait_for_state", "Fully locked"}, {"timeout_s", stop_timeout_s}},
      {{"wait_s", 3.0}},  // two ServerStatus periods while the device still publishes
      {{"quit", true}},
  });
  const std::string script = (dir_ / "drill.json").string();
  std::ofstream(script) << steps.dump(1);
  std::printf("[desk] plan entry (%.2f, %.2f, %.2f) mm along (%.3f, %.3f, %.3f); touch hold %.2f s, push %.2f s to "
              "%.1f mm past the entry (saturation %.1f mm + cutting tip %.1f mm + 1 mm); Eq 12 at %.0f N, %.0f rpm, "
              "%.2f g/cc: %.3f mm/s, %.1f s for the cutting tip; #2 allowed %.1f s\n",
              entry.x() * 1e3, entry.y() * 1e3, entry.z() * 1e3, dir.x(), dir.y(), dir.z(), touch_s, push_s,
              device_depth_m * 1e3, saturate_m * 1e3, wire->cutting_tip_m * 1e3, thrust_N, kDrillRpm,
              sc.phantom.cortical_density_gcc, feed_mps * 1e3, drill_s, immersed_timeout_s);
  ASSERT_GT(feed_mps, 0.0);

  // The server keeps its device path (DDS receive and delivery threads, the
  // receiver) at SCHED_FIFO 70 where it may, else at nice 0: scheduled as
  // the publisher; a second set of sleepers samples the same stalls there.
  Sleepers publisher_like(true, 0), receiver_like(true, 0);
  const std::string png = (dir_ / "desk.png").string();
  auto device = std::make_unique<Subprocess>(std::vector<std::string>{
      test::BinPath("kwsim-desk-device"), "--headless", "--width", std::to_string(kWidth), "--height",
      std::to_string(kHeight), "--script", script, "--screenshot", png, "--advance-mps", std::to_string(kAdvanceMps),
      "--home-mm", std::to_string(kHomeMm), "--park-mm", std::to_string(kParkMm), "--drill-rpm",
      std::to_string(kDrillRpm), "--spinup-s", std::to_string(kSpinupS), "--duration", "120"});

  // ---- what the server saw, until a status after #3 ---------------------------
  std::vector<kwsim_FsmTransition> transitions;
  double max_force_N = 0, max_torque_Nm = 0;
  uint64_t wrench_samples = 0;
  struct SeqAt { uint64_t seq = 0, stamp_ns = 0; };
  std::optional<SeqAt> first_input, last_input;
  Vec3 force_at_check = Vec3::Zero();
  bool trusted = false;
  uint64_t tool_after_trust = 0, trusted_at_ns = 0;
  std::vector<uint64_t> tool_not_ok_ns;  // stamps of ToolStates not OK after the first OK
  std::optional<kwsim_ServerStatus> status_after_stop;
  const auto deadline = Clock::now() + 90s;
  int early_exit = -1000;  // the device quit before #3 (a script step failed)
  auto next_check = Clock::now();
  while (!status_after_stop && Clock::now() < deadline && early_exit == -1000) {
    if (Clock::now() >= next_check) {
      next_check = Clock::now() + 200ms;
      early_exit = device->Wait(0ms);
    }
    fsm_r.WaitTakeEach([&](const kwsim_FsmTransition& t, const dds::SampleInfo&) { transitions.push_back(t); }, 5ms);
    wrench_r.TakeEach([&](const kwsim_DeviceWrench& w, const dds::SampleInfo&) {
      ++wrench_samples;
      max_force_N = std::max(max_force_N, FromIdl(w.force_N).norm());
      max_torque_Nm = std::max(max_torque_Nm, FromIdl(w.torque_Nm).norm());
      if (w.input_seq == 0) return;
      if (!first_input) first_input = SeqAt{w.input_seq, w.stamp_ns};
      last_input = SeqAt{w.input_seq, w.stamp_ns};
      force_at_check = FromIdl(w.force_N);
    });
    tool_r.TakeEach([&](const kwsim_ToolState& t, const dds::SampleInfo&) {
      if (t.device_health == kwsim_DEVICE_OK && !trusted) {
        trusted = true;
        trusted_at_ns = t.stamp_ns;
      }
      if (!trusted) return;
      ++tool_after_trust;
      if (t.device_health != kwsim_DEVICE_OK) tool_not_ok_ns.push_back(t.stamp_ns);
    });
    status_r.TakeEach([&](const kwsim_ServerStatus& s, const dds::SampleInfo&) {
      const bool stopped = !transitions.empty() && transitions.back().number == 3;
      if (stopped && s.stamp_ns > transitions.back().stamp_ns) status_after_stop = s;
    });
  }
  ASSERT_TRUE(status_after_stop.has_value()) << "no #3 followed by a ServerStatus (device exit " << early_exit
                                             << "); transitions " << transitions.size() << "\n" << device->output();
  // On until the device quits: its last sample's wrench is the one its screenshot shows.
  Vec3 force_final = force_at_check;
  uint64_t newest_input = last_input->seq;
  std::vector<std::pair<uint64_t, double>> recent;  // (server stamp, |F|) of fresh samples
  int device_code = -1000;
  for (const auto until = Clock::now() + 30s; device_code == -1000 && Clock::now() < until;) {
    wrench_r.TakeEach([&](const kwsim_DeviceWrench& w, const dds::SampleInfo&) {
      max_force_N = std::max(max_force_N, FromIdl(w.force_N).norm());
      max_torque_Nm = std::max(max_torque_Nm, FromIdl(w.torque_Nm).norm());
      if (w.input_seq > newest_input) {
        newest_input = w.input_seq;
        force_final = FromIdl(w.force_N);
        recent.emplace_back(w.stamp_ns, force_final.norm());
      }
    });
    device_code = device->Wait(0ms);
  }
  const std::string out = device->output();
  EXPECT_EQ(device_code, 0) << out;
  server->Kill(SIGTERM);
  EXPECT_EQ(server->Wait(30s), 0);

  // ---- #1, #2, #3 in order ---------------------------------------------------
  ASSERT_EQ(transitions.size(), 3u) << out;
  const int want[3][3] = {{1, kwsim_DRILL_FREE, kwsim_DRILL_POINT_LOCKED},
                          {2, kwsim_DRILL_POINT_LOCKED, kwsim_DRILL_AXIS_LOCKED},
                          {3, kwsim_DRILL_AXIS_LOCKED, kwsim_DRILL_FULLY_LOCKED}};
  for (size_t i = 0; i < 3; ++i) {
    const auto& t = transitions[i];
    std::printf("[desk] seq %llu #%d %s -> %s at %.3f s, depth %.3f mm, tip %.2f mm from the entry\n",
                static_cast<unsigned long long>(t.seq), t.number, StateName(t.from_state), StateName(t.to_state),
                t.sim_time_s, t.depth_m * 1e3, (FromIdl(t.wire_tip_m) - entry).norm() * 1e3);
    EXPECT_EQ(static_cast<int>(t.number), want[i][0]);
    EXPECT_EQ(static_cast<int>(t.from_state), want[i][1]);
    EXPECT_EQ(static_cast<int>(t.to_state), want[i][2]);
    EXPECT_EQ(t.cause, kwsim_CAUSE_CONDITION);
  }
  EXPECT_LT((FromIdl(transitions[0].wire_tip_m) - entry).norm(), 1.5e-3) << "the touch is at the planned entry";
  EXPECT_GE(transitions[1].depth_m, wire->cutting_tip_m) << "immersed past the cutting tip";
  const double drilled_s = transitions[1].sim_time_s - transitions[0].sim_time_s;
  EXPECT_LT(drilled_s, touch_s + push_s + immersed_timeout_s);

  // Only ToolStates up to the status checked count against its fault count
  // (the loop's last pass may take a few newer ones).
  const uint64_t tool_not_ok = static_cast<uint64_t>(std::count_if(
      tool_not_ok_ns.begin(), tool_not_ok_ns.end(), [&](uint64_t ns) { return ns <= status_after_stop->stamp_ns; }));

  // ---- the stream the server saw ----------------------------------------------
  ASSERT_TRUE(first_input && last_input);
  const double span_s = static_cast<double>(last_input->stamp_ns - first_input->stamp_ns) * 1e-9;
  const double server_rate_hz = static_cast<double>(last_input->seq - first_input->seq) / span_s;
  std::printf("[desk] the server read DeviceInput %llu -> %llu over %.2f s: %.1f Hz; %llu DeviceWrench samples; "
              "ToolState after trust %llu, not OK %llu; ServerStatus after #3: health %d, faults %llu, loop %.0f Hz\n",
              static_cast<unsigned long long>(first_input->seq), static_cast<unsigned long long>(last_input->seq), span_s,
              server_rate_hz, static_cast<unsigned long long>(wrench_samples),
              static_cast<unsigned long long>(tool_after_trust), static_cast<unsigned long long>(tool_not_ok),
              static_cast<int>(status_after_stop->device_health),
              static_cast<unsigned long long>(status_after_stop->device_faults), status_after_stop->loop_rate_hz);
  EXPECT_GT(span_s, 10.0);
  EXPECT_NEAR(server_rate_hz, 1000.0, 50.0);
  EXPECT_GT(tool_after_trust, 1000u);
  // No stale fault, unless the machine stalled one of the threads it hangs on.
  publisher_like.Stop();
  receiver_like.Stop();
  const int64_t trusted_ns = static_cast<int64_t>(trusted_at_ns), checked_ns = static_cast<int64_t>(status_after_stop->stamp_ns);
  // A gap past the 5 ms watchdog: a 1 ms period plus a wake-up 4 ms late,
  // or 3 ms late and a dds_write slowed by the same load (seen up to 1.5 ms).
  constexpr int64_t kStallNs = 3000000;
  const int pub_stalls = publisher_like.Stalls(trusted_ns, checked_ns, kStallNs);
  const int recv_stalls = receiver_like.Stalls(trusted_ns, checked_ns, kStallNs);
  const int pub_stalls_all = publisher_like.Stalls(0, std::numeric_limits<int64_t>::max(), kStallNs);
  const uint64_t faults = status_after_stop->device_faults;
  std::printf("[desk] the machine meanwhile (trusted to checked), 1 ms sleepers on each of %zu CPUs: scheduled as the "
              "publisher (%s) woke over 3 ms late %d times (worst %.2f ms; %d over the whole run), as the server's "
              "device path (the same) %d times (worst %.2f ms)\n",
              publisher_like.cpus(), publisher_like.fifo() ? "SCHED_FIFO 70" : "nice 0", pub_stalls,
              publisher_like.MaxMs(trusted_ns, checked_ns),
              pub_stalls_all, recv_stalls, receiver_like.MaxMs(trusted_ns, checked_ns));
  EXPECT_LE(faults, static_cast<uint64_t>(pub_stalls + recv_stalls))
      << "the server called the device stale (or jumped) more often than the machine stalled\n" << out;
  EXPECT_EQ(tool_not_ok == 0, faults == 0) << "ToolState.device_health and ServerStatus.device_faults disagree";
  if (faults == 0) {
    EXPECT_EQ(status_after_stop->device_health, kwsim_DEVICE_OK);
  }
  // The device's own account (its exit summary).
  double dev_rate_hz = 0, dev_span_s = 0;
  unsigned long long dev_published = 0, dev_over5 = 0;
  const size_t at = out.find("kwsim-desk-device: published ");
  ASSERT_NE(at, std::string::npos) << out;
  ASSERT_EQ(std::sscanf(out.c_str() + at, "kwsim-desk-device: published %llu samples in %*f s (%lf Hz over %lf s", &dev_published,
                        &dev_rate_hz, &dev_span_s),
            3)
      << out.substr(at);
  const size_t g5 = out.find("> 5 ms: ", at);
  ASSERT_NE(g5, std::string::npos);
  dev_over5 = std::stoull(out.substr(g5 + 8));
  std::printf("[desk] the device published %llu samples at %.1f Hz over %.2f s, %llu gaps over 5 ms\n", dev_published,
              dev_rate_hz, dev_span_s, dev_over5);
  EXPECT_NEAR(dev_rate_hz, 1000.0, 50.0);
  EXPECT_GE(dev_published, last_input->seq);
  EXPECT_LE(dev_over5, static_cast<uint64_t>(pub_stalls_all)) << "the device's own gaps over 5 ms, the machine quiet";

  // ---- the wrench --------------------------------------------------------------
  std::printf("[desk] DeviceWrench max |F| %.3f N (peak %.1f N), max |T| %.4f N*m (peak %.2f N*m); |F| %.2f N at the "
              "check, %.2f N at the device's last sample\n",
              max_force_N, peak_N, max_torque_Nm, peak_Nm, force_at_check.norm(), force_final.norm());
  EXPECT_LE(max_force_N, peak_N + 1e-9);
  EXPECT_LE(max_torque_Nm, peak_Nm + 1e-9);
  EXPECT_GT(max_force_N, 0.9 * peak_N) << "the push saturated the device";
  if (faults == 0) {  // (after a fault the wrench ramps back in over 200 ms)
    EXPECT_GT(force_at_check.norm(), 0.5 * peak_N);
    EXPECT_GT(force_final.norm(), 0.3 * peak_N) << "still pushing on the locked wire when it quits";
  }

  // ---- the screenshot: arrows as the views define them ------------------------
  const cv::Mat img = cv::imread(png, cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty()) << "no screenshot at " << png;
  EXPECT_EQ(img.cols, kWidth);
  EXPECT_EQ(img.rows, kHeight);
  double tx, ty, tw, th, fx, fy, fw, fh, ring;
  int lw, lh;
  const size_t lay = out.find("kwsim-desk-device: layout ");
  ASSERT_NE(lay, std::string::npos);
  ASSERT_EQ(std::sscanf(out.c_str() + lay,
                        "kwsim-desk-device: layout %dx%d: top view %lf,%lf %lfx%lf, front view %lf,%lf %lfx%lf, ring %lf",
                        &lw, &lh, &tx, &ty, &tw, &th, &fx, &fy, &fw, &fh, &ring),
            11);
  // Top: x right, y up the screen; front: x right, z up (screen y runs down).
  const Eigen::Vector2d want_top(force_final.x(), -force_final.y());
  const Eigen::Vector2d want_front(force_final.x(), -force_final.z());
  const ArrowPixels top = FindArrow(img, tx, ty, tw), front = FindArrow(img, fx, fy, fw);
  // The device draws its last frame from the wrench of up to 1/fps (0.1 s)
  // before it quits: the arrow is as long as the definition makes some |F|
  // of the last 0.3 s (the derating glides it; a stale sample zeroes it).
  double f_min = INFINITY, f_max = 0;
  for (const auto& [stamp, f] : recent)
    if (stamp + 300000000 >= recent.back().first) {
      f_min = std::min(f_min, f);
      f_max = std::max(f_max, f);
    }
  auto reach_of = [&](const Eigen::Vector2d& proj, double f) {  // the projection's share of |F|, scaled to f
    return std::min(ring, ring * f * proj.norm() / std::max(force_final.norm(), 1e-12) / peak_N);
  };
  const double top_lo = reach_of(want_top, f_min), top_hi = reach_of(want_top, f_max);
  const double front_lo = reach_of(want_front, f_min), front_hi = reach_of(want_front, f_max);
  std::printf("[desk] screenshot %dx%d: top arrow %d px, %.1f deg off, reach %.1f px (%.1f-%.1f for |F| %.2f-%.2f N of "
              "the last 0.3 s); front arrow %d px, %.1f deg off, reach %.1f px (%.1f-%.1f)\n",
              img.cols, img.rows, top.n, AngleDeg(top.centroid, want_top), top.reach_px, top_lo, top_hi, f_min, f_max,
              front.n, AngleDeg(front.centroid, want_front), front.reach_px, front_lo, front_hi);
  EXPECT_EQ(lw, kWidth);
  EXPECT_EQ(lh, kHeight);
  ASSERT_FALSE(recent.empty());
  // The check needs arrows long enough to see: a quiet run ends pushing on
  // the locked wire; after a stale fault the wrench may still be ramping in.
  const bool arrows_long = reach_of(want_top, force_final.norm()) > 20.0 && reach_of(want_front, force_final.norm()) > 20.0;
  if (faults == 0) {
    ASSERT_TRUE(arrows_long) << "|F| " << force_final.norm() << " N at the last sample";
  }
  if (!arrows_long) {
    std::printf("[desk] arrows not checked: |F| %.2f N at the last sample after %llu faults\n", force_final.norm(),
                static_cast<unsigned long long>(faults));
    ASSERT_GT(faults, 0u);
    return;
  }
  EXPECT_GT(top.n, 20);
  EXPECT_GT(front.n, 20);
  EXPECT_LT(AngleDeg(top.centroid, want_top), 10.0);
  EXPECT_LT(AngleDeg(front.centroid, want_front), 10.0);
  EXPECT_GE(top.reach_px, top_lo - 3.0);  // 3 px: the arrow head's anti-aliased tip
  EXPECT_LE(top.reach_px, top_hi + 3.0);
  EXPECT_GE(front.reach_px, front_lo - 3.0);
  EXPECT_LE(front.reach_px, front_hi + 3.0);
  if (HasFailure()) std::printf("---- kwsim-desk-device's output ----\n%s", out.c_str());
}

}  // namespace
}  // namespace kwsim
