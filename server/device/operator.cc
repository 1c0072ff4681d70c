#include "server/device/operator.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace kwsim::device {
namespace {

const Vec3 kZ = Vec3::UnitZ();

// Rotation vector (axis·angle, angle in [0, pi]) of a unit quaternion: the
// shortest rotation, matching Eigen's slerp.
Vec3 RotationVector(const Quat& q_in) {
  Quat q = q_in;
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();
  const double s = q.vec().norm();
  if (s < 1e-12) return 2.0 * q.vec();  // small-angle limit
  return (2.0 * std::atan2(s, q.w()) / s) * q.vec();
}

Vec3 ClampNorm(const Vec3& v, double max_norm) {
  const double n = v.norm();
  return n > max_norm ? Vec3(v * (max_norm / n)) : v;
}

// World pose of the wire tip that a target asks for.
Pose TipInWorld(const OperatorModel& model, const PoseTarget& target, double wire_length_m) {
  Pose X_W = target.frame == TargetFrame::kPlan ? model.X_W_plan * target.X_F_target
                                                : target.X_F_target;
  if (target.point == TargetPoint::kControlPoint) X_W.p_m += wire_length_m * (X_W.q * kZ);
  return X_W;
}

std::size_t FindPose(const Timeline& timeline, std::size_t from) {
  const std::size_t n = timeline.keyframes.size();
  while (from < n && !timeline.keyframes[from].target) ++from;
  return from;
}

[[noreturn]] void ThrowKeyframe(std::string_view source, std::size_t i, const char* field,
                                const char* problem, double value) {
  std::ostringstream msg;
  msg << source << ": keyframe " << i << " " << field << ": " << problem << ", got " << value;
  throw std::invalid_argument(msg.str());
}

void RequireNonNegative(const char* field, double value) {
  if (!std::isfinite(value) || value < 0.0) {
    std::ostringstream msg;
    msg << "OperatorModel." << field << " must be a finite number >= 0, got " << value;
    throw std::invalid_argument(msg.str());
  }
}

void RequirePositive(const char* field, double value) {
  if (!std::isfinite(value) || value <= 0.0) {
    std::ostringstream msg;
    msg << "OperatorModel." << field << " must be a finite number > 0, got " << value;
    throw std::invalid_argument(msg.str());
  }
}

}  // namespace

const char* ToString(CommandKind kind) noexcept {
  switch (kind) {
    case CommandKind::kSelectWire: return "select_wire";
    case CommandKind::kAlignWire: return "align_wire";
    case CommandKind::kXrayShot: return "xray_shot";
    case CommandKind::kReset: return "reset";
  }
  return "unknown";
}

void OperatorModel::ValidateOrThrow() const {
  // 0: a force-only hand (pushes, no position target) is a legitimate operator.
  RequireNonNegative("stiffness_N_per_m", stiffness_N_per_m);
  RequirePositive("damping_N_s_per_m", damping_N_s_per_m);
  RequirePositive("rot_stiffness_Nm_per_rad", rot_stiffness_Nm_per_rad);
  RequirePositive("rot_damping_Nm_s_per_rad", rot_damping_Nm_s_per_rad);
  RequirePositive("max_force_N", max_force_N);
  RequirePositive("max_torque_Nm", max_torque_Nm);
  if (!(push_time_constant_s >= 0.0 && push_time_constant_s < 10.0)) {
    throw std::invalid_argument("OperatorModel.push_time_constant_s must be in [0, 10) s, got " +
                                std::to_string(push_time_constant_s));
  }
  if (!AllFinite(X_W_plan) || std::abs(X_W_plan.q.norm() - 1.0) > 1e-6) {
    std::ostringstream msg;
    msg << "OperatorModel.X_W_plan must be finite with a unit quaternion, got p = ["
        << X_W_plan.p_m.transpose() << "], |q| = " << X_W_plan.q.norm();
    throw std::invalid_argument(msg.str());
  }
}

void Timeline::ValidateOrThrow(std::string_view source_name) const {
  for (std::size_t i = 0; i < keyframes.size(); ++i) {
    const Keyframe& k = keyframes[i];
    if (!std::isfinite(k.t_s) || k.t_s < 0.0 || k.t_s > kMaxTimeS) {
      ThrowKeyframe(source_name, i, "t_s", "must be finite and in [0, 1e6] s", k.t_s);
    }
    if (i > 0 && !(k.t_s > keyframes[i - 1].t_s)) {
      ThrowKeyframe(source_name, i, "t_s", "must be after the previous keyframe's time", k.t_s);
    }
    if (k.target) {
      const Pose& X = k.target->X_F_target;
      if (!AllFinite(X.p_m) || X.p_m.norm() > kMaxTargetDistanceM) {
        ThrowKeyframe(source_name, i, "target position", "must be finite and within 2 m",
                      X.p_m.norm());
      }
      if (!AllFinite(X.q) || std::abs(X.q.norm() - 1.0) > 1e-6) {
        ThrowKeyframe(source_name, i, "target orientation",
                      "must be a finite unit quaternion; its norm", X.q.norm());
      }
    }
    if (k.push_N && (!std::isfinite(*k.push_N) || std::abs(*k.push_N) > kMaxPushN)) {
      ThrowKeyframe(source_name, i, "push_N", "must be finite and in [-50, 50] N", *k.push_N);
    }
    if (k.drill_rpm &&
        (!std::isfinite(*k.drill_rpm) || *k.drill_rpm < 0.0 || *k.drill_rpm > kMaxDrillRpm)) {
      ThrowKeyframe(source_name, i, "drill_rpm", "must be in [0, 4000] rpm", *k.drill_rpm);
    }
    if (k.command && k.command->kind == CommandKind::kSelectWire && k.command->wire_id < 0) {
      ThrowKeyframe(source_name, i, "command.wire_id", "select_wire needs an id >= 0",
                    k.command->wire_id);
    }
  }
}

HandOutput OperatorStep(const OperatorModel& model, const Timeline& timeline, OperatorState* st,
                        const SimDeviceState& device, double time_s) noexcept {
  const auto& keys = timeline.keyframes;
  const std::size_t n = keys.size();
  HandOutput out;

  if (!st->started) {
    st->started = true;
    st->start_X_W_cp = device.X_W_cp;
    st->start_t_s = time_s;
    st->last_time_s = time_s;
    st->next_pose = FindPose(timeline, st->next_keyframe);
  }

  // Keyframes whose time has come set the held values.
  while (st->next_keyframe < n && keys[st->next_keyframe].t_s <= time_s) {
    const Keyframe& k = keys[st->next_keyframe];
    if (k.push_N) st->push_N = *k.push_N;
    if (k.drill_rpm) st->drill_rpm = *k.drill_rpm;
    if (k.lever) st->lever = *k.lever;
    if (k.grip) st->grip = *k.grip;
    if (k.target) st->last_pose = st->next_keyframe;
    ++st->next_keyframe;
  }
  if (st->next_pose < st->next_keyframe) st->next_pose = FindPose(timeline, st->next_keyframe);

  // Commands: each once, in order, at most one per tick so none is lost when
  // two fall into the same tick.
  while (st->next_command < st->next_keyframe && !keys[st->next_command].command) {
    ++st->next_command;
  }
  if (st->next_command < st->next_keyframe) {
    out.command = keys[st->next_command].command;
    ++st->next_command;
  }

  // Target tip pose: from the last pose keyframe passed (or the start pose)
  // toward the next one.
  const double L = st->wire_length_m;
  Pose prev_tip;
  double prev_t_s;
  if (st->last_pose != OperatorState::kNone) {
    prev_tip = TipInWorld(model, *keys[st->last_pose].target, L);
    prev_t_s = keys[st->last_pose].t_s;
  } else {
    prev_tip = st->start_X_W_cp;
    prev_tip.p_m += L * (prev_tip.q * kZ);
    prev_t_s = st->start_t_s;
  }
  Pose tip = prev_tip;
  Vec3 v_tip_mps = Vec3::Zero();
  Vec3 w_radps = Vec3::Zero();
  if (st->next_pose < n && keys[st->next_pose].t_s > prev_t_s) {
    const Pose next_tip = TipInWorld(model, *keys[st->next_pose].target, L);
    const double span_s = keys[st->next_pose].t_s - prev_t_s;
    const double s = std::clamp((time_s - prev_t_s) / span_s, 0.0, 1.0);
    tip.p_m = prev_tip.p_m + s * (next_tip.p_m - prev_tip.p_m);
    tip.q = prev_tip.q.slerp(s, next_tip.q).normalized();
    v_tip_mps = (next_tip.p_m - prev_tip.p_m) / span_s;
    // Slerp turns at a constant rate about a fixed world axis.
    w_radps = RotationVector(next_tip.q * prev_tip.q.conjugate()) / span_s;
  }
  out.target_X_W_tip = tip;
  const Vec3 tip_offset_W = L * (tip.q * kZ);
  out.target_X_W_cp = {tip.p_m - tip_offset_W, tip.q};
  // cp = tip − L·z, so v_cp = v_tip − ω × (L·z).
  const Vec3 v_cp_mps = v_tip_mps - w_radps.cross(tip_offset_W);

  const double dt_s = std::max(0.0, time_s - st->last_time_s);
  st->last_time_s = time_s;
  const double blend = model.push_time_constant_s > 0.0 ? std::min(1.0, dt_s / model.push_time_constant_s) : 1.0;
  st->push_applied_N += (st->push_N - st->push_applied_N) * blend;

  const Vec3 z_cp = device.X_W_cp.q * kZ;
  const double g = st->grip;
  const Vec3 force_N = g * model.stiffness_N_per_m * (out.target_X_W_cp.p_m - device.X_W_cp.p_m) +
                       g * model.damping_N_s_per_m * (v_cp_mps - device.V_W_cp.v_mps) +
                       st->push_applied_N * z_cp;
  const Vec3 torque_Nm =
      g * model.rot_stiffness_Nm_per_rad * RotationVector(tip.q * device.X_W_cp.q.conjugate()) +
      g * model.rot_damping_Nm_s_per_rad * (w_radps - device.V_W_cp.w_radps);
  out.hand_wrench.force_N = ClampNorm(force_N, model.max_force_N);
  out.hand_wrench.torque_Nm = ClampNorm(torque_Nm, model.max_torque_Nm);

  out.drill_rpm = st->drill_rpm;
  out.drill_button = st->drill_rpm > 0.0;
  out.lever = st->lever;
  return out;
}

}  // namespace kwsim::device
