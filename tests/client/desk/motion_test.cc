// The desk device's kinematics and controls without DDS: every step stays
// inside the motion limits (so the server's pose-jump watchdog cannot trip),
// the reported twist is the pose's own motion, rotations keep the wire tip
// in place, a held advance covers exactly speed x hold time (what the
// end-to-end script's durations rest on), Home ends exactly on the home
// pose, the spindle ramps both ways, and the keys map to the view frame.
#include <gtest/gtest.h>

#include <cmath>

#include "client/desk/controls.h"
#include "client/desk/motion.h"

namespace kwsim::desk {
namespace {

constexpr double kDt = 1e-3;

MotionState Placed(const Pose& X, OperatorCommand* cmd) {
  MotionState s;
  cmd->place_X_W_cp = X;
  ++cmd->place_request;
  StepMotion(MotionLimits{}, *cmd, kDt, &s);
  return s;
}

Pose SomePose() {
  Pose X;
  X.p_m = Vec3(0.01, -0.02, 0.05);
  X.q = Quat(Eigen::AngleAxisd(0.7, Vec3(1, 2, 3).normalized()));
  return X;
}

TEST(DeskMotion, NothingMovesBeforeThePlaceRequestAndThePlacedDeviceIsAtRest) {
  MotionState s;
  OperatorCommand cmd;
  cmd.v_W_mps = Vec3(0.01, 0, 0);
  StepMotion(MotionLimits{}, cmd, kDt, &s);
  EXPECT_FALSE(s.placed);
  cmd.v_W_mps.setZero();
  s = Placed(SomePose(), &cmd);
  EXPECT_TRUE(s.placed);
  EXPECT_LT((s.X_W_cp.p_m - SomePose().p_m).norm(), 1e-15);
  EXPECT_EQ(s.V_W_cp.v_mps.norm(), 0.0);
  EXPECT_EQ(s.V_W_cp.w_radps.norm(), 0.0);
}

// Everything asked at once and far too fast: each step obeys the limits, and
// the twist sent is exactly the step taken.
TEST(DeskMotion, StepsStayInsideTheLimitsAndTheTwistIsThePosesMotion) {
  const MotionLimits lim;
  OperatorCommand cmd;
  MotionState s = Placed(SomePose(), &cmd);
  cmd.v_W_mps = Vec3(3.0, -2.0, 1.0);  // m/s, beyond any desk
  cmd.advance_mps = 1.0;
  cmd.w_W_radps = Vec3(0, 30.0, 5.0);
  cmd.pivot_offset_m = 0.07;
  Vec3 v_prev = Vec3::Zero(), w_prev = Vec3::Zero();
  double max_tip_step = 0, max_turn = 0, max_dv = 0, max_dw = 0, max_twist_error = 0;
  for (int k = 0; k < 3000; ++k) {
    if (k == 1500) cmd.v_W_mps = -cmd.v_W_mps;  // a reversal: still no step in velocity
    const Pose before = s.X_W_cp;
    const Vec3 tip_before = before.Apply(Vec3(0, 0, cmd.pivot_offset_m));
    StepMotion(lim, cmd, kDt, &s);
    const Vec3 tip_after = s.X_W_cp.Apply(Vec3(0, 0, cmd.pivot_offset_m));
    max_tip_step = std::max(max_tip_step, (tip_after - tip_before).norm());
    max_turn = std::max(max_turn, s.X_W_cp.q.angularDistance(before.q));
    max_dv = std::max(max_dv, (s.v_W_mps - v_prev).norm());
    max_dw = std::max(max_dw, (s.w_W_radps - w_prev).norm());
    v_prev = s.v_W_mps;
    w_prev = s.w_W_radps;
    // The twist integrates back to the pose.
    const Vec3 p_again = before.p_m + s.V_W_cp.v_mps * kDt;
    const Quat q_again = Quat(Eigen::AngleAxisd(s.V_W_cp.w_radps.norm() * kDt,
                                                s.V_W_cp.w_radps.norm() > 0 ? s.V_W_cp.w_radps.normalized() : Vec3::UnitZ())) *
                         before.q;
    max_twist_error = std::max({max_twist_error, (p_again - s.X_W_cp.p_m).norm(), q_again.angularDistance(s.X_W_cp.q)});
  }
  std::printf("[motion] per 1 ms step: tip %.4f mm (limit %.4f), turn %.5f rad (limit %.5f), dv %.5f m/s (limit %.5f), "
              "dw %.4f rad/s (limit %.4f); twist vs pose %.2e\n",
              max_tip_step * 1e3, lim.max_speed_mps * kDt * 1e3, max_turn, lim.max_rate_radps * kDt, max_dv,
              lim.max_accel_mps2 * kDt, max_dw, lim.max_ang_accel_radps2 * kDt, max_twist_error);
  EXPECT_LE(max_tip_step, lim.max_speed_mps * kDt * (1 + 1e-9));
  EXPECT_LE(max_turn, lim.max_rate_radps * kDt * (1 + 1e-9));
  EXPECT_LE(max_dv, lim.max_accel_mps2 * kDt * (1 + 1e-9));
  EXPECT_LE(max_dw, lim.max_ang_accel_radps2 * kDt * (1 + 1e-9));
  EXPECT_LT(max_twist_error, 1e-12);
  // The server's watchdog (5 mm + 2 m/s·Δt, 0.1 rad + 20 rad/s·Δt) for the
  // control point, which also swings about the tip: |ω| L on top.
  EXPECT_LT(max_tip_step + max_turn * cmd.pivot_offset_m, 0.005 + 2.0 * kDt);
  EXPECT_LT(max_turn, 0.1 + 20.0 * kDt);
}

TEST(DeskMotion, RotationTurnsAboutTheWireTip) {
  OperatorCommand cmd;
  MotionState s = Placed(SomePose(), &cmd);
  cmd.pivot_offset_m = 0.07;
  cmd.w_W_radps = Vec3(0.3, -0.4, 0.5);
  const Vec3 tip0 = s.X_W_cp.Apply(Vec3(0, 0, 0.07));
  for (int k = 0; k < 2000; ++k) StepMotion(MotionLimits{}, cmd, kDt, &s);
  const Vec3 tip1 = s.X_W_cp.Apply(Vec3(0, 0, 0.07));
  const double turned = s.X_W_cp.q.angularDistance(SomePose().q);
  std::printf("[motion] turned %.3f rad about the tip; the tip moved %.2e m\n", turned, (tip1 - tip0).norm());
  EXPECT_GT(turned, 0.5);
  EXPECT_LT((tip1 - tip0).norm(), 1e-12);
}

// Distance = speed x hold time: the acceleration ramp loses at the start
// exactly what the deceleration ramp gains after the release.
TEST(DeskMotion, AHeldAdvanceCoversSpeedTimesHoldTimeAlongTheWire) {
  const MotionLimits lim;
  OperatorCommand cmd;
  MotionState s = Placed(SomePose(), &cmd);
  const Vec3 z = SomePose().q * Vec3::UnitZ();
  cmd.advance_mps = 0.002;
  const int hold_steps = 1200;  // 1.2 s
  for (int k = 0; k < hold_steps; ++k) StepMotion(lim, cmd, kDt, &s);
  cmd.advance_mps = 0;
  for (int k = 0; k < 100; ++k) StepMotion(lim, cmd, kDt, &s);
  const Vec3 moved = s.X_W_cp.p_m - SomePose().p_m;
  std::printf("[motion] advance 2 mm/s held 1.2 s: %.9f mm along the wire, %.2e mm off it\n", moved.dot(z) * 1e3,
              (moved - moved.dot(z) * z).norm() * 1e3);
  EXPECT_NEAR(moved.dot(z), 0.002 * hold_steps * kDt, 1e-12);
  EXPECT_LT((moved - moved.dot(z) * z).norm(), 1e-12);
  EXPECT_EQ(s.V_W_cp.v_mps.norm(), 0.0);
}

TEST(DeskMotion, HomeEndsExactlyOnTheHomePoseWithinItsSpeedAndAManualMoveCancelsIt) {
  const MotionLimits lim;
  OperatorCommand cmd;
  MotionState s = Placed(SomePose(), &cmd);
  cmd.pivot_offset_m = 0.07;
  cmd.home_X_W_cp = ApproachPose(Vec3(0.02, 0.01, 0.0), Vec3(-1, 0, 0), 0.005, 0.07);
  ++cmd.home_request;
  const Vec3 tip_goal = cmd.home_X_W_cp.Apply(Vec3(0, 0, 0.07));
  const double dist = (s.X_W_cp.Apply(Vec3(0, 0, 0.07)) - tip_goal).norm();
  int steps = 0;
  double max_v = 0;
  do {
    StepMotion(lim, cmd, kDt, &s);
    max_v = std::max(max_v, s.v_W_mps.norm());
    ++steps;
  } while (s.homing && steps < 100000);
  std::printf("[motion] home: %.1f mm in %d steps (%.1f mm at %.0f mm/s takes %.0f), max speed %.1f mm/s\n",
              dist * 1e3, steps, dist * 1e3, lim.home_speed_mps * 1e3, dist / lim.home_speed_mps / kDt, max_v * 1e3);
  EXPECT_FALSE(s.homing);
  EXPECT_LT((s.X_W_cp.p_m - cmd.home_X_W_cp.p_m).norm(), 1e-12);
  EXPECT_LT(s.X_W_cp.q.angularDistance(cmd.home_X_W_cp.q), 1e-9);
  EXPECT_LE(max_v, lim.home_speed_mps * (1 + 1e-9));
  EXPECT_GE(steps, static_cast<int>(dist / lim.home_speed_mps / kDt));
  EXPECT_EQ(s.home_seen, cmd.home_request);
  // Home again from elsewhere, then a key: the operator wins.
  cmd.v_W_mps = Vec3(0.01, 0, 0);
  for (int k = 0; k < 200; ++k) StepMotion(lim, cmd, kDt, &s);
  cmd.v_W_mps.setZero();
  ++cmd.home_request;
  StepMotion(lim, cmd, kDt, &s);
  EXPECT_TRUE(s.homing);
  cmd.advance_mps = 0.001;
  StepMotion(lim, cmd, kDt, &s);
  EXPECT_FALSE(s.homing);
}

TEST(DeskMotion, TheSpindleRampsUpToTheTriggerSpeedAndDownAfterTheRelease) {
  MotionLimits lim;
  lim.rpm_per_s = 1500.0 / 0.5;
  OperatorCommand cmd;
  MotionState s = Placed(SomePose(), &cmd);
  cmd.drill_button = true;
  cmd.drill_rpm = 1500;
  int up = 0;
  while (s.rpm < 1500 && up < 10000) {
    StepMotion(lim, cmd, kDt, &s);
    ++up;
  }
  cmd.drill_button = false;
  StepMotion(lim, cmd, kDt, &s);
  EXPECT_FALSE(s.drill_button) << "the button goes with the finger";
  int down = 1;
  while (s.rpm >= 10.0 && down < 10000) {  // the server's "stopped" threshold (#3)
    StepMotion(lim, cmd, kDt, &s);
    ++down;
  }
  std::printf("[motion] spindle 0 -> 1500 rpm in %d ms, 1500 -> below 10 rpm in %d ms\n", up, down);
  EXPECT_NEAR(up, 500, 1);
  EXPECT_NEAR(down, (1500.0 - 10.0) / lim.rpm_per_s / kDt, 1.5);
}

TEST(DeskControls, KeysMoveInTheViewFrameAndModifiersScale) {
  Speeds sp;
  const Pose X = SomePose();
  auto with = [](std::initializer_list<Action> as) {
    ActionSet s;
    for (Action a : as) s.set(static_cast<size_t>(a));
    return s;
  };
  EXPECT_LT((MakeCommand(with({Action::kForward}), {}, sp, X, 0.07).v_W_mps - sp.translate_mps * Vec3::UnitY()).norm(), 1e-15);
  EXPECT_LT((MakeCommand(with({Action::kLeft}), {}, sp, X, 0.07).v_W_mps + sp.translate_mps * Vec3::UnitX()).norm(), 1e-15);
  EXPECT_LT((MakeCommand(with({Action::kUp, Action::kFast}), {}, sp, X, 0.07).v_W_mps -
             sp.fast_factor * sp.translate_mps * Vec3::UnitZ()).norm(), 1e-15);
  EXPECT_DOUBLE_EQ(MakeCommand(with({Action::kRetract, Action::kFine}), {}, sp, X, 0.07).advance_mps,
                   -sp.fine_factor * sp.advance_mps);
  EXPECT_LT((MakeCommand(with({Action::kYawLeft}), {}, sp, X, 0.07).w_W_radps - sp.rate_radps * Vec3::UnitZ()).norm(), 1e-15);
  EXPECT_LT((MakeCommand(with({Action::kRollRight}), {}, sp, X, 0.07).w_W_radps - sp.rate_radps * (X.q * Vec3::UnitZ())).norm(),
            1e-15);
  const OperatorCommand d = MakeCommand(with({Action::kDrill, Action::kLever}), {}, sp, X, 0.07);
  EXPECT_TRUE(d.drill_button);
  EXPECT_DOUBLE_EQ(d.drill_rpm, sp.drill_rpm);
  EXPECT_TRUE(d.lever);
  EXPECT_DOUBLE_EQ(d.pivot_offset_m, 0.07);
  // A half-pulled trigger: half the speed; a stick and a key add, capped at full.
  AnalogInput a;
  a.drill = 0.5;
  a.right = 0.8;
  const OperatorCommand g = MakeCommand(with({Action::kRight}), a, sp, X, 0.07);
  EXPECT_DOUBLE_EQ(g.drill_rpm, 0.5 * sp.drill_rpm);
  EXPECT_DOUBLE_EQ(g.v_W_mps.x(), sp.translate_mps);
  for (int i = 0; i < kActionCount; ++i) EXPECT_EQ(ActionFromName(ActionName(static_cast<Action>(i))), static_cast<Action>(i));
}

}  // namespace
}  // namespace kwsim::desk
