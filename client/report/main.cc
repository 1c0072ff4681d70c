// kwsim-report: the instructor's assessment of K-wire drilling sessions.
// From recorded sessions (MCAP files) or live on DDS (--live), it computes
// each attempt's training metrics (docs/metrics.md), writes one
// self-contained HTML page with plots after the paper's Fig. 6, the PNGs and
// JSON; live, it publishes a kwsim_Assessment per attempt as it changes
// (at most 2 Hz) and once complete.
//
// Exit codes: 0 ok; 2 bad options or input (the message names the file and
// what); 3 DDS failure.
#include <signal.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "client/report/analyzer.h"
#include "client/report/html.h"
#include "client/report/json.h"
#include "client/report/plots.h"
#include "common/dds/endpoint.h"
#include "common/dds/participant.h"
#include "common/rt/thread_priority.h"

namespace kwsim::report {
// client/report/mcap_source.cc: decodes each recorded message of the file and
// calls the matching Add in log-time order; throws with the file and offset
// on malformed input.
void ReadSessionFile(const std::string& path, SessionAnalyzer& a);
}  // namespace kwsim::report

namespace {

using namespace kwsim;
using namespace kwsim::report;
using Clock = std::chrono::steady_clock;

std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop = true; }

struct Options {
  std::vector<std::string> files;
  std::string out_dir;
  std::string json_path;
  bool live = false;
  double duration_s = 0.0;
  double risk_margin_mm = 1.0;
  int width_px = 1200;
  int height_px = 500;
  std::string dds_config;
  int nice = rt::kClientNice;
};

// Status lines go to stdout, or to stderr when stdout carries the JSON.
FILE* g_log = stdout;
void Log(const std::string& s) {
  std::fprintf(g_log, "kwsim-report: %s\n", s.c_str());
  std::fflush(g_log);
}

struct InputAttempts {
  std::string source;
  SessionAnalyzer analyzer;
};

// Writes DIR/<session>-<attempt>-<plot>.png, DIR/report.html and the JSON.
// Returns false (message printed) when a file cannot be written.
bool WriteOutputs(const Options& o, const std::vector<std::unique_ptr<InputAttempts>>& inputs) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(o.out_dir, ec);
  if (ec) {
    std::fprintf(stderr, "kwsim-report: --out %s: cannot create the folder: %s\n", o.out_dir.c_str(),
                 ec.message().c_str());
    return false;
  }
  const PlotSize size{o.width_px, o.height_px};
  std::vector<HtmlAttempt> html;
  std::vector<const AttemptReport*> all;
  std::vector<std::string> labels;
  for (const auto& in : inputs) {
    for (const auto& a : in->analyzer.attempts()) {
      HtmlAttempt h;
      h.report = &a;
      h.source = in->source;
      h.plots = RenderPlots(a, size);
      const std::string label = AttemptLabel(a.metrics);
      for (const auto& p : h.plots) {
        const fs::path path = fs::path(o.out_dir) / (label + "-" + p.name + ".png");
        std::ofstream f(path, std::ios::binary);
        f.write(reinterpret_cast<const char*>(p.png.data()), static_cast<std::streamsize>(p.png.size()));
        if (!f) {
          std::fprintf(stderr, "kwsim-report: %s: cannot write\n", path.c_str());
          return false;
        }
      }
      html.push_back(std::move(h));
      all.push_back(&a);
      labels.push_back(label + (a.metrics.trainee_id.empty() ? "" : " (" + a.metrics.trainee_id + ")"));
    }
  }
  std::vector<uint8_t> overlay;
  if (all.size() > 1) {
    overlay = EncodePng(PlotForceOverlay(all, labels, size));
    const fs::path path = fs::path(o.out_dir) / "overlay-force.png";
    std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(overlay.data()),
                                                static_cast<std::streamsize>(overlay.size()));
  }
  const fs::path html_path = fs::path(o.out_dir) / "report.html";
  {
    std::ofstream f(html_path, std::ios::binary);
    f << RenderHtml(html, overlay);
    if (!f) {
      std::fprintf(stderr, "kwsim-report: %s: cannot write\n", html_path.c_str());
      return false;
    }
  }
  if (!o.json_path.empty()) {
    const std::string text = ReportJson(all).dump(2) + "\n";
    if (o.json_path == "-") {
      std::fwrite(text.data(), 1, text.size(), stdout);
      std::fflush(stdout);
    } else {
      std::ofstream f(o.json_path, std::ios::binary);
      f << text;
      if (!f) {
        std::fprintf(stderr, "kwsim-report: --json %s: cannot write\n", o.json_path.c_str());
        return false;
      }
    }
  }
  Log("wrote " + html_path.string() + " (" + std::to_string(all.size()) + " attempts)");
  return true;
}

// ---- live ------------------------------------------------------------------

// A sample taken from DDS, kept until the batch is sorted by source time.
// Scene's sequences are copied into the holder (the loan is returned at once);
// the X-ray image's PNG and the edit's brick list are not needed and dropped.
struct SceneHolder {
  kwsim_Scene scene{};
  std::vector<kwsim_BoneInfo> bones;
  std::vector<kwsim_WireInfo> wires;
  std::vector<kwsim_RiskStructure> risks;
  explicit SceneHolder(const kwsim_Scene& s) : scene(s) {
    bones.assign(s.bones._buffer, s.bones._buffer + (s.bones._buffer ? s.bones._length : 0));
    wires.assign(s.wires._buffer, s.wires._buffer + (s.wires._buffer ? s.wires._length : 0));
    risks.assign(s.risk_structures._buffer, s.risk_structures._buffer + (s.risk_structures._buffer ? s.risk_structures._length : 0));
    Point(scene.bones, bones);
    Point(scene.wires, wires);
    Point(scene.risk_structures, risks);
  }
  template <typename Seq, typename V>
  static void Point(Seq& seq, V& v) {
    seq._buffer = v.empty() ? nullptr : v.data();
    seq._length = seq._maximum = static_cast<uint32_t>(v.size());
    seq._release = false;
  }
};

struct Item {
  int64_t stamp_ns;
  int order;  // ties: Scene and ServerStatus first
  size_t index;
};

class LiveSession {
 public:
  LiveSession(const Options& o, SessionAnalyzer& a)
      : o_(o),
        a_(a),
        participant_(dds::ParticipantOptions{dds::DomainFromEnv(0), o.dds_config, "kwsim-report"}),
        scene_(participant_),
        status_(participant_),
        transitions_(participant_),
        edits_(participant_),
        images_(participant_),
        // Deeper than keep-last 1: every ToolState between two polls counts.
        tools_(participant_, dds::TopicTraits<kwsim_ToolState>::kProfile, dds::TopicTraits<kwsim_ToolState>::kName,
               dds::QosOverrides{4096, 0}),
        writer_(participant_),
        waitset_(participant_) {
    waitset_.Attach(scene_);
    waitset_.Attach(status_);
    waitset_.Attach(transitions_);
    waitset_.Attach(edits_);
    waitset_.Attach(images_);
    waitset_.Attach(tools_);
  }
  const dds::Participant& participant() const { return participant_; }
  // ServerStatus' writer holds its liveliness lease: false once a server
  // stopped or was killed (the lease lapsed), true again when one is back.
  bool server_alive() const { return status_.AliveWriters() > 0; }

  // One batch of samples, fed to the analyzer in source-time order.
  void Poll(std::chrono::milliseconds timeout) {
    waitset_.Wait(timeout);
    std::vector<std::unique_ptr<SceneHolder>> scenes;
    std::vector<kwsim_ServerStatus> statuses;
    std::vector<kwsim_FsmTransition> transitions;
    std::vector<kwsim_VoxelEdit> edits;
    std::vector<kwsim_XrayImage> images;
    std::vector<kwsim_ToolState> tools;
    std::vector<Item> items;
    scene_.TakeEach([&](const kwsim_Scene& s, const dds::SampleInfo& i) {
      items.push_back({i.source_timestamp_ns, 0, scenes.size()});
      scenes.push_back(std::make_unique<SceneHolder>(s));
    });
    status_.TakeEach([&](const kwsim_ServerStatus& s, const dds::SampleInfo& i) {
      items.push_back({i.source_timestamp_ns, 1, statuses.size()});
      statuses.push_back(s);
    });
    transitions_.TakeEach([&](const kwsim_FsmTransition& s, const dds::SampleInfo& i) {
      items.push_back({i.source_timestamp_ns, 2, transitions.size()});
      transitions.push_back(s);
    });
    edits_.TakeEach([&](const kwsim_VoxelEdit& s, const dds::SampleInfo& i) {
      items.push_back({i.source_timestamp_ns, 3, edits.size()});
      edits.push_back(s);
      edits.back().brick_ids = {};  // not needed; the loan's buffer goes back
    });
    images_.TakeEach([&](const kwsim_XrayImage& s, const dds::SampleInfo& i) {
      items.push_back({i.source_timestamp_ns, 4, images.size()});
      images.push_back(s);
      images.back().png = {};
    });
    tools_.TakeEach(
        [&](const kwsim_ToolState& s, const dds::SampleInfo& i) {
          items.push_back({i.source_timestamp_ns, 5, tools.size()});
          tools.push_back(s);
        },
        4096);
    std::stable_sort(items.begin(), items.end(), [](const Item& x, const Item& y) {
      return x.stamp_ns != y.stamp_ns ? x.stamp_ns < y.stamp_ns : x.order < y.order;
    });
    for (const Item& it : items) {
      switch (it.order) {
        case 0: a_.Add(scenes[it.index]->scene); break;
        case 1: a_.Add(statuses[it.index]); break;
        case 2: a_.Add(transitions[it.index]); break;
        case 3: a_.Add(edits[it.index]); break;
        case 4: a_.Add(images[it.index]); break;
        default: a_.Add(tools[it.index]); break;
      }
    }
  }

  // Publishes each attempt whose metrics changed, at most 2 Hz per attempt,
  // and at once when it became complete. force: every attempt not yet
  // published complete (the final round).
  void Publish(bool force) {
    const auto now = Clock::now();
    const auto& attempts = a_.attempts();
    published_.resize(attempts.size());
    for (size_t i = 0; i < attempts.size(); ++i) {
      auto& p = published_[i];
      const AttemptReport& r = attempts[i];
      const bool newly_complete = r.metrics.complete && !p.complete_sent;
      if (!newly_complete && !force && now - p.at < std::chrono::milliseconds(500)) continue;
      std::string dump = MetricsJson(r.metrics).dump();
      if (dump == p.dump && !newly_complete) continue;
      std::vector<kwsim_RiskApproach> storage;
      const kwsim_Assessment msg = ToAssessment(r, storage);
      writer_.Write(msg);
      p.dump = std::move(dump);
      p.at = now;
      p.complete_sent = r.metrics.complete;
      ++written_;
    }
  }
  void Flush() { writer_.WaitForAcks(std::chrono::seconds(2)); }
  uint64_t written() const { return written_; }

 private:
  struct Published {
    std::string dump;
    Clock::time_point at{};
    bool complete_sent = false;
  };
  const Options& o_;
  SessionAnalyzer& a_;
  dds::Participant participant_;
  dds::Reader<kwsim_Scene> scene_;
  dds::Reader<kwsim_ServerStatus> status_;
  dds::Reader<kwsim_FsmTransition> transitions_;
  dds::Reader<kwsim_VoxelEdit> edits_;
  dds::Reader<kwsim_XrayImage> images_;
  dds::Reader<kwsim_ToolState> tools_;
  dds::Writer<kwsim_Assessment> writer_;
  dds::WaitSet waitset_;
  std::vector<Published> published_;
  uint64_t written_ = 0;
};

int RunLive(const Options& o, SessionAnalyzer& a) {
  std::unique_ptr<LiveSession> live;
  try {
    live = std::make_unique<LiveSession>(o, a);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kwsim-report: DDS: %s\n", e.what());
    return 3;
  }
  Log("live on domain " + std::to_string(live->participant().domain_id()) + " (" + live->participant().config_path() +
      "), waiting for kwsim-server");
  const auto end = o.duration_s > 0 ? Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                                          std::chrono::duration<double>(o.duration_s))
                                    : Clock::time_point::max();
  size_t attempts_seen = 0;
  bool alive = false;
  try {
    while (!g_stop && Clock::now() < end) {
      live->Poll(std::chrono::milliseconds(20));
      if (live->server_alive() != alive) {
        alive = !alive;
        Log(alive ? "server up" : "server gone");
      }
      if (a.attempts().size() != attempts_seen) {
        attempts_seen = a.attempts().size();
        const Metrics& m = a.attempts().back().metrics;
        Log("attempt " + AttemptLabel(m) + " ('" + m.scenario_name + "')");
      }
      live->Publish(false);
    }
    live->Poll(std::chrono::milliseconds(0));
    a.Finish();
    live->Publish(true);
    live->Flush();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kwsim-report: DDS: %s\n", e.what());
    return 3;
  }
  Log("live done: " + std::to_string(a.attempts().size()) + " attempts, " + std::to_string(live->written()) +
      " Assessment samples written");
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"kwsim-report: training metrics, plots and an HTML report of K-wire drilling sessions"};
  Options o;
  app.add_option("files", o.files, "recorded sessions (MCAP)");
  app.add_option("--out", o.out_dir, "folder for report.html and the PNG plots")->required();
  app.add_option("--json", o.json_path, "write the metrics as JSON to PATH ('-': stdout)");
  app.add_flag("--live", o.live, "join the DDS domain, assess the running session and publish Assessment");
  app.add_option("--duration", o.duration_s, "--live: seconds to run (0: until SIGINT/SIGTERM)")
      ->check(CLI::Range(0.0, 1e7));
  app.add_option("--risk-margin-mm", o.risk_margin_mm, "list risk structures the wire came within this of (mm)")
      ->check(CLI::Range(0.0, 1000.0));
  app.add_option("--width", o.width_px, "plot width (pixels)")->check(CLI::Range(200, 8000));
  app.add_option("--height", o.height_px, "plot height (pixels)")->check(CLI::Range(100, 8000));
  app.add_option("--dds-config", o.dds_config, "Cyclone DDS XML config (default: KWSIM_DDS_CONFIG, else loopback)");
  app.add_option("--nice", o.nice, "scheduling nice value (0-19) on the haptic PC")->check(CLI::Range(0, 19));
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  if (o.json_path == "-") g_log = stderr;
  if (o.files.empty() && !o.live) {
    std::fprintf(stderr, "kwsim-report: no input: give recorded session files or --live\n");
    return 2;
  }
  if (!o.files.empty() && o.live) {
    std::fprintf(stderr, "kwsim-report: give either files or --live, not both\n");
    return 2;
  }
  AnalyzerOptions ao;
  ao.risk_margin_m = o.risk_margin_mm * 1e-3;

  std::vector<std::unique_ptr<InputAttempts>> inputs;
  if (o.live) {
    if (const rt::ReniceResult rn = rt::ReniceProcess(o.nice); rn.failed > 0)
      std::fprintf(stderr, "kwsim-report: --nice %d: %s\n", o.nice, rn.error.c_str());
    signal(SIGINT, OnSignal);
    signal(SIGTERM, OnSignal);
    inputs.push_back(std::make_unique<InputAttempts>(InputAttempts{"live", SessionAnalyzer(ao)}));
    if (const int rc = RunLive(o, inputs.back()->analyzer); rc != 0) return rc;
  } else {
#if defined(KWSIM_REPORT_HAVE_MCAP)
    for (const auto& f : o.files) {
      std::error_code ec;
      if (!std::filesystem::is_regular_file(f, ec)) {
        std::fprintf(stderr, "kwsim-report: %s: not a readable file\n", f.c_str());
        return 2;
      }
      inputs.push_back(std::make_unique<InputAttempts>(InputAttempts{f, SessionAnalyzer(ao)}));
      try {
        ReadSessionFile(f, inputs.back()->analyzer);
      } catch (const std::exception& e) {
        std::fprintf(stderr, "kwsim-report: %s: %s\n", f.c_str(), e.what());
        return 2;
      }
      inputs.back()->analyzer.Finish();
      Log(f + ": " + std::to_string(inputs.back()->analyzer.attempts().size()) + " attempts");
    }
#else
    std::fprintf(stderr, "kwsim-report: MCAP input not built yet (%s)\n", o.files.front().c_str());
    return 2;
#endif
  }
  try {
    if (!WriteOutputs(o, inputs)) return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kwsim-report: writing the report in %s: %s\n", o.out_dir.c_str(), e.what());
    return 2;
  }
  return 0;
}
