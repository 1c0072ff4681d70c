// Shared pieces of the simulation tests: a coarse default model (built once
// per binary), a flat test plate, and a scripted operator that drives SimStep
// directly with device readings computed per tick.
#pragma once

#include <cmath>
#include <functional>
#include <optional>
#include <memory>
#include <vector>

#include "common/volume/volume.h"
#include "server/sim/procedure.h"
#include "server/sim/sim.h"

namespace kwsim::sim::test {

// The default scenario at 0.5 mm voxels (the physics is the same; building
// and stepping are ~8x cheaper than at 0.25 mm).
inline Scenario CoarseDefaultScenario() {
  Scenario s = DefaultScenario();
  s.phantom.voxel_size_m = 0.5e-3;
  return s;
}

// A plate of cortical bone of thickness `thickness_m` (density rho) normal to
// world z, top face at z = 0, in air, 12 mm wide. Voxels of `h_m`.
inline volume::Volume MakePlate(double thickness_m, double rho_gcc, double h_m = 0.1e-3) {
  const double width = 6e-3, below = thickness_m + 3e-3, above = 3e-3;
  const Eigen::Vector3i dims(static_cast<int>(width / h_m), static_cast<int>(width / h_m),
                             static_cast<int>((above + below) / h_m));
  // Volume frame: corner at (-w/2, -w/2, -below) in world.
  volume::Volume v(dims, h_m, Pose{Vec3(-width / 2, -width / 2, -below), Quat::Identity()});
  const auto voxel = volume::MakeVoxel(volume::Tissue::kCortical, rho_gcc);
  for (int k = 0; k < dims.z(); ++k) {
    const double z = -below + (k + 0.5) * h_m;
    if (z > 0.0 || z < -thickness_m) continue;
    for (int j = 0; j < dims.y(); ++j)
      for (int i = 0; i < dims.x(); ++i) v.Set({i, j, k}, voxel);
  }
  return v;
}

// Scenario for a plate: the plan's entry at the origin, drilling along −z.
inline Scenario PlateScenario() {
  Scenario s = DefaultScenario();
  s.name = "plate";
  s.plan.entry_H_m = Vec3::Zero();
  s.plan.direction_H = -Vec3::UnitZ();
  s.timeline = {};
  return s;
}

// Runs SimStep tick by tick with readings from `drive(k, state, last_out)`.
struct Driver {
  const SimModel& model;
  SimState& state;
  SimOutput out;
  std::vector<SimEvent> events;
  std::vector<Vec3> forces;  // rendered force per tick
  uint64_t seq = 0;
  double t = 0.0;
  // A reading without a velocity gets the one its poses imply (backward
  // difference, as a device's driver estimates it), so the scripted motion
  // and the velocity the fixtures damp and the passivity observer watches
  // agree.
  bool estimate_velocity = true;
  std::optional<Pose> last_pose;

  Driver(const SimModel& m, SimState& s) : model(m), state(s) {}

  // One tick with this reading (pose in world); returns the output.
  const SimOutput& Step(const device::DeviceReading& reading, const SimCommand& command = {}) {
    t += model.dt_s;
    SimInput in;
    in.reading = reading;
    const bool at_rest = reading.V_W_cp.v_mps.isZero(0.0) && reading.V_W_cp.w_radps.isZero(0.0);
    if (estimate_velocity && at_rest && last_pose) {
      in.reading.V_W_cp.v_mps = (reading.X_W_cp.p_m - last_pose->p_m) / model.dt_s;
      in.reading.V_W_cp.w_radps = physics::QuaternionError_rad(reading.X_W_cp.q, last_pose->q) / model.dt_s;
    }
    last_pose = reading.X_W_cp;
    in.reading.time_s = t;
    in.reading.seq = ++seq;
    in.now_s = t;
    in.command = command;
    SimStep(model, in, &state, &out);
    for (int i = 0; i < out.event_count; ++i) events.push_back(out.events[static_cast<size_t>(i)]);
    forces.push_back(out.wrench.force_N);
    return out;
  }

  // Numbers of the FSM transitions seen so far.
  std::vector<int> Transitions() const {
    std::vector<int> n;
    for (const auto& e : events)
      if (e.kind == SimEventKind::kTransition) n.push_back(e.fsm.number);
    return n;
  }
  const SimEvent* First(SimEventKind kind) const {
    for (const auto& e : events)
      if (e.kind == kind) return &e;
    return nullptr;
  }
};

// A reading with the wire tip at p_tip (world), wire along `axis` (unit,
// chuck → tip), free length L, at rest.
inline device::DeviceReading ReadingWithTip(const Vec3& p_tip, const Vec3& axis, double L, double rpm = 0.0,
                                            bool lever = false) {
  device::DeviceReading r;
  // From "wire straight down" (180° about x), the smallest swing onto axis:
  // continuous for axes near −z (FromTwoVectors(+z, −z) picks an arbitrary
  // half turn, and a tilt starting there looked like a pose jump).
  const Quat down(Eigen::AngleAxisd(M_PI, Vec3::UnitX()));
  r.X_W_cp.q = (Quat::FromTwoVectors(-Vec3::UnitZ(), axis) * down).normalized();
  r.X_W_cp.p_m = p_tip - axis * L;
  r.drill_rpm = rpm;
  r.drill_button = rpm > 0.0;
  r.lever_pressed = lever;
  return r;
}

}  // namespace kwsim::sim::test
