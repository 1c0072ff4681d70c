// A counter one thread bumps and another sleeps on (Linux futex): the servo
// wakes its publisher thread without a lock and without waiting for it.
// Thread: Notify from one producer thread; Wait from one consumer thread.
// Real-time safe: Notify yes — an atomic increment plus, only while the
// consumer sleeps, one FUTEX_WAKE system call, which never blocks; Wait no.
#pragma once

#include <linux/futex.h>
#include <sys/syscall.h>
#include <time.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdint>

namespace kwsim {

class WakeSignal {
 public:
  // The value to pass to Wait: read it before checking for work.
  uint32_t Current() const noexcept { return count_.load(std::memory_order_acquire); }

  void Notify() noexcept {
    // seq_cst on both sides (Dekker): either the sleeper sees the new count
    // or the notifier sees the sleeper; the kernel rechecks the word as well.
    count_.fetch_add(1, std::memory_order_seq_cst);
    if (sleeping_.load(std::memory_order_seq_cst)) {
      syscall(SYS_futex, reinterpret_cast<uint32_t*>(&count_), FUTEX_WAKE_PRIVATE, 1, nullptr, nullptr, 0);
    }
  }

  // Sleeps until the count differs from `seen` or the timeout passes.
  void Wait(uint32_t seen, std::chrono::nanoseconds timeout) noexcept {
    sleeping_.store(true, std::memory_order_seq_cst);
    if (count_.load(std::memory_order_seq_cst) == seen) {
      timespec ts{static_cast<time_t>(timeout.count() / 1000000000), static_cast<long>(timeout.count() % 1000000000)};
      syscall(SYS_futex, reinterpret_cast<uint32_t*>(&count_), FUTEX_WAIT_PRIVATE, seen, &ts, nullptr, 0);
    }
    sleeping_.store(false, std::memory_order_relaxed);
  }

 private:
  static_assert(sizeof(std::atomic<uint32_t>) == sizeof(uint32_t), "futex word");
  alignas(64) std::atomic<uint32_t> count_{0};
  std::atomic<bool> sleeping_{false};
};

}  // namespace kwsim
