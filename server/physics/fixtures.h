// Virtual fixtures of the six drilling states (paper section 2.3, Eqs 1–11),
// the IIR gain ramp that makes state changes jerk-free (Eqs 7–8), the align
// proxy's geodesic path (Eq 11) and the device wrench saturation.
//
// Thread: servo thread (any thread may call; nothing is shared). Real-time
// safe: every function here — pure, noexcept, fixed-size Eigen types only,
// no allocation. FixtureParams::ValidateOrThrow (params.h) is not.
//
// Frames and names (Drake monogram, see common/math/spatial.h): W world,
// C the device control point (the drill chuck; +z along the K-wire toward its
// cutting tip), T the wire tip, P the state's proxy. X_W_cp is C's pose in W,
// V_W_cp C's twist in W, p_CT_C the tip's offset from C expressed in C.
// Every wrench returned is about C, expressed in W.
#pragma once

#include "common/math/spatial.h"
#include "server/physics/fsm.h"
#include "server/physics/params.h"

namespace kwsim::physics {

// Gains of one fixture. Translational gains are in the wire frame (z along
// the wire axis, lateral = x and y), rotational gains are isotropic.
struct FixtureGains {
  double k_lateral_Npm = 0.0;
  double k_axial_Npm = 0.0;
  double k_rot_Nmprad = 0.0;
  double b_lateral_Nspm = 0.0;
  double b_axial_Nspm = 0.0;
  double b_rot_Nmsprad = 0.0;
};

// ---- Eqs 1–5: Free and Point locked --------------------------------------

// Eq 1: F = 0, T = 0.
Wrench FreeWrench() noexcept;

// Eq 2: a force acting at the tip, moved to the control point:
// F = F_tip, T = Δ_tip × F_tip with Δ_tip = p_CT_W (tip offset from C, in W).
Wrench TransferTipForce(const Vec3& force_tip_W_N, const Vec3& p_CT_W_m) noexcept;

// Eq 5: K_tip = K_T^max / (1 + L² K_T^max / K_R^max). The series combination
// of the translational spring and the rotational spring seen at lever arm L
// (1/K_tip = 1/K_T^max + L²/K_R^max), so the tip spring never asks the device
// for more than K_R^max in rotation.
double TipStiffness_Npm(double k_trans_max_Npm, double k_rot_max_Nmprad, double wire_length_m) noexcept;

// The damping analogue of Eq 5 (the paper leaves B_tip open):
// B_tip = B_T^max / (1 + L² B_T^max / B_R^max), the same series combination of
// the translational and rotational dampers at lever arm L.
double TipDamping_Nspm(double b_trans_max_Nspm, double b_rot_max_Nmsprad, double wire_length_m) noexcept;

// Eq 4 rotated into world: R diag(lateral, lateral, axial) Rᵀ with R the
// rotation of the wire frame (z = wire axis) in W.
Mat3 WireFrameMatrix_W(double lateral, double axial, const Quat& q_W_wire) noexcept;

// Eq 3: F_tip = K (X_lock − X_tip) − B V_tip, K and B already in W.
Vec3 TipForce_N(const Mat3& K_W_Npm, const Mat3& B_W_Nspm, const Vec3& p_W_lock_m,
                const Vec3& p_W_tip_m, const Vec3& v_W_tip_mps) noexcept;

// Eqs 2–5 together. The tip is at X_W_cp.Apply(p_CT_C_m), moving at
// v_cp + ω × Δ_tip; K, B are in C's frame (the wire lies along C's z). Uses
// gains.{k,b}_{lateral,axial}; gains.{k,b}_rot are ignored (the torque is
// Eq 2's).
Wrench PointLockedWrench(const FixtureGains& gains, const Vec3& p_W_lock_m, const Pose& X_W_cp,
                         const Twist& V_W_cp, const Vec3& p_CT_C_m) noexcept;

// ---- Eqs 7–8: the gain ramp ------------------------------------------------

// Eq 4/5 gains for Point locked at wire length L (lateral K_tip, B_tip;
// axial K_T^max, B_T^max). k_rot/b_rot are the rotational stiffness and
// damping the tip spring produces about C (K_tip·L², B_tip·L²), so a ramp
// started from these into a locked state is continuous in rotation as well.
FixtureGains PointLockedGains(const FixtureParams& p, double wire_length_m) noexcept;

// Eq 5's bound on gains that may still be ramping: the tip spring's lateral
// stiffness seen about the control point (K_lat·L²) at most K_R^max, its
// damping (B_lat·L²) at most B_R^max. PointLockedGains is inside it by
// construction; a ramp that starts from the locked gains (#10) is not.
FixtureGains ClampToTipBound(const FixtureGains& g, const FixtureParams& p, double wire_length_m) noexcept;

// Eq 8's target: every gain at its maximum (K_T^max, B_T^max, K_R^max, B_R^max).
FixtureGains LockedGains(const FixtureParams& p) noexcept;

// Eq 7's α for a time constant τ and step dt: α = exp(−dt/τ); α = 0 for τ = 0.
// The defaults give α = 0.999 at dt = 1 ms.
double RampAlpha(double time_constant_s, double dt_s) noexcept;

// −3 dB cut-off of the first-order IIR y_n = α y_{n−1} + (1−α) x:
// f_c ≈ −ln(α) / (2π dt) (paper: ≈ 0.16 Hz for α = 0.999 at 1 kHz).
double RampCutoff_Hz(double alpha, double dt_s) noexcept;

// Ramp state: the gains rendered now and those they converge to.
struct GainRamp {
  FixtureGains current;
  FixtureGains target;
};

// Eq 7 for all six gains: current_n = α current_{n−1} + (1 − α) target.
// After n steps: current = target + (current_0 − target) αⁿ.
GainRamp StepGainRamp(const GainRamp& ramp, double alpha) noexcept;

// ---- Eqs 6, 9, 10, 11: the locked states -----------------------------------

// Eq 6, Axis locked (hinge at C): F = K_IRR (X_proxy − X_cp) − B_IRR V_cp with
// K_IRR, B_IRR in the proxy's wire frame; T = K_R (A_cp × A_proxy) − B_R ω⊥,
// A = the z axes. The stiffness torque is perpendicular to A_cp and only the
// part of ω perpendicular to A_cp is damped, so spinning about the wire is
// free. (The paper prints A_proxy × A_cp and K_IRR, B_IRR in the torque row;
// we use the order that restores the axis and the rotational gains, as
// DESIGN section 4 asks.)
Wrench AxisLockedWrench(const FixtureGains& gains, const Pose& X_W_proxy, const Pose& X_W_cp,
                        const Twist& V_W_cp) noexcept;

// Eq 9's orientation error: 2·vec(q_target · q_current⁻¹) with the sign of
// the product chosen so that its scalar part is ≥ 0 (shortest arc). For a
// rotation by θ about unit axis u from current to target this is
// 2 sin(θ/2) u with θ ∈ [0, π], ≈ θ u for small θ; expressed in W.
Vec3 QuaternionError_rad(const Quat& q_W_target, const Quat& q_W_current) noexcept;

// Eq 9, Fully locked: F as Eq 6; T = K_R QuaternionError(q_proxy, q_cp) − B_R ω.
Wrench FullyLockedWrench(const FixtureGains& gains, const Pose& X_W_proxy, const Pose& X_W_cp,
                         const Twist& V_W_cp) noexcept;

// Eq 10, Shift wire (sliding hinge): the proxy X_sp is C's projection onto
// the wire's axis line (through X_W_wire.p_m along X_W_wire's z), so only the
// offset perpendicular to the axis is restored and only the perpendicular
// velocity is damped: sliding along the wire is free (no axial spring or
// damper). Torque as Eq 6 with A_sp = the wire's axis.
Wrench ShiftWireWrench(const FixtureGains& gains, const Pose& X_W_wire, const Pose& X_W_cp,
                       const Twist& V_W_cp) noexcept;

// Eq 11, Align wire: Eq 9 with the moving proxy X_rp (AlignPathStep).
Wrench AlignWireWrench(const FixtureGains& gains, const Pose& X_W_rp, const Pose& X_W_cp,
                       const Twist& V_W_cp) noexcept;

// ---- Eq 11's path --------------------------------------------------------------

// Where C must end to reconnect: the discarded wire's rear-tip pose moved
// `axial_offset_m` along the wire's +z (toward its cutting tip), orientation
// unchanged, so the chuck sits on the wire and #5 does not fire at once.
Pose AlignTargetPose(const Pose& X_W_rear_tip, double axial_offset_m) noexcept;

// A geodesic from C's pose on entering Align wire to the target: straight
// line in position, slerp in orientation, one parameter s ∈ [0, 1].
struct AlignPath {
  Pose X_W_start;
  Pose X_W_target;
  double length_m = 0.0;   // |p_target − p_start|
  double angle_rad = 0.0;  // shortest-arc angle between the two orientations
};
AlignPath MakeAlignPath(const Pose& X_W_start, const Pose& X_W_target) noexcept;

// The proxy pose at s (clamped to [0, 1]).
Pose AlignPathPose(const AlignPath& path, double s) noexcept;

struct AlignStepResult {
  double s = 0.0;
  Pose X_W_rp;           // the proxy at the new s
  bool reached = false;  // s == 1: the proxy is at the target
};

// Advances s by dt·min(v_max / length, ω_max / angle), so the proxy moves no
// faster than max_speed_mps in position and max_angular_speed_radps in
// orientation, and brakes at a constant rate over the last 0.25 s so it
// arrives at rest (the trip takes 0.125 s longer than at constant speed). A
// path of zero length and angle is reached at once.
AlignStepResult AlignPathStep(const AlignPath& path, double s, double max_speed_mps,
                              double max_angular_speed_radps, double dt_s) noexcept;

// True when b is within tol_m and tol_rad (shortest arc) of a.
bool PoseWithin(const Pose& a, const Pose& b, double tol_m, double tol_rad) noexcept;

// ---- Dispatch and saturation ---------------------------------------------

// Everything a fixture may read. X_W_proxy is the state's proxy: Point
// locked: the lock point (position only); Axis locked: hinge point and axis
// (z); Fully locked: the pose to hold; Shift wire: a point on the wire's axis
// and its direction (z); Align wire: the moving proxy X_rp.
struct FixtureInput {
  FixtureGains gains;
  Pose X_W_cp;
  Twist V_W_cp;
  Pose X_W_proxy;
  Vec3 p_CT_C_m = Vec3::Zero();  // wire tip from C, in C (Point locked)
};

// The wrench of `state`'s fixture (Eq 1, 2–5, 6, 9, 10 or 11), unsaturated.
Wrench FixtureWrench(DrillState state, const FixtureInput& in) noexcept;

// Scales force and torque by one common factor s = min(1, F_max/|F|,
// T_max/|T|), so |F| ≤ peak_force_N and |T| ≤ peak_torque_Nm and the wrench
// keeps its direction (its screw axis: a tip force moved by Eq 2 still acts at
// the tip). A non-finite input gives zero.
Wrench Saturate(const Wrench& w, const DeviceLimits& limits) noexcept;

// Force and torque each clipped to its own peak: the independent rows of
// Eqs 6, 9, 10 and 11, where twisting the handle must not weaken the
// translational lock or the felt thrust. A non-finite input gives zero.
Wrench SaturateRows(const Wrench& w, const DeviceLimits& limits) noexcept;

// The saturation each state's fixture needs: one common factor where one
// force at one point makes the wrench (Free's contact, Eq 2's tip force in
// Point locked), per row for the others.
Wrench SaturateFor(DrillState state, const Wrench& w, const DeviceLimits& limits) noexcept;

}  // namespace kwsim::physics
