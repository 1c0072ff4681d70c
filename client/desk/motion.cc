// The desk device's kinematics (motion.h): homing, limits, integration about
// the wire tip, the finite-difference twist and the spindle ramp.
#include "client/desk/motion.h"

#include <algorithm>
#include <cmath>

namespace kwsim::desk {
namespace {

// `v` shortened to at most `max` (a NaN-free zero stays zero).
Vec3 ClampNorm(const Vec3& v, double max) {
  const double n = v.norm();
  return n > max && n > 0 ? Vec3(v * (max / n)) : v;
}

// `from` moved toward `to` by at most `max_step` (the acceleration limit).
Vec3 Approach(const Vec3& from, const Vec3& to, double max_step) { return from + ClampNorm(to - from, max_step); }

Quat Rotated(const Quat& q, const Vec3& angle_W_rad) {
  const double a = angle_W_rad.norm();
  if (!(a > 0)) return q;
  return (Quat(Eigen::AngleAxisd(a, angle_W_rad / a)) * q).normalized();
}

bool Moving(const OperatorCommand& c) {
  return c.v_W_mps.squaredNorm() > 0 || c.advance_mps != 0 || c.w_W_radps.squaredNorm() > 0;
}

}  // namespace

Twist PoseRate(const Pose& a, const Pose& b, double dt_s) noexcept {
  Twist t;
  if (!(dt_s > 0)) return t;
  t.v_mps = (b.p_m - a.p_m) / dt_s;
  const Eigen::AngleAxisd turn(b.q * a.q.conjugate());  // angle in [0, pi]
  if (turn.angle() > 0) t.w_radps = turn.axis() * (turn.angle() / dt_s);
  return t;
}

Pose ApproachPose(const Vec3& entry_m, const Vec3& direction, double back_m, double free_length_m) noexcept {
  const Vec3 d = direction.normalized();
  Pose X;
  X.q = Quat::FromTwoVectors(Vec3::UnitZ(), d).normalized();
  X.p_m = entry_m - (back_m + free_length_m) * d;
  return X;
}

void StepMotion(const MotionLimits& lim, const OperatorCommand& cmd, double dt_s, MotionState* s) noexcept {
  s->lever = cmd.lever;
  s->drill_button = cmd.drill_button;
  const double rpm_goal = cmd.drill_button ? std::max(0.0, cmd.drill_rpm) : 0.0;
  s->rpm += std::clamp(rpm_goal - s->rpm, -lim.rpm_per_s * dt_s, lim.rpm_per_s * dt_s);

  if (cmd.place_request != s->place_seen) {
    s->place_seen = cmd.place_request;
    s->placed = true;
    s->X_W_cp = cmd.place_X_W_cp;
    s->X_W_cp.q.normalize();
    s->V_W_cp = {};
    s->v_W_mps = s->w_W_radps = Vec3::Zero();
    s->homing = false;
    return;
  }
  if (!s->placed || !(dt_s > 0)) return;
  if (cmd.home_request != s->home_seen) {
    s->home_seen = cmd.home_request;
    s->homing = true;
  }
  if (Moving(cmd)) s->homing = false;  // the operator took over

  const Pose before = s->X_W_cp;
  const Vec3 z = before.q * Vec3::UnitZ();
  const double L = cmd.pivot_offset_m;
  const Vec3 p_pivot = before.p_m + L * z;

  // The velocities wanted this step.
  Vec3 v_goal, w_goal;
  double max_move_m = INFINITY, max_turn_rad = INFINITY;  // homing never overshoots
  if (s->homing) {
    const Vec3 g = cmd.home_X_W_cp.p_m + L * (cmd.home_X_W_cp.q * Vec3::UnitZ());
    const Vec3 d = g - p_pivot;
    const double dist = d.norm();
    const Eigen::AngleAxisd turn(cmd.home_X_W_cp.q.normalized() * before.q.conjugate());
    // sqrt(2 a d): the speed from which the acceleration limit still stops at the goal.
    v_goal = dist > 0 ? Vec3(d / dist * std::min({lim.home_speed_mps, lim.max_speed_mps,
                                                   std::sqrt(2.0 * lim.max_accel_mps2 * dist)}))
                      : Vec3::Zero();
    w_goal = turn.angle() > 0 ? Vec3(turn.axis() * std::min({lim.home_rate_radps, lim.max_rate_radps,
                                                             std::sqrt(2.0 * lim.max_ang_accel_radps2 * turn.angle())}))
                              : Vec3::Zero();
    max_move_m = dist;
    max_turn_rad = turn.angle();
  } else {
    v_goal = ClampNorm(cmd.v_W_mps + cmd.advance_mps * z, lim.max_speed_mps);
    w_goal = ClampNorm(cmd.w_W_radps, lim.max_rate_radps);
  }
  s->v_W_mps = Approach(s->v_W_mps, v_goal, lim.max_accel_mps2 * dt_s);
  s->w_W_radps = Approach(s->w_W_radps, w_goal, lim.max_ang_accel_radps2 * dt_s);

  const Vec3 step_m = ClampNorm(s->v_W_mps * dt_s, max_move_m);
  const Vec3 turn_rad = ClampNorm(s->w_W_radps * dt_s, max_turn_rad);
  Pose after;
  after.q = Rotated(before.q, turn_rad);
  after.p_m = (p_pivot + step_m) - L * (after.q * Vec3::UnitZ());
  if (s->homing && step_m.norm() >= max_move_m && turn_rad.norm() >= max_turn_rad) {
    after = cmd.home_X_W_cp;  // arrived (the last step was capped to the goal)
    after.q.normalize();
    s->homing = false;
    s->v_W_mps = s->w_W_radps = Vec3::Zero();
  }
  s->V_W_cp = PoseRate(before, after, dt_s);
  s->X_W_cp = after;
}

}  // namespace kwsim::desk
