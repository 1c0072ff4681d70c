// The desk device's 1 kHz DeviceInput publisher (publisher.h).
#include "client/desk/publisher.h"

#include <pthread.h>
#include <sched.h>
#include <time.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "common/rt/thread_priority.h"

namespace kwsim::desk {
namespace {

kwsim_Vec3 ToIdl(const Vec3& v) { return {v.x(), v.y(), v.z()}; }

timespec ToTimespec(int64_t ns) {
  timespec t;
  t.tv_sec = static_cast<time_t>(ns / 1000000000);
  t.tv_nsec = static_cast<long>(ns % 1000000000);
  return t;
}

}  // namespace

int64_t MonotonicNs() noexcept {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

std::string RaiseThreadsExcept(std::initializer_list<pid_t> keep, int priority) {
  std::string error;
  const std::vector<pid_t> ids = rt::ThreadIdsExcept(keep, &error);
  if (!error.empty()) return "unchanged (" + error + ")";
  const int raised = rt::RaiseThreadsToFifo(ids, priority, &error);
  if (!error.empty()) return "at their nice value (SCHED_FIFO refused: " + error + ")";
  return "SCHED_FIFO " + std::to_string(priority) + " (" + std::to_string(raised) + ")";
}

DeskPublisher::DeskPublisher(const dds::Participant& participant, PublisherOptions options)
    : options_(std::move(options)), writer_(participant) {
  std::snprintf(sample_.device_id, sizeof sample_.device_id, "%s", options_.device_id.c_str());
  command_.Store(cmd_);
  status_.Store(st_);
}

DeskPublisher::~DeskPublisher() { Stop(); }

void DeskPublisher::Start() {
  Stop();
  stop_ = false;
  started_ = false;
  thread_ = std::thread([this] { Run(); });
  while (!started_.load(std::memory_order_acquire)) std::this_thread::sleep_for(std::chrono::microseconds(200));
}

void DeskPublisher::Stop() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
}

std::string DeskPublisher::scheduling() const {
  if (fifo_) return "SCHED_FIFO " + std::to_string(options_.fifo_priority);
  const pid_t tid = tid_.load();
  return "nice " + std::to_string(tid ? rt::ThreadNice(tid) : 0) + " (" + sched_note_ + ")";
}

void DeskPublisher::Tick(int64_t now_ns, int64_t late_ns) noexcept {
  st_.max_late_ns = std::max(st_.max_late_ns, late_ns);
  OperatorCommand c;
  if (command_.TryLoad(&c)) cmd_ = c;  // a store in progress: the previous command one tick longer
  const double period_s = 1.0 / options_.rate_hz;
  const double dt_s = last_tick_ns_ ? std::clamp(static_cast<double>(now_ns - last_tick_ns_) * 1e-9, 1e-4, 0.02)
                                    : period_s;
  last_tick_ns_ = now_ns;
  MotionState& m = st_.motion;
  StepMotion(options_.limits, cmd_, dt_s, &m);
  if (m.placed) {
    sample_.seq = st_.published + 1;
    sample_.pose.position_m = ToIdl(m.X_W_cp.p_m);
    sample_.pose.orientation = {m.X_W_cp.q.w(), m.X_W_cp.q.x(), m.X_W_cp.q.y(), m.X_W_cp.q.z()};
    sample_.velocity_mps = ToIdl(m.V_W_cp.v_mps);
    sample_.angular_velocity_radps = ToIdl(m.V_W_cp.w_radps);
    sample_.drill_rpm = m.rpm;
    sample_.drill_button = m.drill_button;
    sample_.lever_pressed = m.lever;
    const int64_t stamp = MonotonicNs();
    sample_.stamp_ns = static_cast<uint64_t>(stamp);
    try {
      writer_.Write(sample_);
      st_.max_write_ns = std::max(st_.max_write_ns, MonotonicNs() - stamp);
      ++st_.published;
      if (st_.published == 1) st_.first_stamp_ns = sample_.stamp_ns;
      st_.last_stamp_ns = sample_.stamp_ns;
      if (last_write_ns_) {
        const int64_t gap = stamp - last_write_ns_;
        if (gap > st_.max_gap_ns) {
          st_.max_gap_ns = gap;
          st_.worst_gap_at_ns = stamp;
        }
        if (gap > 2000000) ++st_.gaps_over_2ms;
        if (gap > 5000000) ++st_.gaps_over_5ms;
      }
      last_write_ns_ = stamp;
    } catch (...) {
      ++st_.write_errors;  // DDS refused the sample: the server's watchdog will see the gap
    }
  }
  status_.Store(st_);
}

void DeskPublisher::Run() {
  tid_ = rt::CurrentThreadId();
  sched_param sp{};
  sp.sched_priority = options_.fifo_priority;
  const int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
  fifo_ = rc == 0;
  if (!fifo_) {
    sched_note_ = std::string("SCHED_FIFO refused: ") + std::strerror(rc);
    const std::string slice = rt::RequestFairSlice(options_.fair_slice_ns);
    sched_note_ += slice.empty() ? "; fair slice " + std::to_string(options_.fair_slice_ns / 1000) + " us"
                                 : "; " + slice;
  }
  started_.store(true, std::memory_order_release);

  const int64_t period_ns = static_cast<int64_t>(1e9 / options_.rate_hz + 0.5);
  int64_t next_ns = MonotonicNs();
  while (!stop_.load(std::memory_order_relaxed)) {
    next_ns += period_ns;
    const timespec deadline = ToTimespec(next_ns);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &deadline, nullptr) == EINTR) {
    }
    const int64_t now = MonotonicNs();
    const int64_t late = now - next_ns;
    if (late > period_ns) {
      // Woke a period or more late: go on from now instead of bursting
      // through the missed deadlines (the samples would carry no news).
      ++st_.late_wakeups;
      next_ns = now;
    }
    Tick(now, late);
  }
}

}  // namespace kwsim::desk
