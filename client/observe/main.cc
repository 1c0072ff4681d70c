// kwsim-observe: the instructor's terminal view of a running kwsim-server,
// and the reference client of the wire contract (docs/protocol.md). Joins at
// any time, prints the transition history, the live state and forces, depth,
// the volume check and the server's health; says when the server is gone and
// when it is back. With --json: one JSON object per line per event.
#include <signal.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>

#include "client/core/session_mirror.h"
#include "common/dds/participant.h"
#include "common/rt/thread_priority.h"

namespace {

using namespace kwsim;
using client::HexHash;
using Clock = std::chrono::steady_clock;

std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop = true; }

struct Options {
  std::string dds_config;
  bool json = false;
  double duration_s = 0.0;
  double interval_s = 1.0;
  bool exit_when_gone = false;
  int nice = rt::kClientNice;
};

class Printer {
 public:
  explicit Printer(bool json) : json_(json), t0_(Clock::now()) {}

  void Event(nlohmann::json j, const std::string& text) {
    if (json_) {
      j["wall_s"] = Seconds();
      std::puts(j.dump().c_str());
    } else {
      std::puts(text.c_str());
    }
    std::fflush(stdout);
  }
  double Seconds() const { return std::chrono::duration<double>(Clock::now() - t0_).count(); }

 private:
  bool json_;
  Clock::time_point t0_;
};

std::string Fmt(const char* f, auto... args) {
  char buf[512];
  std::snprintf(buf, sizeof buf, f, args...);
  return buf;
}

void PrintTransition(Printer& out, const client::Transition& t) {
  out.Event({{"event", "transition"},
             {"seq", t.seq},
             {"attempt_id", t.attempt_id},
             {"number", t.number},
             {"from", client::ToString(t.from)},
             {"to", client::ToString(t.to)},
             {"cause", client::ToString(t.cause)},
             {"sim_time_s", t.sim_time_s},
             {"depth_m", t.depth_m},
             {"incidence_angle_rad", t.incidence_angle_rad}},
            Fmt("  #%-2d %-12s -> %-12s t %8.3f s  depth %6.2f mm  incidence %4.1f deg  (%s; seq %llu, attempt %u)",
                t.number, client::ToString(t.from), client::ToString(t.to), t.sim_time_s, t.depth_m * 1e3,
                t.incidence_angle_rad * 57.29577951308232, client::ToString(t.cause),
                static_cast<unsigned long long>(t.seq), t.attempt_id));
}

void PrintStatus(Printer& out, const client::SessionMirror& m) {
  nlohmann::json j = {{"event", "status"}, {"state", client::ToString(m.state())}};
  std::string line = Fmt("%-12s", client::ToString(m.state()));
  if (const auto& t = m.latest_tool()) {
    const double f = std::sqrt(t->force_N.x * t->force_N.x + t->force_N.y * t->force_N.y + t->force_N.z * t->force_N.z);
    const double q =
        std::sqrt(t->torque_Nm.x * t->torque_Nm.x + t->torque_Nm.y * t->torque_Nm.y + t->torque_Nm.z * t->torque_Nm.z);
    j["sim_time_s"] = t->sim_time_s;
    j["force_N"] = {t->force_N.x, t->force_N.y, t->force_N.z};
    j["torque_Nm"] = {t->torque_Nm.x, t->torque_Nm.y, t->torque_Nm.z};
    j["depth_m"] = t->depth_m;
    j["drill_rpm"] = t->drill_rpm;
    j["thrust_N"] = t->thrust_N;
    j["feed_rate_mps"] = t->feed_rate_mps;
    j["device_health"] = client::ToString(t->device_health);
    j["force_limit_N"] = t->force_limit_N;
    j["continuous_load"] = t->continuous_load;
    j["toolstate_received"] = m.tool_received();
    j["toolstate_missed"] = m.tool_missed();
    line = Fmt("[%7.2f s] %-12s |F| %5.2f N (limit %4.1f N, load %3.0f %%)  |T| %6.3f N·m  depth %6.2f mm  %5.0f rpm  "
               "thrust %5.1f N  feed %5.2f mm/s",
               t->sim_time_s, client::ToString(m.state()), f, t->force_limit_N, t->continuous_load * 100.0, q,
               t->depth_m * 1e3, t->drill_rpm, t->thrust_N, t->feed_rate_mps * 1e3);
  }
  if (const auto& s = m.status()) {
    j["loop_rate_hz"] = s->loop_rate_hz;
    j["period_error_p99_us"] = s->period_error_p99_us;
    j["compute_p99_us"] = s->compute_p99_us;
    j["overruns"] = s->overruns;
    j["realtime_scheduling"] = s->realtime_scheduling;
    j["server_device_health"] = client::ToString(s->device_health);
    j["device_faults"] = s->device_faults;
    j["ticks"] = s->ticks;
    j["passivity_energy_J"] = s->passivity_energy_J;
    j["passivity_dissipated_J"] = s->passivity_dissipated_J;
    j["passivity_active_ticks"] = s->passivity_active_ticks;
    line += Fmt(" | loop %.0f Hz, period p99 %.0f µs, compute p99 %.0f µs, overruns %llu%s | device %s"
                " | passivity %+.4f J, damped %llu ticks",
                s->loop_rate_hz, s->period_error_p99_us, s->compute_p99_us, static_cast<unsigned long long>(s->overruns),
                s->realtime_scheduling ? "" : " (no RT)", client::ToString(s->device_health), s->passivity_energy_J,
                static_cast<unsigned long long>(s->passivity_active_ticks));
  }
  const auto& h = m.last_hash_check();
  j["volume_verified"] = h.done && h.matched;
  line += h.done ? (h.matched ? " | volume ok" : " | VOLUME MISMATCH") : " | volume ...";
  out.Event(j, line);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"kwsim-observe: watch a kwsim-server session (joins at any time)"};
  Options o;
  app.add_option("--dds-config", o.dds_config, "Cyclone DDS XML config (default: KWSIM_DDS_CONFIG, else loopback)");
  app.add_flag("--json", o.json, "one JSON object per line per event, for scripts");
  app.add_option("--duration", o.duration_s, "seconds to watch (0: until Ctrl-C)")->check(CLI::Range(0.0, 1e7));
  app.add_option("--interval", o.interval_s, "seconds between status lines")->check(CLI::Range(0.05, 3600.0));
  app.add_flag("--exit-when-gone", o.exit_when_gone, "exit (code 1) when the server is gone");
  app.add_option("--nice", o.nice,
                 "scheduling nice value (0-19): on the haptic PC a client yields the CPU to the servo when that runs "
                 "without SCHED_FIFO")
      ->check(CLI::Range(0, 19));
  CLI11_PARSE(app, argc, argv);
  // Before the participant: DDS's threads inherit it.
  if (const rt::ReniceResult rn = rt::ReniceProcess(o.nice); rn.failed > 0) {
    std::fprintf(stderr, "kwsim-observe: --nice %d: %s\n", o.nice, rn.error.c_str());
  }
  signal(SIGINT, OnSignal);
  signal(SIGTERM, OnSignal);

  std::unique_ptr<dds::Participant> participant;
  std::unique_ptr<client::SessionMirror> mirror;
  try {
    participant = std::make_unique<dds::Participant>(
        dds::ParticipantOptions{dds::DomainFromEnv(0), o.dds_config, "kwsim-observe"});
    mirror = std::make_unique<client::SessionMirror>(*participant);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kwsim-observe: DDS: %s\n", e.what());
    return 3;
  }
  Printer out(o.json);
  out.Event({{"event", "waiting"}, {"domain", participant->domain_id()}, {"dds_config", participant->config_path()}},
            Fmt("kwsim-observe: waiting for kwsim-server (domain %u, %s)", participant->domain_id(),
                participant->config_path().c_str()));

  const auto end = o.duration_s > 0 ? Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                                          std::chrono::duration<double>(o.duration_s))
                                    : Clock::time_point::max();
  auto next_status = Clock::now();
  std::string last_error;
  int code = 0;
  while (!g_stop && Clock::now() < end) {
    const client::MirrorChanges ch = mirror->Poll(std::chrono::milliseconds(20));
    if (ch.server_up) out.Event({{"event", "server_up"}}, "kwsim-observe: server up");
    if (ch.new_session) out.Event({{"event", "new_session"}}, "kwsim-observe: a new server session: rebuilding");
    if (ch.scene && mirror->scene()) {
      const auto& s = *mirror->scene();
      out.Event({{"event", "scene"},
                 {"session_id", HexHash(s.session_id)},
                 {"attempt_id", s.attempt_id},
                 {"revision", s.revision},
                 {"scenario", s.scenario_name},
                 {"schema_version", s.schema_version},
                 {"stored_bricks", s.stored_bricks},
                 {"placed_wires", std::count_if(s.wires.begin(), s.wires.end(),
                                                [](const auto& w) { return w.status == kwsim_WIRE_DISCARDED; })}},
                Fmt("kwsim-observe: scene '%s' (session %s, attempt %u, revision %u, schema %u): %u bricks, %zu bones, "
                    "%zu risk structures, plan into %s",
                    s.scenario_name.c_str(), HexHash(s.session_id).c_str(), s.attempt_id, s.revision, s.schema_version,
                    s.stored_bricks, s.bones.size(), s.risk_structures.size(), s.plan.bone.c_str()));
    }
    if (ch.new_transitions > 0) {
      const auto& all = mirror->transitions();
      for (size_t i = all.size() - ch.new_transitions; i < all.size(); ++i) PrintTransition(out, all[i]);
    }
    if (ch.volume_resync) {
      out.Event({{"event", "volume_resync"}, {"bricks_missing", mirror->bricks_missing()},
                 {"pending_edits", mirror->backlog().pending_edits}, {"resyncs", mirror->volume_resyncs()}},
                Fmt("kwsim-observe: %zu bricks still missing and no chunk for a while: fetching the volume again (try %llu)",
                    mirror->bricks_missing(), static_cast<unsigned long long>(mirror->volume_resyncs())));
    }
    if (ch.volume_verified || ch.volume_mismatch) {
      const auto& h = mirror->last_hash_check();
      out.Event({{"event", h.matched ? "volume_verified" : "volume_mismatch"},
                 {"edit_seq", h.edit_seq},
                 {"volume_hash", HexHash(h.our_hash)},
                 {"server_hash", HexHash(h.server_hash)},
                 {"bricks", mirror->bricks_received()}},
                h.matched ? Fmt("kwsim-observe: volume %zu bricks, hash %s equals the server's (edit %llu)",
                                mirror->bricks_received(), HexHash(h.our_hash).c_str(),
                                static_cast<unsigned long long>(h.edit_seq))
                          : Fmt("kwsim-observe: VOLUME MISMATCH: hash %s, server %s (edit %llu)", HexHash(h.our_hash).c_str(),
                                HexHash(h.server_hash).c_str(), static_cast<unsigned long long>(h.edit_seq)));
    }
    if (!mirror->last_error().empty() && mirror->last_error() != last_error) {
      last_error = mirror->last_error();
      out.Event({{"event", "error"}, {"message", last_error}}, "kwsim-observe: " + last_error);
    }
    if (ch.server_gone) {
      out.Event({{"event", "server_gone"}}, "kwsim-observe: server gone");
      if (o.exit_when_gone) {
        code = 1;
        break;
      }
    }
    if (Clock::now() >= next_status && mirror->liveness() == client::Liveness::kAlive && mirror->scene()) {
      next_status = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(o.interval_s));
      PrintStatus(out, *mirror);
    }
  }
  const auto& h = mirror->last_hash_check();
  out.Event({{"event", "exit"},
             {"transitions", mirror->transitions().size()},
             {"transition_gaps", mirror->transition_gaps()},
             {"toolstate_received", mirror->tool_received()},
             {"toolstate_missed", mirror->tool_missed()},
             {"toolstate_off_grid", mirror->tool_off_grid()},
             {"volume_verified", h.done && h.matched},
             {"volume_hash", HexHash(mirror->volume_hash())},
             {"bricks_received", mirror->bricks_received()},
             {"stored_bricks", mirror->scene() ? mirror->scene()->stored_bricks : 0u},
             {"newest_edit_seq", mirror->newest_edit_seq()},
             {"edits_received", mirror->edits_received()},
             {"edits_verified", mirror->edits_verified()},
             {"volume_resyncs", mirror->volume_resyncs()},
             {"backlog",
              {{"holding", mirror->backlog().holding},
               {"early_chunks", mirror->backlog().early_chunks},
               {"pending_edits", mirror->backlog().pending_edits},
               {"status_pending", mirror->backlog().status_pending},
               {"chunks_lost", mirror->backlog().chunks_lost},
               {"chunks_rejected", mirror->backlog().chunks_rejected}}}},
            Fmt("kwsim-observe: %zu transitions (%llu missing), ToolState %llu received, %llu missed, %llu off the "
                "tick grid; volume %s",
                mirror->transitions().size(), static_cast<unsigned long long>(mirror->transition_gaps()),
                static_cast<unsigned long long>(mirror->tool_received()),
                static_cast<unsigned long long>(mirror->tool_missed()),
                static_cast<unsigned long long>(mirror->tool_off_grid()),
                h.done ? (h.matched ? "verified" : "MISMATCH") : "not verified"));
  return code;
}
