// The machine's own scheduling noise, measured beside a servo under test.
//
// On a VM the host deschedules the vCPUs now and then: an idle 1 ms sleeper
// here, even under SCHED_FIFO, wakes more than 1 ms late a few times a
// second. A servo figure (overruns, period error) is therefore judged against
// what a probe sleeping the servo's way measured over the same seconds, not
// against a fixed number that the host's mood exceeds.
#pragma once

#include <atomic>
#include <cstdint>
#include <thread>
#include <vector>

namespace kwsim::test {

class StallProbe {
 public:
  struct Figures {
    uint64_t wakeups = 0;
    uint64_t late_over_1ms = 0;  // the servo's overrun rule: woken more than a period late
    double p99_us = 0.0;         // period error over the last 1000 wake-ups (the servo's window)
    bool realtime = false;       // ran under SCHED_FIFO (priority 79, one below the servo's)
  };

  // Starts a thread that sleeps to 100 µs before each absolute 1 ms deadline
  // and spins the rest, as the servo does.
  StallProbe();
  ~StallProbe();
  StallProbe(const StallProbe&) = delete;
  StallProbe& operator=(const StallProbe&) = delete;

  Figures Stop();

 private:
  void Run();
  std::atomic<bool> stop_{false};
  Figures figures_;
  std::vector<double> window_us_ = std::vector<double>(1000, 0.0);
  std::thread thread_;
};

}  // namespace kwsim::test
