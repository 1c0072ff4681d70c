#include "server/device/sim_device.h"

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <utility>

namespace kwsim::device {
namespace {

// Coulomb friction F_c·tanh(|v|/v_s) written as a damping coefficient c(|v|)
// so it can be applied implicitly; its limit at rest is F_c/v_s.
double FrictionDamping(double friction, double scale, double speed) {
  if (friction <= 0.0) return 0.0;
  const double x = speed / scale;
  if (x < 1e-8) return friction / scale;
  return friction * std::tanh(x) / speed;
}

Vec3 ClampNorm(const Vec3& v, double max_norm) {
  const double n = v.norm();
  return n > max_norm ? Vec3(v * (max_norm / n)) : v;
}

void RequirePositive(const char* field, double value) {
  if (!std::isfinite(value) || value <= 0.0) {
    std::ostringstream msg;
    msg << field << " must be a finite number > 0, got " << value;
    throw std::invalid_argument(msg.str());
  }
}

void RequireNonNegative(const char* field, double value) {
  if (!std::isfinite(value) || value < 0.0) {
    std::ostringstream msg;
    msg << field << " must be a finite number >= 0, got " << value;
    throw std::invalid_argument(msg.str());
  }
}

}  // namespace

void SimDeviceModel::ValidateOrThrow() const {
  RequirePositive("SimDeviceModel.mass_kg", mass_kg);
  RequirePositive("SimDeviceModel.inertia_kgm2.x", inertia_kgm2.x());
  RequirePositive("SimDeviceModel.inertia_kgm2.y", inertia_kgm2.y());
  RequirePositive("SimDeviceModel.inertia_kgm2.z", inertia_kgm2.z());
  RequireNonNegative("SimDeviceModel.damping_N_s_per_m", damping_N_s_per_m);
  RequireNonNegative("SimDeviceModel.damping_Nm_s_per_rad", damping_Nm_s_per_rad);
  RequireNonNegative("SimDeviceModel.friction_N", friction_N);
  RequireNonNegative("SimDeviceModel.friction_Nm", friction_Nm);
  RequirePositive("SimDeviceModel.friction_velocity_scale_mps", friction_velocity_scale_mps);
  RequirePositive("SimDeviceModel.friction_velocity_scale_radps", friction_velocity_scale_radps);
}

SimDeviceState SimDeviceStep(const SimDeviceModel& model, const SimDeviceState& state,
                             const Wrench& applied_by_sim_at_cp,
                             const Wrench& applied_by_hand_at_cp, double dt_s) noexcept {
  SimDeviceState next;

  // Translation: m·(v' − v)/dt = F − (b + c(|v|))·v'.
  const Vec3 force_N = applied_by_sim_at_cp.force_N + applied_by_hand_at_cp.force_N;
  const Vec3& v = state.V_W_cp.v_mps;
  const double c_lin =
      FrictionDamping(model.friction_N, model.friction_velocity_scale_mps, v.norm());
  next.V_W_cp.v_mps = (v + (dt_s / model.mass_kg) * force_N) /
                      (1.0 + dt_s * (model.damping_N_s_per_m + c_lin) / model.mass_kg);
  next.X_W_cp.p_m = state.X_W_cp.p_m + dt_s * next.V_W_cp.v_mps;

  // Rotation, in world: I_W·(ω' − ω)/dt = T − ω × I_W·ω − (b_r + c_r(|ω|))·ω'.
  const Vec3 torque_Nm = applied_by_sim_at_cp.torque_Nm + applied_by_hand_at_cp.torque_Nm;
  const Vec3& w = state.V_W_cp.w_radps;
  const Mat3 R = state.X_W_cp.q.toRotationMatrix();
  const Mat3 I_W = R * model.inertia_kgm2.asDiagonal() * R.transpose();
  const double c_rot =
      FrictionDamping(model.friction_Nm, model.friction_velocity_scale_radps, w.norm());
  const Mat3 A = I_W + (dt_s * (model.damping_Nm_s_per_rad + c_rot)) * Mat3::Identity();
  const Vec3 rhs = I_W * w + dt_s * (torque_Nm - w.cross(I_W * w));
  next.V_W_cp.w_radps = A.inverse() * rhs;

  // q' = exp(ω'·dt) ⊗ q: exact for a constant ω, renormalised against drift.
  const Vec3& w_next = next.V_W_cp.w_radps;
  const double angle_rad = w_next.norm() * dt_s;
  if (angle_rad > 0.0) {
    next.X_W_cp.q = Quat(Eigen::AngleAxisd(angle_rad, w_next / w_next.norm())) * state.X_W_cp.q;
  } else {
    next.X_W_cp.q = state.X_W_cp.q;
  }
  next.X_W_cp.q.normalize();
  next.time_s = state.time_s + dt_s;
  return next;
}

SimDeviceState ApplyWorkspaceStop(const SimDeviceState& state, const Vec3& centre_W_m, double radius_m) noexcept {
  const Vec3 r = state.X_W_cp.p_m - centre_W_m;
  const double d = r.norm();
  if (!(d > radius_m)) return state;
  SimDeviceState out = state;
  const Vec3 n = r / d;
  out.X_W_cp.p_m = centre_W_m + n * radius_m;
  const double outward = out.V_W_cp.v_mps.dot(n);
  if (outward > 0.0) out.V_W_cp.v_mps -= outward * n;
  return out;
}

SimulatedDevice::SimulatedDevice(const SimulatedDeviceConfig& config, Timeline timeline)
    : config_(config), timeline_(std::move(timeline)) {
  config_.spec.ValidateOrThrow();
  config_.model.ValidateOrThrow();
  config_.op.ValidateOrThrow();
  RequirePositive("SimulatedDeviceConfig.dt_s", config_.dt_s);
  RequireNonNegative("SimulatedDeviceConfig.wire_length_m", config_.wire_length_m);
  const SimDeviceState& s = config_.initial;
  if (!AllFinite(s.X_W_cp) || !AllFinite(s.V_W_cp) || !std::isfinite(s.time_s) ||
      std::abs(s.X_W_cp.q.norm() - 1.0) > 1e-6) {
    std::ostringstream msg;
    msg << "SimulatedDeviceConfig.initial must be finite with a unit quaternion, got p = ["
        << s.X_W_cp.p_m.transpose() << "], |q| = " << s.X_W_cp.q.norm() << ", t = " << s.time_s;
    throw std::invalid_argument(msg.str());
  }
  timeline_.ValidateOrThrow("SimulatedDevice timeline");
  state_ = config_.initial;
}

void SimulatedDevice::Open() {
  state_ = config_.initial;
  op_state_ = OperatorState{};
  op_state_.wire_length_m = config_.wire_length_m;
  last_hand_ = HandOutput{};
  held_wrench_ = Wrench{};
  energy_.Reset();
  stop_ticks_ = 0;
  seq_ = 0;
  ticks_ = 0;
  open_ = true;
}

bool SimulatedDevice::Read(DeviceReading* out) noexcept {
  if (!open_) return false;
  if (seq_ > 0) {
    state_ = SimDeviceStep(config_.model, state_, held_wrench_, last_hand_.hand_wrench, config_.dt_s);
    // The arm's reach: a push after a breakthrough ends on the end stop,
    // not metres away.
    const SimDeviceState stopped =
        ApplyWorkspaceStop(state_, config_.workspace_centre_W_m.value_or(config_.initial.X_W_cp.p_m),
                           config_.spec.workspace_radius_m);
    if (stopped.X_W_cp.p_m != state_.X_W_cp.p_m) ++stop_ticks_;
    state_ = stopped;
    ++ticks_;
    // Time from the tick count, not a running sum: no drift over long runs.
    state_.time_s = config_.initial.time_s + static_cast<double>(ticks_) * config_.dt_s;
    energy_.Add(held_wrench_, state_.V_W_cp, config_.dt_s);
  }
  last_hand_ = OperatorStep(config_.op, timeline_, &op_state_, state_, state_.time_s);
  out->X_W_cp = state_.X_W_cp;
  out->V_W_cp = state_.V_W_cp;
  out->drill_rpm = last_hand_.drill_rpm;
  out->drill_button = last_hand_.drill_button;
  out->lever_pressed = last_hand_.lever;
  out->time_s = state_.time_s;
  out->seq = ++seq_;
  return true;
}

void SimulatedDevice::Write(const Wrench& wrench_W_cp) noexcept {
  if (!open_ || !AllFinite(wrench_W_cp)) {
    held_wrench_ = Wrench{};
    return;
  }
  // What the motors can do: the spec's peak force and torque.
  held_wrench_.force_N = ClampNorm(wrench_W_cp.force_N, config_.spec.max_force_peak_N);
  held_wrench_.torque_Nm = ClampNorm(wrench_W_cp.torque_Nm, config_.spec.max_torque_peak_Nm);
}

void SimulatedDevice::Close() noexcept {
  open_ = false;
  held_wrench_ = Wrench{};
}

}  // namespace kwsim::device
