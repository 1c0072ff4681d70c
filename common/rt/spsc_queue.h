// Lock-free single-producer single-consumer ring buffer of trivially
// copyable values, sized at compile time. Thread: exactly one producer thread
// calls TryPush, exactly one consumer thread calls TryPop. Real-time safe:
// yes (no allocation, no locks, wait-free). A full queue refuses the push and
// counts it, so the servo never blocks on a slow consumer.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <type_traits>

namespace kwsim {

template <typename T, size_t Capacity>
class SpscQueue {
  // Plain values: nothing to destroy, no pointers to own. (Eigen's fixed-size
  // types are not formally trivially copyable but copy as their bytes.)
  static_assert(std::is_trivially_destructible_v<T>, "SpscQueue holds plain values");
  static_assert((Capacity & (Capacity - 1)) == 0 && Capacity >= 2, "capacity must be a power of two");

 public:
  bool TryPush(const T& value) noexcept {
    const size_t head = head_.load(std::memory_order_relaxed);
    if (head - tail_cache_ == Capacity) {
      tail_cache_ = tail_.load(std::memory_order_acquire);
      if (head - tail_cache_ == Capacity) {
        dropped_.fetch_add(1, std::memory_order_relaxed);
        return false;
      }
    }
    slots_[head & (Capacity - 1)] = value;
    head_.store(head + 1, std::memory_order_release);
    return true;
  }

  bool TryPop(T* out) noexcept {
    const size_t tail = tail_.load(std::memory_order_relaxed);
    if (tail == head_cache_) {
      head_cache_ = head_.load(std::memory_order_acquire);
      if (tail == head_cache_) return false;
    }
    *out = slots_[tail & (Capacity - 1)];
    tail_.store(tail + 1, std::memory_order_release);
    return true;
  }

  // Any thread: nothing was queued at the moment of the call.
  bool empty() const noexcept { return head_.load(std::memory_order_acquire) == tail_.load(std::memory_order_acquire); }

  // Pushes refused because the queue was full (any thread may read).
  uint64_t dropped() const noexcept { return dropped_.load(std::memory_order_relaxed); }
  static constexpr size_t capacity() { return Capacity; }

 private:
  alignas(64) std::atomic<size_t> head_{0};
  size_t tail_cache_ = 0;  // producer's view of tail_
  alignas(64) std::atomic<size_t> tail_{0};
  size_t head_cache_ = 0;  // consumer's view of head_
  alignas(64) std::atomic<uint64_t> dropped_{0};
  std::array<T, Capacity> slots_{};
};

}  // namespace kwsim
