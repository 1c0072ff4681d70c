// kwsim-bench-contract: the figures docs/protocol.md promises, measured
// against the real kwsim-server (next to this binary) and its clients.
//   1. ToolState delivery at 1 kHz to 4 kwsim-observe processes (received /
//      (received + missed) from each one's exit line), and the tick grid at
//      the default 250 Hz (toolstate_off_grid).
//   2. Command reply latency (p50, p99, per kind, timeouts) with a
//      CommandClient in this process, then one LOAD_SCENARIO.
//   3. Remote-device loop: DeviceInput at 1 kHz from here, DeviceWrench back,
//      latency = now - echoed input_stamp_ns; target from ddsperf's round
//      trip for a sample of about the DeviceInput size.
//   4. Fluoroscopy: kwsim-xray --live with the pedal held while the server
//      drills, images per second beside the servo's period p99.
//   5. Display and GUI: kwsim-display (1280 x 720) and kwsim-gui headless
//      beside the drilling server: frame time, re-mesh time per erosion
//      batch, and the servo's period p99 with them against without.
//   kwsim-bench-contract [--seconds 10] [--commands 1000] [--quick] [--only PHASE]
// Every phase runs its own server on its own DDS domain (KWSIM_DOMAIN if
// set, else one derived from the pid), all children are bounded by their
// own --duration and are stopped (SIGTERM, then SIGKILL) when the bench ends.
// Exit 0 when every figure was measured (a missed target is met:false, not a
// failure); 1 with a message on stderr when one could not be.
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <array>
#include <cerrno>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "bench/support/ddsperf.h"
#include "bench/support/files.h"
#include "bench/support/report.h"
#include "client/core/command_client.h"
#include "common/dds/endpoint.h"
#include "common/validate/validate.h"
#include "tests/support/xvfb.h"

extern char** environ;
using kwsim::bench::Quantile;
using kwsim::bench::Report;
using kwsim::bench::DdsperfRoundTrip;
using Json = nlohmann::json;

namespace {

using kwsim::bench::ExeDir;
using kwsim::bench::ReadFile;

constexpr const char* kBench = "contract";
constexpr const char* kReady = "kwsim-server: ready";

volatile sig_atomic_t g_stop = 0;
void OnSignal(int) { g_stop = 1; }

uint64_t NowNs() { return kwsim::bench::MonotonicNs(); }

std::string Num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

std::string Tail(const std::string& path, size_t chars = 1500) {
  const std::string s = ReadFile(path);
  return s.size() > chars ? "..." + s.substr(s.size() - chars) : s;
}

// ---- child processes ------------------------------------------------------

// Every child still running; Reap/Stop remove them, ~Children stops the rest.
std::vector<pid_t> g_children;

void Forget(pid_t pid) { g_children.erase(std::remove(g_children.begin(), g_children.end(), pid), g_children.end()); }

// stdout and stderr to the given files ("" keeps the bench's own).
pid_t Spawn(std::vector<std::string> args, const std::string& out_file, const std::string& err_file, bool search_path = false) {
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  if (!out_file.empty())
    posix_spawn_file_actions_addopen(&fa, STDOUT_FILENO, out_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (!err_file.empty())
    posix_spawn_file_actions_addopen(&fa, STDERR_FILENO, err_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  pid_t pid = -1;
  const int rc = search_path ? posix_spawnp(&pid, argv[0], &fa, nullptr, argv.data(), environ)
                             : posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) return -1;
  g_children.push_back(pid);
  return pid;
}

// Waits up to `timeout_s` for `pid` to exit; true (and its wait status) when it did.
bool WaitExit(pid_t pid, double timeout_s, int* status = nullptr) {
  const uint64_t end = NowNs() + static_cast<uint64_t>(timeout_s * 1e9);
  for (;;) {
    int st = 0;
    const pid_t r = waitpid(pid, &st, WNOHANG);
    if (r == pid || (r < 0 && errno == ECHILD)) {
      Forget(pid);
      if (status) *status = st;
      return true;
    }
    if (NowNs() >= end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

// SIGTERM, up to `grace_s` to exit, then SIGKILL. Returns the wait status.
int Stop(pid_t pid, double grace_s = 5.0) {
  int st = 0;
  if (pid <= 0 || WaitExit(pid, 0, &st)) return st;
  kill(pid, SIGTERM);
  if (WaitExit(pid, grace_s, &st)) return st;
  std::fprintf(stderr, "kwsim-bench-contract: pid %d ignored SIGTERM for %.0f s: SIGKILL\n", static_cast<int>(pid), grace_s);
  kill(pid, SIGKILL);
  waitpid(pid, &st, 0);
  Forget(pid);
  return st;
}

struct Children {
  ~Children() {
    const auto left = g_children;
    for (pid_t p : left) Stop(p, 3.0);
  }
};

std::string DescribeStatus(int st) {
  if (WIFEXITED(st)) return "exit " + std::to_string(WEXITSTATUS(st));
  if (WIFSIGNALED(st)) return std::string("signal ") + strsignal(WTERMSIG(st));
  return "status " + std::to_string(st);
}

// Waits until the server's stdout has the ready line; false when it exited
// or `timeout_s` passed (with the reason on stderr).
bool WaitReady(pid_t server, const std::string& out_file, const std::string& err_file, double timeout_s) {
  const uint64_t end = NowNs() + static_cast<uint64_t>(timeout_s * 1e9);
  while (!g_stop) {
    if (ReadFile(out_file).find(kReady) != std::string::npos) return true;
    int st = 0;
    if (WaitExit(server, 0, &st)) {
      std::fprintf(stderr, "kwsim-bench-contract: kwsim-server ended (%s) before it was ready:\n%s%s\n",
                   DescribeStatus(st).c_str(), Tail(out_file).c_str(), Tail(err_file).c_str());
      return false;
    }
    if (NowNs() >= end) {
      std::fprintf(stderr, "kwsim-bench-contract: kwsim-server not ready within %.0f s:\n%s%s\n", timeout_s,
                   Tail(out_file).c_str(), Tail(err_file).c_str());
      return false;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

// ---- context ----------------------------------------------------------------

struct Ctx {
  std::filesystem::path dir;  // temp folder with the logs and the scenario
  std::string server;         // kwsim-server next to this binary
  std::string observe;        // kwsim-observe next to this binary
  std::string scenario;       // default scenario with a 0.5 mm phantom
  int domain_base = -1;       // -1: KWSIM_DOMAIN given, use it for every phase
  unsigned env_domain = 0;

  std::string Path(const std::string& name) const { return (dir / name).string(); }

  // A domain per phase so that a straggler of one phase cannot feed the next
  // and parallel runs (ctest uses 10 + pid % 200) rarely meet.
  unsigned Domain(int phase) const {
    const unsigned d = domain_base < 0 ? env_domain : static_cast<unsigned>(domain_base + phase);
    setenv("KWSIM_DOMAIN", std::to_string(d).c_str(), 1);  // the children inherit it
    return d;
  }

  pid_t StartServer(const std::string& tag, std::vector<std::string> extra) const {
    std::vector<std::string> args = {server, "--scenario", scenario};
    args.insert(args.end(), extra.begin(), extra.end());
    return Spawn(args, Path(tag + "-server.out"), Path(tag + "-server.err"));
  }
  bool Ready(const std::string& tag, pid_t pid) const {
    if (pid < 0) {
      std::fprintf(stderr, "kwsim-bench-contract: cannot start %s\n", server.c_str());
      return false;
    }
    return WaitReady(pid, Path(tag + "-server.out"), Path(tag + "-server.err"), 60.0);
  }
};

// The default scenario with volume.phantom.voxel_size_mm = 0.5, written to the temp folder.
bool WriteScenario(Ctx* c) {
  const std::string cmd = "'" + c->server + "' --print-default-scenario 2>/dev/null";
  FILE* f = popen(cmd.c_str(), "r");
  if (!f) return false;
  std::string text;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) text.append(buf, n);
  const int rc = pclose(f);
  try {
    Json j = Json::parse(text);
    j["volume"]["phantom"]["voxel_size_mm"] = 0.5;
    c->scenario = c->Path("scenario-0.5mm.json");
    std::ofstream out(c->scenario);
    out << j.dump(2) << "\n";
    return static_cast<bool>(out);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kwsim-bench-contract: kwsim-server --print-default-scenario (rc %d): %s\n", rc, e.what());
    return false;
  }
}

// The last {"event":"exit",...} line of a kwsim-observe --json log.
std::optional<Json> ObserveExitLine(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::optional<Json> last;
  while (std::getline(in, line)) {
    if (line.find("\"exit\"") == std::string::npos) continue;
    try {
      Json j = Json::parse(line);
      if (j.value("event", "") == "exit") last = std::move(j);
    } catch (const std::exception&) {
    }
  }
  return last;
}

// One real-time sim server at `rate` Hz (0: the server's default) and `subs` kwsim-observe processes
// watching for `seconds` once the server is ready; their exit lines (empty
// optional for a subscriber that printed none).
std::vector<std::optional<Json>> ToolStateRun(const Ctx& c, int phase, const std::string& tag, double rate, int subs,
                                              double seconds) {
  c.Domain(phase);
  std::vector<std::string> args = {"--device", "sim", "--clock", "realtime", "--duration", Num(seconds + 4)};
  if (rate > 0) args.insert(args.end(), {"--toolstate-rate", Num(rate)});
  const pid_t server = c.StartServer(tag, args);
  if (!c.Ready(tag, server)) {
    Stop(server);
    return {};
  }
  std::vector<pid_t> pids;
  for (int i = 0; i < subs; ++i) {
    const std::string name = tag + "-sub" + std::to_string(i);
    pids.push_back(Spawn({c.observe, "--json", "--duration", Num(seconds)}, c.Path(name + ".out"), c.Path(name + ".err")));
  }
  std::vector<std::optional<Json>> lines;
  for (int i = 0; i < subs; ++i) {
    const std::string name = tag + "-sub" + std::to_string(i);
    if (pids[i] < 0) {
      std::fprintf(stderr, "kwsim-bench-contract: cannot start %s\n", c.observe.c_str());
      lines.emplace_back();
      continue;
    }
    int st = 0;
    if (!WaitExit(pids[i], seconds + 20, &st)) {
      std::fprintf(stderr, "kwsim-bench-contract: %s still running %.0f s after its --duration: stopped\n", name.c_str(), 20.0);
      st = Stop(pids[i]);
    }
    lines.push_back(ObserveExitLine(c.Path(name + ".out")));
    if (!lines.back())
      std::fprintf(stderr, "kwsim-bench-contract: %s (%s) printed no exit line:\n%s\n", name.c_str(), DescribeStatus(st).c_str(),
                   Tail(c.Path(name + ".err")).c_str());
  }
  int st = 0;
  if (!WaitExit(server, 10, &st)) {
    std::fprintf(stderr, "kwsim-bench-contract: %s server still running 10 s after the subscribers: stopped\n", tag.c_str());
    st = Stop(server);
  }
  if (!WIFEXITED(st) || WEXITSTATUS(st) != 0)
    std::fprintf(stderr, "kwsim-bench-contract: %s server ended with %s:\n%s\n", tag.c_str(), DescribeStatus(st).c_str(),
                 Tail(c.Path(tag + "-server.err")).c_str());
  return lines;
}

// ---- 1. ToolState delivery --------------------------------------------------

// A number of an exit line; NaN (never a target met) when it is missing.
double Field(const Json& j, const char* key) {
  if (!j.contains(key) || !j[key].is_number()) {
    std::fprintf(stderr, "kwsim-bench-contract: kwsim-observe exit line has no number '%s': %s\n", key, j.dump().c_str());
    return NAN;
  }
  return j[key].get<double>();
}

bool PhaseDelivery(const Ctx& c, double seconds, double grid_seconds) {
  bool ok = true;
  const auto lines = ToolStateRun(c, 0, "delivery", 1000, 4, seconds);
  double min_fraction = 2.0;
  std::vector<double> fractions;
  for (size_t i = 0; i < lines.size(); ++i) {
    if (!lines[i]) continue;
    const double rx = Field(*lines[i], "toolstate_received");
    const double missed = Field(*lines[i], "toolstate_missed");
    if (!(rx + missed > 0)) {
      std::fprintf(stderr, "kwsim-bench-contract: subscriber %zu received no ToolState\n", i);
      continue;
    }
    fractions.push_back(rx / (rx + missed));
    std::fprintf(stderr, "kwsim-bench-contract: 1 kHz subscriber %zu: %.0f received, %.0f missed, %.0f off grid\n", i, rx,
                 missed, Field(*lines[i], "toolstate_off_grid"));
    min_fraction = std::min(min_fraction, fractions.back());
  }
  if (fractions.size() == 4 && lines.size() == 4) {
    Report(kBench, "toolstate_delivery_fraction", min_fraction, "fraction", ">=0.999");
    for (size_t i = 0; i < fractions.size(); ++i)
      Report(kBench, "toolstate_delivery_fraction_sub" + std::to_string(i), fractions[i], "fraction");
  } else {
    std::fprintf(stderr, "kwsim-bench-contract: toolstate_delivery_fraction: only %zu of 4 subscribers gave a figure\n",
                 fractions.size());
    ok = false;
  }

  if (g_stop) return false;
  // No --toolstate-rate: the default, 250 Hz (every 4th tick).
  const auto grid = ToolStateRun(c, 1, "grid250", 0, 1, grid_seconds);
  if (grid.size() == 1 && grid[0] && Field(*grid[0], "toolstate_received") > 0 &&
      std::isfinite(Field(*grid[0], "toolstate_off_grid"))) {
    std::fprintf(stderr, "kwsim-bench-contract: 250 Hz subscriber: %.0f received, %.0f missed\n",
                 Field(*grid[0], "toolstate_received"), Field(*grid[0], "toolstate_missed"));
    Report(kBench, "toolstate_250hz_off_grid", Field(*grid[0], "toolstate_off_grid"), "count", "<=0");
  } else {
    std::fprintf(stderr, "kwsim-bench-contract: toolstate_250hz_off_grid: the 250 Hz subscriber gave no figure\n");
    ok = false;
  }
  return ok;
}

// ---- 2. command replies ---------------------------------------------------

bool PhaseCommands(const Ctx& c, int commands) {
  using kwsim::client::CommandClient;
  const std::string tag = "commands";
  const unsigned domain = c.Domain(2);
  const pid_t server = c.StartServer(tag, {"--device", "sim", "--clock", "realtime", "--duration", "120"});
  if (!c.Ready(tag, server)) {
    Stop(server);
    return false;
  }
  bool ok = true;
  {
    kwsim::dds::Participant p({domain, "", "bench-contract"});
    CommandClient client(p, "kwsim-bench-contract-" + std::to_string(getpid()));
    if (!client.WaitForServer(std::chrono::seconds(20))) {
      std::fprintf(stderr, "kwsim-bench-contract: the server's Command reader / CommandReply writer did not match in 20 s\n");
      Stop(server);
      return false;
    }

    struct Kind {
      std::string kind;
      std::string what;
      kwsim_Command cmd;
    };
    std::vector<Kind> cycle = {
        {"xray_shot", "XRAY_SHOT AP", CommandClient::XrayShot(kwsim_XRAY_AP)},
        {"select_wire", "SELECT_WIRE 1", CommandClient::SelectWire(1)},
        {"align_wire", "ALIGN_WIRE 0", CommandClient::AlignWire(0)},
    };
    size_t nspecs = 0;
    const kwsim::ParameterSpec* specs = kwsim::ParameterSpecs(&nspecs);
    for (size_t i = 0; i < nspecs; ++i) {
      if (!specs[i].runtime) continue;
      const double mid = 0.5 * (specs[i].min + specs[i].max);
      cycle.push_back({"set_parameter", std::string("SET_PARAMETER ") + specs[i].name + " " + Num(mid),
                       CommandClient::SetParameter(specs[i].name, mid)});
    }
    const Kind reset = {"reset", "RESET", CommandClient::Reset()};

    std::vector<double> all;
    std::map<std::string, std::vector<double>> by_kind;
    std::map<std::string, std::array<int, 2>> verdicts;  // what -> {accepted, rejected}
    std::map<std::string, std::string> first_reason;
    std::vector<uint64_t> timed_out;
    int timeouts = 0, consecutive = 0, id_mismatch = 0, slow = 0;
    bool aborted = false;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(100);  // the server runs 120 s
    size_t next = 0;
    for (int i = 0; i < commands; ++i) {
      if (g_stop || std::chrono::steady_clock::now() > deadline || consecutive >= 5) {
        std::fprintf(stderr, "kwsim-bench-contract: command loop stopped after %d of %d commands (%s)\n", i, commands,
                     g_stop ? "interrupted" : consecutive >= 5 ? "5 timeouts in a row" : "100 s budget spent");
        aborted = true;
        break;
      }
      const Kind& k = (i + 1) % 100 == 0 ? reset : cycle[next++ % cycle.size()];
      const uint64_t expected_id = static_cast<uint64_t>(i) + 1;  // CommandClient numbers from 1
      const auto out = client.Send(k.cmd, std::chrono::milliseconds(2000));
      if (!out.reply) {
        ++timeouts;
        ++consecutive;
        timed_out.push_back(expected_id);
        std::fprintf(stderr, "kwsim-bench-contract: command %d (%s): %s\n", i + 1, k.what.c_str(), out.error.c_str());
        continue;
      }
      consecutive = 0;
      if (out.reply->command_id != expected_id) ++id_mismatch;
      if (out.reply->latency_ms > 5.0 && ++slow <= 20)
        std::fprintf(stderr, "kwsim-bench-contract: command %d (%s): reply after %.1f ms (%s)\n", i + 1, k.what.c_str(),
                     out.reply->latency_ms, out.reply->accepted ? "accepted" : "rejected");
      all.push_back(out.reply->latency_ms);
      by_kind[k.kind].push_back(out.reply->latency_ms);
      ++verdicts[k.what][out.reply->accepted ? 0 : 1];
      if (!out.reply->accepted && !first_reason.count(k.what)) first_reason[k.what] = out.reply->reason;
    }
    // Replies that came after their timeout (Send leaves them with the client).
    int late = 0;
    for (uint64_t id : timed_out)
      if (auto r = client.TakeReply(id)) {
        ++late;
        std::fprintf(stderr, "kwsim-bench-contract: command %llu: reply arrived after the 2 s timeout (%.1f ms)\n",
                     static_cast<unsigned long long>(id), r->latency_ms);
      }
    for (const auto& [what, v] : verdicts)
      std::fprintf(stderr, "kwsim-bench-contract: %-40s accepted %4d rejected %4d%s%s\n", what.c_str(), v[0], v[1],
                   first_reason.count(what) ? "  first reason: " : "", first_reason.count(what) ? first_reason[what].c_str() : "");
    if (id_mismatch > 0)
      std::fprintf(stderr, "kwsim-bench-contract: %d replies carried another command_id than the one sent\n", id_mismatch);
    if (late > 0) std::fprintf(stderr, "kwsim-bench-contract: %d late replies\n", late);
    if (slow > 0) std::fprintf(stderr, "kwsim-bench-contract: %d replies took more than 5 ms\n", slow);

    if (all.empty() || aborted) {
      std::fprintf(stderr, "kwsim-bench-contract: command reply latency: %zu replies to %d commands\n", all.size(), commands);
      ok = false;
    }
    if (!all.empty()) {
      Report(kBench, "command_reply_p50", Quantile(all, 0.5), "ms");
      Report(kBench, "command_reply_p99", Quantile(all, 0.99), "ms", "<=5");
      Report(kBench, "command_timeouts", timeouts, "count", "<=0");
      for (const char* kind : {"xray_shot", "select_wire", "align_wire", "set_parameter", "reset"})
        if (by_kind.count(kind)) Report(kBench, std::string("command_reply_p99_") + kind, Quantile(by_kind[kind], 0.99), "ms");
    }

    const auto load = client.Send(CommandClient::LoadScenario(c.scenario), std::chrono::milliseconds(10000));
    if (!load.reply) {
      std::fprintf(stderr, "kwsim-bench-contract: LOAD_SCENARIO %s: %s\n", c.scenario.c_str(), load.error.c_str());
      ok = false;
    } else {
      Report(kBench, "command_reply_load_scenario_ms", load.reply->latency_ms, "ms");
      if (!load.reply->accepted) {
        std::fprintf(stderr, "kwsim-bench-contract: LOAD_SCENARIO %s was rejected: %s\n", c.scenario.c_str(),
                     load.reply->reason.c_str());
        ok = false;
      }
    }
  }
  const int st = Stop(server);
  if (!WIFEXITED(st) || WEXITSTATUS(st) != 0)
    std::fprintf(stderr, "kwsim-bench-contract: commands server ended with %s:\n%s\n", DescribeStatus(st).c_str(),
                 Tail(c.Path(tag + "-server.err")).c_str());
  return ok;
}

// ---- 3. remote-device loop --------------------------------------------------

bool PhaseRemote(const Ctx& c, double seconds) {
  using namespace kwsim::dds;
  const std::string tag = "remote";
  const unsigned domain = c.Domain(3);
  const pid_t server = c.StartServer(tag, {"--device", "remote", "--clock", "realtime", "--duration", Num(seconds + 5)});
  if (!c.Ready(tag, server)) {
    Stop(server);
    return false;
  }
  bool ok = true;
  std::vector<double> lat_us;
  std::string config;
  {
    Participant p({domain, "", "bench-contract-device"});
    config = p.config_path();
    Writer<kwsim_DeviceInput> writer(p);
    Reader<kwsim_DeviceWrench> reader(p, QosProfile::kStateStream, TopicTraits<kwsim_DeviceWrench>::kName,
                                      QosOverrides{.history_depth = 1024, .liveliness_lease_ns = 0});
    if (!writer.WaitForReaders(1, std::chrono::seconds(20)) || !reader.WaitForWriters(1, std::chrono::seconds(20))) {
      std::fprintf(stderr, "kwsim-bench-contract: the server's DeviceInput reader / DeviceWrench writer did not match in 20 s\n");
      Stop(server);
      return false;
    }
    const uint64_t t0 = NowNs();
    const uint64_t warm_end = t0 + 500000000ull;
    const uint64_t end = warm_end + static_cast<uint64_t>(seconds * 1e9);
    const size_t max_seq = static_cast<size_t>((seconds + 1.0) * 1000) + 1000;
    std::vector<std::atomic<uint64_t>> stamps(max_seq + 1);  // stamp_ns sent per seq, to check the echo
    std::atomic<uint64_t> sent{0};
    std::string pub_error;

    std::thread publisher([&] {
      try {
        kwsim_DeviceInput in{};
        std::snprintf(in.device_id, sizeof in.device_id, "bench");
        in.pose.position_m.z = 0.2;
        in.pose.orientation.w = 1.0;
        timespec next;
        clock_gettime(CLOCK_MONOTONIC, &next);
        uint64_t seq = 0;
        while (!g_stop && NowNs() < end && seq < max_seq) {
          in.seq = ++seq;
          in.stamp_ns = NowNs();
          stamps[seq].store(in.stamp_ns, std::memory_order_release);
          writer.Write(in);
          sent.store(seq, std::memory_order_release);
          next.tv_nsec += 1000000;
          while (next.tv_nsec >= 1000000000) { next.tv_nsec -= 1000000000; ++next.tv_sec; }
          clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr);
        }
      } catch (const std::exception& e) {
        pub_error = e.what();
      }
    });

    uint64_t last_input = 0, wrenches = 0, last_tick = 0, tick_gaps = 0, tick_backwards = 0, bad_echo = 0, nonzero = 0;
    uint64_t zero_input = 0;
    try {
      while (!g_stop && NowNs() < end + 50000000ull) {
        reader.WaitTakeEach(
            [&](const kwsim_DeviceWrench& w, const SampleInfo&) {
              const uint64_t now = NowNs();
              ++wrenches;
              if (last_tick != 0 && w.seq > last_tick + 1) tick_gaps += w.seq - last_tick - 1;
              if (last_tick != 0 && w.seq <= last_tick) ++tick_backwards;
              last_tick = std::max(last_tick, w.seq);
              if (w.force_N.x != 0 || w.force_N.y != 0 || w.force_N.z != 0) ++nonzero;
              if (w.input_seq == 0) {
                ++zero_input;
                return;
              }
              if (w.input_seq <= last_input) return;  // the same input, used by a later tick
              last_input = w.input_seq;
              // (The stamp is stored before the Write, so a fast echo finds it.)
              const uint64_t stamp = w.input_seq <= max_seq ? stamps[w.input_seq].load(std::memory_order_acquire) : 0;
              if (stamp != w.input_stamp_ns) {
                if (++bad_echo <= 5)
                  std::fprintf(stderr,
                               "kwsim-bench-contract: DeviceWrench tick %llu echoes input_seq %llu with stamp %llu; "
                               "that sample was sent with stamp %llu\n",
                               static_cast<unsigned long long>(w.seq), static_cast<unsigned long long>(w.input_seq),
                               static_cast<unsigned long long>(w.input_stamp_ns), static_cast<unsigned long long>(stamp));
                return;
              }
              if (now >= warm_end) lat_us.push_back(static_cast<double>(now - w.input_stamp_ns) * 1e-3);
            },
            std::chrono::milliseconds(20));
      }
    } catch (const std::exception& e) {
      std::fprintf(stderr, "kwsim-bench-contract: DeviceWrench reader: %s\n", e.what());
      ok = false;
    }
    publisher.join();
    if (!pub_error.empty()) {
      std::fprintf(stderr, "kwsim-bench-contract: DeviceInput publisher: %s\n", pub_error.c_str());
      ok = false;
    }
    std::fprintf(stderr,
                 "kwsim-bench-contract: remote loop: %llu DeviceInput sent, %llu DeviceWrench received (%llu ticks missing, "
                 "%llu out of order, %llu with input_seq 0, %llu non-zero force), %zu distinct inputs timed, %llu echoes "
                 "that match no sent sample\n",
                 static_cast<unsigned long long>(sent.load()), static_cast<unsigned long long>(wrenches),
                 static_cast<unsigned long long>(tick_gaps), static_cast<unsigned long long>(tick_backwards),
                 static_cast<unsigned long long>(zero_input), static_cast<unsigned long long>(nonzero), lat_us.size(),
                 static_cast<unsigned long long>(bad_echo));
  }
  const int st = Stop(server);
  if (!WIFEXITED(st) || WEXITSTATUS(st) != 0)
    std::fprintf(stderr, "kwsim-bench-contract: remote server ended with %s:\n%s\n", DescribeStatus(st).c_str(),
                 Tail(c.Path(tag + "-server.err")).c_str());

  // ddsperf with the server gone: the DDS floor on this machine, same config.
  // DeviceInput in XCDR1: string<32> "bench" (4 + 6, padded to 16), seq,
  // stamp, pose (7 doubles), two Vec3, rpm, two booleans.
  const size_t sample_bytes = 16 + 8 + 8 + 56 + 24 + 24 + 8 + 2;
  const auto ddsperf = DdsperfRoundTrip(std::min(seconds, 10.0) + 1, 1000, sample_bytes, domain, config);
  if (ddsperf[0] < 0)
    std::fprintf(stderr, "kwsim-bench-contract: ddsperf not available or printed nothing (install cyclonedds-tools): see %s\n",
                 c.Path("ddsperf-pong.err").c_str());

  if (lat_us.empty()) {
    std::fprintf(stderr, "kwsim-bench-contract: remote loop: no DeviceWrench echoed a DeviceInput after the warm-up\n");
    return false;
  }
  std::fprintf(stderr, "kwsim-bench-contract: remote loop latency p90 %.0f us, p999 %.0f us, max %.0f us, %.2f%% over 1 ms\n",
               Quantile(lat_us, 0.9), Quantile(lat_us, 0.999), Quantile(lat_us, 1.0),
               100.0 * static_cast<double>(std::count_if(lat_us.begin(), lat_us.end(), [](double v) { return v > 1000; })) /
                   static_cast<double>(lat_us.size()));
  Report(kBench, "remote_loop_samples", static_cast<double>(lat_us.size()), "count");
  Report(kBench, "remote_loop_p50", Quantile(lat_us, 0.5), "us");
  if (ddsperf[0] < 0) {
    Report(kBench, "remote_loop_p99", Quantile(lat_us, 0.99), "us");
    return false;
  }
  Report(kBench, "ddsperf_rtt_p99", ddsperf[1], "us");
  Report(kBench, "remote_loop_p99", Quantile(lat_us, 0.99), "us", "<=" + Num(std::round(1000 + 2 * ddsperf[1])));
  return ok;
}

// Pulsed fluoroscopy (kwsim-xray --live, 512 x 512 on the default phantom,
// 30 /s asked) while the server drills in real time (the scripted
// operator's Axis-locked cut runs from about 22 s to 58 s of its time): the
// images per second, and the servo's period p99 (ServerStatus, per 1 s
// window) over a window without the X-ray client rendering and one with it.
bool PhaseFluoroscopy(const Ctx& c, double seconds) {
  using kwsim::client::CommandClient;
  const std::string tag = "fluoro";
  const unsigned domain = c.Domain(4);
  const std::string xray_exe = ExeDir() + "kwsim-xray";
  if (access(xray_exe.c_str(), X_OK) != 0) {
    std::fprintf(stderr, "kwsim-bench-contract: %s not found: fluoroscopy figures skipped\n", xray_exe.c_str());
    return false;
  }
  const pid_t server = Spawn({c.server, "--scenario", "default", "--device", "sim", "--clock", "realtime", "--duration", "70"},
                             c.Path(tag + "-server.out"), c.Path(tag + "-server.err"));
  if (!c.Ready(tag, server)) {
    Stop(server);
    return false;
  }
  // Asked for 30 /s, twice the target: the figure is what the client
  // sustains, not the rate it was told (its pulses are on a fixed grid).
  const pid_t xray = Spawn({xray_exe, "--live", "--source-id", "bench-xray", "--fluoro-rate", "30"}, c.Path(tag + "-xray.out"),
                           c.Path(tag + "-xray.err"));
  bool ok = false;
  {
    kwsim::dds::Participant p({domain, "", "bench-contract"});
    CommandClient client(p, "kwsim-bench-contract-" + std::to_string(getpid()));
    kwsim::dds::Reader<kwsim_XrayImage> images(p);
    kwsim::dds::Reader<kwsim_ServerStatus> status(p);
    const bool matched = kwsim::dds::PollUntil(
        [&] { return client.ServerMatched() && client.MatchedCommandReaders() >= 2 && images.MatchedWriters() >= 1; },
        std::chrono::seconds(30));
    double sim_s = 0.0;
    std::vector<double> p99_idle, p99_fluoro;
    uint64_t overruns_at = 0, overruns_idle = 0, overruns_fluoro = 0;
    auto take_status = [&](std::vector<double>* into) {
      status.TakeEach([&](const kwsim_ServerStatus& st, const kwsim::dds::SampleInfo&) {
        sim_s = st.sim_time_s;
        if (into && st.stats_window_s > 0) into->push_back(st.period_error_p99_us);
        overruns_at = st.overruns;
      });
    };
    // One shot first: the client has the whole volume once it answers.
    bool shot = false;
    if (matched) {
      const auto out = client.Send(CommandClient::XrayShot(kwsim_XRAY_AP), std::chrono::seconds(10));
      const uint64_t end = NowNs() + 60'000'000'000ull;
      while (out.reply && !shot && NowNs() < end && !g_stop)
        images.WaitTakeEach([&](const kwsim_XrayImage& m, const kwsim::dds::SampleInfo&) {
          shot = shot || (m.mode == kwsim_XRAY_MODE_SHOT && m.request_id == out.reply->command_id);
        }, std::chrono::milliseconds(100));
    }
    if (!matched || !shot) {
      std::fprintf(stderr, "kwsim-bench-contract: fluoroscopy: the X-ray client did not answer a shot:\n%s%s\n",
                   Tail(c.Path(tag + "-xray.out")).c_str(), Tail(c.Path(tag + "-xray.err")).c_str());
    } else {
      while (sim_s < 24.0 && !g_stop) {  // into the cut
        take_status(nullptr);
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
      take_status(nullptr);
      const uint64_t idle_from = overruns_at;
      const uint64_t idle_end = NowNs() + static_cast<uint64_t>(seconds * 1e9);
      while (NowNs() < idle_end && !g_stop) {
        take_status(&p99_idle);
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
      overruns_idle = overruns_at - idle_from;
      images.TakeEach([](const kwsim_XrayImage&, const kwsim::dds::SampleInfo&) {});
      const uint64_t fluoro_from = overruns_at;
      const uint64_t t0 = NowNs(), fluoro_end = t0 + static_cast<uint64_t>(seconds * 1e9);
      uint64_t frames = 0;
      double render_ms = 0.0;
      uint64_t next_press = 0;
      while (NowNs() < fluoro_end && !g_stop) {
        if (NowNs() >= next_press) {
          client.Post(CommandClient::FluoroPedal(true));
          next_press = NowNs() + 500'000'000ull;
        }
        images.WaitTakeEach([&](const kwsim_XrayImage& m, const kwsim::dds::SampleInfo&) {
          if (m.mode != kwsim_XRAY_MODE_FLUORO) return;
          ++frames;
          render_ms += m.render_ms;
        }, std::chrono::milliseconds(20));
        take_status(&p99_fluoro);
      }
      const double held_s = static_cast<double>(NowNs() - t0) * 1e-9;
      client.Send(CommandClient::FluoroPedal(false), std::chrono::seconds(5));
      overruns_fluoro = overruns_at - fluoro_from;
      const double during_s = sim_s;
      if (frames > 0 && !p99_idle.empty() && !p99_fluoro.empty()) {
        const double idle = Quantile(p99_idle, 0.5), busy = Quantile(p99_fluoro, 0.5);
        std::fprintf(stderr, "kwsim-bench-contract: fluoroscopy %llu frames in %.1f s (render mean %.1f ms) while the server "
                     "drilled (sim time to %.1f s); servo p99 median %.0f us without, %.0f us with; overruns %llu / %llu\n",
                     static_cast<unsigned long long>(frames), held_s, render_ms / static_cast<double>(frames), during_s, idle,
                     busy, static_cast<unsigned long long>(overruns_idle), static_cast<unsigned long long>(overruns_fluoro));
        Report(kBench, "fluoro_images_per_s", static_cast<double>(frames) / held_s, "1/s", ">=15");
        Report(kBench, "fluoro_render_ms_mean", render_ms / static_cast<double>(frames), "ms", "<=66");
        Report(kBench, "servo_p99_without_fluoro", idle, "us");
        Report(kBench, "servo_p99_with_fluoro", busy, "us", "<=" + Num(std::max(1.5 * idle, idle + 50.0)));
        Report(kBench, "servo_overruns_without_fluoro", static_cast<double>(overruns_idle), "count");
        Report(kBench, "servo_overruns_with_fluoro", static_cast<double>(overruns_fluoro), "count");
        ok = true;
      }
    }
  }
  Stop(xray);
  Stop(server);
  return ok;
}

// The display and the GUI beside the servo (issue: display and GUI): the
// real-time server drills the default scenario twice, alone and with
// kwsim-display (1280 x 720, headless: Mesa's llvmpipe under Xvfb when there
// is no DISPLAY, else that display's GL, i.e. the GPU where one exists) and
// kwsim-gui (headless) running beside it, both niced as they are by default.
// The servo's period p99 (ServerStatus, per 1 s window) is taken over the
// same stretch of the procedure in both runs (from 24 s of sim time, inside
// the Axis-locked cut, where the display re-meshes every erosion batch);
// the display reports its frame time and its re-mesh time per batch (its
// --stats-json, written when it is stopped).
bool PhaseDisplay(const Ctx& c, double seconds) {
  const std::string tag = "display";
  const std::string display_exe = ExeDir() + "kwsim-display", gui_exe = ExeDir() + "kwsim-gui";
  for (const auto& exe : {display_exe, gui_exe}) {
    if (access(exe.c_str(), X_OK) != 0) {
      std::fprintf(stderr, "kwsim-bench-contract: %s not found: display figures skipped\n", exe.c_str());
      return false;
    }
  }
  std::optional<kwsim::test::Xvfb> xvfb;
  const char* env_display = std::getenv("DISPLAY");
  if (!env_display || !*env_display) xvfb.emplace();
  const unsigned domain = c.Domain(5);
  const std::string stats_path = c.Path(tag + "-display.json");

  struct Run {
    std::vector<double> p99;
    uint64_t overruns = 0;
    bool ok = false;
  };
  auto run = [&](bool with_clients) {
    Run r;
    const std::string t = tag + (with_clients ? "-with" : "-without");
    const pid_t server = Spawn({c.server, "--scenario", "default", "--device", "sim", "--clock", "realtime", "--duration",
                                "70"}, c.Path(t + "-server.out"), c.Path(t + "-server.err"));
    if (!WaitReady(server, c.Path(t + "-server.out"), c.Path(t + "-server.err"), 60.0)) {
      Stop(server);
      return r;
    }
    pid_t display = -1, gui = -1;
    if (with_clients) {
      display = Spawn({display_exe, "--headless", "--width", "1280", "--height", "720", "--camera", "surgeon",
                       "--stats-json", stats_path, "--exit-when-gone"}, c.Path(t + "-display.out"), c.Path(t + "-display.err"));
      gui = Spawn({gui_exe, "--headless", "--exit-when-gone"}, c.Path(t + "-gui.out"), c.Path(t + "-gui.err"));
    }
    {
      kwsim::dds::Participant p({domain, "", "bench-contract"});
      kwsim::dds::Reader<kwsim_ServerStatus> status(p);
      double sim_s = 0.0;
      uint64_t overruns_at = 0;
      auto take_status = [&](std::vector<double>* into) {
        status.TakeEach([&](const kwsim_ServerStatus& st, const kwsim::dds::SampleInfo&) {
          sim_s = st.sim_time_s;
          if (into && st.stats_window_s > 0) into->push_back(st.period_error_p99_us);
          overruns_at = st.overruns;
        });
      };
      // Into the cut, with the display's surfaces built (it meshes the whole
      // phantom first).
      const uint64_t give_up = NowNs() + 60'000'000'000ull;
      while (!g_stop && NowNs() < give_up &&
             (sim_s < 24.0 ||
              (with_clients && ReadFile(c.Path(t + "-display.out")).find("surfaces built") == std::string::npos))) {
        take_status(nullptr);
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
      if (with_clients && ReadFile(c.Path(t + "-display.out")).find("surfaces built") == std::string::npos) {
        std::fprintf(stderr, "kwsim-bench-contract: kwsim-display built no surfaces:\n%s%s\n",
                     Tail(c.Path(t + "-display.out")).c_str(), Tail(c.Path(t + "-display.err")).c_str());
      } else if (sim_s > 58.0 - seconds) {
        std::fprintf(stderr, "kwsim-bench-contract: display phase: the cut is over (sim time %.1f s)\n", sim_s);
      } else {
        take_status(nullptr);
        const uint64_t from = overruns_at;
        const uint64_t end = NowNs() + static_cast<uint64_t>(seconds * 1e9);
        while (NowNs() < end && !g_stop) {
          take_status(&r.p99);
          std::this_thread::sleep_for(std::chrono::milliseconds(100));
        }
        r.overruns = overruns_at - from;
        r.ok = !r.p99.empty();
      }
    }
    if (with_clients) {
      const int ds = Stop(display), gs = Stop(gui);
      if (!WIFEXITED(ds) || !WIFEXITED(gs)) {
        std::fprintf(stderr, "kwsim-bench-contract: kwsim-display ended with %s, kwsim-gui with %s\n",
                     DescribeStatus(ds).c_str(), DescribeStatus(gs).c_str());
        r.ok = false;
      }
    }
    Stop(server);
    return r;
  };

  const Run without = run(false);
  const Run with = run(true);
  if (!without.ok || !with.ok) return false;
  Json stats;
  try {
    stats = Json::parse(ReadFile(stats_path));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kwsim-bench-contract: kwsim-display's %s: %s\n", stats_path.c_str(), e.what());
    return false;
  }
  const double idle = Quantile(without.p99, 0.5), busy = Quantile(with.p99, 0.5);
  const std::string renderer = stats.value("renderer", std::string("?"));
  const bool software = renderer.find("llvmpipe") != std::string::npos || renderer.find("softpipe") != std::string::npos;
  const auto& fm = stats["frame_ms"];
  const auto& rm = stats["remesh"];
  std::fprintf(stderr, "kwsim-bench-contract: display 1280x720 on %s: %llu frames, frame mean %.1f ms, p95 %.1f ms; re-mesh "
               "%llu batches, mean %.2f ms, max %.2f ms; servo p99 median %.0f us without, %.0f us with; overruns %llu / %llu\n",
               renderer.c_str(), static_cast<unsigned long long>(stats.value("frames", 0ull)), fm.value("mean", 0.0),
               fm.value("p95", 0.0), static_cast<unsigned long long>(rm.value("batches", 0ull)), rm.value("mean_ms", 0.0),
               rm.value("max_ms", 0.0), idle, busy, static_cast<unsigned long long>(without.overruns),
               static_cast<unsigned long long>(with.overruns));
  const std::string where = software ? "llvmpipe" : "gpu";
  Report(kBench, "display_frame_ms_mean_1280x720_" + where, fm.value("mean", 0.0), "ms", "<=33.3");
  Report(kBench, "display_frame_ms_p95_1280x720_" + where, fm.value("p95", 0.0), "ms");
  Report(kBench, "display_remesh_batches", static_cast<double>(rm.value("batches", 0ull)), "count", ">=1");
  Report(kBench, "display_remesh_ms_mean", rm.value("mean_ms", 0.0), "ms", "<=16");
  Report(kBench, "display_remesh_ms_max", rm.value("max_ms", 0.0), "ms", "<=16");
  Report(kBench, "servo_p99_without_display_gui", idle, "us");
  Report(kBench, "servo_p99_with_display_gui", busy, "us", "<=" + Num(std::max(1.5 * idle, idle + 50.0)));
  Report(kBench, "servo_overruns_without_display_gui", static_cast<double>(without.overruns), "count");
  Report(kBench, "servo_overruns_with_display_gui", static_cast<double>(with.overruns), "count");
  return rm.value("batches", 0ull) > 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"kwsim-server against docs/protocol.md: ToolState delivery, command replies, remote-device loop"};
  double seconds = 10;
  int commands = 1000;
  bool quick = false;
  app.add_option("--seconds", seconds, "measurement window of the ToolState and remote-device runs")->check(CLI::Range(1.0, 600.0));
  app.add_option("--commands", commands, "commands to send")->check(CLI::Range(1, 100000));
  app.add_flag("--quick", quick, "smoke run: at most 3 s windows and 200 commands");
  std::string only;
  app.add_option("--only", only, "run one phase: delivery, commands, remote, fluoro or display")
      ->check(CLI::IsMember({"delivery", "commands", "remote", "fluoro", "display"}));
  CLI11_PARSE(app, argc, argv);
  if (quick) {
    seconds = std::min(seconds, 3.0);
    commands = std::min(commands, 200);
  }
  signal(SIGINT, OnSignal);
  signal(SIGTERM, OnSignal);
  signal(SIGPIPE, SIG_IGN);

  Children children;  // stops whatever is left, however main ends
  Ctx c;
  c.dir = std::filesystem::temp_directory_path() / ("kwsim-bench-contract-" + std::to_string(getpid()));
  std::filesystem::create_directories(c.dir);
  c.server = ExeDir() + "kwsim-server";
  c.observe = ExeDir() + "kwsim-observe";
  int rc = 0;
  try {
    for (const auto& exe : {c.server, c.observe})
      if (access(exe.c_str(), X_OK) != 0) throw std::runtime_error(exe + " not found next to this binary");
    if (std::getenv("KWSIM_DOMAIN") && *std::getenv("KWSIM_DOMAIN")) {
      c.env_domain = kwsim::dds::DomainFromEnv(0);
    } else {
      c.domain_base = 10 + static_cast<int>(getpid() % 35) * 6;  // phases use base + 0..5: 10..219
    }
    if (!WriteScenario(&c)) throw std::runtime_error("cannot write the 0.5 mm scenario to " + c.dir.string());

    auto run = [&](const char* phase) { return !g_stop && (only.empty() || only == phase); };
    const bool delivery = !run("delivery") || PhaseDelivery(c, seconds, std::min(seconds, 3.0));
    const bool cmds = !run("commands") || PhaseCommands(c, commands);
    const bool remote = !run("remote") || PhaseRemote(c, seconds);
    const bool fluoro = !run("fluoro") || PhaseFluoroscopy(c, std::max(4.0, seconds));
    const bool display = !run("display") || PhaseDisplay(c, std::max(4.0, seconds));
    if (g_stop) std::fprintf(stderr, "kwsim-bench-contract: interrupted\n");
    rc = delivery && cmds && remote && fluoro && display && !g_stop ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kwsim-bench-contract: %s\n", e.what());
    rc = 1;
  }
  if (rc == 0) {
    std::error_code ec;
    std::filesystem::remove_all(c.dir, ec);
  } else {
    std::fprintf(stderr, "kwsim-bench-contract: some figures could not be measured; logs in %s\n", c.dir.c_str());
  }
  return rc;
}
