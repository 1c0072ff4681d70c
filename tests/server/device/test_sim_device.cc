// SimDeviceStep (the handle's rigid-body step) and SimulatedDevice (the
// HapticDevice backend around it), against values worked out by hand.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

#include "server/device/sim_device.h"

namespace kwsim::device {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDt = 1e-3;

SimDeviceModel Frictionless(double mass_kg) {
  SimDeviceModel m;
  m.mass_kg = mass_kg;
  m.damping_N_s_per_m = 0.0;
  m.damping_Nm_s_per_rad = 0.0;
  m.friction_N = 0.0;
  m.friction_Nm = 0.0;
  return m;
}

SimDeviceState Simulate(const SimDeviceModel& m, SimDeviceState s, const Wrench& sim, const Wrench& hand,
                   int steps, double dt = kDt) {
  for (int i = 0; i < steps; ++i) s = SimDeviceStep(m, s, sim, hand, dt);
  return s;
}

TEST(DeviceSimDeviceStep, ZeroWrenchStaysAtRest) {
  // Gravity is compensated: a device nobody touches does not move.
  SimDeviceState s0;
  s0.X_W_cp.p_m = Vec3(0.01, -0.02, 0.03);
  s0.X_W_cp.q = Quat(Eigen::AngleAxisd(0.3, Vec3(1, 2, 3).normalized()));
  const SimDeviceState s = Simulate(SimDeviceModel{}, s0, Wrench{}, Wrench{}, 1000);
  EXPECT_EQ(s.X_W_cp.p_m, s0.X_W_cp.p_m);
  EXPECT_NEAR(s.X_W_cp.q.angularDistance(s0.X_W_cp.q), 0.0, 1e-12);
  EXPECT_EQ(s.V_W_cp.v_mps, Vec3::Zero());
  EXPECT_EQ(s.V_W_cp.w_radps, Vec3::Zero());
  EXPECT_NEAR(s.time_s, 1.0, 1e-9);
}

TEST(DeviceSimDeviceStep, ConstantForceGivesHandComputedMotion) {
  // m = 0.5 kg, F = 1 N along x (0.25 N from the sim + 0.75 N from the hand):
  // a = 2 m/s². Semi-implicit Euler: v_N = N·a·dt, x_N = a·dt²·N(N+1)/2.
  // N = 10: v = 10·2·1e-3 = 0.02 m/s, x = 2·1e-6·55 = 1.1e-4 m.
  const SimDeviceModel m = Frictionless(0.5);
  Wrench sim, hand;
  sim.force_N = Vec3(0.25, 0, 0);
  hand.force_N = Vec3(0.75, 0, 0);
  const SimDeviceState s = Simulate(m, SimDeviceState{}, sim, hand, 10);
  EXPECT_NEAR(s.V_W_cp.v_mps.x(), 0.02, 1e-15);
  EXPECT_NEAR(s.X_W_cp.p_m.x(), 1.1e-4, 1e-15);
  EXPECT_EQ(s.X_W_cp.p_m.y(), 0.0);
  EXPECT_EQ(s.X_W_cp.p_m.z(), 0.0);
  // A force does not turn the handle: it acts at cp.
  EXPECT_EQ(s.V_W_cp.w_radps, Vec3::Zero());
}

TEST(DeviceSimDeviceStep, ViscousDecayFollowsExponential) {
  // m = 0.25 kg, b = 2 N·s/m, v0 = 0.1 m/s, no friction: v(t) = v0·exp(−b·t/m).
  // At t = 0.25 s: b/m = 8 /s, v = 0.1·exp(−2) = 0.0135335 m/s.
  // The implicit step gives exactly v0/(1 + b·dt/m)^N = 0.1/1.008^250
  // = 0.0136422 m/s; both are checked.
  SimDeviceModel m = Frictionless(0.25);
  m.damping_N_s_per_m = 2.0;
  SimDeviceState s0;
  s0.V_W_cp.v_mps = Vec3(0, 0.1, 0);
  const SimDeviceState s = Simulate(m, s0, Wrench{}, Wrench{}, 250);
  const double v = s.V_W_cp.v_mps.y();
  EXPECT_NEAR(v, 0.1 / std::pow(1.008, 250), 1e-15);
  EXPECT_NEAR(v, 0.1 * std::exp(-2.0), 0.01 * 0.1 * std::exp(-2.0));  // within 1 %
  // Travel tends to v0·m/b = 0.1·0.25/2 = 12.5 mm (discrete sum: v0·m/b exactly
  // in the limit); after 0.25 s: 12.5 mm·(1 − 0.136422) = 10.795 mm.
  EXPECT_NEAR(s.X_W_cp.p_m.y(), 0.0125 * (1.0 - 1.0 / std::pow(1.008, 250)), 1e-12);
}

TEST(DeviceSimDeviceStep, FrictionHoldsUnderSmallForce) {
  // F_c = 0.1 N, v_s = 2 mm/s, m = 0.25 kg, no viscous damping. A 0.05 N push
  // (half of F_c) only creeps at the tanh balance v = v_s·atanh(0.5)
  // = 2e-3·0.549306 = 1.0986 mm/s; without friction the handle would have
  // moved 0.5·(0.05/0.25)·1² = 0.1 m in 1 s.
  SimDeviceModel m = Frictionless(0.25);
  m.friction_N = 0.1;
  m.friction_velocity_scale_mps = 2e-3;
  Wrench push;
  push.force_N = Vec3(0.05, 0, 0);
  const SimDeviceState held = Simulate(m, SimDeviceState{}, push, Wrench{}, 1000);
  EXPECT_NEAR(held.V_W_cp.v_mps.x(), 2e-3 * std::atanh(0.5), 0.01 * 2e-3 * std::atanh(0.5));
  EXPECT_LT(held.X_W_cp.p_m.x(), 1.2e-3);  // ≈ 1 mm against 100 mm frictionless

  // Twice F_c breaks away: net ≈ 0.1 N, a ≈ 0.4 m/s², v(1 s) ≈ 0.4 m/s.
  push.force_N = Vec3(0.2, 0, 0);
  const SimDeviceState slides = Simulate(m, SimDeviceState{}, push, Wrench{}, 1000);
  EXPECT_NEAR(slides.V_W_cp.v_mps.x(), 0.4, 0.01);

  // Rotational friction alike: 1e-3 N·m against F_c = 2e-3 N·m, ω_s = 0.02 rad/s
  // creeps at 0.02·atanh(0.5) = 0.010986 rad/s.
  SimDeviceModel mr = Frictionless(0.25);
  mr.friction_Nm = 2e-3;
  mr.friction_velocity_scale_radps = 2e-2;
  Wrench twist;
  twist.torque_Nm = Vec3(0, 0, 1e-3);
  const SimDeviceState turned = Simulate(mr, SimDeviceState{}, twist, Wrench{}, 1000);
  EXPECT_NEAR(turned.V_W_cp.w_radps.z(), 0.02 * std::atanh(0.5), 1e-4);
}

TEST(DeviceSimDeviceStep, ConstantAngularVelocityIntegratesToRightAngle) {
  // ω = π/2 rad/s about a unit axis, no torque, isotropic inertia: after 1 s
  // the handle has turned 90° about that axis, whatever the start pose.
  const SimDeviceModel m = Frictionless(0.25);
  const Vec3 axis = Vec3(1, -2, 2) / 3.0;
  SimDeviceState s0;
  s0.X_W_cp.q = Quat(Eigen::AngleAxisd(0.4, Vec3::UnitY()));
  s0.V_W_cp.w_radps = (kPi / 2) * axis;
  const SimDeviceState s = Simulate(m, s0, Wrench{}, Wrench{}, 1000);
  const Quat expected = Quat(Eigen::AngleAxisd(kPi / 2, axis)) * s0.X_W_cp.q;
  EXPECT_NEAR(s.X_W_cp.q.angularDistance(expected), 0.0, 1e-9);
  EXPECT_NEAR(s.X_W_cp.q.norm(), 1.0, 1e-12);
  EXPECT_NEAR((s.V_W_cp.w_radps - s0.V_W_cp.w_radps).norm(), 0.0, 1e-12);

  // About a principal axis of an anisotropic body ω stays constant too
  // (ω × I·ω = 0): 10 s at 2π/10 rad/s is one full turn.
  SimDeviceModel a = Frictionless(0.25);
  a.inertia_kgm2 = Vec3(1e-4, 2e-4, 3e-4);
  SimDeviceState s1;
  s1.V_W_cp.w_radps = Vec3(2 * kPi / 10, 0, 0);
  const SimDeviceState t = Simulate(a, s1, Wrench{}, Wrench{}, 10000);
  EXPECT_NEAR(t.X_W_cp.q.angularDistance(Quat::Identity()), 0.0, 1e-8);
  EXPECT_NEAR(t.X_W_cp.q.norm(), 1.0, 1e-12);
}

TEST(DeviceSimDeviceStep, TorqueUsesInertiaRotatedIntoWorld) {
  // Body inertia (1e-4, 1e-4, 4e-4) kg·m², handle turned +90° about x so the
  // body z axis points along world −y. A torque of 4e-4 N·m about world y
  // meets I = 4e-4: α = 1 rad/s². N = 100 steps: ω = 0.1 rad/s and the angle
  // is α·dt²·N(N+1)/2 = 1e-6·5050 = 5.05e-3 rad (semi-implicit Euler).
  SimDeviceModel m = Frictionless(0.25);
  m.inertia_kgm2 = Vec3(1e-4, 1e-4, 4e-4);
  SimDeviceState s0;
  s0.X_W_cp.q = Quat(Eigen::AngleAxisd(kPi / 2, Vec3::UnitX()));
  Wrench t;
  t.torque_Nm = Vec3(0, 4e-4, 0);
  const SimDeviceState s = Simulate(m, s0, t, Wrench{}, 100);
  EXPECT_NEAR(s.V_W_cp.w_radps.y(), 0.1, 1e-12);
  EXPECT_NEAR(s.V_W_cp.w_radps.x(), 0.0, 1e-12);
  EXPECT_NEAR(s.X_W_cp.q.angularDistance(s0.X_W_cp.q), 5.05e-3, 1e-12);
  // The same torque about world x meets I = 1e-4: four times the rate.
  t.torque_Nm = Vec3(4e-4, 0, 0);
  EXPECT_NEAR(Simulate(m, s0, t, Wrench{}, 100).V_W_cp.w_radps.x(), 0.4, 1e-12);
}

TEST(DeviceSimDeviceModel, ValidateNamesField) {
  SimDeviceModel m;
  m.mass_kg = -1.0;
  try {
    m.ValidateOrThrow();
    FAIL() << "expected a throw";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("mass_kg"), std::string::npos) << what;
    EXPECT_NE(what.find("-1"), std::string::npos) << what;
  }
  SimDeviceModel f;
  f.friction_velocity_scale_mps = 0.0;
  EXPECT_THROW(f.ValidateOrThrow(), std::invalid_argument);
  EXPECT_NO_THROW(SimDeviceModel{}.ValidateOrThrow());
}

// --- SimulatedDevice ------------------------------------------------------

SimulatedDeviceConfig StillConfig() {
  SimulatedDeviceConfig c;
  c.model = Frictionless(0.5);
  c.initial.X_W_cp.p_m = Vec3(0.0, 0.0, 0.1);
  return c;
}

TEST(DeviceSimulatedDevice, ReadsOnlyWhenOpenWithIncreasingSeqAndVirtualTime) {
  SimulatedDevice dev(StillConfig(), Timeline{});
  DeviceReading r;
  EXPECT_FALSE(dev.Read(&r));
  dev.Open();
  ASSERT_TRUE(dev.Read(&r));
  EXPECT_EQ(r.seq, 1u);
  EXPECT_EQ(r.time_s, 0.0);  // the first sample is the initial state
  EXPECT_EQ(r.X_W_cp.p_m, Vec3(0.0, 0.0, 0.1));
  for (int i = 0; i < 999; ++i) ASSERT_TRUE(dev.Read(&r));
  EXPECT_EQ(r.seq, 1000u);
  EXPECT_NEAR(r.time_s, 0.999, 1e-12);
  dev.Close();
  EXPECT_FALSE(dev.Read(&r));
  EXPECT_EQ(r.seq, 1000u);  // untouched when no sample
}

TEST(DeviceSimulatedDevice, WrittenWrenchIsHeldSaturatedAndMovesHandle) {
  // No timeline: the hand holds the start pose with K = 300 N/m, so use a
  // stiff-free check: one tick of a 1 N write moves a 0.5 kg handle by
  // a·dt² = 2·1e-6 = 2e-6 m (the hand's restoring force is still zero then).
  SimulatedDevice dev(StillConfig(), Timeline{});
  dev.Open();
  DeviceReading r;
  ASSERT_TRUE(dev.Read(&r));
  Wrench w;
  w.force_N = Vec3(1.0, 0, 0);
  dev.Write(w);
  ASSERT_TRUE(dev.Read(&r));
  EXPECT_NEAR(r.X_W_cp.p_m.x(), 2e-6, 1e-15);
  EXPECT_NEAR(r.V_W_cp.v_mps.x(), 2e-3, 1e-15);

  // 25 N exceeds the 10 N peak: saturated along its direction.
  w.force_N = Vec3(0, 15.0, 20.0);
  w.torque_Nm = Vec3(0, 0, -3.0);
  dev.Write(w);
  EXPECT_NEAR(dev.HeldWrench().force_N.norm(), 10.0, 1e-12);
  EXPECT_NEAR(dev.HeldWrench().force_N.y(), 6.0, 1e-12);
  EXPECT_NEAR(dev.HeldWrench().torque_Nm.z(), -0.5, 1e-12);
  // A non-finite wrench is never rendered.
  w.force_N.x() = std::nan("");
  dev.Write(w);
  EXPECT_EQ(dev.HeldWrench().force_N, Vec3::Zero());
  EXPECT_EQ(dev.HeldWrench().torque_Nm, Vec3::Zero());
}

TEST(DeviceWorkspaceStop, PutsTheHandleBackOnTheSphereAndStopsOutwardMotion) {
  SimDeviceState s;
  s.X_W_cp.p_m = Vec3(0.08, 0.0, 0.1);  // 8 cm from the centre (0, 0, 0.1)
  s.V_W_cp.v_mps = Vec3(0.3, 0.2, 0.0);  // outward 0.3, tangential 0.2
  const SimDeviceState o = ApplyWorkspaceStop(s, Vec3(0, 0, 0.1), 0.06);
  EXPECT_NEAR(o.X_W_cp.p_m.x(), 0.06, 1e-15);
  EXPECT_EQ(o.X_W_cp.p_m.z(), 0.1);
  EXPECT_NEAR(o.V_W_cp.v_mps.x(), 0.0, 1e-15);  // the stop takes the outward part
  EXPECT_EQ(o.V_W_cp.v_mps.y(), 0.2);           // sliding along it stays
  // Moving back inward from the stop is not held.
  s.V_W_cp.v_mps = Vec3(-0.1, 0, 0);
  EXPECT_EQ(ApplyWorkspaceStop(s, Vec3(0, 0, 0.1), 0.06).V_W_cp.v_mps.x(), -0.1);
  // Inside: unchanged.
  s.X_W_cp.p_m = Vec3(0.05, 0, 0.1);
  EXPECT_EQ(ApplyWorkspaceStop(s, Vec3(0, 0, 0.1), 0.06).X_W_cp.p_m, s.X_W_cp.p_m);
}

// A hand that keeps pushing toward a point 50 cm away (a push after a
// breakthrough, nothing resisting): the handle ends on the arm's end stop.
TEST(DeviceSimulatedDevice, AConstantPushEndsAtTheWorkspaceLimit) {
  SimulatedDeviceConfig c = StillConfig();
  Timeline t;
  Keyframe k;
  k.t_s = 0.0;
  k.target = PoseTarget{Pose{Vec3(0.5, 0, 0.1), Quat::Identity()}, TargetFrame::kWorld, TargetPoint::kControlPoint};
  t.keyframes.push_back(k);
  SimulatedDevice dev(c, t);
  dev.Open();
  DeviceReading r;
  double farthest = 0.0;
  for (int i = 0; i < 5000; ++i) {
    ASSERT_TRUE(dev.Read(&r));
    farthest = std::max(farthest, (r.X_W_cp.p_m - c.initial.X_W_cp.p_m).norm());
  }
  std::printf("[device] pushed 5 s toward 0.5 m: farthest %.4f m from home (workspace radius %.3f m), %llu ticks on the stop\n",
              farthest, c.spec.workspace_radius_m, static_cast<unsigned long long>(dev.WorkspaceStopTicks()));
  EXPECT_LE(farthest, c.spec.workspace_radius_m + 1e-12);
  EXPECT_NEAR(farthest, c.spec.workspace_radius_m, 1e-9);  // it did reach the stop
  EXPECT_GT(dev.WorkspaceStopTicks(), 1000u);
}

TEST(DeviceSimulatedDevice, OperatorDrivesHandleAndReportsCommandsAndButtons) {
  // Tip target 10 mm along world x from the start tip; rpm and a command.
  SimulatedDeviceConfig c = StillConfig();
  c.model = SimDeviceModel{};
  c.wire_length_m = 0.08;
  Timeline tl;
  Keyframe k0;
  k0.t_s = 0.0;
  k0.target = PoseTarget{Pose{Vec3(0.01, 0.0, 0.18), Quat::Identity()}, TargetFrame::kWorld,
                         TargetPoint::kWireTip};
  tl.keyframes.push_back(k0);
  Keyframe k1;
  k1.t_s = 0.5005;
  k1.drill_rpm = 900.0;
  k1.command = OperatorCommand{CommandKind::kXrayShot, -1};
  tl.keyframes.push_back(k1);
  SimulatedDevice dev(c, tl);
  dev.Open();
  DeviceReading r;
  int commands = 0;
  for (int i = 0; i <= 1500; ++i) {
    ASSERT_TRUE(dev.Read(&r));
    if (dev.CommandThisTick()) {
      ++commands;
      EXPECT_EQ(dev.CommandThisTick()->kind, CommandKind::kXrayShot);
      EXPECT_EQ(i, 501);  // first tick at or after 0.5005 s
    }
    EXPECT_EQ(r.drill_button, i >= 501);
    dev.Write(Wrench{});
  }
  EXPECT_EQ(commands, 1);
  EXPECT_EQ(r.drill_rpm, 900.0);
  // cp = tip − L·z = (0.01, 0, 0.18 − 0.08) after 1.5 s of the hand's PD.
  EXPECT_NEAR((r.X_W_cp.p_m - Vec3(0.01, 0.0, 0.10)).norm(), 0.0, 1e-4);
  // Nothing was written: the observer saw no energy.
  EXPECT_EQ(dev.Energy().energy_J, 0.0);
}

TEST(DeviceSimulatedDevice, RejectsBadConfig) {
  SimulatedDeviceConfig c;
  c.dt_s = 0.0;
  EXPECT_THROW(SimulatedDevice(c, Timeline{}), std::invalid_argument);
  SimulatedDeviceConfig q;
  q.initial.X_W_cp.q = Quat(2, 0, 0, 0);
  EXPECT_THROW(SimulatedDevice(q, Timeline{}), std::invalid_argument);
  Timeline unsorted;
  unsorted.keyframes.resize(2);
  unsorted.keyframes[0].t_s = 1.0;
  unsorted.keyframes[1].t_s = 0.5;
  EXPECT_THROW(SimulatedDevice(SimulatedDeviceConfig{}, unsorted), std::invalid_argument);
}

}  // namespace
}  // namespace kwsim::device
