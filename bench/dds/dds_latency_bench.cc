// kwsim-bench-dds: ToolState latency between two processes on loopback, and
// Cyclone's own ddsperf round trip for the same sample size on this machine.
//   kwsim-bench-dds [--seconds S] [--rate HZ]     parent: publishes, reports
//   kwsim-bench-dds --echo S                      child: receives, echoes
// The child measures publish->receive (one way, CLOCK_MONOTONIC stamps of the
// same machine) and echoes each sample back so the parent measures the round
// trip, which is what ddsperf's ping/pong reports.
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <array>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "bench/support/ddsperf.h"
#include "bench/support/report.h"
#include "common/dds/endpoint.h"

extern char** environ;
using namespace kwsim::dds;
using kwsim::bench::Quantile;
using kwsim::bench::Report;
using kwsim::bench::DdsperfRoundTrip;

namespace {

uint64_t NowNs() { return kwsim::bench::MonotonicNs(); }

constexpr const char* kEcho = "kwsim/ToolState/echo";

int RunEcho(double seconds) {
  Participant p({DomainFromEnv(0), "", "bench-echo"});
  Reader<kwsim_ToolState> in(p);
  Writer<kwsim_ToolState> out(p, QosProfile::kStateStream, kEcho);
  std::vector<double> oneway_us;
  oneway_us.reserve(static_cast<size_t>(seconds * 1100));
  const uint64_t end = NowNs() + static_cast<uint64_t>(seconds * 1e9);
  while (NowNs() < end) {
    in.WaitTakeEach(
        [&](const kwsim_ToolState& s, const SampleInfo&) {
          const uint64_t now = NowNs();
          out.Write(s);
          if (s.seq > 0) oneway_us.push_back((now - s.stamp_ns) * 1e-3);  // seq 0: warm-up
        },
        std::chrono::milliseconds(50));
  }
  Report("dds_latency", "toolstate_oneway_samples", static_cast<double>(oneway_us.size()), "count");
  Report("dds_latency", "toolstate_oneway_p50", Quantile(oneway_us, 0.5), "us");
  Report("dds_latency", "toolstate_oneway_p99", Quantile(oneway_us, 0.99), "us", "<=1000");
  Report("dds_latency", "toolstate_oneway_p999", Quantile(oneway_us, 0.999), "us");
  Report("dds_latency", "toolstate_oneway_max", Quantile(oneway_us, 1.0), "us");
  return 0;
}

pid_t Spawn(std::vector<std::string> args, bool quiet = false) {
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  if (quiet) {
    posix_spawn_file_actions_addopen(&fa, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&fa, STDERR_FILENO, "/dev/null", O_WRONLY, 0);
  }
  pid_t pid = -1;
  const int rc = posix_spawnp(&pid, argv[0], &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  return rc == 0 ? pid : -1;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ToolState latency between two processes on loopback vs ddsperf"};
  double seconds = 10, rate_hz = 1000, echo_seconds = 0;
  app.add_option("--seconds", seconds, "measurement time")->check(CLI::Range(1.0, 600.0));
  app.add_option("--rate", rate_hz, "publish rate in Hz")->check(CLI::Range(10.0, 5000.0));
  app.add_option("--echo", echo_seconds, "internal: run as the echo process for S seconds");
  CLI11_PARSE(app, argc, argv);
  try {
    if (echo_seconds > 0) return RunEcho(echo_seconds);

    const unsigned domain = DomainFromEnv(0);
    Participant p({domain, "", "bench"});
    Writer<kwsim_ToolState> writer(p);
    Reader<kwsim_ToolState> echo(p, QosProfile::kStateStream, kEcho);
    const pid_t child = Spawn({"/proc/self/exe", "--echo", std::to_string(seconds + 3)});
    if (child < 0) throw std::runtime_error("cannot start the echo process");
    if (!writer.WaitForReaders(1, std::chrono::seconds(20)) || !echo.WaitForWriters(1, std::chrono::seconds(20)))
      throw std::runtime_error("echo process not discovered within 20 s");

    std::vector<double> rtt_us;
    const size_t n = static_cast<size_t>(seconds * rate_hz);
    rtt_us.reserve(n);
    kwsim_ToolState s{};
    s.device_pose.orientation.w = 1;
    const uint64_t period_ns = static_cast<uint64_t>(1e9 / rate_hz);
    timespec next;
    clock_gettime(CLOCK_MONOTONIC, &next);
    auto drain = [&] {
      echo.TakeEach([&](const kwsim_ToolState& e, const SampleInfo&) {
        if (e.seq > 0) rtt_us.push_back((NowNs() - e.stamp_ns) * 1e-3);
      });
    };
    for (int warm = 0; warm < 200; ++warm) {  // seq 0: warm-up, not counted
      s.stamp_ns = NowNs();
      writer.Write(s);
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
      drain();
    }
    for (size_t i = 1; i <= n; ++i) {
      s.seq = i;
      s.stamp_ns = NowNs();
      writer.Write(s);
      // Wait for the echo until the next period starts (waitset, not spin).
      next.tv_nsec += static_cast<long>(period_ns);
      while (next.tv_nsec >= 1000000000) { next.tv_nsec -= 1000000000; ++next.tv_sec; }
      const uint64_t deadline = static_cast<uint64_t>(next.tv_sec) * 1000000000ull + static_cast<uint64_t>(next.tv_nsec);
      const uint64_t now = NowNs();
      if (deadline > now) echo.Wait(std::chrono::nanoseconds(deadline - now));
      drain();
      clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    drain();
    int status = 0;
    waitpid(child, &status, 0);  // the child prints its one-way figures

    const double sample_bytes = 4 + 8 * 2 + 8 + 4 + 56 * 2 + 24 * 9 + 8 + 2 + 2 + 8 * 6 + 4 + 8 + 4;  // CDR, approx.
    Report("dds_latency", "toolstate_sample_size", sample_bytes, "bytes");
    Report("dds_latency", "toolstate_rtt_received", static_cast<double>(rtt_us.size()) / static_cast<double>(n), "fraction");
    Report("dds_latency", "toolstate_rtt_p50", Quantile(rtt_us, 0.5), "us");
    Report("dds_latency", "toolstate_rtt_p99", Quantile(rtt_us, 0.99), "us");
    Report("dds_latency", "toolstate_rtt_p999", Quantile(rtt_us, 0.999), "us");
    const auto ddsperf = DdsperfRoundTrip(seconds, rate_hz, static_cast<size_t>(sample_bytes), domain, p.config_path());
    if (ddsperf[0] < 0) {
      std::fprintf(stderr, "kwsim-bench-dds: ddsperf not available or printed nothing (install cyclonedds-tools)\n");
      return 0;
    }
    Report("dds_latency", "ddsperf_rtt_p50", ddsperf[0], "us");
    Report("dds_latency", "ddsperf_rtt_p99", ddsperf[1], "us");
    Report("dds_latency", "toolstate_rtt_p50_vs_ddsperf", Quantile(rtt_us, 0.5) / ddsperf[0], "ratio");
    Report("dds_latency", "toolstate_rtt_p99_vs_ddsperf", Quantile(rtt_us, 0.99) / ddsperf[1], "ratio");
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kwsim-bench-dds: %s\n", e.what());
    return 1;
  }
}
