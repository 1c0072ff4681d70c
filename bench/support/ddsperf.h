// Cyclone's own ddsperf ping/pong as the baseline our DDS figures are
// compared with (kwsim-bench-dds, kwsim-bench-contract). Bench-only.
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>

#include <array>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "bench/support/report.h"

extern char** environ;

namespace kwsim::bench {

// Round trip of `size`-byte samples at `rate_hz` for `seconds` on `domain`
// with the Cyclone config `config`: {p50, p99} in µs, the median of ddsperf's
// per-second figures with the first (discovery) second dropped; {-1, -1}
// when ddsperf could not be run or printed nothing.
inline std::array<double, 2> DdsperfRoundTrip(double seconds, double rate_hz, size_t size, unsigned domain,
                                              const std::string& config) {
  setenv("CYCLONEDDS_URI", ("file://" + config).c_str(), 1);
  const std::string dom = std::to_string(domain);
  const std::string pong_s = std::to_string(static_cast<int>(seconds) + 2);
  const char* pong_argv[] = {"ddsperf", "-D", pong_s.c_str(), "-i", dom.c_str(), "pong", nullptr};
  posix_spawn_file_actions_t quiet;
  posix_spawn_file_actions_init(&quiet);
  posix_spawn_file_actions_addopen(&quiet, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&quiet, 2, "/dev/null", O_WRONLY, 0);
  pid_t pong = -1;
  const int rc = posix_spawnp(&pong, "ddsperf", &quiet, nullptr, const_cast<char**>(pong_argv), environ);
  posix_spawn_file_actions_destroy(&quiet);
  if (rc != 0) return {-1, -1};
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  // timeout(1) bounds ping even if it never matches its pong.
  const std::string cmd = "timeout -k 2 " + std::to_string(static_cast<int>(seconds) + 10) + " ddsperf -D " +
                          std::to_string(static_cast<int>(seconds)) + " -i " + dom + " ping " +
                          std::to_string(static_cast<int>(rate_hz)) + "Hz size " + std::to_string(size) + " 2>&1";
  FILE* f = popen(cmd.c_str(), "r");
  std::vector<double> p50, p99;
  char line[512];
  while (f && std::fgets(line, sizeof line, f)) {
    const char* a = std::strstr(line, " 50% ");
    const char* b = std::strstr(line, " 99% ");
    if (a && b) {
      p50.push_back(std::atof(a + 5));
      p99.push_back(std::atof(b + 5));
    }
  }
  if (f) pclose(f);
  kill(pong, SIGTERM);
  waitpid(pong, nullptr, 0);
  if (p50.size() > 1) {
    p50.erase(p50.begin());
    p99.erase(p99.begin());
  }
  if (p50.empty()) return {-1, -1};
  return {Quantile(p50, 0.5), Quantile(p99, 0.5)};
}

}  // namespace kwsim::bench
