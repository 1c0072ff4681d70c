// The default scripted procedure on the phantom, headless in virtual time:
// the paper's state order, jerk-free transitions, passivity.
#include <gtest/gtest.h>

#include <cmath>

#include "tests/server/sim/sim_test_support.h"

namespace kwsim::sim {
namespace {

using physics::DrillState;

struct ProcedureRun {
  ProcedureResult result;
  std::vector<Vec3> force;                 // per tick
  std::vector<Vec3> axis;                  // wire axis per tick
  std::vector<uint64_t> transition_ticks;  // tick index of each transition
  std::vector<int> numbers;
  std::vector<bool> contact;               // per tick: the Free-state contact rendered something
  // Eq 5: the largest rotational stiffness about the control point the
  // fixture asked for in any tick, and in which state.
  double max_k_rot_cp = 0.0;
  DrillState max_k_rot_state = DrillState::kFree;
  // The passivity observer's lowest energy and the controller's activity.
  double min_observer_J = 0.0;
  uint64_t pc_ticks = 0;
  double pc_dissipated_J = 0.0;
};

ProcedureRun RunDefault(const Scenario& scenario) {
  auto model = MakeSimModel(scenario);
  SimState state(*model);
  ProcedureRun run;
  ProcedureOptions opt;
  opt.trace_every = 10;
  // The bone collider follows the bores as the server's mesher has it, so
  // the energy and step checks below include its rebuilds.
  opt.follow_bores_every = 250;
  opt.on_tick = [&](const SimState& st, const SimOutput& out, const device::SimulatedDevice&) {
    run.force.push_back(out.wrench.force_N);
    run.axis.push_back(out.wire_axis_W);
    run.contact.push_back(out.contact);
    run.min_observer_J = std::min(run.min_observer_J, out.passivity_energy_J);
    run.pc_ticks = out.passivity_active_ticks;
    run.pc_dissipated_J = out.passivity_dissipated_J;
    // Point locked: the lateral tip spring at lever L (Eq 2); the other
    // locked states: their rotational rows. Free renders no fixture.
    const double L = st.drill.free_length_m;
    const double k = st.fsm == DrillState::kFree          ? 0.0
                     : st.fsm == DrillState::kPointLocked ? st.ramp.current.k_lateral_Npm * L * L
                                                          : st.ramp.current.k_rot_Nmprad;
    if (k > run.max_k_rot_cp) {
      run.max_k_rot_cp = k;
      run.max_k_rot_state = st.fsm;
    }
    for (int i = 0; i < out.event_count; ++i)
      if (out.events[static_cast<size_t>(i)].kind == SimEventKind::kTransition) {
        run.transition_ticks.push_back(run.force.size() - 1);
        run.numbers.push_back(out.events[static_cast<size_t>(i)].fsm.number);
      }
  };
  run.result = RunProcedure(*model, &state, opt);
  return run;
}

bool IntoFree(int number) { return number == 5 || number == 11 || number == 12; }

// Largest per-tick force change from each transition tick to 50 ticks later,
// for the transitions between locked states (into Free the lock releases at
// once: that step is the cue, not a jerk). Into Shift wire (#4, #7) the
// chuck is open: Eq 10's sliding proxy is C itself along the wire (paper
// section 2.3.5), so the axial hold is released at once by the paper's
// design; what must not jump there is the rest (the lateral force).
double MaxStepAtTransitions(const ProcedureRun& run, int* worst_number = nullptr) {
  double worst = 0;
  for (size_t i = 0; i < run.transition_ticks.size(); ++i) {
    if (IntoFree(run.numbers[i])) continue;
    const uint64_t k0 = run.transition_ticks[i];
    for (uint64_t k = std::max<uint64_t>(k0, 1); k < std::min<uint64_t>(k0 + 50, run.force.size()); ++k) {
      Vec3 d = run.force[k] - run.force[k - 1];
      if (run.numbers[i] == 4 || run.numbers[i] == 7) d -= d.dot(run.axis[k]) * run.axis[k];
      const double step = d.norm();
      if (step > worst) {
        worst = step;
        if (worst_number) *worst_number = run.numbers[i];
      }
    }
  }
  return worst;
}

const ProcedureRun& DefaultRun() {
  static const ProcedureRun run = RunDefault(test::CoarseDefaultScenario());
  return run;
}

// Eq 5's bound holds in every tick of the procedure, through every
// transition (#10 used to start Point locked from the locked gains).
TEST(Procedure, RotationalStiffnessAboutTheControlPointNeverExceedsKRmax) {
  const auto& run = DefaultRun();
  const double k_rot_max = test::CoarseDefaultScenario().fixtures.k_rot_max_Nmprad;
  std::printf("[procedure] largest rotational stiffness about the control point %.3f N*m/rad (in state %d), "
              "K_R^max %.3f\n",
              run.max_k_rot_cp, static_cast<int>(run.max_k_rot_state), k_rot_max);
  EXPECT_GT(run.max_k_rot_cp, 0.5 * k_rot_max);  // the locked states do use it
  EXPECT_LE(run.max_k_rot_cp, k_rot_max * (1.0 + 1e-9));
}

TEST(Procedure, VisitsAllSixStatesInThePapersOrder) {
  const ProcedureRun& run = DefaultRun();
  const std::vector<int> expected_numbers = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11};
  EXPECT_EQ(run.numbers, expected_numbers);
  const std::vector<DrillState> expected_states = {
      DrillState::kFree,       DrillState::kPointLocked, DrillState::kAxisLocked, DrillState::kFullyLocked,
      DrillState::kShiftWire,  DrillState::kFree,        DrillState::kAlignWire,  DrillState::kShiftWire,
      DrillState::kFullyLocked, DrillState::kAxisLocked, DrillState::kPointLocked, DrillState::kFree};
  EXPECT_EQ(run.result.states_visited, expected_states);
  // It drilled through the near cortex, the spongiosa and the far cortex.
  int entered = 0, exited = 0;
  for (const auto& e : run.result.events) {
    entered += e.kind == SimEventKind::kBoneEntered;
    exited += e.kind == SimEventKind::kBoneExited;
  }
  EXPECT_GE(entered, 1);
  EXPECT_GE(exited, 1);
  EXPECT_GT(run.result.counters.removed_bone_m3, 0.0);
  EXPECT_GT(run.result.counters.max_depth_m, 8e-3);  // the 5th metacarpal shaft is ~8.5 mm across
  EXPECT_GE(run.result.collider_rebuilds, 2u);
  std::printf("[procedure] %.0f s simulated in %.2f s wall: %.0fx real time; depth %.2f mm; peak |F| %.2f N; bone "
              "collider rebuilt %u times\n",
              run.result.sim_time_s, run.result.wall_time_s, run.result.sim_time_s / run.result.wall_time_s,
              run.result.counters.max_depth_m * 1e3, run.result.counters.peak_force_N, run.result.collider_rebuilds);
}

// Into Free (#5, #11) the wrench is Eq 1's in the very tick of the
// transition: nothing of the released lock is carried into Free.
TEST(Procedure, IntoFreeTheWrenchIsEq1sAtOnce) {
  const ProcedureRun& run = DefaultRun();
  int checked = 0;
  double largest_N = 0.0;
  for (size_t i = 0; i < run.transition_ticks.size(); ++i) {
    if (!IntoFree(run.numbers[i])) continue;
    for (uint64_t k = run.transition_ticks[i]; k < std::min<uint64_t>(run.transition_ticks[i] + 50, run.force.size()); ++k) {
      if (run.contact[k]) continue;  // the shaft touching bone: the coupling, not a fixture
      largest_N = std::max(largest_N, run.force[k].norm());
      ++checked;
    }
  }
  std::printf("[procedure] into Free: %d contact-free ticks within 50 of #5/#11, largest |F| %.4f N (Eq 1: 0)\n", checked,
              largest_N);
  EXPECT_GE(checked, 50);
  EXPECT_EQ(largest_N, 0.0);
}

TEST(Procedure, NoForceStepAbove50mNPerTickAtAnyTransition) {
  const ProcedureRun& run = DefaultRun();
  int worst_number = 0;
  const double worst = MaxStepAtTransitions(run, &worst_number);
  std::printf("[procedure] largest force step within 50 ticks of a transition: %.4f N (at #%d)\n", worst, worst_number);
  EXPECT_LE(worst, 0.05);
}

TEST(Procedure, FixturesGenerateNoNetEnergy) {
  const ProcedureRun& run = DefaultRun();
  // Positive energy = put into the user's hand by the rendered wrench.
  std::printf("[procedure] energy delivered to the handle: net %.5f J, max %.5f J over %.0f s\n",
              run.result.energy.energy_J, run.result.energy.max_J, run.result.sim_time_s);
  EXPECT_LE(run.result.energy.energy_J, 1e-3);
  EXPECT_LE(run.result.energy.max_J, 5e-3);
  // The passivity observer agrees, and its controller barely had to act:
  // what it took out is the Eq 7 ramp stiffening springs under load.
  std::printf("[procedure] passivity observer at least %+.6f J; controller active %llu ticks, took out %.6f J\n",
              run.min_observer_J, static_cast<unsigned long long>(run.pc_ticks), run.pc_dissipated_J);
  EXPECT_GE(run.min_observer_J, -1e-3);
  EXPECT_LE(run.pc_dissipated_J, 1e-3);
  EXPECT_LT(run.pc_ticks, run.force.size() / 100);  // acting in under 1 % of the ticks
}

TEST(Procedure, NoSustainedOscillationWhileHeldFullyLocked) {
  const ProcedureRun& run = DefaultRun();
  // The last second of each Fully locked stretch of the trace (10-tick rows).
  const auto& tr = run.result.trace;
  int stretches = 0;
  for (size_t i = 0; i + 1 < tr.size(); ++i) {
    if (tr[i].state != DrillState::kFullyLocked || tr[i + 1].state == DrillState::kFullyLocked) continue;
    if (i < 100 || tr[i - 100].state != DrillState::kFullyLocked) continue;
    double mean = 0, var = 0;
    for (size_t k = i - 100; k <= i; ++k) mean += tr[k].force_N.norm() / 101.0;
    for (size_t k = i - 100; k <= i; ++k) var += std::pow(tr[k].force_N.norm() - mean, 2) / 101.0;
    EXPECT_LT(std::sqrt(var), 0.05) << "force ripple in Fully locked ending at t=" << tr[i].t_s;
    ++stretches;
  }
  EXPECT_GE(stretches, 1);
}

}  // namespace
}  // namespace kwsim::sim
