// The DDS side of kwsim-server (docs/protocol.md is the contract). Three
// threads, none of them real-time:
// - the publisher sleeps on the servo's wake signal and writes every queued
//   tick's ToolState (every Nth tick), with a remote device its DeviceWrench,
//   and the servo's command results as CommandReply, so no tick is skipped
//   and no reply waits on a poll;
// - the receiver sleeps on one waitset over Command, DeviceInput and HandPose
//   and handles each sample as it arrives (validated at the edge; malformed
//   commands and XRAY_SHOT are answered here, reset/load/parameters go to
//   the main thread, the rest to the servo);
// - the communication thread drains the servo's events and edited bricks
//   every 0.5 ms (FsmTransition, VolumeChunk + VoxelEdit with the content
//   hash), writes Scene and ServerStatus, and republishes the volume after
//   a RESET while the servo runs on; for COMMAND_EXPORT_VOLUME it copies its
//   mirror of the volume (and the wires in the bone from the servo's
//   snapshot) for
// - the export worker, which writes the files (volume_export_job.h) and
//   replies: neither the servo nor the publishing waits on file I/O.
// They talk to the servo only through its queues and seqlocks (servo.h).
//
// Thread: Start/Stop/Republish/WaitControl/Reply from the main thread.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "common/dds/participant.h"
#include "server/app/remote_device.h"
#include "server/app/servo.h"

namespace kwsim::server {

// The receiver thread's name (commands, DeviceInput, HandPose).
inline constexpr const char* kReceiverThreadName = "kwsim-rx";

// The threads a remote device's samples pass on their way to the servo:
// Cyclone's receive threads (one "recv", or per-socket "recvUC"/"recvMC"),
// its user-data delivery queue, and our receiver (ServoLoop::set_device_path_threads).
inline std::vector<std::string> DevicePathThreadNames() {
  return {"recv", "recvUC", "recvMC", "dq.user", kReceiverThreadName};
}

struct CommOptions {
  std::string dds_config;       // empty: the loopback profile
  std::string naming;           // DDS names, "kwsim" | "ros2"; empty: $KWSIM_DDS_NAMING (common/dds/naming.h)
  bool wait_for_start = false;  // START_SESSION accepted from the first command (--wait-for-start)
  uint32_t domain = 0;
  uint32_t toolstate_every_ticks = 4;  // ToolState carries every Nth tick (4: 250 Hz)
  RemoteDevice* remote = nullptr;  // set when --device remote
  ClockMode clock = ClockMode::kVirtual;
  uint64_t session_id = 0;      // random per process (Scene, ServerStatus)
  std::string export_dir;       // COMMAND_EXPORT_VOLUME with an empty text writes here (--export-dir)
};

// A command the servo cannot take inside a tick (reset, load, parameters):
// the main thread pauses the servo and applies it.
struct ControlRequest {
  enum class Kind { kReset, kLoadScenario, kSetParameter } kind = Kind::kReset;
  std::string text;
  double value = 0.0;
  uint64_t command_id = 0;
  std::string client_id;
};

// Where the servo is in the run (ServerStatus.phase).
enum class ServoPhase { kWaiting, kRunning, kFinished };

class CommBridge {
 public:
  CommBridge(const CommOptions& options, const sim::SimModel& model, const sim::SimState& state, ServoLoop& servo);
  ~CommBridge();
  // Publishes Scene and every stored brick (attempt 1), then starts the threads.
  void Start();
  void Stop();
  // Main thread: waits up to `timeout` for a control request (true: *out set).
  bool WaitControl(ControlRequest* out, std::chrono::milliseconds timeout);
  // Any thread: a parameter the Scene shows changed (a new Scene follows).
  void SceneChanged();
  // Any thread.
  void Reply(uint64_t command_id, const std::string& client_id, bool accepted, const std::string& reason);
  // Main thread, servo paused or stopped: a new attempt (RESET, or
  // LOAD_SCENARIO with the new model, state and servo). Stops the threads,
  // publishes the new Scene and volume, and starts them on `servo`.
  void Republish(const sim::SimModel& model, const sim::SimState& state, ServoLoop& servo);
  // Any thread.
  void SetPhase(ServoPhase phase);
  // Main thread, --wait-for-start: from the first call on COMMAND_START_SESSION
  // is accepted (once); waits up to `timeout` for it. True: it came, with the
  // trainee id (may be empty) in *trainee_id.
  bool WaitStartSession(std::string* trainee_id, std::chrono::milliseconds timeout);
  uint64_t volume_hash() const { return volume_hash_.load(); }
  uint64_t toolstate_published() const { return toolstate_published_.load(); }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::atomic<uint64_t> volume_hash_{0};
  std::atomic<uint64_t> toolstate_published_{0};
};

}  // namespace kwsim::server
