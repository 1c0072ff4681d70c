// kwsim-bench-server: the real kwsim-server on the 1 kHz real-time clock with
// four ToolState subscriber processes on loopback. Prints the servo's period
// error and tick compute time (from the server's summary), whether real-time
// scheduling was granted, and the ToolState latency server -> client.
//   kwsim-bench-server [--seconds 60] [--rate 1000]
//   kwsim-bench-server --subscriber S   (internal: one subscriber process)
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "bench/support/files.h"
#include "bench/support/report.h"
#include "common/dds/endpoint.h"

extern char** environ;
using kwsim::bench::Quantile;
using kwsim::bench::Report;

namespace {

using kwsim::bench::ExeDir;

uint64_t NowNs() { return kwsim::bench::MonotonicNs(); }

pid_t Spawn(std::vector<std::string> args, const std::string& out_file) {
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, STDOUT_FILENO, out_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  return rc == 0 ? pid : -1;
}

// One subscriber: one-way latency of every ToolState it gets, as JSON.
int RunSubscriber(double seconds) {
  using namespace kwsim::dds;
  Participant p({DomainFromEnv(0), "", "bench-sub"});
  Reader<kwsim_ToolState> r(p);
  std::vector<double> lat;
  lat.reserve(static_cast<size_t>(seconds * 1100));
  const uint64_t end = NowNs() + static_cast<uint64_t>(seconds * 1e9);
  while (NowNs() < end)
    r.WaitTakeEach([&](const kwsim_ToolState& s, const SampleInfo&) { lat.push_back((NowNs() - s.stamp_ns) * 1e-3); },
                   std::chrono::milliseconds(50));
  std::printf("{\"samples\": %zu, \"p50\": %.2f, \"p99\": %.2f, \"p999\": %.2f, \"max\": %.2f}\n", lat.size(),
              Quantile(lat, 0.5), Quantile(lat, 0.99), Quantile(lat, 0.999), Quantile(lat, 1.0));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"kwsim-server real-time loop and ToolState latency with 4 subscribers"};
  double seconds = 60, rate = 1000, sub_seconds = 0;
  app.add_option("--seconds", seconds, "real-time run length")->check(CLI::Range(2.0, 3600.0));
  app.add_option("--rate", rate, "ToolState rate in Hz")->check(CLI::Range(10.0, 1000.0));
  app.add_option("--subscriber", sub_seconds, "internal: run as a subscriber for S seconds");
  CLI11_PARSE(app, argc, argv);
  if (sub_seconds > 0) return RunSubscriber(sub_seconds);

  const auto dir = std::filesystem::temp_directory_path() / ("kwsim-bench-server-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::string summary = (dir / "summary.json").string();
  std::vector<pid_t> subs;
  for (int i = 0; i < 4; ++i)
    subs.push_back(Spawn({"/proc/self/exe", "--subscriber", std::to_string(seconds + 4)}, (dir / ("sub" + std::to_string(i))).string()));
  std::this_thread::sleep_for(std::chrono::seconds(1));
  const pid_t server = Spawn({ExeDir() + "kwsim-server", "--scenario", "default", "--device", "sim", "--clock", "realtime",
                              "--duration", std::to_string(seconds), "--toolstate-rate", std::to_string(rate),
                              "--summary-json", summary},
                             (dir / "server.log").string());
  if (server < 0) {
    std::fprintf(stderr, "kwsim-bench-server: cannot start kwsim-server next to this binary\n");
    return 1;
  }
  int status = 0;
  waitpid(server, &status, 0);
  for (pid_t s : subs) waitpid(s, nullptr, 0);  // each stops by itself after its window
  std::ifstream in(summary);
  if (!in) {
    std::fprintf(stderr, "kwsim-bench-server: no summary (server exit status %d); see %s\n", status, dir.c_str());
    return 1;
  }
  const auto j = nlohmann::json::parse(in);
  const auto& loop = j["loop"];
  const bool rt = loop["realtime_scheduling"].get<bool>();
  Report("server_loop", "realtime_scheduling_granted", rt ? 1 : 0, "bool");
  Report("server_loop", "ticks", j["ticks"].get<double>(), "count", ">=" + std::to_string(static_cast<int>(seconds * 1000 * 0.99)));
  Report("server_loop", "period_error_p50", loop["period_error_p50_us"].get<double>(), "us");
  Report("server_loop", "period_error_p99", loop["period_error_p99_us"].get<double>(), "us", rt ? "<=100" : "");
  Report("server_loop", "period_error_p999", loop["period_error_p999_us"].get<double>(), "us");
  Report("server_loop", "compute_p50", loop["compute_p50_us"].get<double>(), "us");
  Report("server_loop", "compute_p99", loop["compute_p99_us"].get<double>(), "us", "<=50");
  Report("server_loop", "compute_max", loop["compute_max_us"].get<double>(), "us");
  Report("server_loop", "overruns", loop["overruns"].get<double>(), "count");
  double worst_p99 = 0, worst_p999 = 0, sum_p50 = 0, samples = 0;
  for (int i = 0; i < 4; ++i) {
    std::ifstream f(dir / ("sub" + std::to_string(i)));
    nlohmann::json r;
    try {
      f >> r;
    } catch (const std::exception&) {
      std::fprintf(stderr, "kwsim-bench-server: subscriber %d printed nothing\n", i);
      continue;
    }
    worst_p99 = std::max(worst_p99, r["p99"].get<double>());
    worst_p999 = std::max(worst_p999, r["p999"].get<double>());
    sum_p50 += r["p50"].get<double>() / 4.0;
    samples += r["samples"].get<double>();
  }
  Report("toolstate_latency", "subscribers", 4, "count");
  Report("toolstate_latency", "samples_per_subscriber", samples / 4.0, "count", ">=" + std::to_string(static_cast<int>(seconds * rate * 0.95)));
  Report("toolstate_latency", "server_to_client_p50", sum_p50, "us");
  Report("toolstate_latency", "server_to_client_p99", worst_p99, "us", "<=1000");
  Report("toolstate_latency", "server_to_client_p999", worst_p999, "us");
  std::filesystem::remove_all(dir);
  return 0;
}
