// Tunable parameters of the drilling physics core: the FSM thresholds
// (FsmModel), the virtual-fixture gains and limits (FixtureParams) and the
// device wrench limits they saturate to (DeviceLimits).
//
// Thread: any. Construct and ValidateOrThrow() on a non-real-time thread
// (ValidateOrThrow may throw and builds a message string); afterwards the
// servo thread reads the validated values. Real-time safe: reading fields.
//
// Defaults are for a Haption Virtuose 6D Desktop at a 1 kHz servo rate (the
// paper's device and clock, sections 2.1 and 3). Every field carries its unit.
#pragma once

#include <numbers>

namespace kwsim::physics {

// Thresholds of the FSM guards (paper Table 1, Fig. 3).
struct FsmModel {
  // #12: the wire tip loses hold and slips when the angle between the wire
  // axis and the bone surface normal exceeds this (paper section 2.2: 45°).
  double max_incidence_angle_rad = std::numbers::pi / 4.0;
  // #10 fires when the drilled depth falls below cutting_tip_length_m minus
  // this band, #2 when it rises beyond cutting_tip_length_m: without the band
  // a depth hovering at the threshold would chatter between #2 and #10.
  double immersion_hysteresis_m = 0.25e-3;
  // #11 fires when the device-held tip is this far behind the initial
  // collision point. Larger than zero so that #1 (contact) cannot re-fire on
  // the very next tick after #11.
  double pullout_margin_m = 1.0e-3;
  // The spindle counts as stopped (#3) below and as started (#9) at or above
  // this speed.
  double rotation_threshold_rpm = 10.0;

  // Throws std::invalid_argument naming the field and value.
  void ValidateOrThrow() const;
};

// Peak wrench the device may be commanded (Saturate() in fixtures.h).
struct DeviceLimits {
  // Virtuose 6D Desktop: 10 N peak, 3 N continuous (paper section 4).
  double peak_force_N = 10.0;
  // Thermal limit, supervised by server/device/thermal.h (I²t): the peak is
  // available for peak_time_s from cold, then the force glides to this.
  double continuous_force_N = 3.0;
  // ASSUMPTION (no data sheet here): 10 s at the peak from cold; derating
  // starts at 70 % of the thermal capacity.
  double peak_time_s = 10.0;
  double derate_from = 0.7;
  // ASSUMPTION (no data sheet in this repository; same value as
  // server/device's DeviceSpec): 0.5 N·m peak, 0.2 N·m continuous.
  double peak_torque_Nm = 0.5;
  double continuous_torque_Nm = 0.2;

  void ValidateOrThrow() const;
};

// The passivity controller (passivity.h).
struct PassivityParams {
  bool enabled = true;
  // The controller's damping ceilings: twice the fixtures' B_T^max and
  // B_R^max (params.h). Far below the explicit-damping stability limit of
  // the handle (b·dt/m < 2: 500 N·s/m for 0.25 kg at 1 kHz); a deficit the
  // ceiling cannot clear in one tick is carried to the next.
  double max_damping_Nspm = 20.0;
  double max_damping_Nmsprad = 0.072;

  // Throws std::invalid_argument naming the field and value.
  void ValidateOrThrow() const;
};

// Gains and limits of the virtual fixtures, Eqs 1–11.
struct FixtureParams {
  // Eq 4/5: the stiffest translational and rotational springs the device
  // renders stably at the control point (DESIGN section 4 defaults; with them
  // Eq 5 halves K_tip at L = sqrt(7.2 / 2000) m = 6 cm).
  double k_trans_max_Npm = 2000.0;
  double k_rot_max_Nmprad = 7.2;
  // Eq 4 dampers. 10 N·s/m: with ~0.2 kg of effective handle mass this is a
  // damping ratio of 10 / (2·sqrt(2000·0.2)) ≈ 0.25 at K_T^max, and an
  // explicit 1 kHz update stays far inside B·dt/m < 2 (0.05).
  double b_trans_max_Nspm = 10.0;
  // 0.036 N·m·s/rad = b_trans_max · (6 cm)²: chosen so the damping of Eq 5's
  // analogue (TipDamping_Nspm) halves at the same 6 cm as the stiffness,
  // i.e. B_tip/K_tip is independent of the wire length. With ~1e-3 kg·m² of
  // handle inertia that is a damping ratio ≈ 0.2 at K_R^max.
  double b_rot_max_Nmsprad = 0.036;
  // Eq 7: time constant τ of the gain ramp; α = exp(−dt/τ). This default is
  // −1 ms / ln(0.999), so α = 0.999 at dt = 1 ms (the paper's value) and the
  // cut-off 1/(2πτ) ≈ 0.159 Hz. 0 gives α = 0 (instant gain switch).
  double gain_ramp_time_constant_s = 0.9994999166249727;
  // Eq 11: the align proxy moves along its geodesic no faster than these.
  double align_speed_mps = 0.02;
  double align_angular_speed_radps = 0.5;
  // Eq 11 / #5: the align target sits this far from the discarded wire's rear
  // tip along the wire toward its cutting tip, so the chuck is on the wire and
  // #5 (chuck pulled over the rear end) does not fire on entering Shift wire.
  double align_axial_offset_m = 2.0e-3;
  // #7: the device counts as aligned when the proxy reached the target and
  // the control point is within these of it.
  double align_position_tolerance_m = 0.5e-3;
  double align_angle_tolerance_rad = 0.02;
  DeviceLimits device;
  PassivityParams passivity;

  // Throws std::invalid_argument naming the field and value.
  void ValidateOrThrow() const;
};

}  // namespace kwsim::physics
