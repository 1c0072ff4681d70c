// kwsim-server with --device remote, driven end to end over DDS by this test
// process acting as the haptic device: a 1 kHz DeviceInput stream whose pose
// follows a script (position control; the server's wrench moves nothing), so
// that the server goes through all twelve transitions of paper Table 1:
// touch (#1), slip (#12), touch again (#1), drill the near cortex (#2), stop
// (#3), lever (#4), shift the chuck off the wire (#5), realign from a Command
// (#6) to the discarded wire (#7, #8), drill again (#9) and pull the wire out
// with rotation (#10, #11). Checks the FsmTransition log (numbers, states,
// cause, seq), the drilled depth and the rendered DeviceWrench (≤ 10 N).
#include <gtest/gtest.h>
#include <signal.h>
#include <time.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "common/dds/endpoint.h"
#include "server/sim/scenario.h"
#include "tests/server/app/server_fixture.h"
#include "tests/support/subprocess.h"

namespace kwsim {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;
using test::Subprocess;

uint64_t MonoNs() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<uint64_t>(ts.tv_sec) * 1000000000ull + static_cast<uint64_t>(ts.tv_nsec);
}

Vec3 FromIdl(const kwsim_Vec3& v) { return {v.x, v.y, v.z}; }
kwsim_Vec3 ToIdl(const Vec3& v) { return {v.x(), v.y(), v.z()}; }

const char* StateName(int s) {
  static const char* kNames[] = {"Free", "Point locked", "Axis locked", "Fully locked", "Shift wire", "Align wire"};
  return s >= 0 && s < 6 ? kNames[s] : "?";
}

// Where the scripted hand wants the device: a point `offset_m` along the
// control point's +z (0: the chuck itself, L: the wire tip) and the
// orientation, approached at no more than the given speeds; plus the buttons.
struct Goal {
  Vec3 point_m = Vec3::Zero();
  Quat q = Quat::Identity();
  double offset_m = 0.0;
  double speed_mps = 0.01;
  double rate_radps = 0.5;
  double drill_rpm = 0.0;
  bool drill_button = false;
  bool lever = false;
};

// The remote device: a thread that publishes DeviceInput at ~1 kHz, moving
// the control point toward the goal at bounded speed (rate-limited, so every
// motion is smooth and the server's pose-jump watchdog never trips).
class ScriptedDevice {
 public:
  ScriptedDevice(dds::Participant& p, const Pose& X_W_cp0) : writer_(p), X_W_cp_(X_W_cp0) {
    goal_.point_m = X_W_cp0.p_m;
    goal_.q = X_W_cp0.q;
  }
  ~ScriptedDevice() { Stop(); }

  dds::Writer<kwsim_DeviceInput>& writer() { return writer_; }

  void Start() {
    stop_ = false;
    thread_ = std::thread([this] { Run(); });
  }
  void Stop() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }

  void SetGoal(const Goal& g) {
    std::lock_guard lock(mutex_);
    goal_ = g;
    reached_ = false;
  }
  Goal goal() const {
    std::lock_guard lock(mutex_);
    return goal_;
  }
  // Stop where the device is now (goal = the current pose), buttons kept.
  void Hold() {
    std::lock_guard lock(mutex_);
    goal_.point_m = X_W_cp_.p_m + goal_.offset_m * (X_W_cp_.q * Vec3::UnitZ());
    goal_.q = X_W_cp_.q;
  }
  Pose pose() const {
    std::lock_guard lock(mutex_);
    return X_W_cp_;
  }
  bool reached() const {
    std::lock_guard lock(mutex_);
    return reached_;
  }
  uint64_t published() const { return published_.load(); }
  double max_gap_ms() const { return max_gap_ms_.load(); }

 private:
  void Run() {
    kwsim_DeviceInput d{};
    std::snprintf(d.device_id, sizeof d.device_id, "test-hand");
    auto next = Clock::now();
    auto last = next;
    while (!stop_) {
      next += 1ms;
      std::this_thread::sleep_until(next);
      const auto now = Clock::now();
      if (now - next > 5ms) next = now;  // fell behind: no burst to catch up
      const double gap_s = std::chrono::duration<double>(now - last).count();
      max_gap_ms_ = std::max(max_gap_ms_.load(), gap_s * 1e3);
      const double dt = std::clamp(gap_s, 1e-4, 0.02);
      last = now;
      {
        std::lock_guard lock(mutex_);
        const Pose before = X_W_cp_;
        const Vec3 z = X_W_cp_.q * Vec3::UnitZ();
        Vec3 point = X_W_cp_.p_m + goal_.offset_m * z;
        const Vec3 dp = goal_.point_m - point;
        const double dist = dp.norm();
        const double step = std::min(dist, goal_.speed_mps * dt);
        if (dist > 0) point += dp * (step / dist);
        Quat q = X_W_cp_.q;
        const double angle = q.angularDistance(goal_.q);
        if (angle > 0) q = q.slerp(std::min(1.0, goal_.rate_radps * dt / angle), goal_.q).normalized();
        X_W_cp_ = {point - goal_.offset_m * (q * Vec3::UnitZ()), q};
        reached_ = dist - step < 1e-9 && q.angularDistance(goal_.q) < 1e-9;
        const Eigen::AngleAxisd turn(X_W_cp_.q * before.q.conjugate());
        d.velocity_mps = ToIdl((X_W_cp_.p_m - before.p_m) / dt);
        d.angular_velocity_radps = ToIdl(turn.axis() * (turn.angle() / dt));
        d.pose.position_m = ToIdl(X_W_cp_.p_m);
        d.pose.orientation = {X_W_cp_.q.w(), X_W_cp_.q.x(), X_W_cp_.q.y(), X_W_cp_.q.z()};
        d.drill_rpm = goal_.drill_rpm;
        d.drill_button = goal_.drill_button;
        d.lever_pressed = goal_.lever;
      }
      d.seq = published_ + 1;
      d.stamp_ns = MonoNs();
      writer_.Write(d);
      ++published_;
    }
  }

  dds::Writer<kwsim_DeviceInput> writer_;
  mutable std::mutex mutex_;
  Pose X_W_cp_;
  Goal goal_;
  bool reached_ = false;
  std::atomic<bool> stop_{false};
  std::atomic<uint64_t> published_{0};
  std::atomic<double> max_gap_ms_{0.0};
  std::thread thread_;
};

struct Arrival {
  kwsim_FsmTransition t;
  double wall_s;  // since the script started
};

// Everything the test reads from the server, pumped on the test's thread.
class Observer {
 public:
  explicit Observer(dds::Participant& p) : tool_r(p), wrench_r(p), fsm_r(p), scene_r(p), reply_r(p) {}

  void Pump() {
    tool_r.TakeEach([&](const kwsim_ToolState& t, const dds::SampleInfo&) {
      tool = t;
      ++tool_samples;
      if (t.device_health != kwsim_DEVICE_OK) ++unhealthy_samples;
      if (t.state == kwsim_DRILL_SHIFT_WIRE)
        max_shift_free_length_m = std::max(max_shift_free_length_m, t.wire_free_length_m);
      max_depth_m = std::max(max_depth_m, t.depth_m);
      max_thrust_N = std::max(max_thrust_N, t.thrust_N);
    });
    wrench_r.TakeEach([&](const kwsim_DeviceWrench& w, const dds::SampleInfo&) {
      max_wrench_N = std::max(max_wrench_N, FromIdl(w.force_N).norm());
      max_wrench_torque_Nm = std::max(max_wrench_torque_Nm, FromIdl(w.torque_Nm).norm());
      ++wrench_samples;
    });
    fsm_r.TakeEach([&](const kwsim_FsmTransition& t, const dds::SampleInfo&) {
      transitions.push_back({t, std::chrono::duration<double>(Clock::now() - t0).count()});
    });
    scene_r.TakeEach([&](const kwsim_Scene& s, const dds::SampleInfo&) {
      plan = s.plan;
      scene_revision = s.revision;
      wires.assign(s.wires._buffer, s.wires._buffer + s.wires._length);
    });
    reply_r.TakeEach([&](const kwsim_CommandReply& r, const dds::SampleInfo&) { replies.push_back(r); });
  }

  template <typename Pred>
  bool WaitFor(Pred pred, std::chrono::milliseconds timeout) {
    const auto end = Clock::now() + timeout;
    for (;;) {
      Pump();
      if (pred()) return true;
      if (Clock::now() > end) return false;
      std::this_thread::sleep_for(2ms);
    }
  }

  std::string Dump() const {
    std::string s = "transitions so far:";
    for (const auto& a : transitions)
      s += " #" + std::to_string(a.t.number) + "(" + StateName(a.t.from_state) + "->" + StateName(a.t.to_state) + ")";
    if (tool) {
      char buf[320];
      std::snprintf(buf, sizeof buf,
                    "\nlast ToolState: state %s, depth %.3f mm, free length %.2f mm, incidence %.1f deg, "
                    "thrust %.1f N, "
                    "feed %.3f mm/s, tissue %d, health %d, tip (%.2f %.2f %.2f) mm",
                    StateName(tool->state), tool->depth_m * 1e3, tool->wire_free_length_m * 1e3,
                    tool->incidence_angle_rad * 180 / M_PI, tool->thrust_N, tool->feed_rate_mps * 1e3,
                    static_cast<int>(tool->tip_tissue), static_cast<int>(tool->device_health), tool->wire_tip_m.x * 1e3,
                    tool->wire_tip_m.y * 1e3, tool->wire_tip_m.z * 1e3);
      s += buf;
    }
    return s;
  }

  dds::Reader<kwsim_ToolState> tool_r;
  dds::Reader<kwsim_DeviceWrench> wrench_r;
  dds::Reader<kwsim_FsmTransition> fsm_r;
  dds::Reader<kwsim_Scene> scene_r;
  dds::Reader<kwsim_CommandReply> reply_r;

  Clock::time_point t0 = Clock::now();
  std::optional<kwsim_ToolState> tool;
  std::vector<Arrival> transitions;
  std::optional<kwsim_DrillPlan> plan;
  uint32_t scene_revision = 0;
  std::vector<kwsim_WireInfo> wires;
  std::vector<kwsim_CommandReply> replies;
  uint64_t tool_samples = 0, unhealthy_samples = 0, wrench_samples = 0;
  double max_wrench_N = 0, max_wrench_torque_Nm = 0, max_depth_m = 0, max_thrust_N = 0, max_shift_free_length_m = 0;
};

class RemoteProcedure : public test::ServerFixture {};

// The next transition in the log must be `number` from `from` to `to`, within
// the timeout.
::testing::AssertionResult Next(Observer& o, size_t* index, int number, kwsim_DrillState from, kwsim_DrillState to,
                                std::chrono::milliseconds timeout) {
  const size_t want = *index + 1;
  if (!o.WaitFor([&] { return o.transitions.size() >= want; }, timeout))
    return ::testing::AssertionFailure() << "no transition #" << number << " within " << timeout.count() << " ms; "
                                         << o.Dump();
  const kwsim_FsmTransition& t = o.transitions[*index].t;
  ++*index;
  if (t.number != number || t.from_state != from || t.to_state != to)
    return ::testing::AssertionFailure() << "expected #" << number << " (" << StateName(from) << "->" << StateName(to)
                                         << "), got #" << t.number << " (" << StateName(t.from_state) << "->"
                                         << StateName(t.to_state) << "); " << o.Dump();
  if (t.seq != want)
    return ::testing::AssertionFailure() << "transition #" << number << " has seq " << t.seq << ", expected " << want;
  return ::testing::AssertionSuccess();
}

TEST_F(RemoteProcedure, ScriptedRemoteDeviceDrivesAllTwelveTransitions) {
  auto server = std::make_unique<Subprocess>(std::vector<std::string>{
      test::BinPath("kwsim-server"), "--scenario", scenario_, "--device", "remote", "--clock", "realtime", "--duration",
      "120", "--summary-json", (dir_ / "remote-summary.json").string()});
  ASSERT_TRUE(server->WaitForLine("kwsim-server: ready", 60s)) << server->output();
  const auto wall0 = Clock::now();

  dds::Participant p({dds::DomainFromEnv(0), "", "remote-hand"});
  Observer o(p);
  ASSERT_TRUE(o.WaitFor([&] { return o.plan.has_value(); }, 20s)) << "no Scene";
  const Vec3 entry = FromIdl(o.plan->entry_m);
  const Vec3 dir = FromIdl(o.plan->direction).normalized();
  const Quat q0 = Quat::FromTwoVectors(Vec3::UnitZ(), dir);  // +z of the chuck along the plan
  const double L0 = 0.070;  // the mounted wire's free length before the server tells us
  auto tip_goal = [&](const Vec3& tip, const Quat& q, double L, double v, double w = 0.5) {
    Goal g;
    g.point_m = tip;
    g.q = q;
    g.offset_m = L;
    g.speed_mps = v;
    g.rate_radps = w;
    return g;
  };

  const Vec3 start_tip = entry - 30e-3 * dir;
  ScriptedDevice hand(p, {start_tip - L0 * dir, q0});
  ASSERT_TRUE(hand.writer().WaitForReaders(1, 20s));
  hand.Start();
  ASSERT_TRUE(o.WaitFor([&] { return o.tool && o.tool->device_health == kwsim_DEVICE_OK && o.tool->wire_id > 0; }, 20s))
      << "the server never trusted the remote device; " << o.Dump();
  const double L = o.tool->wire_free_length_m;
  ASSERT_NEAR(L, 0.070, 1e-6) << "a mounted 100 mm wire has 70 mm in front of the chuck";
  ASSERT_EQ(o.tool->state, kwsim_DRILL_FREE);

  o.t0 = Clock::now();
  o.tool_samples = o.unhealthy_samples = 0;
  std::vector<std::pair<std::string, double>> phases;
  auto phase_start = Clock::now();
  auto phase_done = [&](const std::string& name) {
    const auto now = Clock::now();
    phases.emplace_back(name, std::chrono::duration<double>(now - phase_start).count());
    phase_start = now;
  };
  size_t idx = 0;
  auto last = [&] { return o.transitions[idx - 1].t; };  // a copy: the log grows
  Goal g;

  // ---- #1: approach the entry along the plan, slowly for the last mm -------
  g = tip_goal(entry - 4e-3 * dir, q0, L, 0.02);
  hand.SetGoal(g);
  ASSERT_TRUE(o.WaitFor([&] { return hand.reached(); }, 10s));
  ASSERT_TRUE(o.transitions.empty()) << "touched bone 4 mm before the planned entry; " << o.Dump();
  g = tip_goal(entry + 3e-3 * dir, q0, L, 0.002);
  hand.SetGoal(g);
  ASSERT_TRUE(Next(o, &idx, 1, kwsim_DRILL_FREE, kwsim_DRILL_POINT_LOCKED, 10s));
  hand.Hold();
  const kwsim_FsmTransition touch1 = last();
  const Vec3 lock1 = FromIdl(touch1.wire_tip_m);
  EXPECT_LT((lock1 - entry).norm(), 1.5e-3) << "touched " << (lock1 - entry).norm() * 1e3 << " mm from the entry";
  EXPECT_LE(touch1.incidence_angle_rad, M_PI / 4);
  hand.SetGoal(tip_goal(lock1, q0, L, 0.002));  // the tip back on its lock point: no spring load
  phase_done("approach -> #1");

  // ---- #12: tilt about the tip past 45 degrees (the chuck rises dorsally) --
  Vec3 side = -Vec3::UnitZ() + Vec3::UnitZ().dot(dir) * dir;
  side.normalize();
  const double tilt_rad = 60.0 * M_PI / 180.0;
  const Vec3 tilted_axis = std::cos(tilt_rad) * dir + std::sin(tilt_rad) * side;
  const Quat q_tilt = (Quat::FromTwoVectors(dir, tilted_axis) * q0).normalized();
  hand.SetGoal(tip_goal(lock1, q_tilt, L, 0.002, 0.5));
  ASSERT_TRUE(Next(o, &idx, 12, kwsim_DRILL_POINT_LOCKED, kwsim_DRILL_FREE, 10s));
  const kwsim_FsmTransition slip = last();
  EXPECT_GT(slip.incidence_angle_rad, M_PI / 4);
  EXPECT_LT(slip.incidence_angle_rad, 50.0 * M_PI / 180.0) << "#12 should fire right after 45 degrees";
  // On to 60 degrees before lifting off: the tip still rests on the bone, and
  // at the 45 degree limit itself #1 would take hold again (Free re-estimates
  // the surface normal where the tip is; #1 and #12 share the one threshold).
  ASSERT_TRUE(o.WaitFor([&] { return hand.reached(); }, 10s));
  phase_done("tilt -> #12");

  // ---- lift off, upright, touch again: #1 ----------------------------------
  hand.SetGoal(tip_goal(lock1 - 6e-3 * dir, q_tilt, L, 0.01));
  ASSERT_TRUE(o.WaitFor([&] { return hand.reached(); }, 10s));
  hand.SetGoal(tip_goal(entry - 4e-3 * dir, q0, L, 0.01, 0.5));
  ASSERT_TRUE(o.WaitFor([&] { return hand.reached(); }, 10s));
  ASSERT_EQ(o.transitions.size(), idx) << "no transition expected while lifting off; " << o.Dump();
  hand.SetGoal(tip_goal(entry + 3e-3 * dir, q0, L, 0.002));
  ASSERT_TRUE(Next(o, &idx, 1, kwsim_DRILL_FREE, kwsim_DRILL_POINT_LOCKED, 10s));
  hand.Hold();
  const kwsim_FsmTransition touch2 = last();
  const Vec3 lock2 = FromIdl(touch2.wire_tip_m);
  EXPECT_LT((lock2 - entry).norm(), 1.5e-3);
  phase_done("lift off, upright, touch -> #1");

  // ---- #2: drill, the device tip kept 5 mm ahead of the wire tip -----------
  // Thrust = 2000 N/m x 5 mm x thrust scale 2 = 20 N: Eq 12 gives about
  // 0.37 mm/s in 2.42 g/cc cortex at 1500 rpm, so 2 mm takes ~6 s.
  const double ahead_m = 5e-3;
  g = tip_goal(lock2 + ahead_m * dir, q0, L, 0.005);
  g.drill_rpm = 1500;
  g.drill_button = true;
  hand.SetGoal(g);
  double feed_sum = 0;
  int feed_n = 0;
  const auto drill_end = Clock::now() + 90s;
  while (o.transitions.size() == idx && Clock::now() < drill_end) {
    o.WaitFor([] { return false; }, 20ms);
    if (o.tool && o.tool->state == kwsim_DRILL_POINT_LOCKED) {
      g.point_m = lock2 + (o.tool->depth_m + ahead_m) * dir;
      hand.SetGoal(g);
      if (o.tool->feed_rate_mps > 0) {
        feed_sum += o.tool->feed_rate_mps;
        ++feed_n;
      }
    }
  }
  ASSERT_TRUE(Next(o, &idx, 2, kwsim_DRILL_POINT_LOCKED, kwsim_DRILL_AXIS_LOCKED, 1s));
  // ---- #3: release the drill at once --------------------------------------
  g.drill_rpm = 0;
  g.drill_button = false;
  hand.SetGoal(g);
  hand.Hold();
  const kwsim_FsmTransition immersed = o.transitions[idx - 1].t;
  EXPECT_GE(immersed.depth_m, 2e-3);
  EXPECT_LT((FromIdl(immersed.wire_tip_m) - (lock2 + immersed.depth_m * dir)).norm(), 0.05e-3)
      << "the tip went straight along the plan";
  phase_done("drill -> #2");
  ASSERT_TRUE(Next(o, &idx, 3, kwsim_DRILL_AXIS_LOCKED, kwsim_DRILL_FULLY_LOCKED, 5s));
  phase_done("release drill -> #3");
  // The device tip back onto the wire tip (relaxes the fixture spring).
  ASSERT_TRUE(o.WaitFor([&] { return o.tool && o.tool->state == kwsim_DRILL_FULLY_LOCKED; }, 5s));
  const Vec3 wire_tip = FromIdl(o.tool->wire_tip_m);
  const Vec3 axis = FromIdl(o.tool->wire_axis).normalized();
  EXPECT_LT(std::acos(std::clamp(axis.dot(dir), -1.0, 1.0)), 0.01) << "the bore follows the planned direction";
  const double depth = o.tool->depth_m;
  g = tip_goal(wire_tip, q0, L, 0.005);
  hand.SetGoal(g);
  ASSERT_TRUE(o.WaitFor([&] { return hand.reached(); }, 10s));

  // ---- #4: press the lever -------------------------------------------------
  g.lever = true;
  hand.SetGoal(g);
  ASSERT_TRUE(Next(o, &idx, 4, kwsim_DRILL_FULLY_LOCKED, kwsim_DRILL_SHIFT_WIRE, 5s));
  phase_done("lever -> #4");

  // ---- #5: the chuck back along the wire until it is off its rear end ------
  g = tip_goal(wire_tip - 103e-3 * axis, q0, 0.0, 0.02);  // chuck-referenced now
  g.lever = true;
  hand.SetGoal(g);
  ASSERT_TRUE(Next(o, &idx, 5, kwsim_DRILL_SHIFT_WIRE, kwsim_DRILL_FREE, 15s));
  hand.Hold();
  g = hand.goal();
  g.lever = false;
  hand.SetGoal(g);
  EXPECT_GT(o.max_shift_free_length_m, 0.095) << "ToolState's free length grew with the chuck";
  phase_done("shift wire -> #5");

  // ---- #6: the discarded wire from the Scene, ALIGN_WIRE -------------------
  std::optional<kwsim_WireInfo> discarded;
  int discarded_count = 0;
  ASSERT_TRUE(o.WaitFor([&] {
    discarded_count = 0;
    for (const auto& w : o.wires)
      if (w.status == kwsim_WIRE_DISCARDED) {
        discarded = w;
        ++discarded_count;
      }
    return discarded.has_value();
  }, 10s)) << "the Scene never listed the discarded wire";
  EXPECT_EQ(discarded_count, 1) << "the slip's mere touch left no wire behind";
  const uint32_t revision_discarded = o.scene_revision;
  const Vec3 d_tip = FromIdl(discarded->tip_m), d_rear = FromIdl(discarded->rear_m);
  EXPECT_NEAR((d_tip - d_rear).norm(), 0.100, 1e-6);
  EXPECT_LT((d_tip - wire_tip).norm(), 1e-4) << "the discarded wire is where it was drilled";
  EXPECT_NEAR(discarded->length_m, 0.100, 1e-9);
  dds::Writer<kwsim_Command> cmd_w(p);
  ASSERT_TRUE(cmd_w.WaitForReaders(1, 20s));
  kwsim_Command c{};
  std::snprintf(c.client_id, sizeof c.client_id, "remote-hand-test");
  c.command_id = 1;
  c.kind = kwsim_COMMAND_ALIGN_WIRE;
  c.wire_instance = discarded->instance;
  cmd_w.Write(c);
  ASSERT_TRUE(o.WaitFor([&] { return !o.replies.empty(); }, 10s)) << "no CommandReply";
  EXPECT_EQ(o.replies[0].command_id, 1u);
  EXPECT_EQ(o.replies[0].status, kwsim_COMMAND_ACCEPTED) << o.replies[0].reason;
  ASSERT_TRUE(Next(o, &idx, 6, kwsim_DRILL_FREE, kwsim_DRILL_ALIGN_WIRE, 5s));
  EXPECT_EQ(last().cause, kwsim_CAUSE_COMMAND);
  phase_done("ALIGN_WIRE -> #6");

  // ---- #7, #8: the chuck onto the align target, lever up ------------------
  const Vec3 d_axis = (d_tip - d_rear).normalized();
  const Quat q_now = hand.pose().q;
  const Quat q_target = (Quat::FromTwoVectors(q_now * Vec3::UnitZ(), d_axis) * q_now).normalized();
  const Vec3 cp_target = d_rear + 2e-3 * d_axis;
  g = tip_goal(cp_target, q_target, 0.0, 0.01, 0.2);
  hand.SetGoal(g);
  ASSERT_TRUE(Next(o, &idx, 7, kwsim_DRILL_ALIGN_WIRE, kwsim_DRILL_SHIFT_WIRE, 20s));
  const kwsim_FsmTransition reached = last();
  ASSERT_TRUE(Next(o, &idx, 8, kwsim_DRILL_SHIFT_WIRE, kwsim_DRILL_FULLY_LOCKED, 5s));
  EXPECT_LT(last().sim_time_s - reached.sim_time_s, 0.01) << "#8 follows #7 by itself";
  ASSERT_TRUE(o.WaitFor([&] { return o.tool && o.tool->state == kwsim_DRILL_FULLY_LOCKED; }, 5s));
  const double L_remount = o.tool->wire_free_length_m;
  EXPECT_NEAR(L_remount, 0.098, 0.6e-3) << "the chuck grips the wire 2 mm in front of its rear end";
  phase_done("align -> #7, #8");
  // The Scene follows: the wire is on the chuck again, none lies discarded.
  ASSERT_TRUE(o.WaitFor([&] { return o.scene_revision > revision_discarded; }, 10s)) << "no Scene after #7";
  for (const auto& w : o.wires) {
    EXPECT_NE(w.status, kwsim_WIRE_DISCARDED) << "wire " << w.wire_id << " instance " << w.instance;
    if (w.instance == 0) {
      EXPECT_EQ(w.status, w.wire_id == 1 ? kwsim_WIRE_MOUNTED : kwsim_WIRE_IN_CATALOGUE) << "wire " << w.wire_id;
    }
  }

  // ---- #9: drill again ----------------------------------------------------
  g.drill_rpm = 1500;
  g.drill_button = true;
  hand.SetGoal(g);
  ASSERT_TRUE(Next(o, &idx, 9, kwsim_DRILL_FULLY_LOCKED, kwsim_DRILL_AXIS_LOCKED, 5s));
  phase_done("drill -> #9");

  // ---- #10, #11: pull back along the axis with rotation -------------------
  g = tip_goal(cp_target - (depth + 4e-3) * d_axis, q_target, 0.0, 0.002, 0.2);
  g.drill_rpm = 1500;
  g.drill_button = true;
  hand.SetGoal(g);
  ASSERT_TRUE(Next(o, &idx, 10, kwsim_DRILL_AXIS_LOCKED, kwsim_DRILL_POINT_LOCKED, 20s));
  EXPECT_LT(last().depth_m, 2e-3 - 0.25e-3 + 1e-9);
  phase_done("pull back -> #10");
  ASSERT_TRUE(Next(o, &idx, 11, kwsim_DRILL_POINT_LOCKED, kwsim_DRILL_FREE, 20s));
  phase_done("pull out -> #11");
  g.drill_rpm = 0;
  g.drill_button = false;
  hand.SetGoal(g);
  o.WaitFor([] { return false; }, 300ms);
  // On a loaded machine a DeviceInput gap over 5 ms marks a sample stale now
  // and then; the device must be trusted again soon after.
  EXPECT_TRUE(o.WaitFor([&] { return o.tool && o.tool->device_health == kwsim_DEVICE_OK; }, 5s)) << o.Dump();
  EXPECT_EQ(o.tool->state, kwsim_DRILL_FREE);
  EXPECT_EQ(o.tool->wire_id, 1) << "the realigned wire came out with the chuck";
  const double script_s = std::chrono::duration<double>(Clock::now() - o.t0).count();

  // ---- the whole log ------------------------------------------------------
  ASSERT_EQ(o.transitions.size(), 13u) << o.Dump();
  const std::vector<int> expected = {1, 12, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11};
  double last_time = -1;
  for (size_t i = 0; i < o.transitions.size(); ++i) {
    const auto& t = o.transitions[i].t;
    EXPECT_EQ(static_cast<int>(t.number), expected[i]);
    EXPECT_EQ(t.seq, i + 1);
    EXPECT_GT(t.sim_time_s, last_time);
    last_time = t.sim_time_s;
    EXPECT_EQ(t.cause, t.number == 6 ? kwsim_CAUSE_COMMAND : kwsim_CAUSE_CONDITION) << "#" << t.number;
  }
  EXPECT_GT(o.wrench_samples, 100u);
  EXPECT_GT(o.max_wrench_N, 0.5) << "the fixtures rendered something";
  EXPECT_LE(o.max_wrench_N, 10.0 + 1e-9) << "the Virtuose's 10 N peak";
  EXPECT_LE(o.max_wrench_torque_Nm, 0.5 + 1e-9);

  std::printf("[remote] script %.1f s (server start %.1f s); device published %llu samples, max gap %.1f ms; "
              "ToolState %llu (%llu not OK)\n",
              script_s, std::chrono::duration<double>(o.t0 - wall0).count(),
              static_cast<unsigned long long>(hand.published()), hand.max_gap_ms(),
              static_cast<unsigned long long>(o.tool_samples), static_cast<unsigned long long>(o.unhealthy_samples));
  for (const auto& [name, s] : phases) std::printf("[remote]   %-32s %6.2f s\n", name.c_str(), s);
  for (const auto& a : o.transitions)
    std::printf("[remote]   seq %2llu #%-2d %-12s -> %-12s sim %7.3f s, arrived %6.2f s, depth %.3f mm, "
                "incidence %.1f deg\n",
                static_cast<unsigned long long>(a.t.seq), a.t.number, StateName(a.t.from_state),
                StateName(a.t.to_state), a.t.sim_time_s, a.wall_s, a.t.depth_m * 1e3,
                a.t.incidence_angle_rad * 180 / M_PI);
  std::printf("[remote] touches at %.2f and %.2f mm along the plan from its entry (%.2f, %.2f mm off it)\n",
              (lock1 - entry).dot(dir) * 1e3, (lock2 - entry).dot(dir) * 1e3, (lock1 - entry).norm() * 1e3,
              (lock2 - entry).norm() * 1e3);
  std::printf("[remote] depth at #2 %.3f mm, max %.3f mm; mean cortical feed %.3f mm/s; max thrust %.1f N; "
              "max |F| %.2f N, max |T| %.4f N*m (DeviceWrench); free length in Shift wire up to %.1f mm, "
              "after realign %.2f mm\n",
              immersed.depth_m * 1e3, o.max_depth_m * 1e3, feed_n ? feed_sum / feed_n * 1e3 : 0.0, o.max_thrust_N,
              o.max_wrench_N, o.max_wrench_torque_Nm, o.max_shift_free_length_m * 1e3, L_remount * 1e3);

  hand.Stop();
  server->Kill(SIGTERM);
  EXPECT_EQ(server->Wait(30s), 0) << server->output();
  EXPECT_NE(server->output().find("13 transitions"), std::string::npos) << server->output();
  // Passivity over the remote-device procedure, as the server's observer saw
  // it (the remote hand is a position source: whatever the fixtures did,
  // they handed it no energy beyond a small bound).
  std::ifstream summary_in(dir_ / "remote-summary.json");
  ASSERT_TRUE(summary_in.good());
  const auto summary = nlohmann::json::parse(summary_in);
  const auto& pas = summary["passivity"];
  std::printf("[remote] passivity observer: at least %+.5f J, at the end %+.5f J; controller %llu ticks, took out %.5f J\n",
              pas["min_energy_J"].get<double>(), pas["energy_J"].get<double>(),
              static_cast<unsigned long long>(pas["active_ticks"].get<uint64_t>()), pas["dissipated_J"].get<double>());
  // The bound is 5 mJ (0.25 kg at 0.2 m/s) or, where the remote samples
  // came late, what a gap can hide from the observer: between two samples
  // the server holds the last reading, so the hand's motion over the gap
  // arrives as one step; two such steps at the script's top speed (20 mm/s)
  // against the device's peak force (10 N) go unaccounted before the
  // controller can answer. Seen: −0.2 mJ in Release with ~2 ms gaps, −3.1 mJ
  // under ASan with 16 ms gaps, −8.1 mJ on a loaded 2-core CI machine with
  // 28 ms gaps. With the controller off the fixtures alone stay inside it
  // (min −0.0 mJ, end +1.5 mJ): the bound is on what the fixtures do to a
  // position-source hand, not on the controller.
  constexpr double kScriptTopSpeed_mps = 0.02, kPeakForce_N = 10.0;
  const double energy_bound_J =
      std::max(5e-3, 2.0 * kPeakForce_N * kScriptTopSpeed_mps * hand.max_gap_ms() * 1e-3);
  std::printf("[remote] passivity bound %.5f J (max device gap %.1f ms)\n", energy_bound_J, hand.max_gap_ms());
  EXPECT_GE(pas["min_energy_J"].get<double>(), -energy_bound_J);
  EXPECT_GE(pas["energy_J"].get<double>(), -energy_bound_J);
  // It trims what the fixtures and the sampling give away, no more.
  EXPECT_LE(pas["dissipated_J"].get<double>(), 0.02);
  EXPECT_LT(pas["active_ticks"].get<uint64_t>(), summary["ticks"].get<uint64_t>() / 4);
  // The Free state's bone collider followed the bore: the mesher rebuilt it
  // off the servo thread and the servo swapped it in.
  const auto& collider = summary["bone_collider"];
  std::printf("[remote] bone collider: %llu rebuilds (%llu with the base), %llu fine chunks, last %.1f ms, %llu "
              "bricks (%llu dropped), swapped in: %s\n",
              collider["rebuilds"].get<unsigned long long>(), collider["base_rebuilds"].get<unsigned long long>(),
              collider["fine_chunks"].get<unsigned long long>(), collider["last_rebuild_ms"].get<double>(),
              collider["bricks"].get<unsigned long long>(), collider["bricks_dropped"].get<unsigned long long>(),
              collider["swapped_in"].get<bool>() ? "yes" : "no");
  EXPECT_GE(collider["rebuilds"].get<uint64_t>(), 1u);
  EXPECT_GE(collider["base_rebuilds"].get<uint64_t>(), 1u);
  EXPECT_GE(collider["fine_chunks"].get<uint64_t>(), 1u);
  EXPECT_GT(collider["last_rebuild_ms"].get<double>(), 0.0);
  EXPECT_GT(collider["bricks"].get<uint64_t>(), 0u);
  EXPECT_EQ(collider["bricks_dropped"].get<uint64_t>(), 0u);
  EXPECT_TRUE(collider["swapped_in"].get<bool>());
}

}  // namespace
}  // namespace kwsim
