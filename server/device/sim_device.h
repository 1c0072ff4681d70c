// Simulated 6-DoF haptic device: the handle as a rigid body with mass,
// inertia, viscous damping and smoothed Coulomb friction (paper section 2.1's
// Virtuose 6D Desktop stand-in), stepped by a pure function, and
// SimulatedDevice, the HapticDevice backend that couples it to the scripted
// operator (operator.h) in virtual time. DESIGN section 6: the basis of the
// demo, the tests and the benchmarks.
//
// Thread: SimDeviceStep anywhere (pure). SimulatedDevice: constructor, Open,
// Close and SetTimeline on a non-real-time thread; Read/Write/Spec and the
// accessors on the servo thread. Real-time safe: SimDeviceStep and
// SimulatedDevice::Read/Write (no allocation, no throw).
#pragma once

#include <optional>

#include "common/math/spatial.h"
#include "server/device/device.h"
#include "server/device/energy.h"
#include "server/device/operator.h"
#include "server/device/sim_device_state.h"

namespace kwsim::device {

// Read-only parameters of the handle, at the control point. Defaults are
// ASSUMPTIONS for a desktop 6-DoF arm with a ~150 g, ~15 cm drill replica:
// apparent mass 0.25 kg, inertia ≈ m·l²/12 ≈ 3e-4 kg·m² about each axis,
// light viscous damping and friction. Gravity is compensated by the device
// (as vendors do), so there is no gravity term.
struct SimDeviceModel {
  double mass_kg = 0.25;
  // Principal moments of inertia about cp, in the cp frame.
  Vec3 inertia_kgm2 = Vec3::Constant(3e-4);
  double damping_N_s_per_m = 2.0;
  double damping_Nm_s_per_rad = 2e-3;
  // Coulomb friction F_c·tanh(|v|/v_s) against the motion; v_s sets how
  // sharp the smoothed stick-slip is.
  double friction_N = 0.1;
  double friction_Nm = 2e-3;
  double friction_velocity_scale_mps = 2e-3;
  double friction_velocity_scale_radps = 2e-2;

  // Throws std::invalid_argument naming the field and value.
  void ValidateOrThrow() const;
};

// One semi-implicit Euler step of dt_s: velocities first, from the sum of the
// two wrenches (both about cp, in world), then the pose from the new
// velocities; orientation by the exponential map of ω·dt on the quaternion,
// renormalised. Viscous damping and friction enter implicitly (friction as
// the damping coefficient F_c·tanh(|v|/v_s)/|v| taken at the old velocity),
// so the step is stable for any damping and the friction stays bounded.
// Pure, allocation-free, noexcept. dt_s > 0 is the caller's contract.
SimDeviceState SimDeviceStep(const SimDeviceModel& model, const SimDeviceState& state,
                             const Wrench& applied_by_sim_at_cp,
                             const Wrench& applied_by_hand_at_cp, double dt_s) noexcept;

// The arm's mechanical end stop: the control point cannot leave the sphere
// of radius_m about centre_W_m (DeviceSpec::workspace_radius_m about the
// home pose). Beyond it the position is put back on the sphere and the
// outward velocity is stopped (an inelastic stop, as the links hit their
// joint limits); inside, the state is returned unchanged. Pure, RT-safe.
SimDeviceState ApplyWorkspaceStop(const SimDeviceState& state, const Vec3& centre_W_m, double radius_m) noexcept;

// Configuration of a SimulatedDevice, all validated by the constructor.
struct SimulatedDeviceConfig {
  DeviceSpec spec;
  SimDeviceModel model;
  SimDeviceState initial;  // pose/twist/time at Open()
  OperatorModel op;
  double wire_length_m = 0.1;  // initial tip offset along +z of cp
  // Centre of the arm's reach (spec.workspace_radius_m about it); unset:
  // the initial pose, where the arm was homed.
  std::optional<Vec3> workspace_centre_W_m;
  double dt_s = 1e-3;          // one virtual tick per Read()
};

// The simulated device driven by the scripted operator in virtual time.
// Each Read() is one tick: it first advances the handle by dt with the wrench
// last written (held, like hardware) and the hand's wrench from the previous
// tick, then lets the operator react at the new time and reports the handle.
// Write() saturates to the spec's peak force/torque (a non-finite wrench
// becomes zero) and holds it for the next tick.
class SimulatedDevice final : public HapticDevice {
 public:
  // Throws std::invalid_argument when any part of the config is invalid.
  SimulatedDevice(const SimulatedDeviceConfig& config, Timeline timeline);

  void Open() override;
  bool Read(DeviceReading* out) noexcept override;
  void Write(const Wrench& wrench_W_cp) noexcept override;
  const DeviceSpec& Spec() const override { return config_.spec; }
  void Close() noexcept override;

  // The server tells the device the current wire length (select wire, shift
  // wire) so the operator can aim the wire tip. Real-time safe.
  void SetWireLength(double wire_length_m) noexcept { op_state_.wire_length_m = wire_length_m; }
  // The GUI-like command the operator fired in the last Read(), if any.
  // kReset asks the server to reset the scene; it is not a reason to re-Open
  // the device, which would restart the script from its first keyframe.
  const std::optional<OperatorCommand>& CommandThisTick() const noexcept { return last_hand_.command; }
  const HandOutput& LastHand() const noexcept { return last_hand_; }
  const SimDeviceState& State() const noexcept { return state_; }
  const Wrench& HeldWrench() const noexcept { return held_wrench_; }
  // Energy the written (saturated) wrench delivered to the handle since Open.
  const EnergyObserver& Energy() const noexcept { return energy_; }
  // Ticks the handle sat on its workspace end stop since Open.
  std::uint64_t WorkspaceStopTicks() const noexcept { return stop_ticks_; }
  const SimulatedDeviceConfig& Config() const noexcept { return config_; }

 private:
  SimulatedDeviceConfig config_;
  Timeline timeline_;
  SimDeviceState state_;
  OperatorState op_state_;
  HandOutput last_hand_;
  Wrench held_wrench_;
  EnergyObserver energy_;
  std::uint64_t seq_ = 0;    // samples handed out since Open
  std::uint64_t ticks_ = 0;  // physics steps since Open
  std::uint64_t stop_ticks_ = 0;
  bool open_ = false;
};

}  // namespace kwsim::device
