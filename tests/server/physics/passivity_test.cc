// The time-domain passivity observer and controller (Hannaford & Ryu)
// against hand values, and in a closed loop with a deliberately active
// fixture: without the controller the handle's energy grows, with it the
// simulation never hands out more than the user put in.
#include "server/physics/passivity.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

namespace kwsim::physics {
namespace {

constexpr double kDt = 1e-3;

Twist Lin(double vx) { return {Vec3(vx, 0, 0), Vec3::Zero()}; }

TEST(Passivity, ObserverIntegratesTheEnergyTheUserPutsIn) {
  // The handle pushes into a spring at 0.1 m/s against 1 N: the user does
  // 1 N * 0.1 m/s * 1 ms = 1e-4 J of work on the simulation.
  PassivityState s;
  s = ObservePassivity(s, {Vec3(-1, 0, 0), Vec3::Zero()}, Lin(0.1), {}, kDt);
  EXPECT_NEAR(s.energy_J, 1e-4, 1e-15);
  // The spring gives it back as the handle returns: the sum is zero.
  s = ObservePassivity(s, {Vec3(-1, 0, 0), Vec3::Zero()}, Lin(-0.1), {}, kDt);
  EXPECT_NEAR(s.energy_J, 0.0, 1e-15);
  // A torque row counts too: 0.5 N*m against 2 rad/s for 1 ms = 1e-3 J in.
  s = ObservePassivity(s, {Vec3::Zero(), Vec3(0, 0, -0.5)}, {Vec3::Zero(), Vec3(0, 0, 2)}, {}, kDt);
  EXPECT_NEAR(s.energy_J, 1e-3, 1e-15);
  // A proxy that moves with the handle exchanges nothing with it.
  PassivityState t;
  t = ObservePassivity(t, {Vec3(-3, 0, 0), Vec3::Zero()}, Lin(0.2), Lin(0.2), kDt);
  EXPECT_NEAR(t.energy_J, 0.0, 1e-15);
  // Non-finite input leaves the observer as it was.
  const double nan = std::numeric_limits<double>::quiet_NaN();
  t = ObservePassivity(t, {Vec3(nan, 0, 0), Vec3::Zero()}, Lin(0.2), {}, kDt);
  EXPECT_NEAR(t.energy_J, 0.0, 1e-15);
  EXPECT_LE(s.min_energy_J, 0.0);
}

TEST(Passivity, ControllerDampsExactlyTheDeficit) {
  const PassivityParams p;  // 20 N*s/m, 0.072 N*m*s/rad
  // E = 0 and the new wrench would push the handle along (2 N at 0.5 m/s):
  // deficit 2 * 0.5 * 1e-3 = 1e-3 J, alpha = 1e-3 / (0.25 * 1e-3) = 4 N*s/m,
  // F' = 2 - 4 * 0.5 = 0.
  const PassivityControl a = ControlPassivity(p, {}, {Vec3(2, 0, 0), Vec3::Zero()}, Lin(0.5), {}, kDt);
  EXPECT_NEAR(a.state.last_alpha_Nspm, 4.0, 1e-12);
  EXPECT_NEAR(a.wrench.force_N.x(), 0.0, 1e-12);
  EXPECT_NEAR(a.state.dissipated_J, 1e-3, 1e-15);
  EXPECT_EQ(a.state.active_ticks, 1u);
  // At 0.05 m/s: alpha would be 1e-4 / (0.0025 * 1e-3) = 40, capped at 20
  // (F' = 2 - 20 * 0.05 = 1 N); the rest, 1e-4 - 20 * 0.0025 * 1e-3 = 5e-5 J,
  // goes to the rotation at 1 rad/s: beta = 5e-5 / 1e-3 = 0.05 N*m*s/rad.
  const Twist mixed{Vec3(0.05, 0, 0), Vec3(0, 0, 1)};
  const PassivityControl b = ControlPassivity(p, {}, {Vec3(2, 0, 0), Vec3::Zero()}, mixed, {}, kDt);
  EXPECT_NEAR(b.state.last_alpha_Nspm, 20.0, 1e-12);
  EXPECT_NEAR(b.wrench.force_N.x(), 1.0, 1e-12);
  EXPECT_NEAR(b.state.last_beta_Nmsprad, 0.05, 1e-12);
  EXPECT_NEAR(b.wrench.torque_Nm.z(), -0.05, 1e-12);
  // A stored budget covers the same push: nothing added.
  PassivityState banked;
  banked.energy_J = 2e-3;
  const PassivityControl c = ControlPassivity(p, banked, {Vec3(2, 0, 0), Vec3::Zero()}, Lin(0.5), {}, kDt);
  EXPECT_EQ(c.state.active_ticks, 0u);
  EXPECT_EQ(c.wrench.force_N.x(), 2.0);
  // Eq 1's zero wrench gets no damping, whatever the deficit; nor does
  // anything when the controller is off.
  PassivityState owed;
  owed.energy_J = -1.0;
  EXPECT_EQ(ControlPassivity(p, owed, {}, Lin(0.5), {}, kDt).wrench.force_N.norm(), 0.0);
  PassivityParams off;
  off.enabled = false;
  EXPECT_EQ(ControlPassivity(off, owed, {Vec3(2, 0, 0), Vec3::Zero()}, Lin(0.5), {}, kDt).wrench.force_N.x(), 2.0);
  // The damping acts on the velocity relative to a moving proxy.
  const PassivityControl d =
      ControlPassivity(p, owed, {Vec3(1, 0, 0), Vec3::Zero()}, Lin(0.3), Lin(0.2), kDt);
  EXPECT_NEAR(d.wrench.force_N.x(), 1.0 - 20.0 * 0.1, 1e-12);
  EXPECT_THROW((PassivityParams{true, -1.0, 0.072}.ValidateOrThrow()), std::invalid_argument);
}

TEST(Passivity, ProxyTwistFromTwoPoses) {
  const Pose a{Vec3(0, 0, 0), Quat::Identity()};
  const Pose b{Vec3(1e-3, 0, 0), Quat(Eigen::AngleAxisd(1e-3, Vec3::UnitZ()))};
  const Twist v = ProxyTwist(a, b, kDt);
  EXPECT_NEAR(v.v_mps.x(), 1.0, 1e-12);
  EXPECT_NEAR(v.w_radps.z(), 2.0 * std::sin(0.5e-3) / kDt, 1e-9);  // 2 sin(θ/2)/dt ≈ 1 rad/s
}

// A handle of 0.25 kg without physical damping against a wall fixture made
// deliberately active (a spring with negative damping, -5 N*s/m). The hand
// pushes in with 2 N for 0.3 s, then lets go. Without the controller the
// wall pumps energy into the bouncing handle; with it the energy the
// simulation handed out never exceeds what the hand put in, but for the
// controller's prediction error (it damps with this tick's velocity, the
// observer sees the next one's; the damping ceiling carries what is left
// to the next tick): under 0.5 mJ, the kinetic energy of the handle at 6 cm/s,
// and under 2 % of what the wall hands out without it.
struct Bounce {
  double hand_work_J = 0.0;     // what the hand put in
  double delivered_J = 0.0;     // what the wall's wrench did on the handle
  double max_surplus_J = 0.0;   // the most the wall had handed out, net, at any time
  double final_speed_mps = 0.0;
  uint64_t active_ticks = 0;
};

Bounce RunActiveWall(bool controller) {
  PassivityParams p;
  p.enabled = controller;
  PassivityState ps;
  const double m = 0.25, k = 2000.0, b = -5.0;
  double x = 0.0, v = 0.0;  // x > 0: inside the wall
  Wrench held;
  Bounce r;
  for (int n = 0; n < 5000; ++n) {
    // The observer sees the interval the held wrench acted over.
    ps = ObservePassivity(ps, held, Lin(v), {}, kDt);
    Wrench w;
    if (x > 0.0) w.force_N.x() = -k * x - b * v;  // -b v: pushes along the motion
    const PassivityControl pc = ControlPassivity(p, ps, w, Lin(v), {}, kDt);
    ps = pc.state;
    held = pc.wrench;
    const double hand_N = n < 300 ? 2.0 : 0.0;
    // Semi-implicit Euler, as a device integrates.
    v += kDt * (held.force_N.x() + hand_N) / m;
    x += kDt * v;
    r.hand_work_J += hand_N * v * kDt;
    r.delivered_J += held.force_N.x() * v * kDt;
    // Passive: what came out of the wall is at most what went in.
    r.max_surplus_J = std::max(r.max_surplus_J, r.delivered_J);
  }
  r.final_speed_mps = std::abs(v);
  r.active_ticks = ps.active_ticks;
  return r;
}

TEST(Passivity, ControllerKeepsADeliberatelyActiveFixturePassive) {
  const Bounce off = RunActiveWall(false);
  const Bounce on = RunActiveWall(true);
  std::printf("[passivity] active wall, 5 s, the hand's work %.4f J: without the controller the wall delivered "
              "%+.4f J net, with it %+.4f J (at most %+.5f J at any time, %llu ticks damped)\n",
              on.hand_work_J, off.delivered_J, on.delivered_J, on.max_surplus_J,
              static_cast<unsigned long long>(on.active_ticks));
  // Without: the wall hands out energy (it grows with every bounce).
  EXPECT_GT(off.delivered_J, on.hand_work_J);
  // With: the wall's net output never rises above zero by more than the
  // controller's one-tick prediction error.
  EXPECT_GT(on.hand_work_J, 1e-3);
  EXPECT_LE(on.max_surplus_J, 5e-4);
  EXPECT_LE(on.max_surplus_J, 0.02 * off.delivered_J);
  EXPECT_LE(on.delivered_J, 5e-4);
  EXPECT_GT(on.active_ticks, 10u);
}

}  // namespace
}  // namespace kwsim::physics
