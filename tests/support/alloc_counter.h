// Counts heap allocations (every form of global operator new, and malloc,
// calloc, realloc, posix_memalign, aligned_alloc and memalign — except under
// AddressSanitizer, whose allocator owns those — on every thread, or on the
// constructing one) while an
// AllocationCounter is alive: the "limit_malloc" guard of the real-time
// tests. Linking kwsim_test_alloc replaces the global operator new/delete and
// the C allocator of that test binary, so each allocation test is a binary of
// its own.
// Test-only.
#pragma once

namespace kwsim::test {

class AllocationCounter {
 public:
  // kThisThread: only what the constructing thread allocates (a servo tick
  // while its helper threads work beside it); destroy it on that thread.
  enum class Scope { kEveryThread, kThisThread };
  explicit AllocationCounter(Scope scope = Scope::kEveryThread);  // resets the count and starts counting
  ~AllocationCounter();                                           // stops counting
  AllocationCounter(const AllocationCounter&) = delete;
  AllocationCounter& operator=(const AllocationCounter&) = delete;
  long Count() const;    // allocations since construction
  // Whether malloc and friends are counted in this build (not under ASan).
  static bool CountsMalloc();

 private:
  Scope scope_;
};

}  // namespace kwsim::test
