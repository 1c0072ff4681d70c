// The desk device's DeviceInput stream: a dedicated thread that wakes on
// absolute deadlines (clock_nanosleep TIMER_ABSTIME, 1 kHz by default),
// takes the operator's latest command from a seqlock, steps the kinematics
// (motion.h) over the time since its last wake-up and writes one
// kwsim_DeviceInput (seq +1 per sample, stamp_ns on CLOCK_MONOTONIC). What
// it sent goes back to the UI through a second seqlock.
//
// Thread: SetCommand from one input thread (the main thread), status() from
// any; the loop runs on its own thread. Real-time safe: the loop (no lock,
// no allocation of ours; Cyclone's dds_write is the one call it does not
// control). Start/Stop: non-real-time.
#pragma once

#include <sys/types.h>

#include <atomic>
#include <cstdint>
#include <initializer_list>
#include <string>
#include <thread>

#include "client/desk/motion.h"
#include "common/dds/endpoint.h"
#include "common/rt/seqlock.h"
#include "kwsim.h"

namespace kwsim::desk {

struct PublisherOptions {
  std::string device_id = "desk";  // DeviceInput key (the server takes any)
  double rate_hz = 1000.0;
  MotionLimits limits;
  int fifo_priority = 70;          // SCHED_FIFO when granted (below the servo's 80)
  int64_t fair_slice_ns = 100000;  // else: a short EEVDF slice, so a wake-up is picked promptly
};

// What the loop reports (seqlock snapshot).
struct PublisherStatus {
  MotionState motion;
  uint64_t published = 0;         // samples written (= the last seq)
  uint64_t first_stamp_ns = 0;    // stamp of sample 1, and of the newest
  uint64_t last_stamp_ns = 0;
  int64_t max_gap_ns = 0;         // between consecutive samples
  uint64_t gaps_over_2ms = 0;
  uint64_t gaps_over_5ms = 0;     // each would have made the server call the device stale
  uint64_t late_wakeups = 0;      // woke more than one period after the deadline (no catch-up burst follows)
  int64_t max_late_ns = 0;        // wake-up after the deadline, worst
  int64_t max_write_ns = 0;       // one dds_write, worst
  int64_t worst_gap_at_ns = 0;    // stamp of the sample that ended the longest gap
  uint64_t write_errors = 0;
};

class DeskPublisher {
 public:
  // The writer is created on `participant` (which must outlive this).
  DeskPublisher(const dds::Participant& participant, PublisherOptions options);
  ~DeskPublisher();
  DeskPublisher(const DeskPublisher&) = delete;
  DeskPublisher& operator=(const DeskPublisher&) = delete;

  void Start();
  void Stop();
  // Input thread: the command the next ticks apply.
  void SetCommand(const OperatorCommand& c) noexcept { command_.Store(c); }
  PublisherStatus status() const noexcept { return status_.Load(); }
  pid_t thread_id() const noexcept { return tid_.load(); }
  // How the thread is scheduled ("SCHED_FIFO 70", or the nice value and why not FIFO); after Start.
  std::string scheduling() const;
  int matched_readers() const { return writer_.MatchedReaders(); }

  // One wake-up of the loop at `now_ns` (CLOCK_MONOTONIC), exposed for the
  // allocation test: command, step, write, statistics.
  // `late_ns`: how long after its deadline the loop woke.
  void Tick(int64_t now_ns, int64_t late_ns = 0) noexcept;

 private:
  void Run();

  PublisherOptions options_;
  dds::Writer<kwsim_DeviceInput> writer_;
  Seqlock<OperatorCommand> command_;
  Seqlock<PublisherStatus> status_;
  // Loop-owned.
  OperatorCommand cmd_;
  PublisherStatus st_;
  kwsim_DeviceInput sample_{};
  int64_t last_tick_ns_ = 0;
  int64_t last_write_ns_ = 0;
  std::atomic<bool> stop_{false};
  std::atomic<pid_t> tid_{0};
  std::atomic<bool> fifo_{false};
  std::string sched_note_;  // written by the thread before `started_`
  std::atomic<bool> started_{false};
  std::thread thread_;
};

int64_t MonotonicNs() noexcept;

// Every thread of this process but `keep` to SCHED_FIFO `priority` (the DDS
// threads beside the publisher); "SCHED_FIFO 60 (n threads)" or why not.
std::string RaiseThreadsExcept(std::initializer_list<pid_t> keep, int priority);

}  // namespace kwsim::desk
