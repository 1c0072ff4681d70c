#include "tests/support/stall_probe.h"

#include <pthread.h>
#include <sched.h>
#include <time.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <limits>

namespace kwsim::test {
namespace {

int64_t MonoNs() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

constexpr int64_t kPeriodNs = 1000000, kSpinNs = 100000;

}  // namespace

StallProbe::StallProbe(double max_s) {
  cpu_set_t allowed;
  CPU_ZERO(&allowed);
  sched_getaffinity(0, sizeof allowed, &allowed);
  for (int cpu = 0; cpu < CPU_SETSIZE; ++cpu) {
    if (!CPU_ISSET(cpu, &allowed)) continue;
    auto c = std::make_unique<Cpu>();
    c->cpu = cpu;
    c->wakes.reserve(static_cast<size_t>(max_s * 1000.0) + 1);
    cpus_.push_back(std::move(c));
  }
  for (auto& c : cpus_) c->thread = std::thread([this, p = c.get()] { Run(p); });
}

StallProbe::~StallProbe() { Stop(); }

void StallProbe::Run(Cpu* c) {
  cpu_set_t one;
  CPU_ZERO(&one);
  CPU_SET(c->cpu, &one);
  pthread_setaffinity_np(pthread_self(), sizeof one, &one);
  sched_param sp{};
  sp.sched_priority = 79;
  c->realtime = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
  int64_t deadline = MonoNs();
  while (!stop_.load(std::memory_order_relaxed) && c->wakes.size() < c->wakes.capacity()) {
    deadline += kPeriodNs;
    const int64_t wake_at = deadline - kSpinNs;
    const timespec ts{static_cast<time_t>(wake_at / 1000000000), static_cast<long>(wake_at % 1000000000)};
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    }
    int64_t now = MonoNs();
    while (now < deadline) now = MonoNs();
    c->wakes.push_back({deadline, now - deadline});
    if (now - deadline > kPeriodNs) deadline = now;  // skip, as the servo does
  }
}

StallProbe::Figures StallProbe::Stop() {
  stop_ = true;
  for (auto& c : cpus_)
    if (c->thread.joinable()) c->thread.join();
  return Between(std::numeric_limits<int64_t>::min(), std::numeric_limits<int64_t>::max());
}

StallProbe::Figures StallProbe::Between(int64_t begin_ns, int64_t end_ns) const {
  Figures worst;
  worst.wakeups = std::numeric_limits<uint64_t>::max();
  for (const auto& c : cpus_) {
    const Figures f = Of(*c, begin_ns, end_ns);
    worst.wakeups = std::min(worst.wakeups, f.wakeups);
    worst.late_over_1ms = std::max(worst.late_over_1ms, f.late_over_1ms);
    worst.p99_us = std::max(worst.p99_us, f.p99_us);
    worst.max_us = std::max(worst.max_us, f.max_us);
    worst.realtime = worst.realtime || f.realtime;
    ++worst.cpus;
  }
  if (cpus_.empty()) worst.wakeups = 0;
  return worst;
}

StallProbe::Figures StallProbe::Of(const Cpu& c, int64_t begin_ns, int64_t end_ns) const {
  Figures f;
  f.realtime = c.realtime;
  std::vector<double> late_us;
  late_us.reserve(c.wakes.size());
  for (const Wake& w : c.wakes) {
    if (w.deadline_ns < begin_ns || w.deadline_ns > end_ns) continue;
    ++f.wakeups;
    if (w.late_ns > kPeriodNs) ++f.late_over_1ms;
    late_us.push_back(static_cast<double>(w.late_ns) * 1e-3);
    f.max_us = std::max(f.max_us, late_us.back());
  }
  if (!late_us.empty()) {
    const size_t k = std::min(late_us.size() - 1, static_cast<size_t>(0.99 * static_cast<double>(late_us.size())));
    std::nth_element(late_us.begin(), late_us.begin() + static_cast<std::ptrdiff_t>(k), late_us.end());
    f.p99_us = late_us[k];
  }
  return f;
}

}  // namespace kwsim::test
