// Eqs 1–11 against values worked out by hand, the Eq 7 ramp, the Eq 11 path
// and saturation. Defaults: K_T^max = 2000 N/m, K_R^max = 7.2 N·m/rad,
// B_T^max = 10 N·s/m, B_R^max = 0.036 N·m·s/rad.
#include "server/physics/fixtures.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

namespace kwsim::physics {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kTol = 1e-9;

void ExpectVec(const Vec3& got, const Vec3& want, double tol = kTol) {
  EXPECT_NEAR(got.x(), want.x(), tol) << "got " << got.transpose() << " want " << want.transpose();
  EXPECT_NEAR(got.y(), want.y(), tol) << "got " << got.transpose() << " want " << want.transpose();
  EXPECT_NEAR(got.z(), want.z(), tol) << "got " << got.transpose() << " want " << want.transpose();
}

Quat AxisAngle(double angle_rad, const Vec3& axis) { return Quat(Eigen::AngleAxisd(angle_rad, axis.normalized())); }

// The wire (C's z) pointing along world +x: 90° about y maps z to x.
const Quat kWireAlongX = AxisAngle(kPi / 2, Vec3::UnitY());

TEST(PhysicsFixtures, Eq1FreeIsZero) {
  const Wrench w = FreeWrench();
  ExpectVec(w.force_N, Vec3::Zero(), 0);
  ExpectVec(w.torque_Nm, Vec3::Zero(), 0);
  FixtureInput in;
  in.X_W_cp.p_m = Vec3(1, 2, 3);  // far from any proxy: still nothing
  ExpectVec(FixtureWrench(DrillState::kFree, in).force_N, Vec3::Zero(), 0);
}

TEST(PhysicsFixtures, Eq2TorqueTransfer) {
  // F_tip = (1, 0, 0) N at Δ = (0, 0, 0.1) m: T = Δ × F = (0·0 − 0.1·0,
  // 0.1·1 − 0·0, 0·0 − 0·1) = (0, 0.1, 0) N·m; F passes unchanged.
  Wrench w = TransferTipForce(Vec3(1, 0, 0), Vec3(0, 0, 0.1));
  ExpectVec(w.force_N, Vec3(1, 0, 0));
  ExpectVec(w.torque_Nm, Vec3(0, 0.1, 0));
  // A force along the offset makes no torque.
  w = TransferTipForce(Vec3(0, 0, -3), Vec3(0, 0, 0.1));
  ExpectVec(w.torque_Nm, Vec3::Zero());
}

TEST(PhysicsFixtures, Eq5HalvesTipStiffnessAtSixCentimetres) {
  // K_tip = 2000 / (1 + L²·2000/7.2): L = 0.06 → 2000/(1 + 0.0036·277.78) =
  // 2000/2 = 1000; L = 0 → 2000; L = 0.12 → 2000/(1 + 4) = 400.
  EXPECT_NEAR(TipStiffness_Npm(2000, 7.2, 0.06), 1000.0, 1e-9);
  EXPECT_NEAR(TipStiffness_Npm(2000, 7.2, 0.0), 2000.0, 1e-12);
  EXPECT_NEAR(TipStiffness_Npm(2000, 7.2, 0.12), 400.0, 1e-9);
  // Damping analogue with B_R = 10·0.06²: halves at 6 cm too, 10 → 5.
  const FixtureParams p;
  EXPECT_NEAR(TipDamping_Nspm(p.b_trans_max_Nspm, p.b_rot_max_Nmsprad, 0.06), 5.0, 1e-9);
  // So B_tip/K_tip is the same at every L (here 10/2000 = 5 ms).
  for (double L : {0.0, 0.03, 0.09, 0.15}) {
    EXPECT_NEAR(TipDamping_Nspm(p.b_trans_max_Nspm, p.b_rot_max_Nmsprad, L) /
                    TipStiffness_Npm(p.k_trans_max_Npm, p.k_rot_max_Nmprad, L),
                0.005, 1e-12);
  }
  const FixtureGains g = PointLockedGains(p, 0.06);
  EXPECT_NEAR(g.k_lateral_Npm, 1000, 1e-9);
  EXPECT_NEAR(g.k_axial_Npm, 2000, 0);
  EXPECT_NEAR(g.b_lateral_Nspm, 5, 1e-9);
  EXPECT_NEAR(g.b_axial_Nspm, 10, 0);
  EXPECT_NEAR(g.k_rot_Nmprad, 1000 * 0.0036, 1e-9);  // K_tip L² = 3.6 = K_R^max / 2
}

TEST(PhysicsFixtures, Eq4GainsAreInTheWireFrame) {
  // Wire along world x: diag(lateral, lateral, axial) in the wire frame is
  // diag(axial, lateral, lateral) in world.
  const Mat3 K = WireFrameMatrix_W(1000, 2000, kWireAlongX);
  EXPECT_NEAR(K(0, 0), 2000, 1e-9);
  EXPECT_NEAR(K(1, 1), 1000, 1e-9);
  EXPECT_NEAR(K(2, 2), 1000, 1e-9);
  EXPECT_NEAR(K(0, 1), 0, 1e-9);
  EXPECT_NEAR(K(0, 2), 0, 1e-9);
}

TEST(PhysicsFixtures, Eq3PointLockedStiffnessInWireFrame) {
  // C at the origin, wire along world x, tip 6 cm out: Δ = (0.06, 0, 0).
  // Lock 1 mm beyond the tip on every axis; at rest.
  // F = K (X_lock − X_tip) = (2000·1e-3, 1000·1e-3, 1000·1e-3) = (2, 1, 1) N
  // (world x is axial: K_T^max; y, z lateral: K_tip(6 cm) = 1000).
  // T = Δ × F = (0.06,0,0) × (2,1,1) = (0·1 − 0·1, 0·2 − 0.06·1, 0.06·1 − 0·2)
  //   = (0, −0.06, 0.06) N·m.
  const FixtureParams p;
  const FixtureGains g = PointLockedGains(p, 0.06);
  const Pose X_W_cp{Vec3::Zero(), kWireAlongX};
  const Vec3 p_CT_C(0, 0, 0.06);
  const Vec3 lock = Vec3(0.06, 0, 0) + Vec3(1e-3, 1e-3, 1e-3);
  const Wrench w = PointLockedWrench(g, lock, X_W_cp, Twist{}, p_CT_C);
  ExpectVec(w.force_N, Vec3(2, 1, 1));
  ExpectVec(w.torque_Nm, Vec3(0, -0.06, 0.06));
}

TEST(PhysicsFixtures, Eq3PointLockedDampsTipVelocity) {
  // Lock at the tip, C turning at ω = (0, 0, 1) rad/s: the tip moves at
  // v_tip = ω × Δ = (0,0,1) × (0.06,0,0) = (0, 0.06, 0) m/s (lateral), so
  // F = −B_tip v_tip = −5·(0, 0.06, 0) = (0, −0.3, 0) N and
  // T = Δ × F = (0.06,0,0) × (0,−0.3,0) = (0, 0, −0.018) N·m, against ω.
  const FixtureParams p;
  const FixtureGains g = PointLockedGains(p, 0.06);
  const Pose X_W_cp{Vec3::Zero(), kWireAlongX};
  Twist V;
  V.w_radps = Vec3(0, 0, 1);
  const Wrench w = PointLockedWrench(g, Vec3(0.06, 0, 0), X_W_cp, V, Vec3(0, 0, 0.06));
  ExpectVec(w.force_N, Vec3(0, -0.3, 0));
  ExpectVec(w.torque_Nm, Vec3(0, 0, -0.018));
}

TEST(PhysicsFixtures, Eq6AxisLockedLeavesSpinFreeAndResistsTheRest) {
  const FixtureParams p;
  const FixtureGains g = LockedGains(p);
  const Pose proxy;  // hinge at the origin, axis z
  // Spinning about the wire: ω = (0, 0, 2) → no torque.
  Twist spin;
  spin.w_radps = Vec3(0, 0, 2);
  ExpectVec(AxisLockedWrench(g, proxy, Pose{}, spin).torque_Nm, Vec3::Zero(), 0);
  // Turned 1 rad about the wire: the axis still coincides → no torque.
  ExpectVec(AxisLockedWrench(g, proxy, Pose{Vec3::Zero(), AxisAngle(1.0, Vec3::UnitZ())}, Twist{}).torque_Nm,
            Vec3::Zero());
  // Tilted 0.1 rad about x: A_cp = (0, −sin 0.1, cos 0.1),
  // A_cp × A_proxy = (−sin 0.1, 0, 0), T = 7.2·(−0.0998334) = (−0.7188, 0, 0):
  // about −x, back toward the axis.
  const Wrench tilted = AxisLockedWrench(g, proxy, Pose{Vec3::Zero(), AxisAngle(0.1, Vec3::UnitX())}, Twist{});
  ExpectVec(tilted.torque_Nm, Vec3(-7.2 * std::sin(0.1), 0, 0));
  // Turning about x at 1 rad/s is damped: −B_R·(1, 0, 0) = (−0.036, 0, 0).
  Twist tilt_rate;
  tilt_rate.w_radps = Vec3(1, 0, 2);  // with spin: only the x part is damped
  ExpectVec(AxisLockedWrench(g, proxy, Pose{}, tilt_rate).torque_Nm, Vec3(-0.036, 0, 0));
  // Translation: 1 mm lateral → −2 N; 1 mm axial → −2 N; 0.1 m/s lateral → −1 N.
  ExpectVec(AxisLockedWrench(g, proxy, Pose{Vec3(1e-3, 0, 0), Quat::Identity()}, Twist{}).force_N, Vec3(-2, 0, 0));
  ExpectVec(AxisLockedWrench(g, proxy, Pose{Vec3(0, 0, 1e-3), Quat::Identity()}, Twist{}).force_N, Vec3(0, 0, -2));
  Twist slide;
  slide.v_mps = Vec3(0.1, 0, 0);
  ExpectVec(AxisLockedWrench(g, proxy, Pose{}, slide).force_N, Vec3(-1, 0, 0));
  // Mid-ramp lateral gain (1500) lateral, K_T^max axial: (−1.5, 0, −2) N.
  FixtureGains mid = g;
  mid.k_lateral_Npm = 1500;
  ExpectVec(AxisLockedWrench(mid, proxy, Pose{Vec3(1e-3, 0, 1e-3), Quat::Identity()}, Twist{}).force_N,
            Vec3(-1.5, 0, -2));
}

TEST(PhysicsFixtures, Eq9QuaternionErrorSignAndShortestArc) {
  // Current 30° about x, target identity: q_t q_c⁻¹ = 30° about −x,
  // 2·vec = 2 sin 15°·(−1, 0, 0) = (−0.517638, 0, 0).
  const Quat q30 = AxisAngle(30 * kPi / 180, Vec3::UnitX());
  ExpectVec(QuaternionError_rad(Quat::Identity(), q30), Vec3(-2 * std::sin(15 * kPi / 180), 0, 0));
  // −q is the same rotation: the same error.
  Quat q30_neg = q30;
  q30_neg.coeffs() = -q30.coeffs();
  ExpectVec(QuaternionError_rad(Quat::Identity(), q30_neg), Vec3(-2 * std::sin(15 * kPi / 180), 0, 0));
  // Current 350° about x (= −10°): the short way back is +10° about x,
  // error 2 sin 5° = +0.174311, not the 350° the long way round.
  const Quat q350 = AxisAngle(350 * kPi / 180, Vec3::UnitX());
  ExpectVec(QuaternionError_rad(Quat::Identity(), q350), Vec3(2 * std::sin(5 * kPi / 180), 0, 0));
  // Torque: K_R times the error minus B_R ω: 7.2·(−0.517638) = −3.72699 N·m.
  const FixtureParams p;
  Twist V;
  V.w_radps = Vec3(0, 1, 0);
  const Wrench w = FullyLockedWrench(LockedGains(p), Pose{}, Pose{Vec3::Zero(), q30}, V);
  ExpectVec(w.torque_Nm, Vec3(-7.2 * 2 * std::sin(15 * kPi / 180), -0.036, 0));
}

TEST(PhysicsFixtures, Eq9FullyLockedPositionPD) {
  // Proxy at the origin, C at (1, 2, −3) mm, all gains 2000: F = (−2, −4, 6) N.
  const FixtureParams p;
  ExpectVec(FullyLockedWrench(LockedGains(p), Pose{}, Pose{Vec3(1e-3, 2e-3, -3e-3), Quat::Identity()}, Twist{}).force_N,
            Vec3(-2, -4, 6));
  // Proxy with the wire along x and lateral gain 1000: 1 mm along x is axial
  // (−2 N), 1 mm along y lateral (−1 N).
  FixtureGains g = LockedGains(p);
  g.k_lateral_Npm = 1000;
  const Pose proxy{Vec3::Zero(), kWireAlongX};
  ExpectVec(FullyLockedWrench(g, proxy, Pose{Vec3(1e-3, 0, 0), kWireAlongX}, Twist{}).force_N, Vec3(-2, 0, 0));
  ExpectVec(FullyLockedWrench(g, proxy, Pose{Vec3(0, 1e-3, 0), kWireAlongX}, Twist{}).force_N, Vec3(0, -1, 0));
}

TEST(PhysicsFixtures, Eq10ShiftWireSlidesFreelyAlongTheAxis) {
  const FixtureParams p;
  const FixtureGains g = LockedGains(p);
  const Pose wire;  // axis: the z line through the origin
  // 5 cm along the axis, moving along it at 0.1 m/s and spinning: nothing.
  Twist V;
  V.v_mps = Vec3(0, 0, 0.1);
  V.w_radps = Vec3(0, 0, 3);
  const Wrench slide = ShiftWireWrench(g, wire, Pose{Vec3(0, 0, 0.05), Quat::Identity()}, V);
  ExpectVec(slide.force_N, Vec3::Zero(), 0);
  ExpectVec(slide.torque_Nm, Vec3::Zero(), 0);
  // 1 mm off the axis (anywhere along it): −2 N back toward the axis.
  ExpectVec(ShiftWireWrench(g, wire, Pose{Vec3(1e-3, 0, 0.05), Quat::Identity()}, Twist{}).force_N, Vec3(-2, 0, 0));
  // Only the perpendicular velocity is damped: v = (0.1, 0, 0.1) → (−1, 0, 0).
  V = Twist{};
  V.v_mps = Vec3(0.1, 0, 0.1);
  ExpectVec(ShiftWireWrench(g, wire, Pose{}, V).force_N, Vec3(-1, 0, 0));
  // Tilting is resisted as in Eq 6.
  ExpectVec(ShiftWireWrench(g, wire, Pose{Vec3::Zero(), AxisAngle(0.1, Vec3::UnitX())}, Twist{}).torque_Nm,
            Vec3(-7.2 * std::sin(0.1), 0, 0));
  // A wire along world x: an offset along x is a slide (free), along y is not.
  const Pose wire_x{Vec3(0, 0, 0.01), kWireAlongX};
  ExpectVec(ShiftWireWrench(g, wire_x, Pose{Vec3(0.03, 0, 0.01), kWireAlongX}, Twist{}).force_N, Vec3::Zero());
  ExpectVec(ShiftWireWrench(g, wire_x, Pose{Vec3(0.03, 1e-3, 0.01), kWireAlongX}, Twist{}).force_N, Vec3(0, -2, 0));
}

TEST(PhysicsFixtures, Eq11AlignTargetAndPathReachTargetAtBoundedSpeed) {
  // Target: rear tip at (10, 20, 30) mm, wire along x, 2 mm offset toward the
  // cutting tip → (12, 20, 30) mm, same orientation.
  const Pose target = AlignTargetPose(Pose{Vec3(0.01, 0.02, 0.03), kWireAlongX}, 2e-3);
  ExpectVec(target.p_m, Vec3(0.012, 0.02, 0.03));
  EXPECT_NEAR(target.q.angularDistance(kWireAlongX), 0, 1e-12);

  // Path from the origin to (0.1, 0, 0) m turning 90° about z, limits
  // 0.02 m/s and 0.5 rad/s: ds/dt = min(0.02/0.1, 0.5/(π/2)) = min(0.2, 0.318)
  // = 0.2 /s, so the position limit binds and the trip takes 5 s = 5000 ticks.
  const Pose start;
  const Pose goal{Vec3(0.1, 0, 0), AxisAngle(kPi / 2, Vec3::UnitZ())};
  const AlignPath path = MakeAlignPath(start, goal);
  EXPECT_NEAR(path.length_m, 0.1, 1e-12);
  EXPECT_NEAR(path.angle_rad, kPi / 2, 1e-12);
  const double dt = 1e-3;
  double s = 0;
  Pose prev = AlignPathPose(path, 0);
  int ticks = 0;
  bool reached = false;
  double max_v = 0, max_w = 0, last_v = 0;
  while (!reached && ticks < 10000) {
    const AlignStepResult r = AlignPathStep(path, s, 0.02, 0.5, dt);
    last_v = (r.X_W_rp.p_m - prev.p_m).norm() / dt;
    max_v = std::max(max_v, last_v);
    max_w = std::max(max_w, r.X_W_rp.q.angularDistance(prev.q) / dt);
    prev = r.X_W_rp;
    s = r.s;
    reached = r.reached;
    ++ticks;
  }
  EXPECT_TRUE(reached);
  // 5 s at the cruise speed plus half the 0.25 s braking: 5125 ticks.
  EXPECT_GE(ticks, 5120);
  EXPECT_LE(ticks, 5130);
  // It arrives at rest: the last tick's speed is a few percent of the
  // cruise speed (v at d from the end: sqrt(2 a d), a = 0.08 m/s^2).
  EXPECT_LT(last_v, 0.1 * 0.02);
  EXPECT_LE(max_v, 0.02 * (1 + 1e-6));
  EXPECT_NEAR(max_v, 0.02, 1e-6);  // it does go at the limit
  EXPECT_LE(max_w, 0.5);
  EXPECT_NEAR(max_w, 0.2 * kPi / 2, 1e-6);  // 0.314 rad/s, under its limit
  ExpectVec(prev.p_m, goal.p_m, 1e-12);
  EXPECT_NEAR(prev.q.angularDistance(goal.q), 0, 1e-9);

  // Rotation-bound path: 2 rad about x over 1 cm: ds/dt = min(2, 0.25) =
  // 0.25 /s, the proxy turns at exactly 0.5 rad/s.
  const AlignPath turn = MakeAlignPath(start, Pose{Vec3(0, 0, 0.01), AxisAngle(2.0, Vec3::UnitX())});
  const AlignStepResult t1 = AlignPathStep(turn, 0, 0.02, 0.5, dt);
  EXPECT_NEAR(t1.s, 0.25e-3, 1e-15);  // cruising: far from the braking zone
  EXPECT_NEAR(t1.X_W_rp.q.angularDistance(start.q) / dt, 0.5, 1e-6);
  // Nothing to travel: reached at once.
  EXPECT_TRUE(AlignPathStep(MakeAlignPath(goal, goal), 0, 0.02, 0.5, dt).reached);
  // A bad dt does not jump to the end.
  EXPECT_FALSE(AlignPathStep(path, 0.5, 0.02, 0.5, std::numeric_limits<double>::quiet_NaN()).reached);
}

TEST(PhysicsFixtures, Eq11AlignWrenchPullsTowardMovingProxy) {
  // Proxy 2 mm ahead along x, C still at the start: F = 2000·(0.002, 0, 0) = (4, 0, 0) N.
  const FixtureParams p;
  const Wrench w = AlignWireWrench(LockedGains(p), Pose{Vec3(2e-3, 0, 0), Quat::Identity()}, Pose{}, Twist{});
  ExpectVec(w.force_N, Vec3(4, 0, 0));
  ExpectVec(w.torque_Nm, Vec3::Zero());
  // #7's tolerance check.
  EXPECT_TRUE(PoseWithin(Pose{}, Pose{Vec3(0.4e-3, 0, 0), AxisAngle(0.01, Vec3::UnitZ())}, 0.5e-3, 0.02));
  EXPECT_FALSE(PoseWithin(Pose{}, Pose{Vec3(0.6e-3, 0, 0), Quat::Identity()}, 0.5e-3, 0.02));
  EXPECT_FALSE(PoseWithin(Pose{}, Pose{Vec3::Zero(), AxisAngle(0.03, Vec3::UnitZ())}, 0.5e-3, 0.02));
}

TEST(PhysicsFixtures, Eq7RampCutoffAndClosedForm) {
  const FixtureParams p;
  // α = exp(−1 ms / 0.9995 s) = 0.999; f_c = −ln(0.999)·1000/(2π) = 0.159235 Hz.
  const double alpha = RampAlpha(p.gain_ramp_time_constant_s, 1e-3);
  EXPECT_NEAR(alpha, 0.999, 1e-12);
  EXPECT_NEAR(RampCutoff_Hz(alpha, 1e-3), 0.159235, 1e-6);
  // The same τ at 2 kHz: two half steps equal one 1 ms step.
  const double alpha_half = RampAlpha(p.gain_ramp_time_constant_s, 0.5e-3);
  EXPECT_NEAR(alpha_half * alpha_half, alpha, 1e-15);
  EXPECT_NEAR(RampCutoff_Hz(alpha_half, 0.5e-3), 0.159235, 1e-6);
  EXPECT_EQ(RampAlpha(0.0, 1e-3), 0.0);

  // From K0 = 1000 to 2000: after n ticks K = 2000 + (1000 − 2000)·0.999ⁿ;
  // n = 1000: 0.999¹⁰⁰⁰ = 0.367695, K = 1632.305 N/m (63 % of the way in 1 s).
  GainRamp ramp{PointLockedGains(p, 0.06), LockedGains(p)};
  const FixtureGains k0 = ramp.current;
  for (int n = 0; n < 1000; ++n) ramp = StepGainRamp(ramp, alpha);
  EXPECT_NEAR(ramp.current.k_lateral_Npm, 1632.3045752, 1e-6);
  const double an = std::pow(alpha, 1000);
  EXPECT_NEAR(ramp.current.b_lateral_Nspm, 10 + (k0.b_lateral_Nspm - 10) * an, 1e-9);
  EXPECT_NEAR(ramp.current.k_rot_Nmprad, 7.2 + (k0.k_rot_Nmprad - 7.2) * an, 1e-9);
  EXPECT_NEAR(ramp.current.k_axial_Npm, 2000, 1e-9);  // already there: stays
  // α = 0 switches in one step.
  ramp = StepGainRamp(GainRamp{k0, LockedGains(p)}, 0.0);
  EXPECT_EQ(ramp.current.k_lateral_Npm, 2000);
}

TEST(PhysicsFixtures, Eq7RampRemovesTheForceJerk) {
  // Entering Axis locked with C 1 mm off the hinge laterally. Without the
  // ramp (α = 0) the lateral stiffness jumps 1000 → 2000 N/m: a 1 N step in
  // one tick. With α = 0.999 the first step is (1 − α)·1000·1e-3 = 1 mN and
  // every later one is smaller: far under the 0.05 N/tick DESIGN bound.
  const FixtureParams p;
  const Pose hinge;
  const Pose cp{Vec3(1e-3, 0, 0), Quat::Identity()};
  const auto lateral_force = [&](const FixtureGains& g) { return AxisLockedWrench(g, hinge, cp, Twist{}).force_N.x(); };
  const FixtureGains start = PointLockedGains(p, 0.06);
  EXPECT_NEAR(lateral_force(StepGainRamp({start, LockedGains(p)}, 0.0).current) - lateral_force(start), -1.0, 1e-9);
  GainRamp ramp{start, LockedGains(p)};
  double prev = lateral_force(ramp.current), max_step = 0;
  for (int n = 0; n < 3000; ++n) {
    ramp = StepGainRamp(ramp, RampAlpha(p.gain_ramp_time_constant_s, 1e-3));
    const double f = lateral_force(ramp.current);
    max_step = std::max(max_step, std::abs(f - prev));
    prev = f;
  }
  EXPECT_NEAR(max_step, 1e-3, 1e-9);
  EXPECT_LT(max_step, 0.05);
}

// Eqs 6, 9, 10: independent rows. Twisting the handle to 4x the peak torque
// leaves the 6 N lock force whole (one common factor would cut it to 1.5 N).
TEST(PhysicsFixtures, SaturateRowsClipsForceAndTorqueIndependently) {
  DeviceLimits lim;  // 10 N, 0.5 N·m
  Wrench w = SaturateRows({Vec3(0, 0, -6), Vec3(2, 0, 0)}, lim);
  EXPECT_NEAR(w.force_N.z(), -6.0, 1e-12);
  EXPECT_NEAR(w.torque_Nm.norm(), 0.5, 1e-12);
  EXPECT_NEAR(w.torque_Nm.x(), 0.5, 1e-12);  // direction kept
  w = SaturateRows({Vec3(30, 40, 0), Vec3(0, 0, 0.1)}, lim);
  EXPECT_NEAR(w.force_N.norm(), 10.0, 1e-12);
  EXPECT_NEAR(w.torque_Nm.z(), 0.1, 1e-12);  // under its peak: untouched
  EXPECT_TRUE(SaturateRows({Vec3(std::nan(""), 0, 0), Vec3::Zero()}, lim).force_N.isZero());
  // Which states clip per row: the independent-row fixtures.
  const Wrench twisted{Vec3(0, 0, -6), Vec3(2, 0, 0)};
  for (DrillState s : {DrillState::kAxisLocked, DrillState::kFullyLocked, DrillState::kShiftWire, DrillState::kAlignWire})
    EXPECT_NEAR(SaturateFor(s, twisted, lim).force_N.norm(), 6.0, 1e-12) << static_cast<int>(s);
  // Eq 2's single tip force (and Free's contact) keep one factor: the screw axis stays.
  for (DrillState s : {DrillState::kFree, DrillState::kPointLocked})
    EXPECT_NEAR(SaturateFor(s, twisted, lim).force_N.norm(), 6.0 * 0.25, 1e-12) << static_cast<int>(s);
}

// Eq 5's bound for a ramp in progress, by hand: L = 70 mm, K_R^max = 7.2
// N·m/rad → K_lat ≤ 7.2 / 0.0049 = 1469.39 N/m; the locked 2000 N/m is cut,
// a gain already inside is kept, and L = 0 (no wire) changes nothing.
TEST(PhysicsFixtures, ClampToTipBoundKeepsTheRampInsideEq5) {
  FixtureParams p;
  p.k_trans_max_Npm = 2000.0;
  p.k_rot_max_Nmprad = 7.2;
  const FixtureGains locked = LockedGains(p);
  const FixtureGains g = ClampToTipBound(locked, p, 0.07);
  EXPECT_NEAR(g.k_lateral_Npm, 7.2 / 0.0049, 1e-9);
  EXPECT_NEAR(g.b_lateral_Nspm * 0.0049, std::min(locked.b_lateral_Nspm * 0.0049, p.b_rot_max_Nmsprad), 1e-12);
  EXPECT_EQ(g.k_axial_Npm, locked.k_axial_Npm);  // the axial spring has no lever about the control point
  FixtureGains soft = locked;
  soft.k_lateral_Npm = 1000.0;
  EXPECT_EQ(ClampToTipBound(soft, p, 0.07).k_lateral_Npm, 1000.0);
  EXPECT_EQ(ClampToTipBound(locked, p, 0.0).k_lateral_Npm, 2000.0);
  // The Point-locked target is inside the bound by construction (Eq 5).
  EXPECT_LE(PointLockedGains(p, 0.07).k_lateral_Npm * 0.0049, 7.2 + 1e-12);
}

TEST(PhysicsFixtures, SaturateKeepsDirectionAndHandlesNonFinite) {
  const DeviceLimits lim;  // 10 N, 0.5 N·m
  // |F| = |(30, 40, 0)| = 50 N → factor 0.2 → (6, 8, 0), |F| = 10 N; the
  // torque is scaled by the same factor: (0, 0, 0.1) → (0, 0, 0.02).
  Wrench w = Saturate({Vec3(30, 40, 0), Vec3(0, 0, 0.1)}, lim);
  ExpectVec(w.force_N, Vec3(6, 8, 0));
  ExpectVec(w.torque_Nm, Vec3(0, 0, 0.02));
  // Torque-bound: |T| = 1 N·m → factor 0.5 on both.
  w = Saturate({Vec3(2, 0, 0), Vec3(0, 1, 0)}, lim);
  ExpectVec(w.force_N, Vec3(1, 0, 0));
  ExpectVec(w.torque_Nm, Vec3(0, 0.5, 0));
  // Within limits: unchanged.
  w = Saturate({Vec3(1, 2, 3), Vec3(0.1, 0, 0)}, lim);
  ExpectVec(w.force_N, Vec3(1, 2, 3), 0);
  // NaN or inf anywhere: zero.
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  for (const Wrench& bad : {Wrench{Vec3(nan, 0, 0), Vec3::Zero()}, Wrench{Vec3::Zero(), Vec3(0, inf, 0)}}) {
    w = Saturate(bad, lim);
    ExpectVec(w.force_N, Vec3::Zero(), 0);
    ExpectVec(w.torque_Nm, Vec3::Zero(), 0);
  }
}

TEST(PhysicsFixtures, DispatchMatchesEachEquation) {
  const FixtureParams p;
  FixtureInput in;
  in.gains = LockedGains(p);
  in.X_W_cp = Pose{Vec3(1e-3, -2e-3, 0.5e-3), AxisAngle(0.05, Vec3(1, 1, 0))};
  in.V_W_cp.v_mps = Vec3(0.01, 0, -0.02);
  in.V_W_cp.w_radps = Vec3(0.1, 0.2, 0.3);
  in.X_W_proxy = Pose{Vec3(0, 0, 1e-3), AxisAngle(0.02, Vec3::UnitY())};
  in.p_CT_C_m = Vec3(0, 0, 0.08);
  const auto same = [](const Wrench& a, const Wrench& b) {
    ExpectVec(a.force_N, b.force_N, 0);
    ExpectVec(a.torque_Nm, b.torque_Nm, 0);
  };
  same(FixtureWrench(DrillState::kPointLocked, in),
       PointLockedWrench(in.gains, in.X_W_proxy.p_m, in.X_W_cp, in.V_W_cp, in.p_CT_C_m));
  same(FixtureWrench(DrillState::kAxisLocked, in), AxisLockedWrench(in.gains, in.X_W_proxy, in.X_W_cp, in.V_W_cp));
  same(FixtureWrench(DrillState::kFullyLocked, in), FullyLockedWrench(in.gains, in.X_W_proxy, in.X_W_cp, in.V_W_cp));
  same(FixtureWrench(DrillState::kShiftWire, in), ShiftWireWrench(in.gains, in.X_W_proxy, in.X_W_cp, in.V_W_cp));
  same(FixtureWrench(DrillState::kAlignWire, in), AlignWireWrench(in.gains, in.X_W_proxy, in.X_W_cp, in.V_W_cp));
}

TEST(PhysicsFixtures, ParamsValidation) {
  EXPECT_NO_THROW(FixtureParams{}.ValidateOrThrow());
  FixtureParams p;
  p.b_rot_max_Nmsprad = -1;
  try {
    p.ValidateOrThrow();
    FAIL() << "expected a throw";
  } catch (const std::invalid_argument& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("FixtureParams.b_rot_max_Nmsprad"), std::string::npos) << m;
    EXPECT_NE(m.find("-1"), std::string::npos) << m;
  }
  p = FixtureParams{};
  p.device.continuous_force_N = 20;
  try {
    p.ValidateOrThrow();
    FAIL() << "expected a throw";
  } catch (const std::invalid_argument& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("device"), std::string::npos) << m;
    EXPECT_NE(m.find("continuous_force_N"), std::string::npos) << m;
    EXPECT_NE(m.find("20"), std::string::npos) << m;
  }
  p = FixtureParams{};
  p.gain_ramp_time_constant_s = 0;  // allowed: no ramp
  EXPECT_NO_THROW(p.ValidateOrThrow());
  p.k_trans_max_Npm = std::numeric_limits<double>::infinity();
  EXPECT_THROW(p.ValidateOrThrow(), std::invalid_argument);
}

}  // namespace
}  // namespace kwsim::physics
