// The machine's own scheduling noise, measured beside a servo under test.
//
// On a VM the host deschedules the vCPUs now and then: an idle 1 ms sleeper
// here, even under SCHED_FIFO, wakes more than 1 ms late a few times a
// second. A servo figure (overruns, period error) is therefore judged against
// what a probe sleeping the servo's way measured over the same seconds, not
// against a fixed number that the host's mood exceeds. Stalls come in
// bursts, so a windowed figure is compared over the servo's own window
// (ServerStatus.stats_window_end_ns and stats_window_s, CLOCK_MONOTONIC).
// The host stalls one vCPU at a time (a servo with 32 late ticks beside a
// probe with none on the other vCPU), so there is one probe per CPU, pinned,
// and the figures are the worst CPU's.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <thread>
#include <vector>

namespace kwsim::test {

class StallProbe {
 public:
  struct Figures {
    uint64_t wakeups = 0;
    uint64_t late_over_1ms = 0;  // the servo's overrun rule: woken more than a period late
    double p99_us = 0.0;         // period error (wake - deadline) at the 99th percentile
    double max_us = 0.0;         // and the worst one
    bool realtime = false;       // ran under SCHED_FIFO (priority 79, one below the servo's)
    int cpus = 0;                // probes (one per CPU this process may run on)
  };

  // Starts a thread per CPU that sleeps to 100 µs before each absolute 1 ms
  // deadline and spins the rest, as the servo does. Records up to max_s seconds.
  explicit StallProbe(double max_s = 120.0);
  ~StallProbe();
  StallProbe(const StallProbe&) = delete;
  StallProbe& operator=(const StallProbe&) = delete;

  // Stops the thread; figures over every wake-up.
  Figures Stop();
  // After Stop: the worst CPU's figures over the wake-ups whose deadline
  // fell in [begin_ns, end_ns] of CLOCK_MONOTONIC (wakeups: the fewest).
  Figures Between(int64_t begin_ns, int64_t end_ns) const;

 private:
  struct Wake {
    int64_t deadline_ns;
    int64_t late_ns;
  };
  struct Cpu {
    int cpu = 0;
    bool realtime = false;
    std::vector<Wake> wakes;  // reserved up front: a probe allocates nothing while it runs
    std::thread thread;
  };
  void Run(Cpu* c);
  Figures Of(const Cpu& c, int64_t begin_ns, int64_t end_ns) const;
  std::atomic<bool> stop_{false};
  std::vector<std::unique_ptr<Cpu>> cpus_;
};

}  // namespace kwsim::test
