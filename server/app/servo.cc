#include "server/app/servo.h"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <time.h>

#include <cerrno>
#include <cstring>

#include "common/rt/thread_priority.h"
#include "server/sim/procedure.h"

namespace kwsim::server {
namespace {

constexpr int64_t kPeriodNs = 1000000;  // 1 kHz

int64_t MonoNs() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

timespec ToTimespec(int64_t ns) {
  timespec ts;
  ts.tv_sec = ns / 1000000000;
  ts.tv_nsec = ns % 1000000000;
  return ts;
}

void CopyText(char* dst, size_t cap, const char* src) {
  std::strncpy(dst, src, cap - 1);
  dst[cap - 1] = '\0';
}

}  // namespace

const char* ToString(ClockMode mode) { return mode == ClockMode::kRealtime ? "realtime" : "virtual"; }

ServoLoop::ServoLoop(const sim::SimModel& model, sim::SimState& state, device::HapticDevice& device, ClockMode clock,
                     device::SimulatedDevice* scripted)
    : model_(model), state_(state), device_(device), clock_(clock), scripted_(scripted), mesher_(model) {
  epoch_ns_ = MonoNs() - static_cast<int64_t>(state.time_s * 1e9);
}

ServoLoop::~ServoLoop() { Stop(); }

void ServoLoop::OnStateReplaced() {
  // The mesher's copy of the volume is the old attempt's: it starts over
  // from the pristine volume the state was reset to, copying it itself (the
  // servo is paused now), and drops what it had queued or built.
  if (mesher_running_) mesher_.Restart(&model_.pristine);
  removed_reported_m3_ = state_.counters.removed_bone_m3;
  epoch_ns_ = MonoNs() - static_cast<int64_t>(state_.time_s * 1e9);
}

SchedulingReport ServoLoop::SetUpRealtime() {
  SchedulingReport r;
  // Lock memory so page faults cannot stall a tick.
  if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
    r.memory_locked = true;
  } else {
    r.note += std::string("mlockall refused (") + std::strerror(errno) + "); ";
  }
  sched_param sp{};
  sp.sched_priority = kServoFifoPriority;
  const int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
  if (rc == 0) {
    r.realtime_granted = true;
  } else {
    r.note += std::string("SCHED_FIFO refused (") + std::strerror(rc) +
              "): running at normal priority, expect more jitter; grant CAP_SYS_NICE or rtprio in limits.conf";
  }
  return r;
}

void ServoLoop::Start(uint64_t ticks) {
  Stop();
  stop_ = false;
  running_ = true;
  epoch_ns_ = MonoNs() - static_cast<int64_t>(state_.time_s * 1e9);  // the state's clock goes on from here
  // Touch the per-tick storage now so the first ticks do not fault pages in.
  snapshot_ = ToolSnapshot{};
  started_ = false;
  starter_tid_ = rt::CurrentThreadId();
  // Before the servo thread: it lowers every thread but itself and us.
  StartBoneMesher();
  thread_ = std::thread([this, ticks] { Run(ticks); });
  // Wait until the servo thread reported its scheduling (scheduling() is
  // read by the caller right after Start).
  while (!started_.load(std::memory_order_acquire)) std::this_thread::sleep_for(std::chrono::milliseconds(1));
}

void ServoLoop::StartBoneMesher() {
  mesher_.Start(state_.volume);
  mesher_running_ = true;
}

void ServoLoop::Stop() {
  stop_ = true;
  Join();
}

void ServoLoop::Join() {
  if (thread_.joinable()) thread_.join();
  running_ = false;
  mesher_.Stop();
  mesher_running_ = false;
}

void ServoLoop::Pause() {
  if (!running_) return;
  pause_requested_ = true;
  while (running_ && !paused_) std::this_thread::sleep_for(std::chrono::microseconds(200));
}

void ServoLoop::Resume() { pause_requested_ = false; }

void ServoLoop::Run(uint64_t ticks) {
  if (clock_ == ClockMode::kRealtime) {
    scheduling_ = SetUpRealtime();
    std::string error;
    const std::vector<pid_t> device_path = rt::ThreadIdsNamed(device_path_threads_, &error);
    if (!error.empty()) scheduling_.note += "; device path threads unknown (" + error + ")";
    if (scheduling_.realtime_granted) {
      if (!device_path.empty()) {
        scheduling_.device_path_threads = rt::RaiseThreadsToFifo(device_path, kDevicePathFifoPriority, &error);
        scheduling_.note += "the " + std::to_string(scheduling_.device_path_threads) + " device path threads SCHED_FIFO " +
                            std::to_string(kDevicePathFifoPriority) +
                            (error.empty() ? std::string() : " (some refused: " + error + ")");
      }
    } else {
      // The unprivileged remedy: every other server thread (DDS's, the
      // publishers) yields to this one; the thread that started us stays,
      // so a restarted servo is created at nice 0 again, and so does the
      // device's path (a stale sample is a fault).
      const std::string slice = rt::RequestFairSlice(100000);
      if (!slice.empty()) scheduling_.note += "; short slice refused (" + slice + ")";
      std::vector<pid_t> keep = device_path;
      keep.push_back(starter_tid_);
      keep.push_back(rt::CurrentThreadId());
      const rt::ReniceResult rn = rt::ReniceThreadsExcept(keep, rt::kServerBackgroundNice);
      scheduling_.device_path_threads = static_cast<int>(device_path.size());
      if (rn.failed == 0) {
        scheduling_.others_nice = rt::kServerBackgroundNice;
        scheduling_.note += "; the server's other " + std::to_string(rn.reniced) + " threads at nice " +
                            std::to_string(rt::kServerBackgroundNice);
        if (!device_path.empty())
          scheduling_.note += ", the " + std::to_string(device_path.size()) + " device path threads at nice 0";
      } else {
        scheduling_.note += "; lowering the other threads failed (" + rn.error + ")";
      }
    }
  } else {
    scheduling_.note = "virtual clock: no real-time scheduling requested";
  }
  started_.store(true, std::memory_order_release);
  int64_t deadline = MonoNs();
  double virtual_now = state_.time_s;
  int64_t window_start_ns = deadline;
  uint64_t window_start_tick = tick_;
  while (!stop_ && (ticks == 0 || tick_ < ticks)) {
    if (pause_requested_) {
      device_.Write({});
      paused_ = true;
      while (pause_requested_ && !stop_) std::this_thread::sleep_for(std::chrono::microseconds(200));
      paused_ = false;
      deadline = MonoNs();
      virtual_now = state_.time_s;
      continue;
    }
    double now_s;
    if (clock_ == ClockMode::kRealtime) {
      deadline += kPeriodNs;
      // Sleep to just before the deadline, then spin the last stretch: the
      // kernel's wake-up latency (tens to hundreds of µs on a VM) lands in
      // the spin instead of in the period (the usual haptic-loop trade of a
      // few % of one core for timing).
      const int64_t target = deadline - spin_ns_;
      const timespec ts = ToTimespec(target);
      while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
      }
      int64_t wake = MonoNs();
      window_wake_lateness_.Record(static_cast<double>(wake - target) * 1e-3);
      spin_max_ns_ = std::max(spin_max_ns_, spin_ns_);
      spin_sum_ns_ += spin_ns_;
      ++spin_ticks_;
      while (wake < deadline) wake = MonoNs();
      // Period error: how far this wake-up is from the ideal 1 ms grid.
      const double error_us = std::abs(static_cast<double>(wake - deadline)) * 1e-3;
      period_error_.Record(error_us);
      window_period_error_.Record(error_us);
      now_s = static_cast<double>(wake - epoch_ns_) * 1e-9;
    } else {
      virtual_now += model_.dt_s;
      now_s = virtual_now;
    }
    const int64_t t0 = MonoNs();
    Tick(now_s);
    const int64_t t1 = MonoNs();
    compute_.Record(static_cast<double>(t1 - t0) * 1e-3);
    window_compute_.Record(static_cast<double>(t1 - t0) * 1e-3);
    if (clock_ == ClockMode::kRealtime && t1 > deadline + kPeriodNs) {
      ++overruns_;
      deadline = t1;  // skip, do not try to catch up with a burst of ticks
    }
    if (tick_ % kStatsWindowTicks == 0) {
      // Off the tick: five O(bins) scans and two resets, once a window.
      const int64_t now_ns = MonoNs();
      LoopStats s;
      s.ticks = tick_;
      s.overruns = overruns_;
      s.window_s = static_cast<double>(now_ns - window_start_ns) * 1e-9;
      s.window_end_ns = now_ns;
      s.rate_hz = s.window_s > 0 ? static_cast<double>(tick_ - window_start_tick) / s.window_s : 0.0;
      s.period_error_p50_us = window_period_error_.Quantile(0.5);
      s.period_error_p99_us = window_period_error_.Quantile(0.99);
      s.period_error_p999_us = window_period_error_.Quantile(0.999);
      s.period_error_max_us = window_period_error_.max_us();
      s.compute_p50_us = window_compute_.Quantile(0.5);
      s.compute_p99_us = window_compute_.Quantile(0.99);
      s.compute_max_us = window_compute_.max_us();
      if (clock_ == ClockMode::kRealtime) {
        s.wake_lateness_p99_us = window_wake_lateness_.Quantile(0.99);
        spin_ns_ = SpinAfterWindow(spin_model_, spin_ns_, static_cast<int64_t>(s.wake_lateness_p99_us * 1e3));
        window_wake_lateness_.Reset();
      }
      s.spin_us = static_cast<double>(spin_ns_) * 1e-3;
      s.dropped = commands_.dropped() + results_.dropped() + events_.dropped() + bricks_.dropped();
      s.tool_dropped = tool_samples_.dropped();
      s.fault = out_.fault;
      s.faults = state_.counters.device_faults;
      stats_.Store(s);
      window_period_error_.Reset();
      window_compute_.Reset();
      window_start_ns = now_ns;
      window_start_tick = tick_;
    }
  }
  device_.Write({});  // zero wrench first, whatever stopped us
  running_ = false;
}

void ServoLoop::RunInline(uint64_t ticks) {
  double now = state_.time_s;
  for (uint64_t k = 0; k < ticks; ++k) {
    now += model_.dt_s;
    Tick(now);
  }
}

void ServoLoop::Tick(double now_s) {
  ++tick_;
  // Between two ticks: the mesher's new bone collider, if one is ready
  // (pointer swaps; the replaced geometry goes back to be freed there).
  ColliderSwap sw;
  if (mesher_.TakeSwap(&sw)) {
    if (sw.base)
      mesher_.GiveBack(state_.contact->SwapMeshGeometry(state_.contact_bone_mesh, contact::MeshGeometryPtr(sw.base)).release());
    mesher_.GiveBack(state_.contact->SwapMeshGeometry(state_.contact_bores_mesh, contact::MeshGeometryPtr(sw.bores)).release());
    state_.bone_collider_drilled = true;
  }
  // Device in. A backend without a fresh sample leaves the last one: the
  // watchdog in SimStep judges its age.
  device_.Read(&in_.reading);
  in_.now_s = now_s;
  if (scripted_) in_.reading.time_s = now_s;  // a local device: sampled now
  in_.command = {};
  // One command at a time; a deferred one (device not trusted) is offered
  // again each tick before the next is taken from the queue.
  if (!command_pending_) command_pending_ = commands_.TryPop(&command_);
  if (command_pending_) {
    in_.command = command_.command;
  } else if (scripted_ && scripted_->CommandThisTick()) {
    in_.command = sim::ToSimCommand(*scripted_->CommandThisTick());
  }
  in_.X_W_hand.reset();
  if (hand_pose_.version() != hand_pose_version_) {
    Pose p;
    uint64_t v = 0;
    if (hand_pose_.TryLoad(&p, &v)) {
      in_.X_W_hand = p;
      hand_pose_version_ = v;
    }
  }

  sim::SimStep(model_, in_, &state_, &out_);
  device_.Write(out_.wrench);
  if (scripted_) scripted_->SetWireLength(state_.drill.wire_id > 0 ? state_.drill.free_length_m : 0.0);

  // A command waits for a trusted device at most 1 s, then is refused.
  const bool expired = out_.command_deferred && ++command_deferred_ticks_ >= 1000;
  if (command_pending_ && (!out_.command_deferred || expired)) {
    command_pending_ = false;
    command_deferred_ticks_ = 0;
    CommandResult r;
    r.command_id = command_.command_id;
    std::memcpy(r.client_id, command_.client_id, sizeof r.client_id);
    r.accepted = out_.command_accepted;
    CopyText(r.reason, sizeof r.reason,
             expired ? "the device has not been trusted for 1 s (stale, non-finite or jumping): command not applied"
                     : (out_.command_accepted ? "" : out_.command_reason));
    if (results_.TryPush(r)) tool_wake_.Notify();  // the publisher writes the reply
  }
  for (int i = 0; i < out_.event_count; ++i) {
    EventMessage e;
    e.event = out_.events[static_cast<size_t>(i)];
    e.seq = ++event_seq_;
    e.depth_m = out_.depth_m;
    e.p_W_tip_m = out_.p_W_tip_m;
    e.wire_axis_W = out_.wire_axis_W;
    e.incidence_rad = out_.incidence_rad;
    events_.TryPush(e);
    events_main_.TryPush(e);
  }
  if (out_.edited_brick_count > 0) {
    ++edit_seq_;
    BrickMessage b;
    b.edit_seq = edit_seq_;
    b.sim_time_s = now_s;
    for (int i = 0; i < out_.edited_brick_count; ++i) {
      b.id = out_.edited_bricks[static_cast<size_t>(i)];
      // The batch's removed bone rides on its last brick, so the consumer's
      // sum over what it popped is exact.
      const bool last = i + 1 == out_.edited_brick_count;
      b.batch_removed_m3 = last ? state_.counters.removed_bone_m3 - removed_reported_m3_ : 0.0;
      state_.volume.CopyBrick(b.id, b.voxels);
      if (bricks_.TryPush(b) && last) removed_reported_m3_ = state_.counters.removed_bone_m3;
      if (mesher_running_) mesher_.PushBrick(b);
    }
  }
  needs_maintenance_.store(state_.contact_tool_stale, std::memory_order_release);
  snapshot_.tick = tick_;
  snapshot_.sim_time_s = now_s;
  snapshot_.state = state_.fsm;
  snapshot_.out = out_;
  snapshot_.reading = in_.reading;
  snapshot_.wire_id = state_.drill.wire_id;
  snapshot_.wire_free_length_m = state_.drill.free_length_m;
  snapshot_.max_depth_m = state_.counters.max_depth_m;
  snapshot_.wires = state_.wires;
  snapshot_.active_bore = state_.drill.bore;
  snapshot_.X_W_hand = state_.X_W_hand;
  snapshot_.X_WV = state_.volume.X_WV();
  tool_.Store(snapshot_);

  const bool publish_tool = tick_ % tool_every_ == 0;
  if (publish_tool || tool_every_tick_) {
    ToolSample& t = tool_sample_;
    t.tick = tick_;
    t.sim_time_s = now_s;
    t.state = state_.fsm;
    t.publish_tool = publish_tool;
    t.X_W_cp = out_.X_W_cp;
    t.X_W_driller = out_.X_W_driller;
    t.V_W_cp = out_.V_W_cp;
    t.p_W_tip_m = out_.p_W_tip_m;
    t.wire_axis_W = out_.wire_axis_W;
    t.wrench = out_.wrench;
    t.drill_rpm = in_.reading.drill_rpm;
    t.drill_button = in_.reading.drill_button;
    t.lever_pressed = in_.reading.lever_pressed;
    t.wire_id = state_.drill.wire_id;
    t.wire_free_length_m = state_.drill.free_length_m;
    t.depth_m = out_.depth_m;
    t.thrust_N = out_.thrust_N;
    t.feed_mps = out_.feed_mps;
    t.tip_density_gcc = out_.tip_density_gcc;
    t.tip_tissue = out_.tip_tissue;
    t.incidence_rad = out_.incidence_rad;
    t.fault = out_.fault;
    t.force_limit_N = out_.force_limit_N;
    t.continuous_load = out_.continuous_load;
    t.input_seq = in_.reading.source_seq;
    t.input_stamp_ns = in_.reading.source_stamp_ns;
    if (tool_samples_.TryPush(t)) tool_wake_.Notify();
  }
}

}  // namespace kwsim::server
