// Process faults on loopback (issue 12, point 2, the process part), against a
// real kwsim-server drilling in real time and every client as a real process:
//
// 1. Each client SIGKILLed mid-drilling and restarted at once: the restarted
//    one catches up, by what it prints or writes itself (observe's JSON, the
//    display's log and transition shots, the GUI's state JSON, the X-ray
//    client's image, the recorder's new file, kwsim-report's Assessment),
//    and the servo's period p99 and overruns over the kill-to-caught-up
//    window stay those of a quiet window of the same length.
// 2. The server SIGKILLed and restarted under its clients: each client says
//    the server is gone within 1 s of the kill (timed to its own line) and
//    takes up the new session (its id) when it is back.
//
// The figures go into a report table on stdout; each one is asserted.
// What the test knows of the server it reads off DDS itself (ServerStatus,
// FsmTransition, VoxelEdit), never from a client's code.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "client/mcap/mcap.h"
#include "common/dds/cdr.h"
#include "common/dds/endpoint.h"
#include "common/dds/participant.h"
#include "common/dds/topics.h"
#include "tests/server/app/server_fixture.h"
#include "tests/support/subprocess.h"
#include "tests/support/xvfb.h"

extern char** environ;

namespace kwsim {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;
using nlohmann::json;

double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

int64_t MonotonicNs(Clock::time_point t) {  // steady_clock is CLOCK_MONOTONIC, as ServerStatus' window ends
  return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
}

uint64_t RealtimeNs() {  // the recorder's MCAP log times
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<uint64_t>(ts.tv_sec) * 1000000000ull + static_cast<uint64_t>(ts.tv_nsec);
}

std::string Hex(uint64_t v) {
  char buf[24];
  std::snprintf(buf, sizeof buf, "0x%016llx", static_cast<unsigned long long>(v));
  return buf;
}

// A child whose stdout lines are stamped as they arrive (a reader thread per
// child), so that six clients are watched at once and a "server gone" line
// is timed to the millisecond, not to a round-robin poll. stderr is inherited.
class Child {
 public:
  struct Line {
    Clock::time_point at;
    std::string text;
  };

  Child(std::string name, std::vector<std::string> argv) : name_(std::move(name)), started_(Clock::now()) {
    int fds[2];
    if (pipe2(fds, O_CLOEXEC) != 0) throw std::runtime_error(name_ + ": pipe2 failed");
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, fds[1], STDOUT_FILENO);
    std::vector<char*> args;
    for (auto& a : argv) args.push_back(a.data());
    args.push_back(nullptr);
    const int rc = posix_spawn(&pid_, args[0], &fa, nullptr, args.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    close(fds[1]);
    if (rc != 0) {
      close(fds[0]);
      throw std::runtime_error(name_ + ": cannot start " + argv[0]);
    }
    fd_ = fds[0];
    reader_ = std::thread([this] { Read(); });
  }
  ~Child() {
    if (!exited_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
    if (reader_.joinable()) reader_.join();
    close(fd_);
  }
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;

  const std::string& name() const { return name_; }
  Clock::time_point started() const { return started_; }
  size_t line_count() const {
    std::lock_guard<std::mutex> l(mu_);
    return lines_.size();
  }
  std::vector<Line> lines() const {
    std::lock_guard<std::mutex> l(mu_);
    return lines_;
  }
  // The arrival of the first line at index >= from containing `needle`;
  // nullopt when the timeout passes or the child closes stdout first.
  std::optional<Line> WaitFor(const std::string& needle, Clock::duration timeout, size_t from = 0) const {
    const auto end = Clock::now() + timeout;
    std::unique_lock<std::mutex> l(mu_);
    size_t i = from;
    while (true) {
      for (; i < lines_.size(); ++i)
        if (lines_[i].text.find(needle) != std::string::npos) return lines_[i];
      if (eof_ || !cv_.wait_until(l, end, [&] { return eof_ || lines_.size() > i; })) {
        for (; i < lines_.size(); ++i)
          if (lines_[i].text.find(needle) != std::string::npos) return lines_[i];
        return std::nullopt;
      }
    }
  }
  // The last lines, for failure messages.
  std::string Tail(size_t n = 30) const {
    std::lock_guard<std::mutex> l(mu_);
    std::string s = "--- " + name_ + " stdout (last lines):\n";
    for (size_t i = lines_.size() > n ? lines_.size() - n : 0; i < lines_.size(); ++i) s += lines_[i].text + "\n";
    return s;
  }
  void Kill(int signal) {
    if (!exited_) kill(pid_, signal);
  }
  // The exit code, -signal, or -1000 on timeout.
  int Wait(Clock::duration timeout) {
    const auto end = Clock::now() + timeout;
    while (!exited_) {
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        exited_ = true;
        code_ = WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
        break;
      }
      if (Clock::now() > end) return -1000;
      std::this_thread::sleep_for(5ms);
    }
    if (reader_.joinable()) reader_.join();
    return code_;
  }

 private:
  void Read() {
    std::string partial;
    char buf[8192];
    while (true) {
      const ssize_t n = read(fd_, buf, sizeof buf);
      if (n <= 0) break;
      const auto now = Clock::now();
      partial.append(buf, static_cast<size_t>(n));
      std::lock_guard<std::mutex> l(mu_);
      for (size_t nl; (nl = partial.find('\n')) != std::string::npos;) {
        lines_.push_back({now, partial.substr(0, nl)});
        partial.erase(0, nl + 1);
      }
      cv_.notify_all();
    }
    std::lock_guard<std::mutex> l(mu_);
    if (!partial.empty()) lines_.push_back({Clock::now(), partial});
    eof_ = true;
    cv_.notify_all();
  }

  std::string name_;
  Clock::time_point started_;
  pid_t pid_ = -1;
  int fd_ = -1;
  bool exited_ = false;
  int code_ = 0;
  mutable std::mutex mu_;
  mutable std::condition_variable cv_;
  std::vector<Line> lines_;
  bool eof_ = false;
  std::thread reader_;
};

// The server as the test sees it on DDS, sampled by a thread of its own.
class Truth {
 public:
  struct Status {
    Clock::time_point at;
    uint64_t session_id = 0;
    int64_t window_end_ns = 0;
    double window_s = 0.0;
    double loop_rate_hz = 0.0;
    double p99_us = 0.0;
    double max_us = 0.0;
    uint64_t overruns = 0;
    uint64_t ticks = 0;
    bool realtime = false;
    uint64_t edit_seq = 0;
    uint64_t volume_hash = 0;
    int phase = 0;
  };
  struct Image {
    Clock::time_point at;
    std::string requester;
    uint64_t session_id = 0;
    uint64_t edit_seq = 0;
    uint64_t volume_hash = 0;
  };
  struct Assessment {
    Clock::time_point at;
    uint64_t session_id = 0;
    uint32_t transitions = 0;
    std::vector<uint32_t> counts;
  };

  explicit Truth(unsigned domain)
      : participant_([&] {
          dds::ParticipantOptions po;
          po.domain_id = domain;
          po.name = "faults-test";
          return po;
        }()),
        status_(participant_),
        transitions_(participant_),
        edits_(participant_),
        images_(participant_),
        assessments_(participant_),
        thread_([this] { Run(); }) {}
  ~Truth() {
    stop_ = true;
    thread_.join();
  }

  // Forgets the transitions and edits (seq numbers start again with a new server).
  void NewServer() {
    std::lock_guard<std::mutex> l(mu_);
    transitions_seen_.clear();
    hash_at_seq_.clear();
  }
  std::vector<Status> statuses() const {
    std::lock_guard<std::mutex> l(mu_);
    return statuses_;
  }
  std::optional<Status> latest_status() const {
    std::lock_guard<std::mutex> l(mu_);
    if (statuses_.empty()) return std::nullopt;
    return statuses_.back();
  }
  std::map<uint64_t, int> transitions() const {  // seq -> number
    std::lock_guard<std::mutex> l(mu_);
    return transitions_seen_;
  }
  std::optional<uint64_t> hash_at(uint64_t seq) const {
    std::lock_guard<std::mutex> l(mu_);
    auto it = hash_at_seq_.find(seq);
    if (it == hash_at_seq_.end()) return std::nullopt;
    return it->second;
  }
  std::vector<Image> images() const {
    std::lock_guard<std::mutex> l(mu_);
    return images_seen_;
  }
  std::vector<Assessment> assessments() const {
    std::lock_guard<std::mutex> l(mu_);
    return assessments_seen_;
  }
  // Waits for a ServerStatus of a session other than `not_this`.
  std::optional<Status> WaitSession(uint64_t not_this, Clock::duration timeout) const {
    const auto end = Clock::now() + timeout;
    while (Clock::now() < end) {
      if (auto s = latest_status(); s && s->session_id != 0 && s->session_id != not_this) return s;
      std::this_thread::sleep_for(10ms);
    }
    return std::nullopt;
  }

 private:
  void Run() {
    while (!stop_) {
      const auto now = Clock::now();
      {
        std::lock_guard<std::mutex> l(mu_);
        status_.TakeEach([&](const kwsim_ServerStatus& s, const dds::SampleInfo&) {
          Status st;
          st.at = now;
          st.session_id = s.session_id;
          st.window_end_ns = static_cast<int64_t>(s.stats_window_end_ns);
          st.window_s = s.stats_window_s;
          st.loop_rate_hz = s.loop_rate_hz;
          st.p99_us = s.period_error_p99_us;
          st.max_us = s.period_error_max_us;
          st.overruns = s.overruns;
          st.ticks = s.ticks;
          st.realtime = s.realtime_scheduling;
          st.edit_seq = s.edit_seq;
          st.volume_hash = s.volume_hash;
          st.phase = static_cast<int>(s.phase);
          statuses_.push_back(st);
          hash_at_seq_[s.edit_seq] = s.volume_hash;
        });
        transitions_.TakeEach([&](const kwsim_FsmTransition& t, const dds::SampleInfo&) {
          transitions_seen_[t.seq] = static_cast<int>(t.number);
        });
        edits_.TakeEach([&](const kwsim_VoxelEdit& e, const dds::SampleInfo&) { hash_at_seq_[e.seq] = e.volume_hash; },
                        4096);
        images_.TakeEach([&](const kwsim_XrayImage& m, const dds::SampleInfo&) {
          images_seen_.push_back({now, m.requester_id, m.session_id, m.volume_edit_seq, m.volume_hash});
        });
        assessments_.TakeEach([&](const kwsim_Assessment& a, const dds::SampleInfo&) {
          assessments_seen_.push_back(
              {now, a.session_id, a.transitions, std::vector<uint32_t>(a.transition_counts, a.transition_counts + 13)});
        });
      }
      std::this_thread::sleep_for(5ms);
    }
  }

  dds::Participant participant_;
  dds::Reader<kwsim_ServerStatus> status_;
  dds::Reader<kwsim_FsmTransition> transitions_;
  dds::Reader<kwsim_VoxelEdit> edits_;
  dds::Reader<kwsim_XrayImage> images_;
  dds::Reader<kwsim_Assessment> assessments_;
  mutable std::mutex mu_;
  std::vector<Status> statuses_;
  std::map<uint64_t, int> transitions_seen_;
  std::map<uint64_t, uint64_t> hash_at_seq_;
  std::vector<Image> images_seen_;
  std::vector<Assessment> assessments_seen_;
  std::atomic<bool> stop_{false};
  std::thread thread_;  // last: starts once the readers exist
};

// What a recorder's file holds of the latched state, with the log time
// (CLOCK_REALTIME ns) at which the last piece of it was in.
struct RecordedFile {
  bool readable = false;
  uint64_t messages = 0;
  std::set<uint32_t> bricks;
  uint32_t stored_bricks = 0;  // the first Scene's
  std::set<uint64_t> scene_sessions;
  std::map<uint64_t, int> transitions;  // seq -> number
  bool status = false;
  std::vector<std::string> metadata_sessions;  // kwsim.session records' session_id, in file order
  uint64_t first_log_ns = 0;
  uint64_t complete_log_ns = 0;  // Scene, every stored brick, `want` transitions and a ServerStatus all in
  uint64_t first_scene_log_ns_of = 0;  // of the session asked for
};

RecordedFile ReadRecording(const std::filesystem::path& path, size_t want_transitions, uint64_t session_of_interest) {
  RecordedFile f;
  auto r = mcap::Reader::Open(path);
  f.readable = true;
  std::map<uint16_t, std::string> topic;
  for (const auto& c : r.channels()) topic[c.id] = c.topic;
  for (const auto& m : r.metadata())
    if (m.name == "kwsim.session" && m.metadata.count("session_id")) f.metadata_sessions.push_back(m.metadata.at("session_id"));
  bool have_scene = false;
  r.ReadMessages(0, UINT64_MAX, [&](const mcap::MessageView& m) {
    ++f.messages;
    if (f.first_log_ns == 0) f.first_log_ns = m.log_time_ns;
    const std::string& t = topic[m.channel_id];
    if (t == dds::TopicTraits<kwsim_VolumeChunk>::kName) {
      dds::DecodedSample<kwsim_VolumeChunk> s;
      if (s.Decode(m.data).empty()) f.bricks.insert(s.get().brick_id);
    } else if (t == dds::TopicTraits<kwsim_Scene>::kName) {
      dds::DecodedSample<kwsim_Scene> s;
      if (s.Decode(m.data).empty()) {
        if (!have_scene) f.stored_bricks = s.get().volume.stored_bricks;
        have_scene = true;
        if (s.get().session_id == session_of_interest && !f.scene_sessions.count(session_of_interest))
          f.first_scene_log_ns_of = m.log_time_ns;
        f.scene_sessions.insert(s.get().session_id);
      }
    } else if (t == dds::TopicTraits<kwsim_FsmTransition>::kName) {
      dds::DecodedSample<kwsim_FsmTransition> s;
      if (s.Decode(m.data).empty()) f.transitions[s.get().seq] = static_cast<int>(s.get().number);
    } else if (t == dds::TopicTraits<kwsim_ServerStatus>::kName) {
      f.status = true;
    }
    if (f.complete_log_ns == 0 && have_scene && f.status && f.stored_bricks > 0 && f.bricks.size() >= f.stored_bricks &&
        f.transitions.size() >= want_transitions)
      f.complete_log_ns = m.log_time_ns;
    return true;
  });
  return f;
}

// A history a restarted client shows is the server's: all it had when the
// client was killed, nothing it never sent (a transition may come meanwhile).
bool SameHistory(const std::map<uint64_t, int>& shown, const std::map<uint64_t, int>& at_kill,
                 const std::map<uint64_t, int>& now) {
  for (const auto& t : at_kill)
    if (!shown.count(t.first) || shown.at(t.first) != t.second) return false;
  for (const auto& t : shown)
    if (!now.count(t.first) || now.at(t.first) != t.second) return false;
  return true;
}

// Observe's JSON lines of one event kind.
std::vector<json> ObserveEvents(const Child& c, const std::string& kind, size_t from = 0) {
  std::vector<json> out;
  const auto lines = c.lines();
  for (size_t i = from; i < lines.size(); ++i) {
    if (lines[i].text.empty() || lines[i].text[0] != '{') continue;
    auto j = json::parse(lines[i].text, nullptr, false);
    if (!j.is_discarded() && j.value("event", "") == kind) out.push_back(j);
  }
  return out;
}

// Waits for observe's first JSON event of `kind` (at line index >= from) that
// `pred` accepts; its arrival time and index.
std::optional<std::pair<Clock::time_point, size_t>> WaitObserveEvent(const Child& c, const std::string& kind,
                                                                     const std::function<bool(const json&)>& pred,
                                                                     Clock::duration timeout, size_t from) {
  const auto end = Clock::now() + timeout;
  while (true) {
    const auto lines = c.lines();
    for (size_t i = from; i < lines.size(); ++i) {
      if (lines[i].text.empty() || lines[i].text[0] != '{') continue;
      auto j = json::parse(lines[i].text, nullptr, false);
      if (!j.is_discarded() && j.value("event", "") == kind && pred(j)) return std::make_pair(lines[i].at, i);
    }
    if (Clock::now() > end) return std::nullopt;
    std::this_thread::sleep_for(20ms);
  }
}

// The servo's figures over the ServerStatus windows that overlap [from, to].
struct ServoWindow {
  size_t windows = 0;
  double p99_us = 0.0;  // the worst window's
  double max_us = 0.0;
  uint64_t overruns = 0;  // over those windows
  double min_rate_hz = 0.0;
};

ServoWindow ServoOver(const std::vector<Truth::Status>& all, uint64_t session, int64_t from_ns, int64_t to_ns) {
  ServoWindow w;
  w.min_rate_hz = 1e9;
  std::optional<uint64_t> before;
  uint64_t last = 0;
  for (const auto& s : all) {
    if (s.session_id != session || s.window_s <= 0.0) continue;
    const int64_t begin = s.window_end_ns - static_cast<int64_t>(s.window_s * 1e9);
    if (s.window_end_ns < from_ns) {
      before = s.overruns;
      continue;
    }
    if (begin > to_ns) break;
    ++w.windows;
    w.p99_us = std::max(w.p99_us, s.p99_us);
    w.max_us = std::max(w.max_us, s.max_us);
    w.min_rate_hz = std::min(w.min_rate_hz, s.loop_rate_hz);
    last = s.overruns;
    if (!before) before = s.overruns;  // no window before: count from this one's
  }
  if (w.windows > 0) w.overruns = last - *before;
  if (w.windows == 0) w.min_rate_hz = 0.0;
  return w;
}

// The n windows that end at or before `until_ns` (the quiet reference).
// The quiet reference: the last n windows inside [from_ns, until_ns] (all
// clients up and in sync, none killed yet); when fewer are there, all of
// them, their overruns scaled to n windows.
ServoWindow ServoQuiet(const std::vector<Truth::Status>& all, uint64_t session, int64_t from_ns, int64_t until_ns,
                       size_t n) {
  std::vector<const Truth::Status*> v;
  std::optional<uint64_t> before;
  for (const auto& s : all) {
    if (s.session_id != session || s.window_s <= 0.0 || s.window_end_ns > until_ns) continue;
    if (s.window_end_ns - static_cast<int64_t>(s.window_s * 1e9) < from_ns) {
      before = s.overruns;  // the count as the quiet windows begin
      continue;
    }
    v.push_back(&s);
  }
  ServoWindow w;
  if (v.empty() || !before || n == 0) return w;
  const size_t first = v.size() > n ? v.size() - n : 0;
  const uint64_t at_first = first > 0 ? v[first - 1]->overruns : *before;
  w.min_rate_hz = 1e9;
  for (size_t i = first; i < v.size(); ++i) {
    ++w.windows;
    w.p99_us = std::max(w.p99_us, v[i]->p99_us);
    w.max_us = std::max(w.max_us, v[i]->max_us);
    w.min_rate_hz = std::min(w.min_rate_hz, v[i]->loop_rate_hz);
  }
  w.overruns = (v.back()->overruns - at_first) * n / w.windows;
  return w;
}

// The clients each fault test runs, in kill order.
const std::vector<std::string> kClients = {"observe", "display", "gui", "xray", "record", "report"};

class ProcessFaults : public test::ServerFixture {
 protected:
  void SetUp() override {
    ServerFixture::SetUp();
    xvfb_ = std::make_unique<test::Xvfb>();
    truth_ = std::make_unique<Truth>(domain_);
    // GUI script: in sync, then (scenario 2) the server gone, back, in sync again.
    // Each step's "ok" line is the GUI's own word; its state JSON what it shows.
    // After the server is back, a step every 0.25 s: each writes the state
    // JSON, so the test sees when the new session shows.
    json script = json::array({
        {{"wait_for", "server"}, {"timeout_s", 60}},
        {{"wait_for", "scene"}, {"timeout_s", 60}},
        {{"wait_s", 0.5}},
        {{"wait_for", "gone"}, {"timeout_s", 300}},
        {{"wait_for", "server"}, {"timeout_s", 60}},
    });
    for (int i = 0; i < 80; ++i) script.push_back({{"wait_s", 0.25}});
    script.push_back({{"wait_s", 600}});
    gui_script_ = (dir_ / "gui.script.json").string();
    std::ofstream(gui_script_) << script.dump(2);
  }

  std::unique_ptr<Child> StartServer(const std::string& duration_s) {
    auto s = std::make_unique<Child>("kwsim-server", std::vector<std::string>{test::BinPath("kwsim-server"), "--scenario",
                                                                              scenario_, "--clock", "realtime",
                                                                              "--duration", duration_s});
    EXPECT_TRUE(s->WaitFor("kwsim-server: ready", 60s)) << s->Tail();
    return s;
  }

  // Client `name`, its `gen`-th start (files of its own per start).
  // Every client of kClients started (generation 1) and in sync with the server.
  std::map<std::string, std::unique_ptr<Child>> StartClientsInSync() {
    std::map<std::string, std::unique_ptr<Child>> clients;
    for (const auto& n : kClients) clients[n] = StartClient(n, 1);
    for (const auto& n : kClients) {
      WaitInSync(n, *clients[n], 1);
      if (HasFatalFailure()) {
        ADD_FAILURE() << n << " not in sync";
        break;
      }
    }
    return clients;
  }

  std::unique_ptr<Child> StartClient(const std::string& name, int gen) {
    const std::string g = std::to_string(gen);
    std::vector<std::string> a;
    if (name == "observe") {
      a = {test::BinPath("kwsim-observe"), "--json", "--interval", "1"};
    } else if (name == "display") {
      const auto shots = dir_ / ("display-shots-" + g);
      std::filesystem::create_directories(shots);
      a = {test::BinPath("kwsim-display"), "--headless", "--width", "160", "--height", "120", "--max-fps", "30",
           "--wait-s", "60", "--transition-shots", shots.string()};
    } else if (name == "gui") {
      a = {test::BinPath("kwsim-gui"), "--headless", "--width", "320", "--height", "240", "--script", gui_script_,
           "--state-json", (dir_ / ("gui-state-" + g + ".json")).string(), "--client-id", "faults-gui-" + g};
    } else if (name == "xray") {
      a = {test::BinPath("kwsim-xray"), "--live", "--size", "64", "--threads", "1", "--source-id", "xray-1"};
    } else if (name == "record") {
      a = {test::BinPath("kwsim-record"), "-o", RecordPath(gen).string(), "--status-interval", "0"};
    } else if (name == "report") {
      a = {test::BinPath("kwsim-report"), "--live", "--out", (dir_ / ("report-" + g)).string()};
    }
    return std::make_unique<Child>(name, a);
  }
  std::filesystem::path RecordPath(int gen) const { return dir_ / ("record-" + std::to_string(gen) + ".mcap"); }

  // An X-ray shot through kwsim-command; the image the X-ray client published for it.
  std::optional<Truth::Image> Shot(const std::string& id) {
    Child cmd("kwsim-command", {test::BinPath("kwsim-command"), "--timeout", "20", "--client-id", id, "xray-shot",
                                "--xray-clients", "1"});
    const int rc = cmd.Wait(30s);
    EXPECT_EQ(rc, 0) << cmd.Tail();
    const auto end = Clock::now() + 3s;
    while (Clock::now() < end) {
      for (const auto& im : truth_->images())
        if (im.requester == id) return im;
      std::this_thread::sleep_for(10ms);
    }
    return std::nullopt;
  }

  // Started and in sync: each client's own first word that it has the session.
  void WaitInSync(const std::string& name, Child& c, int gen, size_t from = 0) {
    if (name == "observe") {
      ASSERT_TRUE(c.WaitFor("\"event\":\"volume_verified\"", 60s, from)) << c.Tail();
    } else if (name == "display") {
      ASSERT_TRUE(c.WaitFor("surfaces built", 60s, from)) << c.Tail();
    } else if (name == "gui") {
      ASSERT_TRUE(c.WaitFor("(wait_s 0.5): ok", 60s, from)) << c.Tail();
    } else if (name == "xray") {
      ASSERT_TRUE(c.WaitFor("server up", 60s, from)) << c.Tail();
    } else if (name == "record") {
      ASSERT_TRUE(c.WaitFor("recording domain", 60s, from)) << c.Tail();
    } else if (name == "report") {
      ASSERT_TRUE(c.WaitFor("kwsim-report: attempt ", 60s, from)) << c.Tail();
    }
    (void)gen;
  }

  std::unique_ptr<test::Xvfb> xvfb_;
  std::unique_ptr<Truth> truth_;
  std::string gui_script_;
};


struct Row {
  std::string client;
  double restart_s = -1;    // kill -> the new process started
  double caught_up_s = -1;  // kill -> the restarted client in step with the server
  ServoWindow during, quiet;
  double gone_s = -1;       // server kill -> the client's own "gone"
  double resync_s = -1;     // server restart -> the client on the new session
  std::string note;
};

// The bounds on the servo while clients die and rejoin: the kill window's
// worst 1 s p99 against the same number of quiet windows just before, with a
// floor for a quiet servo whose p99 is tens of µs (2 cores, a dozen
// processes, llvmpipe drawing: seen 90-1170 µs in kill windows, ratios up to
// 4.6, under a loaded machine). The servo skips a late tick rather than
// catching up, so a tick that blocks shows in the overruns and the loop rate,
// not in the period error: a servo made to block 1.5 ms a tick for 1 s after
// each ToolState reader change gave 400-600 overruns and 520-620 Hz (fails).
constexpr double kP99RatioMax = 4.0;
constexpr double kP99FloorUs = 2000.0;
constexpr uint64_t kOverrunsFloorPerWindow = 25;

TEST_F(ProcessFaults, EachClientKilledMidDrillingAndRestartedCatchesUpAndTheServoIsUndisturbed) {
  auto server = StartServer("60");
  ASSERT_FALSE(HasFailure());
  auto clients = StartClientsInSync();
  ASSERT_FALSE(HasFatalFailure());
  const auto st0 = truth_->WaitSession(0, 10s);
  ASSERT_TRUE(st0);
  const uint64_t session = st0->session_id;
  // Drilling starts 5 s in (the default scenario): kill only once edits come.
  const auto drill_end = Clock::now() + 20s;
  while (Clock::now() < drill_end && !truth_->hash_at(3)) std::this_thread::sleep_for(50ms);
  ASSERT_TRUE(truth_->hash_at(3)) << "no VoxelEdit #3: not drilling";
  // A quiet reference: five whole windows with every client up and in sync.
  const auto quiet_from = Clock::now();
  std::this_thread::sleep_for(5500ms);

  std::vector<Row> rows;
  std::vector<Clock::time_point> kills;
  uint64_t record_kill_realtime_ns = 0;
  size_t record_transitions_at_kill = 0;
  for (const auto& n : kClients) {
    Row row;
    row.client = n;
    const auto before_transitions = truth_->transitions();
    const auto kill_at = Clock::now();
    if (n == "record") record_kill_realtime_ns = RealtimeNs();
    clients[n]->Kill(SIGKILL);
    ASSERT_EQ(clients[n]->Wait(10s), -SIGKILL) << n;
    if (n == "record") record_transitions_at_kill = before_transitions.size();
    clients[n] = StartClient(n, 2);
    Child& c = *clients[n];
    row.restart_s = Seconds(c.started() - kill_at);
    kills.push_back(kill_at);
    std::optional<Clock::time_point> caught;
    if (n == "observe") {
      // The event, not a status line's "volume_verified" field (keys are dumped sorted).
      const auto v = c.WaitFor("\"event\":\"volume_verified\"", 30s);
      ASSERT_TRUE(v) << c.Tail();
      caught = v->at;
      std::this_thread::sleep_for(300ms);  // the transitions printed with it
      const auto verified = ObserveEvents(c, "volume_verified");
      ASSERT_FALSE(verified.empty());
      EXPECT_EQ(verified[0]["volume_hash"], verified[0]["server_hash"]);
      std::map<uint64_t, int> seen;
      for (const auto& t : ObserveEvents(c, "transition")) seen[t["seq"].get<uint64_t>()] = t["number"].get<int>();
      EXPECT_TRUE(SameHistory(seen, before_transitions, truth_->transitions()))
          << seen.size() << " transitions shown, " << before_transitions.size() << " at the kill\n" << c.Tail();
      const auto scene = ObserveEvents(c, "scene");
      ASSERT_FALSE(scene.empty());
      EXPECT_EQ(scene[0]["session_id"].get<std::string>(), Hex(session));
    } else if (n == "display") {
      const auto b = c.WaitFor("surfaces built", 30s);
      ASSERT_TRUE(b) << c.Tail();
      caught = b->at;
      // One transition shot per FsmTransition it took up: the server's history.
      std::map<uint64_t, int> shots;
      const auto end = Clock::now() + 5s;
      while (Clock::now() < end && !SameHistory(shots, before_transitions, truth_->transitions())) {
        std::this_thread::sleep_for(100ms);
        shots.clear();
        for (const auto& e : std::filesystem::directory_iterator(dir_ / "display-shots-2")) {
          unsigned long long seq = 0;
          int num = 0;
          if (std::filesystem::file_size(e.path()) > 0 &&
              std::sscanf(e.path().filename().c_str(), "transition-%llu-n%d.png", &seq, &num) == 2)
            shots[seq] = num;
        }
      }
      EXPECT_TRUE(SameHistory(shots, before_transitions, truth_->transitions()))
          << shots.size() << " transition shots, " << before_transitions.size() << " transitions at the kill\n"
          << c.Tail();
      ASSERT_TRUE(c.WaitFor("session " + Hex(session), 1s)) << c.Tail();
    } else if (n == "gui") {
      const auto ok = c.WaitFor("(wait_s 0.5): ok", 30s);
      ASSERT_TRUE(ok) << c.Tail();
      caught = ok->at;
      std::ifstream in(dir_ / "gui-state-2.json");
      const json st = json::parse(in, nullptr, false);
      ASSERT_FALSE(st.is_discarded());
      EXPECT_EQ(st["server"]["session_id"].get<std::string>(), Hex(session));
      EXPECT_EQ(st["server"]["liveness"].get<std::string>(), "alive");
      // The GUI lists the last 12 transitions: the tail of the server's history.
      std::vector<std::pair<uint64_t, int>> shown;
      for (const auto& t : st["fsm"]["transitions"]) shown.emplace_back(t["seq"].get<uint64_t>(), t["number"].get<int>());
      const auto now = truth_->transitions();
      std::vector<std::pair<uint64_t, int>> want_tail;
      for (const auto& t : now)
        if (shown.empty() || t.first <= shown.back().first) want_tail.push_back(t);
      if (want_tail.size() > 12) want_tail.erase(want_tail.begin(), want_tail.end() - 12);
      EXPECT_EQ(shown, want_tail);
      EXPECT_GE(shown.empty() ? 0u : shown.back().first,
                before_transitions.empty() ? 0u : before_transitions.rbegin()->first);
    } else if (n == "xray") {
      ASSERT_TRUE(c.WaitFor("server up", 30s)) << c.Tail();
      const auto im = Shot("faults-shot-1");
      ASSERT_TRUE(im) << c.Tail();
      caught = im->at;
      EXPECT_EQ(im->session_id, session);
      const auto h = truth_->hash_at(im->edit_seq);
      ASSERT_TRUE(h) << "edit " << im->edit_seq;
      EXPECT_EQ(im->volume_hash, *h) << "the restarted X-ray client imaged another volume than the server's";
      EXPECT_GT(im->edit_seq, 0u);
    } else if (n == "record") {
      ASSERT_TRUE(c.WaitFor("recording domain", 30s)) << c.Tail();
      caught = std::nullopt;  // from the file's log times, once it is closed at the end
    } else if (n == "report") {
      // The first Assessment of the restarted report: the history counted again.
      // (Its first samples may come before the whole history is in: the first
      // one that counts it all is the catch-up.)
      const auto end = Clock::now() + 30s;
      std::optional<Truth::Assessment> first;
      size_t published = 0;
      std::map<uint64_t, int> want;
      while (Clock::now() < end && !first) {
        want = truth_->transitions();
        std::vector<uint32_t> counts(13, 0);
        for (const auto& [seq, num] : want) ++counts[static_cast<size_t>(num)];
        published = 0;
        for (const auto& a : truth_->assessments()) {
          if (a.at <= c.started() || a.session_id != session) continue;
          ++published;
          if (a.transitions == want.size() && a.counts == counts) {
            first = a;
            break;
          }
        }
        std::this_thread::sleep_for(10ms);
      }
      ASSERT_TRUE(first) << published << " Assessments from the restarted report, none with the server's "
                         << want.size() << " transitions\n" << c.Tail();
      caught = first->at;
    }
    if (caught) row.caught_up_s = Seconds(*caught - kill_at);
    rows.push_back(row);
    std::this_thread::sleep_for(1s);  // the next kill in a window of its own
  }
  // The killed recorder's file is cut short but readable up to its last
  // flush (read now: decoding it in the kill window would load the machine).
  const RecordedFile f1 = ReadRecording(RecordPath(1), 0, session);
  EXPECT_TRUE(f1.readable);
  EXPECT_GT(f1.messages, 100u);
  EXPECT_GE(f1.bricks.size(), f1.stored_bricks);
  // The recorder's second file: closed cleanly, its latched state whole.
  clients["record"]->Kill(SIGTERM);
  EXPECT_EQ(clients["record"]->Wait(20s), 0);
  const RecordedFile f2 = ReadRecording(RecordPath(2), record_transitions_at_kill, session);
  EXPECT_GT(f2.stored_bricks, 0u);
  EXPECT_EQ(f2.bricks.size(), f2.stored_bricks);
  EXPECT_GE(f2.transitions.size(), record_transitions_at_kill);
  EXPECT_EQ(f2.scene_sessions, std::set<uint64_t>{session});
  ASSERT_GT(f2.complete_log_ns, record_kill_realtime_ns);
  for (auto& r : rows)
    if (r.client == "record") r.caught_up_s = static_cast<double>(f2.complete_log_ns - record_kill_realtime_ns) * 1e-9;

  // Let the window after the last catch-up close, then judge the servo.
  std::this_thread::sleep_for(1200ms);
  const auto statuses = truth_->statuses();
  const int64_t first_kill_ns = MonotonicNs(kills.front());  // the quiet windows end before it
  for (size_t i = 0; i < rows.size(); ++i) {
    Row& r = rows[i];
    const int64_t from = MonotonicNs(kills[i]);
    const int64_t to = from + static_cast<int64_t>(std::max(r.caught_up_s, 0.5) * 1e9);
    r.during = ServoOver(statuses, session, from, to);
    r.quiet = ServoQuiet(statuses, session, MonotonicNs(quiet_from), first_kill_ns, r.during.windows);
  }

  std::printf("\n[faults] clients SIGKILLed mid-drilling and restarted (server: real-time clock, %s)\n",
              statuses.back().realtime ? "SCHED_FIFO" : "no SCHED_FIFO");
  std::printf("[faults] %-8s %10s %12s %8s %12s %12s %7s %10s %10s %9s\n", "client", "restart s", "caught-up s",
              "win k/q", "p99 kill us", "p99 quiet us", "ratio", "overruns k", "overruns q", "min Hz");
  for (const Row& r : rows) {
    const double ratio = r.quiet.p99_us > 0 ? r.during.p99_us / r.quiet.p99_us : 0.0;
    const std::string win = std::to_string(r.during.windows) + "/" + std::to_string(r.quiet.windows);
    std::printf("[faults] %-8s %10.3f %12.3f %8s %12.0f %12.0f %7.2f %10llu %10llu %9.0f\n", r.client.c_str(),
                r.restart_s, r.caught_up_s, win.c_str(), r.during.p99_us, r.quiet.p99_us, ratio,
                static_cast<unsigned long long>(r.during.overruns), static_cast<unsigned long long>(r.quiet.overruns),
                r.during.min_rate_hz);
  }
  for (const Row& r : rows) {
    SCOPED_TRACE(r.client);
    EXPECT_GE(r.caught_up_s, 0.0);
    EXPECT_LE(r.caught_up_s, 15.0);  // a late joiner's whole volume on 2 loaded cores
    EXPECT_LE(r.restart_s, 1.0);
    ASSERT_GE(r.during.windows, 1u);
    ASSERT_GE(r.quiet.windows, std::min<size_t>(r.during.windows, 4)) << "too few quiet windows before the first kill";
#if !defined(__SANITIZE_ADDRESS__)
    EXPECT_LE(r.during.p99_us, std::max(kP99RatioMax * r.quiet.p99_us, kP99FloorUs));
    EXPECT_LE(r.during.overruns, std::max<uint64_t>(4 * r.quiet.overruns, kOverrunsFloorPerWindow * r.during.windows));
    EXPECT_GE(r.during.min_rate_hz, 900.0);
#endif
  }
  server->Kill(SIGTERM);
  EXPECT_EQ(server->Wait(30s), 0) << server->Tail();
}

TEST_F(ProcessFaults, ServerKilledAndRestartedUnderItsClientsIsSeenGoneWithinOneSecondAndTakenUpAgain) {
  auto server = StartServer("60");
  ASSERT_FALSE(HasFailure());
  auto clients = StartClientsInSync();
  ASSERT_FALSE(HasFatalFailure());
  const auto st0 = truth_->WaitSession(0, 10s);
  ASSERT_TRUE(st0);
  const uint64_t old_session = st0->session_id;
  std::this_thread::sleep_for(1s);

  std::map<std::string, size_t> mark;
  for (const auto& n : kClients) mark[n] = clients[n]->line_count();
  const auto killed = Clock::now();
  server->Kill(SIGKILL);
  ASSERT_EQ(server->Wait(10s), -SIGKILL);
  // Each client's own word that the server is gone.
  const std::map<std::string, std::string> gone_line = {{"observe", "\"server_gone\""},
                                                        {"display", "kwsim-display: server gone"},
                                                        {"gui", "(wait_for gone): ok"},
                                                        {"xray", "kwsim-xray: server gone"},
                                                        {"record", "kwsim-record: server gone"},
                                                        {"report", "kwsim-report: server gone"}};
  std::map<std::string, Row> rows;
  for (const auto& n : kClients) rows[n].client = n;
  for (const auto& [n, needle] : gone_line) {
    const auto l = clients[n]->WaitFor(needle, 5s, mark[n]);
    ASSERT_TRUE(l) << clients[n]->Tail();
    rows[n].gone_s = Seconds(l->at - killed);
  }

  // The server back: a new session, which every client takes up.
  truth_->NewServer();
  for (const auto& n : kClients) mark[n] = clients[n]->line_count();
  const uint64_t restart_realtime_ns = RealtimeNs();
  const auto restarted = Clock::now();
  server = StartServer("30");
  ASSERT_FALSE(HasFailure());
  const auto st1 = truth_->WaitSession(old_session, 10s);
  ASSERT_TRUE(st1);
  const uint64_t session = st1->session_id;
  ASSERT_NE(session, old_session);
  {
    // The new session's Scene, then its volume checked against the new server's hash.
    Child& c = *clients["observe"];
    const auto scene = WaitObserveEvent(
        c, "scene", [&](const json& j) { return j["session_id"].get<std::string>() == Hex(session); }, 30s,
        mark["observe"]);
    ASSERT_TRUE(scene) << c.Tail();
    const auto v = WaitObserveEvent(
        c, "volume_verified", [](const json& j) { return j["volume_hash"] == j["server_hash"]; }, 30s, scene->second);
    ASSERT_TRUE(v) << c.Tail();
    rows["observe"].resync_s = Seconds(v->first - restarted);
    EXPECT_FALSE(ObserveEvents(c, "new_session", mark["observe"]).empty()) << c.Tail();
  }
  {
    Child& c = *clients["display"];
    const auto l = c.WaitFor("kwsim-display: session " + Hex(session), 30s, mark["display"]);
    ASSERT_TRUE(l) << c.Tail();
    rows["display"].resync_s = Seconds(l->at - restarted);
  }
  {
    // The first 0.25 s step whose state JSON shows the new session, alive.
    Child& c = *clients["gui"];
    const auto up = c.WaitFor("(wait_for server): ok", 30s, mark["gui"]);
    ASSERT_TRUE(up) << c.Tail();
    size_t from = mark["gui"];
    std::string shown;
    const auto end = Clock::now() + 30s;
    while (Clock::now() < end) {
      const auto step = c.WaitFor("(wait_s 0.25): ok", 5s, from);
      ASSERT_TRUE(step) << c.Tail();
      from = c.line_count();
      std::ifstream in(dir_ / "gui-state-1.json");
      const json st = json::parse(in, nullptr, false);
      if (st.is_discarded()) continue;  // being replaced
      shown = st["server"]["session_id"].get<std::string>();
      if (shown == Hex(session) && st["server"]["liveness"] == "alive") {
        rows["gui"].resync_s = Seconds(step->at - restarted);
        break;
      }
    }
    EXPECT_EQ(shown, Hex(session)) << c.Tail();
  }
  {
    Child& c = *clients["xray"];
    ASSERT_TRUE(c.WaitFor("kwsim-xray: server up", 30s, mark["xray"])) << c.Tail();
    const auto im = Shot("faults-shot-2");
    ASSERT_TRUE(im) << c.Tail();
    rows["xray"].resync_s = Seconds(im->at - restarted);
    EXPECT_EQ(im->session_id, session);
    const auto h = truth_->hash_at(im->edit_seq);
    ASSERT_TRUE(h) << "edit " << im->edit_seq;
    EXPECT_EQ(im->volume_hash, *h);
  }
  {
    Child& c = *clients["report"];
    const auto l = c.WaitFor("kwsim-report: attempt " + Hex(session) + "-", 30s, mark["report"]);
    ASSERT_TRUE(l) << c.Tail();
    rows["report"].resync_s = Seconds(l->at - restarted);
    EXPECT_TRUE(c.WaitFor("kwsim-report: server up", 1s, mark["report"])) << c.Tail();
  }
  {
    // The recorder goes on in the same file: the new session's Scene and a
    // kwsim.session record naming it.
    clients["record"]->Kill(SIGTERM);
    EXPECT_EQ(clients["record"]->Wait(20s), 0);
    const RecordedFile f = ReadRecording(RecordPath(1), 0, session);
    EXPECT_EQ(f.scene_sessions, (std::set<uint64_t>{old_session, session}));
    EXPECT_NE(std::find(f.metadata_sessions.begin(), f.metadata_sessions.end(), std::to_string(session)),
              f.metadata_sessions.end());
    ASSERT_GT(f.first_scene_log_ns_of, restart_realtime_ns);
    rows["record"].resync_s = static_cast<double>(f.first_scene_log_ns_of - restart_realtime_ns) * 1e-9;
    EXPECT_TRUE(clients["record"]->WaitFor("kwsim-record: server up", 1s, mark["record"]))
        << clients["record"]->Tail();
  }

  std::printf("\n[faults] server SIGKILLed under its clients and restarted (session %s -> %s)\n", Hex(old_session).c_str(),
              Hex(session).c_str());
  std::printf("[faults] %-8s %20s %28s\n", "client", "kill -> gone s", "restart -> new session s");
  for (const auto& n : kClients) {
    const Row& r = rows[n];
    if (r.gone_s >= 0)
      std::printf("[faults] %-8s %20.3f %28.3f\n", n.c_str(), r.gone_s, r.resync_s);
    else
      std::printf("[faults] %-8s %20s %28.3f  (%s)\n", n.c_str(), "-", r.resync_s, r.note.c_str());
  }
  for (const auto& n : kClients) {
    SCOPED_TRACE(n);
    const Row& r = rows[n];
    if (gone_line.count(n)) {
      EXPECT_GE(r.gone_s, 0.0);
      EXPECT_LE(r.gone_s, 1.0);
    }
    EXPECT_GE(r.resync_s, 0.0);
    EXPECT_LE(r.resync_s, 20.0);
  }
  server->Kill(SIGTERM);
  EXPECT_EQ(server->Wait(30s), 0) << server->Tail();
}

}  // namespace
}  // namespace kwsim
