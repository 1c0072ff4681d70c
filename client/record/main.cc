// kwsim-record: records every kwsim topic on the domain into MCAP files that
// Foxglove and the MCAP libraries read (omgidl schemas, CDR messages).
#include <signal.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <optional>
#include <nlohmann/json.hpp>

#include "client/record/recorder.h"
#include "common/rt/thread_priority.h"

namespace {

std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop = true; }

using Clock = std::chrono::steady_clock;

nlohmann::json Summary(const kwsim::record::Recorder& r, double elapsed_s) {
  nlohmann::json topics = nlohmann::json::object();
  for (const auto& c : r.counts())
    topics[c.topic] = {{"messages", c.messages}, {"bytes", c.bytes},         {"missed", c.missed},
                       {"lost", c.lost},         {"rejected", c.rejected},   {"restarts", c.restarts},
                       {"decode_errors", c.decode_errors}};
  return {{"elapsed_s", elapsed_s},          {"messages", r.total_messages()}, {"missed", r.total_missed()},
          {"bytes_written", r.bytes_written()}, {"files", r.files()}, {"files_latched_bytes", r.files_latched_bytes()},          {"topics", topics}};
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"kwsim-record: every kwsim topic to MCAP (omgidl schemas, cdr messages)"};
  kwsim::record::RecorderOptions o;
  std::string dds_config, stats_json;
  double duration_s = 0, status_s = 5, split_mb = 0;
  bool until_finished = false;
  int nice = 0;  // the recording loses nothing to a busy PC; --nice 10 beside a servo without SCHED_FIFO
  app.add_option("-o,--output", o.output, "MCAP file to write (with --split-*: <stem>-0001.mcap, ...)")->required();
  app.add_option("--split-size-mb", split_mb, "start a new file when this one holds this much beyond the latched state re-written at its start (0: never)")
      ->check(CLI::Range(0.0, 1e6));
  app.add_option("--split-duration-s", o.split_s, "start a new file after this long (0: never)")->check(CLI::Range(0.0, 1e7));
  app.add_option("--flush-interval-s", o.flush_interval_s,
                 "hand the open chunk to the OS at least this often: what a SIGKILL can lose (0-1 s)")
      ->check(CLI::Range(0.01, 1.0));
  app.add_option("--compression", o.compression, "chunk compression: zstd or none")->check(CLI::IsMember({"zstd", "none"}));
  app.add_option("--trainee", o.trainee_id, "trainee id for the session metadata (default: the server's)");
  app.add_option("--topics", o.topics, "record only these DDS topics (default: every kwsim topic)");
  app.add_option("--duration", duration_s, "seconds to record (0: until Ctrl-C)")->check(CLI::Range(0.0, 1e7));
  app.add_flag("--until-server-finished", until_finished,
               "stop once the server reports its run finished or stops (ServerStatus.phase / stopping)");
  app.add_option("--status-interval", status_s, "seconds between status lines (0: none)")->check(CLI::Range(0.0, 3600.0));
  app.add_option("--stats-json", stats_json, "write the counts (per topic: messages, missed, lost) here at exit");
  app.add_option("--dds-config", dds_config, "Cyclone DDS XML config (default: KWSIM_DDS_CONFIG, else loopback)");
  app.add_option("--nice", nice, "scheduling nice value (0-19; default 0: the recording keeps up with a burst; 10 beside a servo without SCHED_FIFO)")->check(CLI::Range(0, 19));
  CLI11_PARSE(app, argc, argv);
  o.split_bytes = static_cast<uint64_t>(split_mb * 1024 * 1024);
  if (const kwsim::rt::ReniceResult rn = kwsim::rt::ReniceProcess(nice); rn.failed > 0)
    std::fprintf(stderr, "kwsim-record: --nice %d: %s\n", nice, rn.error.c_str());
  signal(SIGINT, OnSignal);
  signal(SIGTERM, OnSignal);

  std::unique_ptr<kwsim::dds::Participant> participant;
  try {
    participant = std::make_unique<kwsim::dds::Participant>(
        kwsim::dds::ParticipantOptions{kwsim::dds::DomainFromEnv(0), dds_config, "kwsim-record"});
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kwsim-record: DDS: %s\n", e.what());
    return 3;
  }
  std::unique_ptr<kwsim::record::Recorder> rec;
  try {
    rec = std::make_unique<kwsim::record::Recorder>(*participant, o);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kwsim-record: %s\n", e.what());
    return 2;
  }
  std::printf("kwsim-record: recording domain %u (%s) to %s\n", participant->domain_id(), participant->config_path().c_str(),
              rec->files().back().c_str());
  std::fflush(stdout);
  const auto t0 = Clock::now();
  auto next_status = t0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(status_s));
  std::optional<Clock::time_point> finish_at;
  int code = 0;
  bool server_up = false;
  try {
    while (!g_stop) {
      rec->Poll(std::chrono::milliseconds(50));
      if (rec->server_alive() != server_up) {
        // Said at each change, as the other clients do; the recording goes on
        // (a restarted server's session lands in the same file).
        server_up = !server_up;
        std::printf("kwsim-record: server %s\n", server_up ? "up" : "gone");
        std::fflush(stdout);
      }
      const auto now = Clock::now();
      const double elapsed = std::chrono::duration<double>(now - t0).count();
      if (duration_s > 0 && elapsed >= duration_s) break;
      if (until_finished && !finish_at && (rec->server_phase() == 2 || rec->server_stopping()))
        finish_at = now + std::chrono::milliseconds(1500);  // the last reliable samples still arriving
      if (finish_at && now >= *finish_at) break;
      if (status_s > 0 && now >= next_status) {
        next_status = now + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(status_s));
        std::printf("kwsim-record: %.1f s, %llu messages, %.2f MB, missed %llu, file %s\n", elapsed,
                    static_cast<unsigned long long>(rec->total_messages()), rec->bytes_written() / 1e6,
                    static_cast<unsigned long long>(rec->total_missed()), rec->files().back().c_str());
        std::fflush(stdout);
      }
    }
    rec->Close();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kwsim-record: %s\n", e.what());
    code = 1;
  }
  const double elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
  const nlohmann::json summary = Summary(*rec, elapsed);
  std::printf("kwsim-record: %llu messages in %.1f s to %zu file(s), %.2f MB; missed %llu\n",
              static_cast<unsigned long long>(rec->total_messages()), elapsed, rec->files().size(),
              rec->bytes_written() / 1e6, static_cast<unsigned long long>(rec->total_missed()));
  for (const auto& c : rec->counts())
    if (c.messages > 0 || c.missed + c.lost > 0)
      std::printf("kwsim-record:   %-20s %8llu messages, missed %llu, lost %llu\n", c.topic.c_str(),
                  static_cast<unsigned long long>(c.messages), static_cast<unsigned long long>(c.missed),
                  static_cast<unsigned long long>(c.lost));
  if (!stats_json.empty()) std::ofstream(stats_json) << summary.dump(2) << "\n";
  return code;
}
