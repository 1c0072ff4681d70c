#include "common/rt/thread_priority.h"

#include <dirent.h>
#include <sched.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace kwsim::rt {

pid_t CurrentThreadId() { return static_cast<pid_t>(syscall(SYS_gettid)); }

int ThreadNice(pid_t tid) {
  errno = 0;
  // PRIO_PROCESS with a thread id addresses that one thread on Linux.
  return getpriority(PRIO_PROCESS, static_cast<id_t>(tid));
}

std::vector<pid_t> ThreadIdsExcept(const std::vector<pid_t>& keep, std::string* error) {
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

std::string ThreadName(pid_t tid) {
  const std::string path = "/proc/self/task/" + std::to_string(tid) + "/comm";
  std::FILE* f = std::fopen(path.c_str(), "r");
  if (f == nullptr) return {};
  char buf[32] = {};
  const size_t n = std::fread(buf, 1, sizeof buf - 1, f);
  std::fclose(f);
  std::string name(buf, n);
  while (!name.empty() && name.back() == '\n') name.pop_back();
  return name;
}

int RaiseThreadsToFifo(const std::vector<pid_t>& tids, int priority, std::string* error) {
  int raised = 0;
  for (pid_t tid : tids) {
    sched_param sp{};
    sp.sched_priority = priority;
    if (sched_setscheduler(tid, SCHED_FIFO, &sp) == 0) {
      ++raised;
    } else if (errno != ESRCH) {  // a thread that just ended is no failure
      *error = std::strerror(errno);
    }
  }
  return raised;
}

std::vector<pid_t> ThreadIdsNamed(const std::vector<std::string>& names, std::string* error) {
  std::vector<pid_t> named;
  for (pid_t tid : ThreadIdsExcept({}, error)) {
    const std::string name = ThreadName(tid);
    for (const std::string& n : names)
      if (name == n) {
        named.push_back(tid);
        break;
      }
  }
  return named;
}

ReniceResult ReniceThreadsExcept(const std::vector<pid_t>& keep, int value) {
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
