// kwsim-server: the haptic PC's process. Loads a scenario, runs the 1 kHz
// servo (simulated device with the scripted operator, or a remote device over
// DDS), publishes the simulation on DDS, and writes a summary.
#include <signal.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <thread>

#include "common/dds/participant.h"
#include "common/validate/validate.h"
#include "server/app/comm.h"
#include "server/app/remote_device.h"
#include "server/app/servo.h"
#include "server/app/volume_export_job.h"
#include "server/sim/procedure.h"

namespace {

std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop = true; }

using namespace kwsim;

const char* kStateNames[] = {"Free", "Point locked", "Axis locked", "Fully locked", "Shift wire", "Align wire"};

struct Options {
  std::string scenario = "default";
  std::string device = "sim";
  std::string clock = "virtual";
  std::string dds_config;
  bool ros2_names = false;
  std::string summary_json;
  double duration_s = 0.0;
  double toolstate_rate_hz = 250.0;
  bool progress = false;
  bool no_dds = false;
  bool print_scenario = false;
  double linger_s = 0.0;
  double start_after_s = 0.0;
  bool wait_for_start = false;
  std::string spin_us = "auto";  // "auto" or a fixed number of µs
  std::string export_dir;
  std::string export_format = "nrrd";
  std::string export_quantity = "hu";
};

// Applies a set_parameter request to the (paused) model; returns the reason
// when refused.
std::string SetParameter(sim::SimModel* m, const std::string& name, double v) {
  // The validator already refused unknown, non-runtime and out-of-range ones.
  const ParameterSpec* spec = FindParameter(name);
  if (!spec || !spec->runtime) return "parameter '" + name + "' cannot change while the server runs";
  auto& sc = m->scenario;
  if (name == "thrust_scale") sc.drilling.thrust_scale = v;
  else if (name == "k_translation_max_N_per_m") sc.fixtures.k_trans_max_Npm = v;
  else if (name == "k_rotation_max_Nm_per_rad") sc.fixtures.k_rot_max_Nmprad = v;
  else if (name == "ramp_alpha") {
    sc.fixtures.gain_ramp_time_constant_s = v <= 0 ? 0.0 : -m->dt_s / std::log(v);
    m->ramp_alpha = v;
  } else if (name == "incidence_limit_rad") sc.fsm.max_incidence_angle_rad = v;
  else if (name == "max_force_N") sc.fixtures.device.peak_force_N = v;
  else if (name == "max_torque_Nm") sc.fixtures.device.peak_torque_Nm = v;
  else if (name == "align_speed_mps") sc.fixtures.align_speed_mps = v;
  else return "internal error: runtime parameter '" + name + "' has no setter";
  return "";
}

// Random per process: Scene/ServerStatus.session_id tell clients a restart.
uint64_t NewSessionId() {
  std::random_device rd;
  const uint64_t id = (static_cast<uint64_t>(rd()) << 32) ^ rd() ^ static_cast<uint64_t>(getpid());
  return id == 0 ? 1 : id;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"kwsim-server: 1 kHz K-wire drilling servo with DDS"};
  Options o;
  app.add_option("--scenario", o.scenario, "scenario file, or 'default' (embedded)");
  app.add_option("--device", o.device, "sim (scripted operator) | remote (DeviceInput topic)")
      ->check(CLI::IsMember({"sim", "remote"}));
  app.add_option("--clock", o.clock, "realtime (1 kHz, absolute deadlines) | virtual (as fast as possible)")
      ->check(CLI::IsMember({"realtime", "virtual"}));
  app.add_option("--dds-config", o.dds_config, "Cyclone DDS XML config (default: deploy/cyclonedds-loopback.xml)");
  app.add_flag("--ros2-names", o.ros2_names,
               "DDS topic and type names as ROS 2 uses them (rt/kwsim/tool_state, kwsim_msgs::msg::dds_::ToolState_); "
               "as KWSIM_DDS_NAMING=ros2, which every client reads");
  app.add_option("--duration", o.duration_s, "seconds to run (default: the scenario's; 0 with remote: until stopped)")
      ->check(CLI::Range(0.0, 1e7));
  app.add_option("--summary-json", o.summary_json, "write the run's summary here");
  app.add_option("--toolstate-rate", o.toolstate_rate_hz, "ToolState publication rate in Hz")->check(CLI::Range(10.0, 1000.0));
  app.add_flag("--progress", o.progress, "progress bar and live FSM state on the terminal");
  app.add_flag("--no-dds", o.no_dds, "run the servo without DDS (virtual batch runs)");
  app.add_option("--spin-us", o.spin_us,
                 "real-time clock: wake this early and spin to each deadline (less jitter, more CPU): 'auto' "
                 "(default) follows the wake-up lateness this machine shows, 50-500 us; a number in [0, 900] is fixed")
      ->check([](const std::string& v) -> std::string {
        if (v == "auto") return "";
        try {
          size_t used = 0;
          const double us = std::stod(v, &used);
          if (used == v.size() && us >= 0.0 && us <= 900.0) return "";
        } catch (const std::exception&) {
        }
        return "--spin-us: expected 'auto' or a number of microseconds in [0, 900], got '" + v + "'";
      });
  app.add_option("--linger", o.linger_s, "keep serving DDS this long after the run (late joiners, instructors)")
      ->check(CLI::Range(0.0, 3600.0));
  app.add_flag("--wait-for-start", o.wait_for_start,
               "serve DDS and hold the servo until a COMMAND_START_SESSION (the GUI's Start, kwsim-command start)");
  app.add_option("--start-after", o.start_after_s,
                 "serve DDS (Scene, volume, commands) this long before the servo starts: clients join first, "
                 "an X-ray client takes its shots before drilling")
      ->check(CLI::Range(0.0, 3600.0));
  app.add_option("--export-dir", o.export_dir,
                 "write the drilled volume (and its labels) here when the run ends, also on SIGINT/SIGTERM; "
                 "COMMAND_EXPORT_VOLUME without a path writes here too");
  app.add_option("--export-format", o.export_format, "nrrd (gzip, default) | nhdr | mha | mhd")
      ->check(CLI::IsMember({"nrrd", "nhdr", "mha", "mhd"}));
  app.add_option("--export-quantity", o.export_quantity, "hu (short, default) | density (float g/cc)")
      ->check(CLI::IsMember({"hu", "density"}));
  app.add_flag("--print-default-scenario", o.print_scenario, "print the embedded default scenario and exit");
  CLI11_PARSE(app, argc, argv);
  if (o.print_scenario) {
    std::puts(sim::DefaultScenarioJson());
    return 0;
  }
  // ToolState carries exactly every Nth tick of the 1 kHz servo.
  const double every = 1000.0 / o.toolstate_rate_hz;
  const auto toolstate_every = static_cast<uint32_t>(std::lround(every));
  if (std::abs(every - toolstate_every) > 1e-3 * every) {
    std::fprintf(stderr,
                 "kwsim-server: --toolstate-rate %g Hz: ToolState carries every Nth tick of the 1 kHz servo, so the rate "
                 "must be 1000/N Hz (1000, 500, 333.333, 250, 200, 125, 100, ...)\n",
                 o.toolstate_rate_hz);
    return 2;
  }
  if (!o.export_dir.empty()) {
    if (auto err = server::CheckExportDir(o.export_dir)) {
      std::fprintf(stderr, "kwsim-server: --export-dir: %s\n", err->c_str());
      return 2;
    }
  }
  if (o.device == "remote" && o.no_dds) {
    std::fprintf(stderr, "kwsim-server: --device remote needs DDS (drop --no-dds)\n");
    return 2;
  }

  std::unique_ptr<sim::SimModel> model;
  try {
    model = sim::MakeSimModel(sim::LoadScenario(o.scenario));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kwsim-server: scenario: %s\n", e.what());
    return 2;
  }
  auto state = std::make_unique<sim::SimState>(*model);
  const server::ClockMode clock = o.clock == "realtime" ? server::ClockMode::kRealtime : server::ClockMode::kVirtual;

  std::unique_ptr<device::SimulatedDevice> sim_device;
  std::unique_ptr<server::RemoteDevice> remote;
  device::HapticDevice* dev = nullptr;
  if (o.device == "remote") {
    remote = std::make_unique<server::RemoteDevice>(model->scenario.device);
    dev = remote.get();
  }
  // Run length: --duration, else the scenario's own (for the scripted
  // device); recomputed when LOAD_SCENARIO brings another scenario.
  double duration = 0.0;
  uint64_t ticks = 0;
  auto set_run_length = [&] {
    duration = o.duration_s > 0 ? o.duration_s : (o.device == "sim" ? model->scenario.duration_s : 0.0);
    ticks = duration > 0 ? static_cast<uint64_t>(duration / model->dt_s + 0.5) : 0;
  };
  set_run_length();

  signal(SIGINT, OnSignal);
  signal(SIGTERM, OnSignal);

  std::unique_ptr<server::ServoLoop> servo;
  std::unique_ptr<server::CommBridge> comm;
  // A servo for the current model and state (also after LOAD_SCENARIO).
  auto make_servo = [&] {
    if (o.device == "sim") {
      sim_device = sim::MakeScenarioDevice(*model);
      dev = sim_device.get();
    }
    auto s = std::make_unique<server::ServoLoop>(*model, *state, *dev, clock, sim_device.get());
    if (o.spin_us == "auto") {
      s->set_spin(100.0, server::SpinModel{});
    } else {
      s->set_spin(std::stod(o.spin_us), server::SpinModel{.adaptive = false});
    }
    if (remote) s->set_device_path_threads(server::DevicePathThreadNames());
    return s;
  };
  servo = make_servo();
  if (!o.no_dds) {
    try {
      server::CommOptions co;
      co.dds_config = o.dds_config;
      if (o.ros2_names) co.naming = "ros2";
      co.wait_for_start = o.wait_for_start;
      co.domain = dds::DomainFromEnv(0);
      co.toolstate_every_ticks = toolstate_every;
      co.remote = remote.get();
      co.clock = clock;
      co.session_id = NewSessionId();
      co.export_dir = o.export_dir;
      comm = std::make_unique<server::CommBridge>(co, *model, *state, *servo);
      comm->Start();
    } catch (const std::exception& e) {
      std::fprintf(stderr, "kwsim-server: DDS: %s\n", e.what());
      return 3;
    }
  }

  std::printf("kwsim-server: scenario '%s' (%s), device %s, clock %s, %s\n", model->scenario.name.c_str(),
              model->scenario.source.c_str(), o.device.c_str(), o.clock.c_str(),
              duration > 0 ? (std::to_string(duration) + " s").c_str() : "until stopped");
  std::fflush(stdout);
  // Before the servo starts, reset, scenario load and parameter requests are
  // answered (the main loop that applies them has not begun): rejected,
  // with the reason, rather than left to time out.
  auto reject_controls_before_start = [&] {
    server::ControlRequest req;
    while (comm->WaitControl(&req, std::chrono::milliseconds(0))) {
      comm->Reply(req.command_id, req.client_id, false,
                  o.wait_for_start ? "the session has not started yet (START_SESSION first)"
                                   : "the session has not started yet (the servo starts after --start-after)");
    }
  };
  if (o.wait_for_start && comm) {
    std::printf("kwsim-server: serving DDS; the servo starts on COMMAND_START_SESSION (kwsim-gui, kwsim-command start)\n");
    std::fflush(stdout);
    std::string trainee;
    while (!g_stop && !comm->WaitStartSession(&trainee, std::chrono::milliseconds(100))) {
      reject_controls_before_start();
    }
    if (!g_stop) std::printf("kwsim-server: session started%s%s\n", trainee.empty() ? "" : " by trainee ", trainee.c_str());
    std::fflush(stdout);
  } else if (o.start_after_s > 0 && comm) {
    std::printf("kwsim-server: serving DDS; the servo starts in %.1f s\n", o.start_after_s);
    std::fflush(stdout);
    const auto start_at = std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                                                 std::chrono::duration<double>(o.start_after_s));
    while (!g_stop && std::chrono::steady_clock::now() < start_at) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      reject_controls_before_start();
    }
  }
  const auto wall0 = std::chrono::steady_clock::now();
  // Stopped while waiting to start: the servo never runs (the summary says 0 ticks).
  if (!g_stop) {
    servo->Start(ticks);
    if (comm) comm->SetPhase(server::ServoPhase::kRunning);
    if (clock == server::ClockMode::kRealtime) {
      const auto& sch = servo->scheduling();
      std::printf("kwsim-server: real-time scheduling %s, memory %s%s%s\n",
                  sch.realtime_granted ? "granted" : "NOT granted", sch.memory_locked ? "locked" : "NOT locked",
                  sch.note.empty() ? "" : ": ", sch.note.c_str());
    }
    std::printf("kwsim-server: ready\n");
    std::fflush(stdout);
  }

  nlohmann::json transitions = nlohmann::json::array();
  nlohmann::json visited = nlohmann::json::array({kStateNames[0]});
  nlohmann::json events = nlohmann::json::array();
  auto drain_events = [&] {
    server::EventMessage e;
    while (servo->events_for_main().TryPop(&e)) {
      if (e.event.kind == sim::SimEventKind::kTransition) {
        transitions.push_back({{"number", e.event.fsm.number},
                               {"from", kStateNames[static_cast<int>(e.event.fsm.from)]},
                               {"to", kStateNames[static_cast<int>(e.event.fsm.to)]},
                               {"time_s", e.event.time_s},
                               {"depth_mm", e.depth_m * 1e3}});
        visited.push_back(kStateNames[static_cast<int>(e.event.fsm.to)]);
        if (o.progress) std::printf("\n  #%-2d %s -> %s at %.3f s\n", e.event.fsm.number,
                                    kStateNames[static_cast<int>(e.event.fsm.from)],
                                    kStateNames[static_cast<int>(e.event.fsm.to)], e.event.time_s);
      } else {
        events.push_back({{"event", sim::ToString(e.event.kind)}, {"time_s", e.event.time_s}, {"depth_mm", e.depth_m * 1e3}});
      }
    }
  };

  const bool realtime = clock == server::ClockMode::kRealtime;
  const auto tick = std::chrono::milliseconds(realtime ? 100 : 20);
  double wall_s = 0.0;
  // After the run, --linger keeps DDS up for late joiners and keeps taking
  // commands: a RESET or LOAD_SCENARIO then runs the scenario again.
  bool lingering = false;
  auto linger_until = std::chrono::steady_clock::now();
  // A new servo (and scripted device) on the current model and state, as a
  // new attempt on the same DDS participant and session; the old servo must
  // be stopped.
  auto relaunch_servo = [&] {
    auto old_servo = std::move(servo);
    auto old_device = std::move(sim_device);
    servo = make_servo();
    // A new scripted device: its sample numbers restart, so must the watchdog's.
    if (sim_device) state->watchdog.Reset();
    comm->Republish(*model, *state, *servo);
    old_servo.reset();
    servo->Start(ticks);
    comm->SetPhase(server::ServoPhase::kRunning);
  };
  while (!g_stop) {
    if (!lingering && !servo->running()) {
      // The run is over (ticks ran out): zero wrench first (Stop writes it).
      servo->Stop();
      dev->Write({});
      drain_events();
      wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
      if (!comm || o.linger_s <= 0) break;
      comm->SetPhase(server::ServoPhase::kFinished);
      std::printf("kwsim-server: run done; serving DDS for %.1f s more\n", o.linger_s);
      std::fflush(stdout);
      lingering = true;
      linger_until = std::chrono::steady_clock::now() +
                     std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(o.linger_s));
    }
    if (lingering && std::chrono::steady_clock::now() >= linger_until) break;
    // Wakes at once for a control request (reset, load, parameter), so its
    // reply takes milliseconds, not a poll period.
    server::ControlRequest req;
    bool have_req = false;
    if (comm) {
      have_req = comm->WaitControl(&req, tick);
    } else {
      std::this_thread::sleep_for(tick);
    }
    drain_events();
    if (servo->needs_maintenance()) {
      servo->Pause();
      sim::RefreshContactTool(*model, state.get());
      servo->Resume();
    }
    while (have_req) {
      if (req.kind == server::ControlRequest::Kind::kLoadScenario) {
        // Build and validate the new scenario while the old one keeps running.
        std::unique_ptr<sim::SimModel> next;
        try {
          next = sim::MakeSimModel(sim::LoadScenario(req.text));
        } catch (const std::exception& e) {
          comm->Reply(req.command_id, req.client_id, false, e.what());
          have_req = comm->WaitControl(&req, std::chrono::milliseconds(0));
          continue;
        }
        lingering = false;
        servo->Stop();
        drain_events();
        auto next_state = std::make_unique<sim::SimState>(*next);
        std::swap(model, next);
        std::swap(state, next_state);
        set_run_length();
        relaunch_servo();
        comm->Reply(req.command_id, req.client_id, true, "");
        std::printf("\nkwsim-server: loaded scenario '%s' (%s)\n", model->scenario.name.c_str(), req.text.c_str());
        std::fflush(stdout);
      } else {
        servo->Pause();
        std::string reason;
        try {
          if (req.kind == server::ControlRequest::Kind::kReset) {
            sim::ResetSimState(*model, state.get());
            servo->OnStateReplaced();
          } else {
            reason = SetParameter(model.get(), req.text, req.value);
          }
        } catch (const std::exception& e) {
          reason = e.what();
        }
        // The reply first: the servo runs on the reset state once resumed;
        // the new attempt's Scene and volume follow.
        comm->Reply(req.command_id, req.client_id, reason.empty(), reason);
        if (req.kind == server::ControlRequest::Kind::kSetParameter && reason.empty()) comm->SceneChanged();
        if (req.kind == server::ControlRequest::Kind::kReset && reason.empty()) {
          if (lingering) {
            lingering = false;
            relaunch_servo();
          } else {
            comm->Republish(*model, *state, *servo);
          }
        }
        servo->Resume();
        // The pristine collider for the next reset, built while the servo runs.
        if (req.kind == server::ControlRequest::Kind::kReset) sim::PreparePristineCollider(*model, state.get());
      }
      have_req = comm->WaitControl(&req, std::chrono::milliseconds(0));
    }
    if (o.progress && !lingering) {
      const server::ToolSnapshot snap = servo->tool().Load();
      const double frac = duration > 0 ? std::min(1.0, snap.sim_time_s / duration) : 0.0;
      const int bar = static_cast<int>(frac * 30);
      std::printf("\r[%.*s%*s] %5.1f s  %-12s depth %5.2f mm  |F| %5.2f N  thrust %5.1f N", bar,
                  "##############################", 30 - bar, "", snap.sim_time_s, kStateNames[static_cast<int>(snap.state)],
                  snap.out.depth_m * 1e3, snap.out.wrench.force_N.norm(), snap.out.thrust_N);
      std::fflush(stdout);
    }
  }
  // SIGINT/SIGTERM or the end: zero wrench first (Stop writes it), then flush.
  servo->Stop();
  dev->Write({});
  drain_events();
  if (!lingering) wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  if (comm) comm->Stop();
  if (o.progress) std::printf("\n");
  // The final drilled volume: the servo is stopped, the state is this thread's.
  bool export_failed = false;
  if (!o.export_dir.empty()) {
    const std::filesystem::path path =
        std::filesystem::path(o.export_dir) / (server::DefaultExportStem(model->scenario.name, "final") + "." + o.export_format);
    volume::ExportOptions eo = server::ExportOptionsForValue(o.export_quantity == "density" ? 1.0 : 0.0);
    eo.wires = server::WiresInBone(model->scenario, state->wires, state->drill.bore, state->drill.wire_id,
                                   state->drill.free_length_m, state->X_W_hand);
    eo.description = "kwsim drilled volume, scenario " + model->scenario.name + ", end of session at " +
                     std::to_string(state->time_s) + " s";
    try {
      const volume::ExportResult r = volume::ExportVolume(state->volume, path, eo);
      std::printf("kwsim-server: exported the drilled volume: %s\n", server::DescribeExport(r, 4096).c_str());
    } catch (const std::exception& e) {
      std::fprintf(stderr, "kwsim-server: export to %s failed: %s\n", path.c_str(), e.what());
      export_failed = true;
    }
  }

  const auto& c = state->counters;
  const server::LoopStats stats = servo->stats().Load();
  const auto& period = servo->period_error_histogram();
  const auto& compute = servo->compute_histogram();
  const server::BoneMesherStats mesher = servo->mesher_stats();
  nlohmann::json summary = {
      {"scenario", model->scenario.name},
      {"clock", o.clock},
      {"device", o.device},
      {"sim_time_s", state->time_s},
      {"wall_time_s", wall_s},
      {"speed_vs_realtime", wall_s > 0 ? state->time_s / wall_s : 0.0},
      {"ticks", c.ticks},
      {"states_visited", visited},
      {"transitions", transitions},
      {"events", events},
      {"peak_force_N", c.peak_force_N},
      {"peak_torque_Nm", c.peak_torque_Nm},
      {"max_force_step_N", c.max_force_step_N},
      {"max_depth_mm", c.max_depth_m * 1e3},
      {"far_cortex_overshoot_mm", state->drill.far_cortex_overshoot_m * 1e3},
      {"removed_bone_mm3", c.removed_bone_m3 * 1e9},
      {"slips", c.slips},
      {"derated_s", c.derated_s},
      {"passivity", {{"energy_J", state->passivity.energy_J},
                     {"min_energy_J", state->passivity.min_energy_J},
                     {"dissipated_J", state->passivity.dissipated_J},
                     {"active_ticks", state->passivity.active_ticks},
                     {"max_damping_Nspm", state->passivity.max_alpha_Nspm}}},
      {"device_faults", c.device_faults},
      {"bone_collider", {{"rebuilds", mesher.rebuilds},
                         {"base_rebuilds", mesher.base_rebuilds},
                         {"fine_chunks", mesher.fine_chunks},
                         {"last_rebuild_ms", mesher.last_rebuild_ms},
                         {"bricks", mesher.bricks},
                         {"bricks_dropped", mesher.bricks_dropped},
                         {"swapped_in", state->bone_collider_drilled}}},
      // Where the colliders came from (scenario "meshes", issue 13).
      {"contact_meshes",
       {{"skin_from_file", model->scenario.meshes.skin.has_value()},
        {"skin_triangles", model->skin_mesh.indices.size() / 3},
        {"bones_from_file", !model->scenario.meshes.bones.empty()},
        {"pristine_bone_triangles", model->bone_meshes.empty() ? size_t{0} : model->bone_meshes[0].indices.size() / 3},
        {"driller_from_file", model->scenario.meshes.driller.has_value()},
        {"driller_radius_mm", model->contact.driller_radius_m * 1e3},
        {"driller_length_mm", model->contact.driller_length_m * 1e3}}},
      {"volume_hash", volume::HexHash(comm ? comm->volume_hash() : state->volume.ContentHash())},
      // The whole run (the servo's since-start histograms, read after it
      // stopped); the last 1 s ServerStatus window beside it.
      {"loop", {{"period_error_p50_us", period.Quantile(0.5)},
                {"period_error_p99_us", period.Quantile(0.99)},
                {"period_error_p999_us", period.Quantile(0.999)},
                {"period_error_max_us", period.max_us()},
                {"compute_p50_us", compute.Quantile(0.5)},
                {"compute_p99_us", compute.Quantile(0.99)},
                {"compute_max_us", compute.max_us()},
                {"samples", compute.count()},
                {"last_window", {{"window_s", stats.window_s},
                                 {"period_error_p99_us", stats.period_error_p99_us},
                                 {"compute_p99_us", stats.compute_p99_us},
                                 {"rate_hz", stats.rate_hz}}},
                {"overruns", stats.overruns},
                {"spin", {{"mode", o.spin_us == "auto" ? "auto" : "fixed"},
                          {"last_us", stats.spin_us},
                          {"mean_us", servo->spin_mean_us()},
                          {"max_us", servo->spin_max_us()}}},
                {"realtime_scheduling", servo->scheduling().realtime_granted},
                {"scheduling_note", servo->scheduling().note}}},
  };
  std::printf("kwsim-server: %.1f s simulated in %.2f s (%.0fx real time); %zu transitions; states:", state->time_s, wall_s,
              wall_s > 0 ? state->time_s / wall_s : 0.0, transitions.size());
  for (const auto& s : visited) std::printf(" %s;", s.get<std::string>().c_str());
  std::printf("\nkwsim-server: depth %.2f mm, peak |F| %.2f N, peak |T| %.3f N*m, bone removed %.2f mm^3\n",
              c.max_depth_m * 1e3, c.peak_force_N, c.peak_torque_Nm, c.removed_bone_m3 * 1e9);
  if (!o.summary_json.empty()) {
    std::error_code ec;
    const auto parent = std::filesystem::path(o.summary_json).parent_path();
    if (!parent.empty()) std::filesystem::create_directories(parent, ec);
    std::ofstream f(o.summary_json);
    f << summary.dump(2) << "\n";
    if (!f) {
      std::fprintf(stderr, "kwsim-server: cannot write %s\n", o.summary_json.c_str());
      return 4;
    }
    std::printf("kwsim-server: summary written to %s\n", o.summary_json.c_str());
  }
  return export_failed ? 4 : 0;
}
