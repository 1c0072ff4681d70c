// kwsim-bench-load: what a full session's clients cost the servo. Runs the
// real kwsim-server (real-time clock, ToolState every tick, the default
// procedure's first seconds) twice for the same length: once with only this
// bench's probe subscriber, once with the load of a busy session on the same
// PC: 8 ToolState subscriber processes, kwsim-record, kwsim-xray in
// continuous fluoroscopy (kwsim-command fluoro holds the pedal) and two
// kwsim-display --headless rendering continuously on Xvfb. Both runs start
// their servo with COMMAND_START_SESSION only once every client is up and
// working, so the window measured is steady load. Prints the servo's period
// error p99 (median 1 s ServerStatus window) and the ToolState delivery
// fraction (distinct seq received / ToolState published), each unloaded,
// loaded and as the loaded / unloaded ratio.
//   kwsim-bench-load [--seconds 10] [--subscribers 8] [--displays 2] [--lp-threads 1]
//   kwsim-bench-load --subscriber S   (internal: one ToolState subscriber process)
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "bench/support/files.h"
#include "bench/support/report.h"
#include "common/dds/endpoint.h"
#include "common/rt/thread_priority.h"

extern char** environ;

namespace {

using kwsim::bench::ExeDir;
using kwsim::bench::ReadFile;

using namespace kwsim;
using bench::Quantile;
using bench::Report;
using Clock = std::chrono::steady_clock;
namespace fs = std::filesystem;

constexpr const char* kBench = "load";
// The DESIGN targets (section 8) and the ones this bench sets itself.
constexpr double kPeriodP99TargetUs = 100;  // 1 kHz period error p99 with real-time scheduling
constexpr double kRatioFloorUs = 10;       // period_error_p99_ratio's least divisor
constexpr double kDeliveryTarget = 0.99;    // best effort, but the displays and the recorder want (nearly) every tick

double SecondsSince(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

std::vector<std::string> Lines(const fs::path& p) {
  std::vector<std::string> out;
  std::ifstream f(p);
  for (std::string l; std::getline(f, l);) out.push_back(l);
  return out;
}

// The last line of a child's stdout that is a JSON object.
std::optional<nlohmann::json> LastJsonLine(const fs::path& p) {
  const auto lines = Lines(p);
  for (auto it = lines.rbegin(); it != lines.rend(); ++it) {
    if (it->empty() || (*it)[0] != '{') continue;
    try {
      return nlohmann::json::parse(*it);
    } catch (const std::exception&) {
      return std::nullopt;
    }
  }
  return std::nullopt;
}

// Busy and total jiffies of all CPUs (/proc/stat's first line).
struct CpuTimes {
  double busy = 0, total = 0;
};
CpuTimes ReadCpu() {
  std::ifstream f("/proc/stat");
  std::string cpu;
  double v[8] = {};
  f >> cpu;
  for (double& x : v) f >> x;
  CpuTimes t;
  for (double x : v) t.total += x;
  t.busy = t.total - v[3] - v[4];  // minus idle and iowait
  return t;
}
double BusyFraction(const CpuTimes& a, const CpuTimes& b) {
  return b.total > a.total ? (b.busy - a.busy) / (b.total - a.total) : 0.0;
}

// ---- child processes ------------------------------------------------------

struct Child {
  std::string name;
  pid_t pid = -1;
  fs::path out, err;
  bool exited = false;
  int status = 0;
  bool killed = false;  // did not stop by itself
};

Child Spawn(const std::string& name, std::vector<std::string> args, const fs::path& dir,
            const std::vector<std::pair<std::string, std::string>>& env_set = {}) {
  Child c;
  c.name = name;
  c.out = dir / (name + ".out");
  c.err = dir / (name + ".err");
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  std::vector<std::string> env;
  for (char** e = environ; *e; ++e) {
    const std::string kv = *e;
    const bool replaced = std::any_of(env_set.begin(), env_set.end(),
                                      [&](const auto& s) { return kv.rfind(s.first + "=", 0) == 0; });
    if (!replaced) env.push_back(kv);
  }
  for (const auto& [k, v] : env_set) env.push_back(k + "=" + v);
  std::vector<char*> envp;
  for (auto& e : env) envp.push_back(e.data());
  envp.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, STDOUT_FILENO, c.out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addopen(&fa, STDERR_FILENO, c.err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  const int rc = posix_spawn(&c.pid, argv[0], &fa, nullptr, argv.data(), envp.data());
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) throw std::runtime_error("cannot start " + args[0] + ": " + std::strerror(rc));
  return c;
}

bool Poll(Child& c) {
  if (c.exited) return true;
  if (waitpid(c.pid, &c.status, WNOHANG) == c.pid) c.exited = true;
  return c.exited;
}

// Waits until every child has exited; SIGTERM then SIGKILL after the timeout.
void WaitAll(std::vector<Child>& cs, double timeout_s) {
  for (int sig : {0, SIGTERM, SIGKILL}) {
    if (sig != 0)
      for (Child& c : cs)
        if (!Poll(c)) {
          kill(c.pid, sig);
          c.killed = true;
        }
    const double limit = sig == 0 ? timeout_s : 3.0;
    const auto start = Clock::now();
    while (SecondsSince(start) < limit && !std::all_of(cs.begin(), cs.end(), [](Child& c) { return Poll(c); }))
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (std::all_of(cs.begin(), cs.end(), [](Child& c) { return Poll(c); })) return;
  }
}

int ExitCode(const Child& c) { return WIFEXITED(c.status) ? WEXITSTATUS(c.status) : 128 + WTERMSIG(c.status); }

std::string Tail(const fs::path& p, size_t chars = 600) {
  const std::string s = ReadFile(p);
  return s.size() > chars ? s.substr(s.size() - chars) : s;
}

// Xvfb on a display number of its own choosing (-displayfd), as tests/support/xvfb.cc.
struct Xvfb {
  pid_t pid = -1;
  std::string display;
  ~Xvfb() {
    if (pid <= 0) return;
    kill(pid, SIGTERM);
    int st = 0;
    for (int i = 0; i < 100 && waitpid(pid, &st, WNOHANG) == 0; ++i) usleep(20000);
    if (waitpid(pid, &st, WNOHANG) == 0) {
      kill(pid, SIGKILL);
      waitpid(pid, &st, 0);
    }
  }
  void Start() {
    int fds[2];
    if (pipe2(fds, O_CLOEXEC) != 0) throw std::runtime_error("Xvfb: pipe2 failed");
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, fds[1], 3);
    posix_spawn_file_actions_addopen(&fa, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&fa, STDERR_FILENO, "/dev/null", O_WRONLY, 0);
    std::vector<std::string> args = {"Xvfb", "-displayfd", "3", "-screen", "0", "1920x1200x24", "-nolisten", "tcp",
                                     "-noreset", "+extension", "GLX"};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    const int rc = posix_spawnp(&pid, "Xvfb", &fa, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    close(fds[1]);
    if (rc != 0) {
      close(fds[0]);
      pid = -1;
      throw std::runtime_error("cannot start Xvfb (package xvfb; deploy/kwsim.sh setup)");
    }
    std::string number;
    const auto t0 = Clock::now();
    fcntl(fds[0], F_SETFL, O_NONBLOCK);
    while (SecondsSince(t0) < 10.0) {
      char ch = 0;
      const ssize_t n = read(fds[0], &ch, 1);
      if (n == 1 && ch == '\n') break;
      if (n == 1) number += ch;
      else if (n == 0) break;
      else std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    close(fds[0]);
    if (number.empty()) throw std::runtime_error("Xvfb did not print its display number within 10 s");
    display = ":" + number;
  }
};

// ---- ToolState counting ---------------------------------------------------

// Distinct ToolState seqs (servo tick numbers) received.
class SeqCounter {
 public:
  void Add(uint64_t seq) {
    if (seq == 0 || seq > 100'000'000) return;  // 100'000 s at 1 kHz: not this bench's
    if (seq >= seen_.size()) seen_.resize(std::max<size_t>(seq + 1, seen_.size() * 2), 0);
    if (seen_[seq]) {
      ++dups_;
      return;
    }
    seen_[seq] = 1;
    ++received_;
    max_seq_ = std::max(max_seq_, seq);
  }
  // Over ticks 1..published (every tick is published: --toolstate-rate 1000).
  nlohmann::json Figures(uint64_t published) const {
    uint64_t got = 0, gap = 0, max_gap = 0, max_gap_from = 0;
    for (uint64_t s = 1; s <= published; ++s) {
      const bool have = s < seen_.size() && seen_[s];
      got += have;
      gap = have ? 0 : gap + 1;
      if (gap > max_gap) {
        max_gap = gap;
        max_gap_from = s - gap + 1;
      }
    }
    return {{"published", published},
            {"received", got},
            {"fraction", published ? static_cast<double>(got) / static_cast<double>(published) : 0.0},
            {"max_gap", max_gap},
            {"max_gap_from_seq", max_gap_from},  // where the longest loss began (1: the start, discovery)
            {"duplicates", dups_},
            {"max_seq", max_seq_}};
  }
  uint64_t max_seq() const { return max_seq_; }

 private:
  std::vector<uint8_t> seen_;
  uint64_t received_ = 0, dups_ = 0, max_seq_ = 0;
};

dds::ParticipantOptions Options(const char* name) {
  dds::ParticipantOptions o;
  o.domain_id = dds::DomainFromEnv(0);
  o.name = name;
  return o;
}

dds::Reader<kwsim_ToolState> MakeToolReader(const dds::Participant& p) {
  // Keep-last 1024 (a second at 1 kHz), as kwsim's client library: the
  // reader's own history is not what is measured.
  return dds::Reader<kwsim_ToolState>(p, dds::QosProfile::kStateStream, dds::TopicTraits<kwsim_ToolState>::kName,
                                      dds::QosOverrides{1024, 0});
}
dds::Reader<kwsim_ServerStatus> MakeStatusReader(const dds::Participant& p) {
  return dds::Reader<kwsim_ServerStatus>(p, dds::TopicTraits<kwsim_ServerStatus>::kProfile,
                                         dds::TopicTraits<kwsim_ServerStatus>::kName, dds::QosOverrides{16, 0});
}

// Child mode: one subscriber process. Prints "matched" once the server's
// ToolState writer matched, then its figures as one JSON line when the
// server says it stops (or after max_s).
int RunSubscriber(double max_s, int nice) {
  rt::ReniceProcess(nice);
  dds::Participant p(Options("bench-load-sub"));
  auto tool = MakeToolReader(p);
  auto status = MakeStatusReader(p);
  const auto t0 = Clock::now();
  while (tool.MatchedWriters() < 1 && SecondsSince(t0) < max_s) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  std::printf("matched\n");
  std::fflush(stdout);
  SeqCounter seqs;
  uint64_t published = 0;
  std::optional<Clock::time_point> stop_at;
  while (SecondsSince(t0) < max_s && !(stop_at && Clock::now() >= *stop_at)) {
    tool.WaitTakeEach([&](const kwsim_ToolState& s, const dds::SampleInfo&) { seqs.Add(s.seq); },
                      std::chrono::milliseconds(20));
    status.TakeEach([&](const kwsim_ServerStatus& s, const dds::SampleInfo&) {
      if (s.stopping && !stop_at) {
        published = s.toolstate_published;
        stop_at = Clock::now() + std::chrono::milliseconds(200);  // ToolStates still in flight
      }
    });
  }
  if (published == 0) published = seqs.max_seq();  // no stopping sample: what it saw
  std::printf("%s\n", seqs.Figures(published).dump().c_str());
  return 0;
}

// ---- one run of the server -----------------------------------------------

struct Window {
  double p50 = 0, p99 = 0, p999 = 0, max = 0, compute_p99 = 0, rate_hz = 0;
};

struct PhaseResult {
  bool ok = false;
  std::string error;
  bool realtime = false;
  uint64_t ticks = 0, overruns = 0, published = 0;
  std::vector<Window> windows;
  nlohmann::json probe;
  std::vector<nlohmann::json> subs;
  double cpu_busy = 0;
  double window_wall_s = 0;
  // loaded only
  std::optional<double> recorder_fraction;
  std::vector<double> display_fps;
  std::optional<double> fluoro_fps;
  double ready_s = 0;
  int displays_built_at_start = 0, displays_built_at_end = 0;
  std::vector<std::string> killed;
};

struct Settings {
  double seconds = 10;
  double ready_timeout_s = 20;
  int subscribers = 8;
  int displays = 2;
  int lp_threads = 1;
  double fluoro_rate_hz = 15;
  double spin_us = -1;  // < 0: the server's default
  int client_nice = rt::kClientNice;
  std::string display;  // X display for the displays
};

bool Contains(const fs::path& p, const std::string& what) { return ReadFile(p).find(what) != std::string::npos; }

// Fluoroscopy frames the X-ray client reported so far (its "image N (...)" lines).
uint64_t XrayFluoroFrames(const fs::path& out) {
  uint64_t frames = 0;
  for (const auto& l : Lines(out)) {
    const size_t at = l.find("fluoroscopy frames ");
    if (l.rfind("kwsim-xray: image ", 0) == 0 && at != std::string::npos)
      frames = std::strtoull(l.c_str() + at + std::strlen("fluoroscopy frames "), nullptr, 10);
  }
  return frames;
}

// The display's --verbose per-second "kwsim-display: F frames/s" lines from line `from` on.
std::vector<double> DisplayFps(const fs::path& err, size_t from, size_t to) {
  std::vector<double> fps;
  const auto lines = Lines(err);
  for (size_t i = from; i < std::min(to, lines.size()); ++i) {
    double f = 0;
    if (std::sscanf(lines[i].c_str(), "kwsim-display: %lf frames/s", &f) == 1) fps.push_back(f);
  }
  return fps;
}

PhaseResult RunPhase(bool loaded, const Settings& st, const fs::path& dir) {
  PhaseResult r;
  fs::create_directories(dir);
  const std::string bin = ExeDir();
  const std::string summary = (dir / "summary.json").string();
  std::vector<Child> clients;
  std::optional<Child> server;
  auto fail = [&](const std::string& why) {
    r.error = why;
    std::vector<Child> all = clients;
    if (server) all.push_back(*server);
    for (Child& c : all) {
      if (!Poll(c)) std::fprintf(stderr, "kwsim-bench-load: %s still running, stopping it\n", c.name.c_str());
      std::fprintf(stderr, "---- %s stderr tail:\n%s\n", c.name.c_str(), Tail(c.err).c_str());
    }
    WaitAll(all, 0.5);
    return r;
  };
  try {
    // The probe first, so the server's ToolState writer matches it before tick 1.
    dds::Participant p(Options("bench-load-probe"));
    auto tool = MakeToolReader(p);
    auto status = MakeStatusReader(p);
    SeqCounter probe;
    std::atomic<bool> probe_stop{false};
    std::thread probe_thread([&] {
      while (!probe_stop) tool.WaitTakeEach([&](const kwsim_ToolState& s, const dds::SampleInfo&) { probe.Add(s.seq); },
                                            std::chrono::milliseconds(20));
    });
    struct JoinGuard {
      std::atomic<bool>& stop;
      std::thread& t;
      ~JoinGuard() {
        stop = true;
        if (t.joinable()) t.join();
      }
    } guard{probe_stop, probe_thread};

    const std::string run_cap = std::to_string(st.ready_timeout_s + st.seconds + 15);
    const auto t_launch = Clock::now();
    if (loaded) {
      const std::string nice = std::to_string(st.client_nice);
      for (int i = 0; i < st.subscribers; ++i)
        clients.push_back(Spawn("sub" + std::to_string(i), {bin + "kwsim-bench-load", "--subscriber", run_cap, "--sub-nice", nice}, dir));
      clients.push_back(Spawn("record", {bin + "kwsim-record", "-o", (dir / "session.mcap").string(), "--until-server-finished",
                                         "--stats-json", (dir / "record.json").string(), "--status-interval", "0",
                                         "--nice", nice, "--duration", run_cap},
                              dir));
      clients.push_back(Spawn("xray", {bin + "kwsim-xray", "--live", "--fluoro-rate", std::to_string(st.fluoro_rate_hz),
                                       "--exit-when-gone", "--duration", run_cap, "--nice", nice},
                              dir));
      std::vector<std::pair<std::string, std::string>> gl_env = {{"DISPLAY", st.display}};
      if (st.lp_threads > 0) gl_env.push_back({"LP_NUM_THREADS", std::to_string(st.lp_threads)});
      for (int i = 0; i < st.displays; ++i)
        clients.push_back(Spawn("display" + std::to_string(i),
                                {bin + "kwsim-display", "--headless", "--verbose", "--exit-when-gone", "--duration", run_cap,
                                 "--wait-s", std::to_string(st.ready_timeout_s), "--nice", nice, "--camera",
                                 i % 2 ? "ap" : "surgeon", "--stats-json", (dir / ("display" + std::to_string(i) + ".json")).string()},
                                dir, gl_env));
      // The pedal held (pressed again every 0.5 s) for longer than the run; stopped after it.
      clients.push_back(Spawn("fluoro", {bin + "kwsim-command", "--timeout", std::to_string(st.ready_timeout_s), "fluoro",
                                         "--seconds", run_cap, "--xray-clients", "1", "--view", "lateral"},
                              dir));
    }
    // The server after its clients: they are matched when it writes the
    // volume, so they get it live rather than as late joiners catching up
    // from the writer's history (which stalls for seconds here).
    std::vector<std::string> server_args{bin + "kwsim-server", "--scenario", "default", "--device", "sim", "--clock",
                                         "realtime", "--duration", std::to_string(st.seconds), "--toolstate-rate",
                                         "1000", "--wait-for-start", "--summary-json", summary};
    if (st.spin_us >= 0) server_args.insert(server_args.end(), {"--spin-us", std::to_string(st.spin_us)});
    server = Spawn("server", server_args, dir);

    // Up: the server waits for START_SESSION (it rejects one that comes while
    // it still writes its volume at start-up), every subscriber matched, the
    // recorder recording, fluoroscopy images coming, every display drawing.
    auto up = [&] {
      if (tool.MatchedWriters() < 1 || !Contains(server->out, "the servo starts on COMMAND_START_SESSION")) return false;
      for (const Child& c : clients) {
        if (c.name.rfind("sub", 0) == 0 && !Contains(c.out, "matched")) return false;
        if (c.name == "record" && !Contains(c.out, "recording domain")) return false;
        if (c.name == "xray" && XrayFluoroFrames(c.out) < 3) return false;
        if (c.name.rfind("display", 0) == 0 && !Contains(c.out, "server up")) return false;
      }
      return true;
    };
    // Also wanted: every display has the whole volume and its surfaces (the
    // GL load of a real session), but the volume's last chunks can take tens
    // of seconds to reach a display here; after the ready timeout the run goes
    // on and says how many displays drew surfaces.
    auto displays_built = [&] {
      int n = 0;
      for (const Child& c : clients) n += c.name.rfind("display", 0) == 0 && Contains(c.out, "surfaces built");
      return n;
    };
    while (!up() || displays_built() < (loaded ? st.displays : 0)) {
      const double waited = SecondsSince(t_launch);
      if (waited > st.ready_timeout_s && up()) {
        std::fprintf(stderr, "kwsim-bench-load: only %d of %d displays have their surfaces after %.0f s; measuring anyway\n",
                     displays_built(), st.displays, waited);
        break;
      }
      if (waited > st.ready_timeout_s + 5) return fail("the load was not up within the ready timeout");
      for (Child& c : clients)
        if (Poll(c)) return fail(c.name + " exited early (code " + std::to_string(ExitCode(c)) + ")");
      if (Poll(*server)) return fail("kwsim-server exited before its servo started");
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    r.ready_s = SecondsSince(t_launch);
    r.displays_built_at_start = displays_built();
    std::fprintf(stderr, "kwsim-bench-load: %s: ready after %.1f s; servo runs %.0f s\n", loaded ? "loaded" : "unloaded",
                 r.ready_s, st.seconds);
    if (loaded) std::this_thread::sleep_for(std::chrono::seconds(1));  // fluoroscopy and rendering in their stride

    // Where each client's counters stand when the servo starts.
    std::map<std::string, size_t> err_lines;
    uint64_t fluoro0 = 0;
    for (const Child& c : clients) {
      err_lines[c.name] = Lines(c.err).size();
      if (c.name == "xray") fluoro0 = XrayFluoroFrames(c.out);
    }
    Child start = Spawn("start", {bin + "kwsim-command", "--timeout", "10", "start"}, dir);
    const CpuTimes cpu0 = ReadCpu();
    const auto t_start = Clock::now();
    std::map<uint64_t, Window> windows;  // by stats_window_end_ns: each 1 s window once
    uint64_t published = 0;
    std::set<uint64_t> sessions;  // more than one: another server shares the domain
    auto take_status = [&] {
      status.TakeEach([&](const kwsim_ServerStatus& s, const dds::SampleInfo&) {
        if (s.stats_window_s > 0 && s.phase != kwsim_SERVO_WAITING)
          windows[s.stats_window_end_ns] = {s.period_error_p50_us, s.period_error_p99_us, s.period_error_p999_us,
                                            s.period_error_max_us, s.compute_p99_us, s.loop_rate_hz};
        if (s.stopping) published = s.toolstate_published;
        sessions.insert(s.session_id);
        r.realtime = r.realtime || s.realtime_scheduling;
      });
    };
    while (!Poll(*server)) {
      take_status();
      // The server's word counts: the reply may come late on a busy machine.
      if (Poll(start) && ExitCode(start) != 0 && !Contains(server->out, "session started"))
        return fail("kwsim-command start failed: " + Tail(start.out) + Tail(start.err));
      if (SecondsSince(t_start) > st.seconds + 20) return fail("kwsim-server ran far past its --duration");
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    r.window_wall_s = SecondsSince(t_start);
    r.cpu_busy = BusyFraction(cpu0, ReadCpu());
    std::vector<Child> starter{start};
    WaitAll(starter, 2.0);
    if (ExitCode(*server) != 0) return fail("kwsim-server exit code " + std::to_string(ExitCode(*server)));
    std::this_thread::sleep_for(std::chrono::milliseconds(200));  // the last ToolStates and the stopping status
    take_status();
    if (sessions.size() > 1)
      return fail("another kwsim-server is on domain " + std::to_string(dds::DomainFromEnv(0)) + " (set KWSIM_DOMAIN)");

    r.displays_built_at_end = displays_built();
    uint64_t fluoro1 = 0;
    for (Child& c : clients) {
      if (c.name == "xray") fluoro1 = XrayFluoroFrames(c.out);
      if (c.name.rfind("display", 0) == 0) {
        const auto fps = DisplayFps(c.err, err_lines[c.name], Lines(c.err).size());
        double sum = 0;
        for (double f : fps) sum += f;
        if (!fps.empty()) r.display_fps.push_back(sum / static_cast<double>(fps.size()));
      }
      if (c.name == "fluoro") kill(c.pid, SIGTERM);  // the pedal: the X-ray client lets go after 1 s
    }
    if (loaded) r.fluoro_fps = static_cast<double>(fluoro1 - fluoro0) / st.seconds;
    WaitAll(clients, 8.0);  // subscribers, recorder, X-ray and displays stop when the server is gone
    for (const Child& c : clients)
      if (c.killed && c.name != "fluoro") r.killed.push_back(c.name);

    const auto j = nlohmann::json::parse(ReadFile(summary));
    r.ticks = j["ticks"].get<uint64_t>();
    r.overruns = j["loop"]["overruns"].get<uint64_t>();
    r.realtime = j["loop"]["realtime_scheduling"].get<bool>();
    r.published = published ? published : r.ticks;  // every tick carries a ToolState
    for (const auto& [end, w] : windows) r.windows.push_back(w);
    probe_stop = true;
    probe_thread.join();
    r.probe = probe.Figures(r.published);
    for (const Child& c : clients) {
      if (c.name.rfind("sub", 0) == 0) {
        auto f = LastJsonLine(c.out);
        if (!f) return fail(c.name + " printed no figures");
        // Its own count of published comes from the stopping status; use the server's.
        r.subs.push_back(*f);
      }
      if (c.name == "record") {
        const auto rec = nlohmann::json::parse(ReadFile(dir / "record.json"));
        const auto& topics = rec["topics"];
        if (topics.contains("kwsim/ToolState"))
          r.recorder_fraction = topics["kwsim/ToolState"]["messages"].get<double>() / static_cast<double>(r.published);
      }
    }
    r.ok = true;
    return r;
  } catch (const std::exception& e) {
    return fail(e.what());
  }
}

double MedianP99(const PhaseResult& r) {
  std::vector<double> v;
  for (const Window& w : r.windows) v.push_back(w.p99);
  return Quantile(v, 0.5);
}
double WorstP99(const PhaseResult& r) {
  double m = 0;
  for (const Window& w : r.windows) m = std::max(m, w.p99);
  return m;
}
double MaxError(const PhaseResult& r) {
  double m = 0;
  for (const Window& w : r.windows) m = std::max(m, w.max);
  return m;
}
double MedianComputeP99(const PhaseResult& r) {
  std::vector<double> v;
  for (const Window& w : r.windows) v.push_back(w.compute_p99);
  return Quantile(v, 0.5);
}
double MinRate(const PhaseResult& r) {
  double m = 1e9;
  for (const Window& w : r.windows) m = std::min(m, w.rate_hz);
  return r.windows.empty() ? 0.0 : m;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"kwsim-server's servo period and ToolState delivery with a full session's clients against none"};
  Settings st;
  double sub_seconds = 0;
  bool keep = false;
  app.add_option("--seconds", st.seconds, "servo run per phase, s (default 10)")->check(CLI::Range(3.0, 120.0));
  app.add_option("--ready-timeout", st.ready_timeout_s, "seconds the load may take to come up: the displays get and mesh the volume (default 20)")
      ->check(CLI::Range(2.0, 120.0));
  app.add_option("--subscribers", st.subscribers, "ToolState subscriber processes in the load (default 8)")
      ->check(CLI::Range(0, 32));
  app.add_option("--displays", st.displays, "kwsim-display --headless processes in the load (default 2)")->check(CLI::Range(0, 4));
  app.add_option("--lp-threads", st.lp_threads, "LP_NUM_THREADS for the displays' llvmpipe (default 1; 0: Mesa's, every core)")
      ->check(CLI::Range(0, 64));
  app.add_option("--fluoro-rate", st.fluoro_rate_hz, "the X-ray client's fluoroscopy rate, images/s (default 15)")
      ->check(CLI::Range(1.0, 30.0));
  app.add_option("--spin-us", st.spin_us, "the server's --spin-us (default: the server's own)");
  app.add_flag("--keep", keep, "keep the run folder (logs, summaries, the recording)");
  app.add_option("--subscriber", sub_seconds, "internal: run as a subscriber process for at most S seconds");
  app.add_option("--sub-nice", st.client_nice, "internal: the subscriber's nice value")->check(CLI::Range(0, 19));
  CLI11_PARSE(app, argc, argv);
  try {
    if (sub_seconds > 0) return RunSubscriber(sub_seconds, st.client_nice);

    const auto t0 = Clock::now();
    double loadavg0 = 0;  // others' work on this machine skews every figure: say how much there was
    if (std::ifstream la("/proc/loadavg"); la) la >> loadavg0;
    // A domain of its own, so no other session's server or clients mix in:
    // 210..232, above the tests' 10..209 (tests/support IsolatedDomain).
    if (!std::getenv("KWSIM_DOMAIN")) setenv("KWSIM_DOMAIN", std::to_string(210 + getpid() % 23).c_str(), 1);
    const fs::path dir = fs::temp_directory_path() / ("kwsim-bench-load-" + std::to_string(getpid()));
    fs::create_directories(dir);
    Xvfb xvfb;
    if (st.displays > 0) {
      xvfb.Start();
      st.display = xvfb.display;
    }
    const PhaseResult idle = RunPhase(false, st, dir / "unloaded");
    if (!idle.ok) {
      std::fprintf(stderr, "kwsim-bench-load: unloaded run: %s (logs in %s)\n", idle.error.c_str(), dir.c_str());
      return 1;
    }
    const PhaseResult load = RunPhase(true, st, dir / "loaded");
    if (!load.ok) {
      std::fprintf(stderr, "kwsim-bench-load: loaded run: %s (logs in %s)\n", load.error.c_str(), dir.c_str());
      return 1;
    }
    if (idle.windows.empty() || load.windows.empty()) {
      std::fprintf(stderr, "kwsim-bench-load: no ServerStatus timing window received (logs in %s)\n", dir.c_str());
      return 1;
    }

    const bool rt = idle.realtime && load.realtime;
    Report(kBench, "realtime_scheduling_granted", rt ? 1 : 0, "bool");
    Report(kBench, "load_subscribers", st.subscribers, "count");
    Report(kBench, "load_displays", st.displays, "count");
    Report(kBench, "load_ready_s", load.ready_s, "s");
    Report(kBench, "load_displays_with_surfaces_at_start", load.displays_built_at_start, "count",
           ">=" + std::to_string(st.displays));
    Report(kBench, "load_displays_with_surfaces_at_end", load.displays_built_at_end, "count");
    Report(kBench, "machine_loadavg_1min_at_start", loadavg0, "count");
    Report(kBench, "windows_unloaded", static_cast<double>(idle.windows.size()), "count");
    Report(kBench, "windows_loaded", static_cast<double>(load.windows.size()), "count");

    // Period error: the median of the 1 s windows' p99 (the VM's own rare
    // stalls land in single windows; the worst window is printed too).
    const std::string abs_target = rt ? "<=" + std::to_string(static_cast<int>(kPeriodP99TargetUs)) : "";
    const double p99_idle = MedianP99(idle), p99_load = MedianP99(load);
    Report(kBench, "period_error_p99_unloaded", p99_idle, "us", abs_target);
    Report(kBench, "period_error_p99_loaded", p99_load, "us", abs_target);
    // Loaded / unloaded, the unloaded p99 floored at 10 us (1 % of the period):
    // below that a ratio of two few-us figures is noise, not a slower servo.
    // Target 1.5: "without slowing the servo" (DESIGN section 8) allows the
    // load half the idle jitter again, and no more.
    Report(kBench, "period_error_p99_ratio", p99_load / std::max(p99_idle, kRatioFloorUs), "ratio", "<=1.5");
    Report(kBench, "period_error_p99_worst_window_unloaded", WorstP99(idle), "us");
    Report(kBench, "period_error_p99_worst_window_loaded", WorstP99(load), "us");
    Report(kBench, "period_error_max_unloaded", MaxError(idle), "us");
    Report(kBench, "period_error_max_loaded", MaxError(load), "us");
    Report(kBench, "compute_p99_unloaded", MedianComputeP99(idle), "us", "<=50");
    Report(kBench, "compute_p99_loaded", MedianComputeP99(load), "us", "<=50");
    Report(kBench, "loop_rate_min_window_unloaded", MinRate(idle), "Hz");
    Report(kBench, "loop_rate_min_window_loaded", MinRate(load), "Hz");
    Report(kBench, "overruns_unloaded", static_cast<double>(idle.overruns), "count");
    Report(kBench, "overruns_loaded", static_cast<double>(load.overruns), "count");

    const std::string frac_target = ">=" + std::to_string(kDeliveryTarget).substr(0, 4);
    const double d_idle = idle.probe["fraction"].get<double>(), d_load = load.probe["fraction"].get<double>();
    Report(kBench, "toolstate_published_loaded", static_cast<double>(load.published), "count",
           ">=" + std::to_string(static_cast<int>(st.seconds * 1000 * 0.99)));
    Report(kBench, "toolstate_delivery_unloaded", d_idle, "fraction", frac_target);
    Report(kBench, "toolstate_delivery_loaded", d_load, "fraction", frac_target);
    Report(kBench, "toolstate_delivery_ratio", d_idle > 0 ? d_load / d_idle : 0.0, "ratio", frac_target);
    Report(kBench, "toolstate_max_gap_loaded", load.probe["max_gap"].get<double>(), "ticks");
    Report(kBench, "toolstate_max_gap_from_seq_loaded", load.probe["max_gap_from_seq"].get<double>(), "seq");
    double sub_min = 1.0, sub_sum = 0.0, sub_gap = 0.0;
    for (const auto& s : load.subs) {
      // Recounted against the server's published total (a subscriber's own is from its stopping sample).
      const double f = s["received"].get<double>() / static_cast<double>(load.published);
      sub_min = std::min(sub_min, f);
      sub_sum += f;
      sub_gap = std::max(sub_gap, s["max_gap"].get<double>());
    }
    if (!load.subs.empty()) {
      Report(kBench, "toolstate_delivery_subscriber_min", sub_min, "fraction", frac_target);
      Report(kBench, "toolstate_delivery_subscriber_mean", sub_sum / static_cast<double>(load.subs.size()), "fraction");
      Report(kBench, "toolstate_max_gap_subscribers", sub_gap, "ticks");
    }
    if (load.recorder_fraction) Report(kBench, "toolstate_delivery_recorder", *load.recorder_fraction, "fraction", frac_target);

    // Was the load what it says: images and frames during the measured run.
    if (load.fluoro_fps) Report(kBench, "load_fluoro_images_per_s", *load.fluoro_fps, "1/s");
    for (size_t i = 0; i < load.display_fps.size(); ++i)
      Report(kBench, "load_display" + std::to_string(i) + "_frames_per_s", load.display_fps[i], "1/s");
    Report(kBench, "cpu_busy_unloaded", idle.cpu_busy, "fraction");
    Report(kBench, "cpu_busy_loaded", load.cpu_busy, "fraction");
    Report(kBench, "cpu_cores", static_cast<double>(std::thread::hardware_concurrency()), "count");
    for (const auto& k : load.killed) std::fprintf(stderr, "kwsim-bench-load: %s did not stop by itself\n", k.c_str());
    Report(kBench, "bench_wall_s", SecondsSince(t0), "s", "<=60");
    if (!keep) fs::remove_all(dir);
    else std::fprintf(stderr, "kwsim-bench-load: run folder kept: %s\n", dir.c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kwsim-bench-load: %s\n", e.what());
    return 1;
  }
}
