// The unprivileged priority helpers: what they lower, what they keep, and
// that they never make a thread less nice than it was.
#include "common/rt/thread_priority.h"

#include <gtest/gtest.h>
#include <sys/resource.h>

#include <atomic>
#include <thread>

namespace kwsim::rt {
namespace {

// A thread that reports its id, optionally sets its own nice, and parks.
class Parked {
 public:
  explicit Parked(int own_nice) {
    thread_ = std::thread([this, own_nice] {
      if (own_nice != 0) setpriority(PRIO_PROCESS, static_cast<id_t>(CurrentThreadId()), own_nice);
      tid_ = CurrentThreadId();
      while (!release_) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    });
    while (tid_ == 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ~Parked() {
    release_ = true;
    thread_.join();
  }
  pid_t tid() const { return tid_; }

 private:
  std::atomic<pid_t> tid_{0};
  std::atomic<bool> release_{false};
  std::thread thread_;
};

TEST(ThreadPriority, EveryThreadButTheKeptOnesIsLoweredAndANicerOneIsLeftAlone) {
  const pid_t self = CurrentThreadId();
  const int self_before = ThreadNice(self);
  ASSERT_LT(self_before, 5) << "the test process already runs at nice " << self_before;
  Parked kept(0), lowered(0), nicer(12);
  ASSERT_EQ(ThreadNice(kept.tid()), self_before);
  ASSERT_EQ(ThreadNice(nicer.tid()), 12);

  const ReniceResult r = ReniceThreadsExcept({self, kept.tid()}, 5);
  EXPECT_EQ(r.failed, 0) << r.error;
  EXPECT_GE(r.reniced, 2);  // `lowered` and `nicer` at least (gtest may have more)
  EXPECT_EQ(ThreadNice(lowered.tid()), 5);
  EXPECT_EQ(ThreadNice(nicer.tid()), 12);  // never made less nice, even where the kernel would allow it (root)
  EXPECT_EQ(ThreadNice(kept.tid()), self_before);
  EXPECT_EQ(ThreadNice(self), self_before);
  // A thread created now inherits its creator's value: the kept caller's.
  Parked later(0);
  EXPECT_EQ(ThreadNice(later.tid()), self_before);
}

}  // namespace
}  // namespace kwsim::rt
