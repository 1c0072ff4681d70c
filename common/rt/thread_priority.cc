#include "common/rt/thread_priority.h"

#include <dirent.h>
#include <sched.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>

namespace kwsim::rt {

pid_t CurrentThreadId() { return static_cast<pid_t>(syscall(SYS_gettid)); }

int ThreadNice(pid_t tid) {
  errno = 0;
  // PRIO_PROCESS with a thread id addresses that one thread on Linux.
  return getpriority(PRIO_PROCESS, static_cast<id_t>(tid));
}

std::vector<pid_t> ThreadIdsExcept(std::initializer_list<pid_t> keep, std::string* error) {
  std::vector<pid_t> ids;
  DIR* dir = opendir("/proc/self/task");
  if (dir == nullptr) {
    *error = std::string("/proc/self/task: ") + std::strerror(errno);
    return ids;
  }
  while (const dirent* e = readdir(dir)) {
    if (e->d_name[0] < '0' || e->d_name[0] > '9') continue;
    const auto tid = static_cast<pid_t>(std::strtol(e->d_name, nullptr, 10));
    bool kept = false;
    for (pid_t k : keep) kept = kept || k == tid;
    if (!kept) ids.push_back(tid);
  }
  closedir(dir);
  return ids;
}

ReniceResult ReniceThreadsExcept(std::initializer_list<pid_t> keep, int value) {
  ReniceResult r;
  std::string error;
  const std::vector<pid_t> ids = ThreadIdsExcept(keep, &error);
  if (!error.empty()) {
    r.failed = 1;
    r.error = error;
    return r;
  }
  for (pid_t tid : ids) {
    if (ThreadNice(tid) >= value) {
      ++r.reniced;
      continue;
    }
    if (setpriority(PRIO_PROCESS, static_cast<id_t>(tid), value) == 0) {
      ++r.reniced;
    } else if (errno != ESRCH) {  // a thread that just ended is no failure
      ++r.failed;
      r.error = "thread " + std::to_string(tid) + ": " + std::strerror(errno);
    }
  }
  return r;
}

std::string RequestFairSlice(int64_t slice_ns) {
  // The kernel's struct sched_attr (uapi/linux/sched/types.h); glibc 2.36
  // has no wrapper.
  struct {
    uint32_t size;
    uint32_t sched_policy;
    uint64_t sched_flags;
    int32_t sched_nice;
    uint32_t sched_priority;
    uint64_t sched_runtime;
    uint64_t sched_deadline;
    uint64_t sched_period;
  } attr{};
  attr.size = sizeof(attr);
  attr.sched_policy = SCHED_OTHER;
  attr.sched_nice = ThreadNice(CurrentThreadId());
  attr.sched_runtime = static_cast<uint64_t>(slice_ns);
  if (syscall(SYS_sched_setattr, 0, &attr, 0) != 0) return std::string("sched_setattr: ") + std::strerror(errno);
  return {};
}

ReniceResult ReniceProcess(int value) { return ReniceThreadsExcept({}, value); }

}  // namespace kwsim::rt
