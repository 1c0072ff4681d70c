#pragma once
// Scheduling priority without privilege.
//
// The servo asks for SCHED_FIFO; where that is refused (no CAP_SYS_NICE, no
// rtprio in limits.conf) it competes with every other thread on the machine
// at equal CFS weight, and on a 2-core haptic PC the clients' bursts (a
// volume decode, a DRR) then cost it whole periods. Raising a nice value
// needs no privilege, so the unprivileged remedy is to lower everything but
// the servo: the server's other threads, and each client process on the
// same PC (README, "Priorities on the haptic PC").

#include <sys/types.h>

#include <cstdint>
#include <string>
#include <vector>

namespace kwsim::rt {

// The nice values the processes use when the servo runs without SCHED_FIFO:
// the server's non-servo threads above the servo (0), clients above those,
// so the servo's ToolState publisher still outruns its subscribers.
inline constexpr int kServerBackgroundNice = 5;
inline constexpr int kClientNice = 10;

// The calling thread's kernel id.
pid_t CurrentThreadId();

struct ReniceResult {
  int reniced = 0;    // threads now at the asked nice value or above
  int failed = 0;     // threads the kernel refused (the reason in `error`)
  std::string error;  // empty when none failed
};

// Sets every thread of this process except `keep` to nice `value`, never
// lowering one that is already nicer (that would need privilege). Threads
// created later inherit their creator's value.
ReniceResult ReniceThreadsExcept(const std::vector<pid_t>& keep, int value);

// The kernel ids of this process' threads (/proc/self/task) except `keep`;
// empty with *error set when the list cannot be read.
std::vector<pid_t> ThreadIdsExcept(const std::vector<pid_t>& keep, std::string* error);

// The kernel ids of this process' threads whose name (/proc/self/task/N/comm,
// as pthread_setname_np set it) is one of `names`.
std::vector<pid_t> ThreadIdsNamed(const std::vector<std::string>& names, std::string* error);

// Puts each of `tids` under SCHED_FIFO at `priority` (needs CAP_SYS_NICE or
// rtprio). Returns how many are now there; a refusal's reason in *error.
int RaiseThreadsToFifo(const std::vector<pid_t>& tids, int priority, std::string* error);

// A thread's name as the kernel keeps it ("" when it has ended).
std::string ThreadName(pid_t tid);

// Every thread of this process, the caller included, to nice `value`
// (a client process calls this before it creates its DDS participant).
ReniceResult ReniceProcess(int value);

// The calling thread's fair-class slice request (EEVDF, Linux 6.12 on;
// sched_attr.sched_runtime for SCHED_OTHER, no privilege needed): a short
// slice gives the thread an early virtual deadline, so when it wakes it is
// picked ahead of threads with the default 2.8 ms slice instead of waiting
// for one to run out. Older kernels accept and ignore it. Returns "" or the
// kernel's refusal.
std::string RequestFairSlice(int64_t slice_ns);

// The nice value of one thread of this process.
int ThreadNice(pid_t tid);

}  // namespace kwsim::rt
