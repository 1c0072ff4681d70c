#include "tests/support/alloc_counter.h"

#include <atomic>
#include <cstddef>
#include <cstdlib>
#include <new>

// Under AddressSanitizer its own allocator owns malloc/free (and memory its
// interceptors hand out is freed through free), so only operator new is
// counted there; in every other build malloc, calloc, realloc and the aligned
// forms are counted too — Bullet allocates through btAlignedAlloc, which is
// malloc.
#if defined(__SANITIZE_ADDRESS__)
#define KWSIM_COUNT_MALLOC 0
#else
#define KWSIM_COUNT_MALLOC 1
#endif

#if KWSIM_COUNT_MALLOC
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
void __libc_free(void*);
}
#endif

namespace {

std::atomic<long> g_allocations{0};
std::atomic<bool> g_counting{false};
thread_local bool t_counting = false;  // constant-initialised: no allocation to reach it

inline void CountOne() {
  if (t_counting || g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
}

void* RawAlloc(std::size_t size, std::size_t align) {
#if KWSIM_COUNT_MALLOC
  return align <= alignof(std::max_align_t) ? __libc_malloc(size) : __libc_memalign(align, size);
#else
  void* p = nullptr;
  if (align <= alignof(std::max_align_t)) return std::malloc(size);
  return posix_memalign(&p, align, size) == 0 ? p : nullptr;
#endif
}

void* Allocate(std::size_t size, std::size_t align) {
  CountOne();
  if (size == 0) size = 1;
  return RawAlloc(size, align);
}

// Out of line, so that the compiler never sees a malloc paired with an
// operator delete (-Wmismatched-new-delete): here they do match.
[[gnu::noinline]] void Deallocate(void* p) noexcept {
#if KWSIM_COUNT_MALLOC
  __libc_free(p);
#else
  std::free(p);
#endif
}

void* AllocateOrThrow(std::size_t n, std::size_t align) {
  void* p = Allocate(n, align);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}

}  // namespace

#if KWSIM_COUNT_MALLOC
// The C allocator, counted the same way (glibc's own entry points behind).
extern "C" {
void* malloc(std::size_t n) {
  CountOne();
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t size) {
  CountOne();
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t n) {
  CountOne();
  return __libc_realloc(p, n);
}
void free(void* p) { __libc_free(p); }
int posix_memalign(void** out, std::size_t align, std::size_t n) {
  CountOne();
  void* p = __libc_memalign(align, n);
  if (p == nullptr) return 12;  // ENOMEM
  *out = p;
  return 0;
}
void* aligned_alloc(std::size_t align, std::size_t n) {
  CountOne();
  return __libc_memalign(align, n);
}
void* memalign(std::size_t align, std::size_t n) {
  CountOne();
  return __libc_memalign(align, n);
}
}
#endif

namespace kwsim::test {

AllocationCounter::AllocationCounter(Scope scope) : scope_(scope) {
  g_allocations = 0;
  if (scope_ == Scope::kEveryThread) {
    g_counting = true;
  } else {
    t_counting = true;
  }
}
AllocationCounter::~AllocationCounter() {
  if (scope_ == Scope::kEveryThread) {
    g_counting = false;
  } else {
    t_counting = false;
  }
}
long AllocationCounter::Count() const { return g_allocations.load(); }
bool AllocationCounter::CountsMalloc() { return KWSIM_COUNT_MALLOC != 0; }

}  // namespace kwsim::test

void* operator new(std::size_t n) { return AllocateOrThrow(n, alignof(std::max_align_t)); }
void* operator new[](std::size_t n) { return AllocateOrThrow(n, alignof(std::max_align_t)); }
void* operator new(std::size_t n, std::align_val_t a) { return AllocateOrThrow(n, static_cast<std::size_t>(a)); }
void* operator new[](std::size_t n, std::align_val_t a) { return AllocateOrThrow(n, static_cast<std::size_t>(a)); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept { return Allocate(n, alignof(std::max_align_t)); }
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept { return Allocate(n, alignof(std::max_align_t)); }
void operator delete(void* p) noexcept { Deallocate(p); }
void operator delete[](void* p) noexcept { Deallocate(p); }
void operator delete(void* p, std::size_t) noexcept { Deallocate(p); }
void operator delete[](void* p, std::size_t) noexcept { Deallocate(p); }
void operator delete(void* p, std::align_val_t) noexcept { Deallocate(p); }
void operator delete[](void* p, std::align_val_t) noexcept { Deallocate(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { Deallocate(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { Deallocate(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { Deallocate(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { Deallocate(p); }
