// Headless scripted run: the simulated device driven by the scenario's
// operator timeline, stepped against SimStep in virtual time, as fast as the
// machine allows and deterministic (DESIGN section 3, "virtual time"). The
// basis of the tests, the benchmarks and `kwsim-server --clock virtual`.
//
// Thread: any one thread; allocates only before the loop (trace storage is
// reserved up front).
#pragma once

#include <functional>
#include <memory>
#include <vector>

#include "server/device/sim_device.h"
#include "server/sim/sim.h"

namespace kwsim::sim {

// One row of the force–time trace (paper Fig. 6 style plots).
struct TraceSample {
  double t_s;
  physics::DrillState state;
  Vec3 force_N;
  Vec3 torque_Nm;
  double depth_m;
  double thrust_N;
  double feed_mps;
  double density_gcc;
};

struct ProcedureResult {
  std::vector<SimEvent> events;
  std::vector<TraceSample> trace;  // every trace_every-th tick
  std::vector<physics::DrillState> states_visited;  // in order, with repeats
  SimCounters counters;
  device::EnergyObserver energy;  // energy the rendered wrench put into the handle
  double sim_time_s = 0.0;
  double wall_time_s = 0.0;
  uint32_t xray_requests = 0;
  uint32_t reset_requests = 0;
  uint32_t collider_rebuilds = 0;  // with ProcedureOptions::follow_bores_every
};

struct ProcedureOptions {
  double duration_s = 0.0;  // 0: the scenario's
  int trace_every = 10;     // ticks per trace row (0: no trace)
  // Every this many ticks with edited bricks, rebuild the Free state's bone
  // collider from the drilled volume between two ticks, as the server's
  // mesher thread does (bone_collider.h); 0: the pristine collider stays.
  int follow_bores_every = 0;
  // Called after every tick (e.g. progress, publishing); may be empty.
  std::function<void(const SimState&, const SimOutput&, const device::SimulatedDevice&)> on_tick;
};

// The simulated device a scenario describes (start pose, operator, timeline).
std::unique_ptr<device::SimulatedDevice> MakeScenarioDevice(const SimModel& model);

// Runs the scenario's timeline from the state's current condition.
ProcedureResult RunProcedure(const SimModel& model, SimState* state, const ProcedureOptions& options = {});

// The SimCommand for an operator command (select wire, align wire); X-ray
// and reset are not physics commands and map to kNone.
SimCommand ToSimCommand(const device::OperatorCommand& c);

}  // namespace kwsim::sim
