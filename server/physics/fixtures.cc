#include "server/physics/fixtures.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <string>

namespace kwsim::physics {

namespace {

const Vec3 kZ = Vec3::UnitZ();

[[noreturn]] void ThrowField(const char* owner, const char* field, const char* rule, double value) {
  std::ostringstream msg;
  msg << owner << "." << field << " must be " << rule << ", got " << value;
  throw std::invalid_argument(msg.str());
}

void RequirePositive(const char* owner, const char* field, double value) {
  if (!std::isfinite(value) || value <= 0.0) ThrowField(owner, field, "finite and > 0", value);
}

void RequireNonNegative(const char* owner, const char* field, double value) {
  if (!std::isfinite(value) || value < 0.0) ThrowField(owner, field, "finite and >= 0", value);
}

// v without its component along the unit vector a.
Vec3 Perpendicular(const Vec3& v, const Vec3& a) { return v - v.dot(a) * a; }

// Translational PD of Eqs 6, 9, 11 at the control point, gains in the frame q.
Vec3 LockedForce_N(const FixtureGains& g, const Pose& X_W_proxy, const Pose& X_W_cp,
                   const Twist& V_W_cp) {
  const Mat3 K = WireFrameMatrix_W(g.k_lateral_Npm, g.k_axial_Npm, X_W_proxy.q);
  const Mat3 B = WireFrameMatrix_W(g.b_lateral_Nspm, g.b_axial_Nspm, X_W_proxy.q);
  return K * (X_W_proxy.p_m - X_W_cp.p_m) - B * V_W_cp.v_mps;
}

// Hinge torque of Eqs 6 and 10: restore C's axis toward a_proxy, damp only
// the angular velocity perpendicular to C's axis.
Vec3 HingeTorque_Nm(const FixtureGains& g, const Vec3& a_W_proxy, const Pose& X_W_cp,
                    const Twist& V_W_cp) {
  const Vec3 a_W_cp = X_W_cp.q * kZ;
  return g.k_rot_Nmprad * a_W_cp.cross(a_W_proxy) - g.b_rot_Nmsprad * Perpendicular(V_W_cp.w_radps, a_W_cp);
}

}  // namespace

void DeviceLimits::ValidateOrThrow() const {
  RequirePositive("DeviceLimits", "peak_force_N", peak_force_N);
  RequirePositive("DeviceLimits", "continuous_force_N", continuous_force_N);
  RequirePositive("DeviceLimits", "peak_torque_Nm", peak_torque_Nm);
  RequirePositive("DeviceLimits", "continuous_torque_Nm", continuous_torque_Nm);
  if (continuous_force_N > peak_force_N) {
    ThrowField("DeviceLimits", "continuous_force_N", "<= peak_force_N", continuous_force_N);
  }
  if (continuous_torque_Nm > peak_torque_Nm) {
    ThrowField("DeviceLimits", "continuous_torque_Nm", "<= peak_torque_Nm", continuous_torque_Nm);
  }
  RequirePositive("DeviceLimits", "peak_time_s", peak_time_s);
  if (!(derate_from >= 0.0 && derate_from < 1.0)) ThrowField("DeviceLimits", "derate_from", "in [0, 1)", derate_from);
}

void FixtureParams::ValidateOrThrow() const {
  const char* o = "FixtureParams";
  RequirePositive(o, "k_trans_max_Npm", k_trans_max_Npm);
  RequirePositive(o, "k_rot_max_Nmprad", k_rot_max_Nmprad);
  RequirePositive(o, "b_trans_max_Nspm", b_trans_max_Nspm);
  RequirePositive(o, "b_rot_max_Nmsprad", b_rot_max_Nmsprad);
  RequireNonNegative(o, "gain_ramp_time_constant_s", gain_ramp_time_constant_s);
  RequirePositive(o, "align_speed_mps", align_speed_mps);
  RequirePositive(o, "align_angular_speed_radps", align_angular_speed_radps);
  RequireNonNegative(o, "align_axial_offset_m", align_axial_offset_m);
  RequirePositive(o, "align_position_tolerance_m", align_position_tolerance_m);
  RequirePositive(o, "align_angle_tolerance_rad", align_angle_tolerance_rad);
  try {
    device.ValidateOrThrow();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("FixtureParams.device: ") + e.what());
  }
  passivity.ValidateOrThrow();
}

Wrench FreeWrench() noexcept { return Wrench{}; }

Wrench TransferTipForce(const Vec3& force_tip_W_N, const Vec3& p_CT_W_m) noexcept {
  return {force_tip_W_N, p_CT_W_m.cross(force_tip_W_N)};
}

double TipStiffness_Npm(double k_trans_max_Npm, double k_rot_max_Nmprad, double wire_length_m) noexcept {
  const double L2 = wire_length_m * wire_length_m;
  return k_trans_max_Npm / (1.0 + L2 * k_trans_max_Npm / k_rot_max_Nmprad);
}

double TipDamping_Nspm(double b_trans_max_Nspm, double b_rot_max_Nmsprad, double wire_length_m) noexcept {
  const double L2 = wire_length_m * wire_length_m;
  return b_trans_max_Nspm / (1.0 + L2 * b_trans_max_Nspm / b_rot_max_Nmsprad);
}

Mat3 WireFrameMatrix_W(double lateral, double axial, const Quat& q_W_wire) noexcept {
  const Mat3 R = q_W_wire.normalized().toRotationMatrix();
  return R * Vec3(lateral, lateral, axial).asDiagonal() * R.transpose();
}

Vec3 TipForce_N(const Mat3& K_W_Npm, const Mat3& B_W_Nspm, const Vec3& p_W_lock_m,
                const Vec3& p_W_tip_m, const Vec3& v_W_tip_mps) noexcept {
  return K_W_Npm * (p_W_lock_m - p_W_tip_m) - B_W_Nspm * v_W_tip_mps;
}

Wrench PointLockedWrench(const FixtureGains& g, const Vec3& p_W_lock_m, const Pose& X_W_cp,
                         const Twist& V_W_cp, const Vec3& p_CT_C_m) noexcept {
  const Vec3 p_CT_W = X_W_cp.q * p_CT_C_m;  // Δ_tip
  const Vec3 p_W_tip = X_W_cp.p_m + p_CT_W;
  const Vec3 v_W_tip = V_W_cp.v_mps + V_W_cp.w_radps.cross(p_CT_W);
  const Mat3 K = WireFrameMatrix_W(g.k_lateral_Npm, g.k_axial_Npm, X_W_cp.q);
  const Mat3 B = WireFrameMatrix_W(g.b_lateral_Nspm, g.b_axial_Nspm, X_W_cp.q);
  return TransferTipForce(TipForce_N(K, B, p_W_lock_m, p_W_tip, v_W_tip), p_CT_W);
}

FixtureGains PointLockedGains(const FixtureParams& p, double wire_length_m) noexcept {
  FixtureGains g;
  const double L2 = wire_length_m * wire_length_m;
  g.k_lateral_Npm = TipStiffness_Npm(p.k_trans_max_Npm, p.k_rot_max_Nmprad, wire_length_m);
  g.b_lateral_Nspm = TipDamping_Nspm(p.b_trans_max_Nspm, p.b_rot_max_Nmsprad, wire_length_m);
  g.k_axial_Npm = p.k_trans_max_Npm;
  g.b_axial_Nspm = p.b_trans_max_Nspm;
  g.k_rot_Nmprad = g.k_lateral_Npm * L2;
  g.b_rot_Nmsprad = g.b_lateral_Nspm * L2;
  return g;
}

FixtureGains ClampToTipBound(const FixtureGains& g, const FixtureParams& p, double wire_length_m) noexcept {
  FixtureGains out = g;
  const double L2 = wire_length_m * wire_length_m;
  if (L2 > 0.0) {
    out.k_lateral_Npm = std::min(out.k_lateral_Npm, p.k_rot_max_Nmprad / L2);
    out.b_lateral_Nspm = std::min(out.b_lateral_Nspm, p.b_rot_max_Nmsprad / L2);
  }
  return out;
}

FixtureGains LockedGains(const FixtureParams& p) noexcept {
  return {p.k_trans_max_Npm, p.k_trans_max_Npm, p.k_rot_max_Nmprad,
          p.b_trans_max_Nspm, p.b_trans_max_Nspm, p.b_rot_max_Nmsprad};
}

double RampAlpha(double time_constant_s, double dt_s) noexcept {
  if (!(time_constant_s > 0.0)) return 0.0;
  return std::exp(-dt_s / time_constant_s);
}

double RampCutoff_Hz(double alpha, double dt_s) noexcept {
  return -std::log(alpha) / (2.0 * std::numbers::pi * dt_s);
}

GainRamp StepGainRamp(const GainRamp& ramp, double alpha) noexcept {
  const auto blend = [alpha](double prev, double target) { return alpha * prev + (1.0 - alpha) * target; };
  const FixtureGains& c = ramp.current;
  const FixtureGains& t = ramp.target;
  GainRamp out;
  out.target = t;
  out.current = {blend(c.k_lateral_Npm, t.k_lateral_Npm), blend(c.k_axial_Npm, t.k_axial_Npm),
                 blend(c.k_rot_Nmprad, t.k_rot_Nmprad),   blend(c.b_lateral_Nspm, t.b_lateral_Nspm),
                 blend(c.b_axial_Nspm, t.b_axial_Nspm),   blend(c.b_rot_Nmsprad, t.b_rot_Nmsprad)};
  return out;
}

Wrench AxisLockedWrench(const FixtureGains& g, const Pose& X_W_proxy, const Pose& X_W_cp,
                        const Twist& V_W_cp) noexcept {
  return {LockedForce_N(g, X_W_proxy, X_W_cp, V_W_cp), HingeTorque_Nm(g, X_W_proxy.q * kZ, X_W_cp, V_W_cp)};
}

Vec3 QuaternionError_rad(const Quat& q_W_target, const Quat& q_W_current) noexcept {
  Quat e = q_W_target.normalized() * q_W_current.normalized().conjugate();
  if (e.w() < 0.0) e.coeffs() = -e.coeffs();  // q and −q are one rotation: take the short way
  return 2.0 * e.vec();
}

Wrench FullyLockedWrench(const FixtureGains& g, const Pose& X_W_proxy, const Pose& X_W_cp,
                         const Twist& V_W_cp) noexcept {
  const Vec3 torque = g.k_rot_Nmprad * QuaternionError_rad(X_W_proxy.q, X_W_cp.q) - g.b_rot_Nmsprad * V_W_cp.w_radps;
  return {LockedForce_N(g, X_W_proxy, X_W_cp, V_W_cp), torque};
}

Wrench ShiftWireWrench(const FixtureGains& g, const Pose& X_W_wire, const Pose& X_W_cp,
                       const Twist& V_W_cp) noexcept {
  const Vec3 a = X_W_wire.q.normalized() * kZ;
  // X_sp − X_cp: from C to its foot on the axis line, perpendicular to a.
  const Vec3 to_axis = -Perpendicular(X_W_cp.p_m - X_W_wire.p_m, a);
  const Vec3 force = g.k_lateral_Npm * to_axis - g.b_lateral_Nspm * Perpendicular(V_W_cp.v_mps, a);
  return {force, HingeTorque_Nm(g, a, X_W_cp, V_W_cp)};
}

Wrench AlignWireWrench(const FixtureGains& g, const Pose& X_W_rp, const Pose& X_W_cp,
                       const Twist& V_W_cp) noexcept {
  return FullyLockedWrench(g, X_W_rp, X_W_cp, V_W_cp);
}

Pose AlignTargetPose(const Pose& X_W_rear_tip, double axial_offset_m) noexcept {
  const Quat q = X_W_rear_tip.q.normalized();
  return {X_W_rear_tip.p_m + axial_offset_m * (q * kZ), q};
}

AlignPath MakeAlignPath(const Pose& X_W_start, const Pose& X_W_target) noexcept {
  AlignPath path;
  path.X_W_start = {X_W_start.p_m, X_W_start.q.normalized()};
  path.X_W_target = {X_W_target.p_m, X_W_target.q.normalized()};
  path.length_m = (path.X_W_target.p_m - path.X_W_start.p_m).norm();
  path.angle_rad = path.X_W_start.q.angularDistance(path.X_W_target.q);
  return path;
}

Pose AlignPathPose(const AlignPath& path, double s) noexcept {
  s = std::clamp(s, 0.0, 1.0);
  const Vec3 p = path.X_W_start.p_m + s * (path.X_W_target.p_m - path.X_W_start.p_m);
  // Eigen's slerp takes the shorter of the two arcs (it flips the sign when
  // the dot product is negative).
  const Quat q = path.X_W_start.q.slerp(s, path.X_W_target.q).normalized();
  return {p, q};
}

namespace {
constexpr double kAlignBrakeTime_s = 0.25;
constexpr double kAlignMinRate = 0.01;  // of the cruise rate: no endless creep at the end
}  // namespace

AlignStepResult AlignPathStep(const AlignPath& path, double s, double max_speed_mps,
                              double max_angular_speed_radps, double dt_s) noexcept {
  constexpr double kTiny = 1e-12;
  s = std::isfinite(s) ? std::clamp(s, 0.0, 1.0) : 0.0;
  double rate_per_s = std::numeric_limits<double>::infinity();  // ds/dt
  if (path.length_m > kTiny) rate_per_s = std::min(rate_per_s, max_speed_mps / path.length_m);
  if (path.angle_rad > kTiny) rate_per_s = std::min(rate_per_s, max_angular_speed_radps / path.angle_rad);
  if (std::isinf(rate_per_s)) {
    s = 1.0;  // nothing to travel
  } else if (dt_s > 0.0 && rate_per_s > 0.0) {
    // The guide arrives at rest: constant deceleration over the last
    // kAlignBrakeTime_s, so the hand it leads is not still moving at the
    // full speed when #7/#8 clamp the chuck (Eq 9's damper would bite).
    const double decel = rate_per_s / kAlignBrakeTime_s;
    const double braking = std::sqrt(2.0 * decel * (1.0 - s));
    const double rate = std::clamp(braking, kAlignMinRate * rate_per_s, rate_per_s);
    s = std::min(1.0, s + rate * dt_s);
  }
  return {s, AlignPathPose(path, s), s >= 1.0};
}

bool PoseWithin(const Pose& a, const Pose& b, double tol_m, double tol_rad) noexcept {
  return (a.p_m - b.p_m).norm() <= tol_m && a.q.normalized().angularDistance(b.q.normalized()) <= tol_rad;
}

Wrench FixtureWrench(DrillState state, const FixtureInput& in) noexcept {
  switch (state) {
    case DrillState::kFree:
      return FreeWrench();
    case DrillState::kPointLocked:
      return PointLockedWrench(in.gains, in.X_W_proxy.p_m, in.X_W_cp, in.V_W_cp, in.p_CT_C_m);
    case DrillState::kAxisLocked:
      return AxisLockedWrench(in.gains, in.X_W_proxy, in.X_W_cp, in.V_W_cp);
    case DrillState::kFullyLocked:
      return FullyLockedWrench(in.gains, in.X_W_proxy, in.X_W_cp, in.V_W_cp);
    case DrillState::kShiftWire:
      return ShiftWireWrench(in.gains, in.X_W_proxy, in.X_W_cp, in.V_W_cp);
    case DrillState::kAlignWire:
      return AlignWireWrench(in.gains, in.X_W_proxy, in.X_W_cp, in.V_W_cp);
  }
  return FreeWrench();
}

Wrench Saturate(const Wrench& w, const DeviceLimits& limits) noexcept {
  if (!AllFinite(w)) return Wrench{};
  const double f = w.force_N.norm();
  const double t = w.torque_Nm.norm();
  double scale = 1.0;
  if (f > limits.peak_force_N) scale = std::min(scale, limits.peak_force_N / f);
  if (t > limits.peak_torque_Nm) scale = std::min(scale, limits.peak_torque_Nm / t);
  return {scale * w.force_N, scale * w.torque_Nm};
}

Wrench SaturateRows(const Wrench& w, const DeviceLimits& limits) noexcept {
  if (!AllFinite(w)) return Wrench{};
  const double f = w.force_N.norm();
  const double t = w.torque_Nm.norm();
  const double sf = f > limits.peak_force_N ? limits.peak_force_N / f : 1.0;
  const double st = t > limits.peak_torque_Nm ? limits.peak_torque_Nm / t : 1.0;
  return {sf * w.force_N, st * w.torque_Nm};
}

Wrench SaturateFor(DrillState state, const Wrench& w, const DeviceLimits& limits) noexcept {
  switch (state) {
    case DrillState::kFree:
    case DrillState::kPointLocked:
      return Saturate(w, limits);
    case DrillState::kAxisLocked:
    case DrillState::kFullyLocked:
    case DrillState::kShiftWire:
    case DrillState::kAlignWire:
      return SaturateRows(w, limits);
  }
  return Saturate(w, limits);
}

}  // namespace kwsim::physics
