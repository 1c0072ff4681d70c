// kwsim-bench-sim: the servo step and the headless procedure on the default
// scenario (DESIGN section 8 targets), measured on the real code.
//   kwsim-bench-sim [--quick] [--runs N]
// 1. SimStep cost per tick while drilling with erosion (Axis locked or Point
//    locked with a feed > 0) and over all ticks, stepping the default
//    procedure tick by tick exactly as RunProcedure does; each call timed with
//    CLOCK_MONOTONIC (wall: what a servo deadline sees) and with the thread's
//    CPU clock (*_cpu_*: the step's own work, without preemption).
// 2. RunProcedure's speed as a multiple of real time at the default 0.25 mm
//    phantom.
// 3. The default phantom's stored bytes and build time.
// 4. The worst-case Free tick at 0.05 mm voxels: a wire tip dragged over a
//    cortical plate steeper than the lock angle, skidding (the surface normal,
//    the depth below the surface, the Bullet contact of the shaft) — target
//    p99.99 <= 200 us.
// 5. The passivity observer + controller per tick (ns).
// Prints one JSON line per figure (bench/support/report.h): median, p99,
// p99.9, p99.99 and max, never a mean alone.
// --quick: one run of the first 30 s of the procedure (approach, touch and
// 25 s of drilling) instead of --runs (3) full 100 s runs.
// Wall-clock tails include preemption by whatever else runs on the machine;
// the *_cpu_* figures, loadavg_1min and sched_fifo tell that apart. Run under
// `chrt -f 50` to measure as the SCHED_FIFO servo thread would run.
#include <sched.h>
#include <time.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstdio>
#include <string>
#include <vector>

#include "bench/support/report.h"
#include "server/physics/passivity.h"
#include "server/sim/bone_collider.h"
#include "server/contact/contact_world.h"
#include "common/volume/phantom.h"
#include "common/volume/volume.h"
#include "server/physics/fsm.h"
#include "server/sim/procedure.h"
#include "server/sim/scenario.h"
#include "server/sim/sim.h"

using kwsim::bench::Quantile;
using kwsim::bench::Report;
namespace sim = kwsim::sim;
using kwsim::physics::DrillState;

namespace {

constexpr const char* kBench = "sim";

double NowS() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double Us(const timespec& a, const timespec& b) {
  return 1e6 * static_cast<double>(b.tv_sec - a.tv_sec) + 1e-3 * static_cast<double>(b.tv_nsec - a.tv_nsec);
}

// Every SimStep of the runs, in µs: all ticks and those drilling with erosion;
// wall time (CLOCK_MONOTONIC, what the servo deadline sees) and the thread's
// CPU time around the same call. CPU time leaves out the time other processes
// held the core, so the two apart tell the step's own cost from preemption;
// its window encloses the wall one, so it carries ~1 µs of clock-call cost and
// any interrupt work charged to the thread.
struct StepTimes {
  std::vector<double> all_us, all_cpu_us;
  std::vector<double> drilling_us, drilling_cpu_us;
  // The slowest tick by wall and by CPU time: when into the run, in which state.
  struct Worst {
    double wall_us = 0.0;
    double cpu_us = 0.0;
    double t_s = 0.0;
    DrillState state = DrillState::kFree;
  } worst_wall, worst_cpu;
};

// The loop of RunProcedure (server/sim/procedure.cc), with each SimStep timed.
void TimeSteps(const sim::SimModel& model, sim::SimState* state, double duration_s, StepTimes* times) {
  auto dev = sim::MakeScenarioDevice(model);
  const auto ticks = static_cast<uint64_t>(duration_s / model.dt_s + 0.5);
  for (auto* v : {&times->all_us, &times->all_cpu_us, &times->drilling_us, &times->drilling_cpu_us})
    v->reserve(v->size() + ticks);
  sim::SimInput in;
  sim::SimOutput out;
  const double t0 = state->time_s;
  for (uint64_t k = 1; k <= ticks; ++k) {
    const double now = t0 + static_cast<double>(k) * model.dt_s;
    dev->Read(&in.reading);
    in.reading.time_s = now;
    in.now_s = now;
    in.command = {};
    if (const auto& cmd = dev->CommandThisTick()) in.command = sim::ToSimCommand(*cmd);
    // The state the step starts in decides which fixture and physics it runs.
    const DrillState before = state->fsm;
    timespec cpu_a, a, b, cpu_b;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &cpu_a);
    clock_gettime(CLOCK_MONOTONIC, &a);
    sim::SimStep(model, in, state, &out);
    clock_gettime(CLOCK_MONOTONIC, &b);
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &cpu_b);
    dev->Write(out.wrench);
    dev->SetWireLength(state->drill.wire_id > 0 ? state->drill.free_length_m : 0.0);
    const double us = Us(a, b), cpu_us = Us(cpu_a, cpu_b);
    times->all_us.push_back(us);
    times->all_cpu_us.push_back(cpu_us);
    const bool locked = before == DrillState::kAxisLocked || before == DrillState::kPointLocked;
    if (locked && out.feed_mps > 0.0) {
      times->drilling_us.push_back(us);
      times->drilling_cpu_us.push_back(cpu_us);
    }
    if (us > times->worst_wall.wall_us) times->worst_wall = {us, cpu_us, now - t0, before};
    if (cpu_us > times->worst_cpu.cpu_us) times->worst_cpu = {us, cpu_us, now - t0, before};
  }
}

void ReportQuantiles(const std::string& prefix, const std::vector<double>& us, const char* p99_target = "",
                     const char* p9999_target = "") {
  Report(kBench, prefix + "_p50", Quantile(us, 0.5), "us");
  Report(kBench, prefix + "_p99", Quantile(us, 0.99), "us", p99_target);
  Report(kBench, prefix + "_p99.9", Quantile(us, 0.999), "us");
  Report(kBench, prefix + "_p99.99", Quantile(us, 0.9999), "us", p9999_target);
  Report(kBench, prefix + "_max", Quantile(us, 1.0), "us");
}

// A cortical plate, top at z = 0, at voxel size h (section 4).
kwsim::volume::Volume MakeBenchPlate(double h_m) {
  const double width = 16e-3, below = 5e-3, above = 3e-3;
  const Eigen::Vector3i dims(static_cast<int>(width / h_m), static_cast<int>(width / h_m),
                             static_cast<int>((above + below) / h_m));
  kwsim::volume::Volume v(dims, h_m, kwsim::Pose{kwsim::Vec3(-width / 2, -width / 2, -below), kwsim::Quat::Identity()});
  const auto bone = kwsim::volume::MakeVoxel(kwsim::volume::Tissue::kCortical, 2.4195);
  for (int k = 0; k < dims.z(); ++k) {
    if (-below + (k + 0.5) * h_m > 0.0 || -below + (k + 0.5) * h_m < -3e-3) continue;
    for (int j = 0; j < dims.y(); ++j)
      for (int i = 0; i < dims.x(); ++i) v.Set({i, j, k}, bone);
  }
  return v;
}

// Section 4: `seconds` of a tip skidding in circles over the plate at 55°.
void TimeSkid(double h_m, double seconds, std::vector<double>* us, std::vector<double>* cpu_us) {
  sim::Scenario sc = sim::DefaultScenario();
  sc.name = "bench-plate";
  sc.plan.entry_H_m = kwsim::Vec3::Zero();
  sc.plan.direction_H = -kwsim::Vec3::UnitZ();
  sc.X_W_hand = kwsim::Pose{};
  sc.timeline = {};
  const auto model = sim::MakeSimModel(sc, MakeBenchPlate(h_m));
  sim::SimState state(*model);
  sim::SimInput in;
  sim::SimOutput out;
  const double L = state.drill.free_length_m, a = 55.0 * M_PI / 180.0;
  const auto ticks = static_cast<int>(seconds / model->dt_s);
  us->reserve(us->size() + static_cast<size_t>(ticks));
  cpu_us->reserve(cpu_us->size() + static_cast<size_t>(ticks));
  for (int k = 1; k <= ticks; ++k) {
    const double t = k * model->dt_s;
    // Down onto the plate over the first 0.5 s, then 0.3 mm into it, circling.
    const double depth = std::min(1.0, t / 0.5) * 0.3e-3 - (1.0 - std::min(1.0, t / 0.5)) * 1e-3;
    const kwsim::Vec3 tip(2e-3 * std::cos(t), 2e-3 * std::sin(t), -depth);
    const kwsim::Vec3 axis(std::sin(a) * std::cos(0.5 * t), std::sin(a) * std::sin(0.5 * t), -std::cos(a));
    in.reading.X_W_cp.q = (kwsim::Quat::FromTwoVectors(-kwsim::Vec3::UnitZ(), axis) *
                           kwsim::Quat(Eigen::AngleAxisd(M_PI, kwsim::Vec3::UnitX())))
                              .normalized();
    const kwsim::Vec3 p = tip - axis * L;
    in.reading.V_W_cp.v_mps = (p - in.reading.X_W_cp.p_m) / model->dt_s;
    in.reading.X_W_cp.p_m = p;
    in.reading.time_s = in.now_s = t;
    in.reading.seq = static_cast<uint64_t>(k);
    timespec cpu_a, wa, wb, cpu_b;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &cpu_a);
    clock_gettime(CLOCK_MONOTONIC, &wa);
    sim::SimStep(*model, in, &state, &out);
    clock_gettime(CLOCK_MONOTONIC, &wb);
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &cpu_b);
    if (t > 0.6) {  // on the bone
      us->push_back(Us(wa, wb));
      cpu_us->push_back(Us(cpu_a, cpu_b));
    }
  }
  if (state.fsm != DrillState::kFree) std::fprintf(stderr, "kwsim-bench-sim: the skid locked (state %d)\n", int(state.fsm));
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"kwsim-bench-sim: servo step cost, headless procedure speed, phantom size and build time"};
  bool quick = false;
  int runs = 3;
  app.add_flag("--quick", quick, "one short run (30 s of the procedure) instead of --runs full ones");
  app.add_option("--runs", runs, "full procedure runs for the step and speed figures")->check(CLI::Range(1, 100));
  CLI11_PARSE(app, argc, argv);
  if (quick) runs = 1;

  // Context for the wall-clock tails: preemption by other load shows there, and
  // only a SCHED_FIFO run (e.g. under chrt -f) is protected from it.
  double load[1] = {0.0};
  if (getloadavg(load, 1) == 1) Report(kBench, "loadavg_1min", load[0], "");
  Report(kBench, "sched_fifo", sched_getscheduler(0) == SCHED_FIFO ? 1.0 : 0.0, "bool");

  try {
    const sim::Scenario scenario = sim::DefaultScenario();
    const double duration_s = quick ? 30.0 : scenario.duration_s;

    // 3. The phantom alone: what MakeSimModel spends on it, and what it holds.
    std::vector<double> build_s;
    size_t stored_bytes = 0;
    for (int i = 0; i < runs; ++i) {
      const double t0 = NowS();
      const kwsim::volume::Volume v = kwsim::volume::BuildHandPhantom(scenario.phantom);
      build_s.push_back(NowS() - t0);
      stored_bytes = v.StoredBytes();
    }
    Report(kBench, "phantom_memory", static_cast<double>(stored_bytes) / (1024.0 * 1024.0), "MiB");
    Report(kBench, "phantom_build", Quantile(build_s, 0.5), "s");
    Report(kBench, "phantom_build_max", Quantile(build_s, 1.0), "s");

    const double m0 = NowS();
    const auto model = sim::MakeSimModel(scenario);
    Report(kBench, "model_build", NowS() - m0, "s");  // phantom + meshes + contact set-up
    sim::SimState state(*model);

    // 1. Per-tick step cost over whole procedure runs.
    StepTimes times;
    for (int i = 0; i < runs; ++i) {
      sim::ResetSimState(*model, &state);
      TimeSteps(*model, &state, duration_s, &times);
    }
    Report(kBench, "step_run_sim_s", duration_s * runs, "s");
    Report(kBench, "step_drilling_samples", static_cast<double>(times.drilling_us.size()), "count");
    ReportQuantiles("step_drilling", times.drilling_us, "<=50", "<=200");
    ReportQuantiles("step_drilling_cpu", times.drilling_cpu_us);
    Report(kBench, "step_all_samples", static_cast<double>(times.all_us.size()), "count");
    ReportQuantiles("step_all", times.all_us, "<=50", "<=200");
    ReportQuantiles("step_all_cpu", times.all_cpu_us);
    // Where the slowest ticks were (time into the procedure, the state they started in).
    for (const auto& [what, w] : {std::pair{"wall", times.worst_wall}, std::pair{"CPU", times.worst_cpu}})
      std::fprintf(stderr,
                   "kwsim-bench-sim: slowest step by %s time: %.0f us wall, %.0f us CPU at t = %.3f s into a run, "
                   "in %s\n",
                   what, w.wall_us, w.cpu_us, w.t_s, kwsim::physics::ToString(w.state));

    // 2. RunProcedure as kwsim-server --clock virtual runs it (trace every 10th tick).
    std::vector<double> speed;
    std::vector<double> wall_s;
    for (int i = 0; i < runs; ++i) {
      sim::ResetSimState(*model, &state);
      sim::ProcedureOptions opt;
      opt.duration_s = duration_s;
      const sim::ProcedureResult r = sim::RunProcedure(*model, &state, opt);
      speed.push_back(r.sim_time_s / r.wall_time_s);
      wall_s.push_back(r.wall_time_s);
    }
    Report(kBench, "procedure_sim_s", duration_s, "s");
    Report(kBench, "procedure_speed", Quantile(speed, 0.5), "x", ">=50");
    Report(kBench, "procedure_speed_min", Quantile(speed, 0.0), "x", ">=50");
    Report(kBench, "procedure_wall_s", Quantile(wall_s, 0.5), "s");

    // 4. The Free tick skidding on bone at 0.05 mm voxels.
    std::vector<double> skid_us, skid_cpu_us;
    TimeSkid(0.05e-3, quick ? 5.0 : 20.0, &skid_us, &skid_cpu_us);
    Report(kBench, "free_skid_0.05mm_samples", static_cast<double>(skid_us.size()), "count");
    ReportQuantiles("free_skid_0.05mm", skid_us, "<=50", "<=200");
    ReportQuantiles("free_skid_0.05mm_cpu", skid_cpu_us);

    // 5. The passivity observer and controller, per tick.
    {
      const kwsim::physics::PassivityParams pp;
      kwsim::physics::PassivityState ps;
      ps.energy_J = -1e-3;  // owed: the controller does its whole work every call
      kwsim::Wrench w{kwsim::Vec3(1.0, 0.5, -2.0), kwsim::Vec3(0.01, 0.0, 0.02)};
      const kwsim::Twist v{kwsim::Vec3(0.01, 0.02, -0.01), kwsim::Vec3(0.1, 0.0, 0.2)};
      constexpr int kCalls = 2000000;
      double sink = 0.0;
      const double t0 = NowS();
      for (int i = 0; i < kCalls; ++i) {
        ps = kwsim::physics::ObservePassivity(ps, w, v, {}, 1e-3);
        const auto pc = kwsim::physics::ControlPassivity(pp, ps, w, v, {}, 1e-3);
        ps = pc.state;
        ps.energy_J = -1e-3 - 1e-12 * (i & 7);
        sink += pc.wrench.force_N.x();
        w.force_N.x() = 1.0 + 1e-9 * (i & 15);
      }
      const double ns = (NowS() - t0) / kCalls * 1e9;
      Report(kBench, "passivity_ns_per_tick", ns, "ns", "<=1000");
      if (sink == 12345.0) std::fprintf(stderr, "%f\n", sink);  // keep the loop
    }

    // 6. The bone collider following the bores (sim/bone_collider.h), on the
    // default 0.25 mm phantom after the default procedure: what the mesher
    // thread spends per update (the bores only: it must stay under its
    // 200 ms update interval with room to spare) and when a bore reaches a new chunk (the base
    // too), and what the servo thread spends swapping it in.
    {
      const auto model = kwsim::sim::MakeSimModel(kwsim::sim::DefaultScenario());
      kwsim::sim::SimState state(*model);
      kwsim::sim::RunProcedure(*model, &state);
      kwsim::sim::BoneColliderMesher mesher(model->pristine, model->bone_meshes.at(0));
      std::array<kwsim::volume::Voxel, kwsim::volume::kBrickVoxels> a, b;
      int edited = 0;
      for (int32_t id = 0; id < state.volume.brick_count(); ++id) {
        model->pristine.CopyBrick(id, a);
        state.volume.CopyBrick(id, b);
        if (a == b) continue;
        mesher.SetBrick(id, b);
        ++edited;
      }
      double t0 = NowS();
      const kwsim::sim::BoneColliderUpdate first = mesher.Rebuild();
      auto bores = kwsim::contact::BuildMeshGeometry(model->contact, kwsim::contact::ViewOf(first.bores), "bores");
      auto base = kwsim::contact::BuildMeshGeometry(model->contact, kwsim::contact::ViewOf(first.base), "bone_0");
      const double with_base_ms = (NowS() - t0) * 1e3;
      // A later update: one edited brick again, its chunks only.
      for (int32_t id = 0; id < state.volume.brick_count(); ++id) {
        model->pristine.CopyBrick(id, a);
        state.volume.CopyBrick(id, b);
        if (a != b) {
          mesher.SetBrick(id, b);
          break;
        }
      }
      t0 = NowS();
      const kwsim::sim::BoneColliderUpdate later = mesher.Rebuild();
      auto bores2 = kwsim::contact::BuildMeshGeometry(model->contact, kwsim::contact::ViewOf(later.bores), "bores");
      const double bores_ms = (NowS() - t0) * 1e3;
      // The servo's part: two pointer swaps, back and forth.
      constexpr int kSwaps = 2000;
      t0 = NowS();
      for (int i = 0; i < kSwaps; ++i) bores2 = state.contact->SwapMeshGeometry(state.contact_bores_mesh, std::move(bores2));
      const double swap_us = (NowS() - t0) / kSwaps * 1e6;
      Report(kBench, "bone_collider_edited_bricks", edited, "count");
      Report(kBench, "bone_collider_fine_chunks", static_cast<double>(first.fine_chunks), "count");
      Report(kBench, "bone_collider_triangles", static_cast<double>((first.base.indices.size() + first.bores.indices.size()) / 3), "count");
      Report(kBench, "bone_collider_update_with_base_ms", with_base_ms, "ms");
      Report(kBench, "bone_collider_update_ms", bores_ms, "ms", "<=100");
      Report(kBench, "bone_collider_swap_us", swap_us, "us", "<=20");
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kwsim-bench-sim: %s\n", e.what());
    return 1;
  }
  return 0;
}
