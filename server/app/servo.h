// The 1 kHz servo of kwsim-server (DESIGN section 3): read device → SimStep
// (FSM, fixture, feed, erosion, contact, saturation) → write device, on its
// own thread, paced by absolute-deadline sleeps (clock_nanosleep
// TIMER_ABSTIME) under SCHED_FIFO with mlockall where permitted, or as fast
// as possible in virtual time. Everything the other threads need leaves
// through lock-free SPSC queues and seqlocks; commands come in the same way.
//
// Thread: Start/Stop/Pause/Resume and the accessors marked non-RT from the
// main thread; Tick() runs only on the servo thread and is real-time safe
// (no allocation, no locks, no logging, no DDS).
#pragma once

#include <sys/types.h>

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "common/rt/histogram.h"
#include "common/rt/seqlock.h"
#include "common/rt/spsc_queue.h"
#include "common/rt/wake_signal.h"
#include "common/volume/volume.h"
#include "server/app/bone_mesher.h"
#include "server/app/brick_message.h"
#include "server/device/device.h"
#include "server/device/sim_device.h"
#include "server/sim/sim.h"
#include "server/app/spin_control.h"

namespace kwsim::server {

enum class ClockMode { kRealtime, kVirtual };

// The latest state of the tool, for ToolState and the terminal.
struct ToolSnapshot {
  uint64_t tick = 0;
  double sim_time_s = 0.0;
  physics::DrillState state = physics::DrillState::kFree;
  sim::SimOutput out;  // telemetry of the tick (plain values)
  device::DeviceReading reading;
  int wire_id = 0;
  double wire_free_length_m = 0.0;
  double max_depth_m = 0.0;
  // What the Scene shows of the state, so the comm thread never reads
  // SimState while the servo writes it.
  std::array<sim::PlacedWire, sim::kMaxPlacedWires> wires{};
  int active_bore = -1;
  Pose X_W_hand;
  Pose X_WV;
};

// One tick's state for ToolState and DeviceWrench, pushed every tick that
// is published (plain values; the publisher thread converts to IDL).
struct ToolSample {
  uint64_t tick = 0;
  double sim_time_s = 0.0;
  physics::DrillState state = physics::DrillState::kFree;
  bool publish_tool = false;  // this tick is one of ToolState's (every Nth)
  Pose X_W_cp;
  Pose X_W_driller;
  Twist V_W_cp;
  Vec3 p_W_tip_m = Vec3::Zero();
  Vec3 wire_axis_W = Vec3::UnitZ();
  Wrench wrench;
  double drill_rpm = 0.0;
  bool drill_button = false;
  bool lever_pressed = false;
  int wire_id = 0;
  double wire_free_length_m = 0.0;
  double depth_m = 0.0;
  double thrust_N = 0.0;
  double feed_mps = 0.0;
  double tip_density_gcc = 0.0;
  uint8_t tip_tissue = 0;
  double incidence_rad = 0.0;
  device::DeviceFault fault = device::DeviceFault::kNone;
  double force_limit_N = 0.0;
  double continuous_load = 0.0;
  uint64_t input_seq = 0;       // the remote sample this tick read (DeviceInput.seq)
  uint64_t input_stamp_ns = 0;  // and its stamp
};

// One event for the communication thread (FSM transitions and the rest).
struct EventMessage {
  sim::SimEvent event;
  uint64_t seq = 0;
  double depth_m = 0.0;
  Vec3 p_W_tip_m = Vec3::Zero();
  Vec3 wire_axis_W = Vec3::UnitZ();  // at the transition (the drilled axis at #2)
  double incidence_rad = 0.0;
};

// A command decoded at the edge, for the tick.
struct CommandMessage {
  sim::SimCommand command;
  uint64_t command_id = 0;
  char client_id[65] = {};
};

struct CommandResult {
  uint64_t command_id = 0;
  char client_id[65] = {};
  bool accepted = false;
  char reason[128] = {};
};

// Timing of the loop (published in ServerStatus): the quantiles, maxima and
// rate are over the last window of kStatsWindowTicks ticks; counts are totals.
struct LoopStats {
  uint64_t ticks = 0;
  uint64_t overruns = 0;  // ticks whose compute ran past the next deadline
  double window_s = 0;    // wall time the window covered (0: no window yet)
  int64_t window_end_ns = 0;  // CLOCK_MONOTONIC when it closed
  double period_error_p50_us = 0, period_error_p99_us = 0, period_error_p999_us = 0, period_error_max_us = 0;
  double compute_p50_us = 0, compute_p99_us = 0, compute_max_us = 0;
  double rate_hz = 0;     // ticks in the window / window_s
  double spin_us = 0;     // the spin before each deadline at the window's end (spin_control.h)
  double wake_lateness_p99_us = 0;   // how late the window's wake-ups were after the sleep's target
  uint64_t dropped = 0;   // command, result, event and brick pushes refused (consumer too slow)
  uint64_t tool_dropped = 0;  // ToolSamples refused (virtual clock outruns the publisher)
  device::DeviceFault fault = device::DeviceFault::kNone;
  uint64_t faults = 0;
};

struct SchedulingReport {
  bool realtime_granted = false;  // SCHED_FIFO
  bool memory_locked = false;     // mlockall
  // Without SCHED_FIFO: the nice value every other thread of the server was
  // raised to so the servo (nice 0) wins the CPU (0: not done).
  int others_nice = 0;
  // The threads that carry a remote device's samples to the servo (see
  // set_device_path_threads): how many were kept at the servo's side.
  int device_path_threads = 0;
  std::string note;               // why not, when not
};

class ServoLoop {
 public:
  // `scripted` is the simulated device when it is the backend: its operator's
  // commands feed the tick and it learns the wire length; its readings are
  // stamped with the servo clock.
  ServoLoop(const sim::SimModel& model, sim::SimState& state, device::HapticDevice& device, ClockMode clock,
            device::SimulatedDevice* scripted = nullptr);
  ~ServoLoop();

  // Non-RT. Starts the servo thread; `ticks` = 0 runs until Stop().
  void Start(uint64_t ticks = 0);
  // Non-RT. Renders zero wrench, stops the thread and joins it.
  void Stop();
  bool running() const { return running_.load(); }
  // Non-RT: holds the servo between ticks (zero wrench rendered), so the
  // main thread may change model or state (reset, load, parameters).
  void Pause();
  void Resume();
  // Wait until the thread has finished (ticks ran out or Stop()).
  void Join();

  const SchedulingReport& scheduling() const { return scheduling_; }
  // CLOCK_MONOTONIC nanoseconds at construction: the servo clock's zero.
  // Remote samples are stamped on the same clock (seconds since the epoch).
  int64_t epoch_ns() const { return epoch_ns_.load(std::memory_order_acquire); }

  // Queues (one producer and one consumer each).
  SpscQueue<CommandMessage, 64>& commands() { return commands_; }          // comm → servo
  SpscQueue<CommandResult, 64>& results() { return results_; }             // servo → publisher (replies)
  SpscQueue<EventMessage, 1024>& events() { return events_; }              // servo → comm
  SpscQueue<BrickMessage, 2048>& bricks() { return bricks_; }              // servo → comm
  SpscQueue<EventMessage, 1024>& events_for_main() { return events_main_; }  // servo → main (log, summary)
  SpscQueue<ToolSample, 512>& tool_samples() { return tool_samples_; }    // servo → ToolState publisher
  // Bumped after every tick that pushed a ToolSample or a CommandResult (the
  // publisher thread sleeps on it).
  WakeSignal& tool_wake() { return tool_wake_; }
  const Seqlock<ToolSnapshot>& tool() const { return tool_; }
  const Seqlock<LoopStats>& stats() const { return stats_; }
  // Tracked hand pose from the comm thread (latest wins).
  Seqlock<Pose>& hand_pose() { return hand_pose_; }

  // The simulation needs a non-real-time step between ticks (the contact
  // tool must be rebuilt for a new wire): the main thread pauses, calls
  // sim::RefreshContactTool and resumes.
  bool needs_maintenance() const { return needs_maintenance_.load(std::memory_order_acquire); }
  // Non-RT, before Start: ToolState every n-th tick (1 = every tick); with
  // `every_tick_for_wrench` a sample is pushed every tick for DeviceWrench.
  void set_tool_publication(uint32_t every_n_ticks, bool every_tick_for_wrench) {
    tool_every_ = every_n_ticks == 0 ? 1 : every_n_ticks;
    tool_every_tick_ = every_tick_for_wrench;
  }
  static constexpr uint64_t kStatsWindowTicks = 1000;
  // Non-RT, servo paused or stopped: the state was reset wholesale
  // (ResetSimState: its counters restarted, its volume is the model's
  // pristine one), so per-batch removal restarts from it and the bone
  // collider's mesher starts over. Its clock restarted too: the servo clock
  // follows it (real time as well).
  void OnStateReplaced();
  // Real-time clock: sleep to this long before each deadline, then spin.
  // Non-RT, before Start. Names of threads (pthread names) on the path of a
  // remote device's samples: the DDS receive and delivery threads and our
  // receiver. With SCHED_FIFO they run at kDevicePathFifoPriority, below the
  // servo and above every normal thread; without it they stay at nice 0
  // instead of joining the other threads at kServerBackgroundNice. A late
  // wake-up of any of them is a stale device, a fault.
  void set_device_path_threads(std::vector<std::string> names) { device_path_threads_ = std::move(names); }
  static constexpr int kServoFifoPriority = 80;
  static constexpr int kDevicePathFifoPriority = 70;
  // Non-RT, before Start: the spin's initial value and how it adapts
  // (spin_control.h; adaptive by default, fixed when model.adaptive is false).
  void set_spin(double initial_us, const SpinModel& model) {
    spin_ns_ = static_cast<int64_t>(initial_us * 1e3);
    spin_model_ = model;
  }
  // Non-RT, after the loop stopped: the largest spin it used.
  double spin_max_us() const { return static_cast<double>(spin_max_ns_) * 1e-3; }
  // ... and its mean over the real-time ticks: the CPU the spin cost, per period.
  double spin_mean_us() const {
    return spin_ticks_ ? static_cast<double>(spin_sum_ns_) * 1e-3 / static_cast<double>(spin_ticks_) : 0.0;
  }
  // Tests: runs ticks on the calling thread with the virtual clock.
  void RunInline(uint64_t ticks);

  // The bone collider's mesher (bone_mesher.h): runs while the servo does
  // (Start starts it; tests driving RunInline start it here).
  void StartBoneMesher();
  BoneMesherStats mesher_stats() const { return mesher_.stats(); }

  // Non-RT: full histograms, read after the loop stopped.
  const LatencyHistogram& period_error_histogram() const { return period_error_; }
  const LatencyHistogram& compute_histogram() const { return compute_; }

 private:
  void Run(uint64_t ticks);
  void Tick(double now_s);
  SchedulingReport SetUpRealtime();

  const sim::SimModel& model_;
  sim::SimState& state_;
  device::HapticDevice& device_;
  ClockMode clock_;
  device::SimulatedDevice* scripted_;
  std::atomic<int64_t> epoch_ns_{0};
  std::thread thread_;
  std::atomic<bool> running_{false};
  std::atomic<bool> stop_{false};
  std::atomic<bool> pause_requested_{false};
  std::atomic<bool> paused_{false};
  std::atomic<bool> needs_maintenance_{false};
  std::atomic<bool> started_{false};
  pid_t starter_tid_ = 0;  // the thread that called Start: it keeps its priority
  int64_t spin_ns_ = 100000;  // 100 µs to start with: see set_spin
  SpinModel spin_model_;
  int64_t spin_max_ns_ = 0;
  int64_t spin_sum_ns_ = 0;
  uint64_t spin_ticks_ = 0;
  SchedulingReport scheduling_;
  std::vector<std::string> device_path_threads_;
  BoneMesherThread mesher_;
  bool mesher_running_ = false;

  SpscQueue<CommandMessage, 64> commands_;
  SpscQueue<CommandResult, 64> results_;
  SpscQueue<EventMessage, 1024> events_;
  SpscQueue<EventMessage, 1024> events_main_;
  SpscQueue<BrickMessage, 2048> bricks_;
  SpscQueue<ToolSample, 512> tool_samples_;
  WakeSignal tool_wake_;
  uint32_t tool_every_ = 4;
  bool tool_every_tick_ = false;
  Seqlock<ToolSnapshot> tool_;
  Seqlock<LoopStats> stats_;
  Seqlock<Pose> hand_pose_;
  uint64_t hand_pose_version_ = 0;

  // Servo-thread state.
  sim::SimInput in_;
  CommandMessage command_;       // the command being applied (kept while deferred)
  bool command_pending_ = false;
  uint32_t command_deferred_ticks_ = 0;
  sim::SimOutput out_;
  ToolSnapshot snapshot_;
  ToolSample tool_sample_;
  LatencyHistogram period_error_;  // since start (summary, benchmarks)
  LatencyHistogram compute_;
  LatencyHistogram window_period_error_;  // the current stats window
  LatencyHistogram window_compute_;
  LatencyHistogram window_wake_lateness_;  // wake-up after the sleep's target, this window
  double removed_reported_m3_ = 0.0;  // counters.removed_bone_m3 at the last batch
  uint64_t overruns_ = 0;
  uint64_t event_seq_ = 0;
  uint64_t edit_seq_ = 0;
  uint64_t tick_ = 0;
};

const char* ToString(ClockMode mode);

}  // namespace kwsim::server
