#include "tests/support/stall_probe.h"

#include <pthread.h>
#include <sched.h>
#include <time.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>

namespace kwsim::test {
namespace {

int64_t MonoNs() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

}  // namespace

StallProbe::StallProbe() : thread_([this] { Run(); }) {}

StallProbe::~StallProbe() {
  if (thread_.joinable()) Stop();
}

void StallProbe::Run() {
  sched_param sp{};
  sp.sched_priority = 79;
  figures_.realtime = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
  constexpr int64_t kPeriodNs = 1000000, kSpinNs = 100000;
  int64_t deadline = MonoNs();
  size_t slot = 0;
  while (!stop_.load(std::memory_order_relaxed)) {
    deadline += kPeriodNs;
    const int64_t wake_at = deadline - kSpinNs;
    const timespec ts{static_cast<time_t>(wake_at / 1000000000), static_cast<long>(wake_at % 1000000000)};
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    }
    int64_t now = MonoNs();
    while (now < deadline) now = MonoNs();
    const int64_t late = now - deadline;
    window_us_[slot] = static_cast<double>(late) * 1e-3;
    slot = (slot + 1) % window_us_.size();
    ++figures_.wakeups;
    if (late > kPeriodNs) {
      ++figures_.late_over_1ms;
      deadline = now;  // skip, as the servo does
    }
  }
}

StallProbe::Figures StallProbe::Stop() {
  stop_ = true;
  thread_.join();
  const size_t n = std::min<size_t>(window_us_.size(), figures_.wakeups);
  std::vector<double> w(window_us_.begin(), window_us_.begin() + static_cast<std::ptrdiff_t>(n));
  if (!w.empty()) {
    const size_t k = std::min(w.size() - 1, static_cast<size_t>(0.99 * static_cast<double>(w.size())));
    std::nth_element(w.begin(), w.begin() + static_cast<std::ptrdiff_t>(k), w.end());
    figures_.p99_us = w[k];
  }
  return figures_;
}

}  // namespace kwsim::test
