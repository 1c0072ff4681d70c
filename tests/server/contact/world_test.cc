// The Free-state contact world: zero wrench in free space (Eq 1), push-back
// of the shaft and driller on meshes with the coupling stiffness, torque
// about the control point, no tunnelling, moving meshes, passivity, leaving
// contact without sticking, tool changes and input validation.
//
// Geometry used throughout: a 60 mm wire of 0.8 mm diameter (radius r =
// 0.4 mm), tip exclusion 1 mm, so the collision shape ends Lc = 59 mm from
// the control point (the chuck). Planes are z = 0 with normal +z unless
// stated. Device poses are driven at 1 kHz.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include "server/contact/contact_world.h"
#include "tests/server/contact/contact_test_util.h"

namespace kwsim::contact {
namespace {

using testing::Drive;
using testing::Hold;
using testing::MakePlane;
using testing::WireAlong;
using testing::WireDown;
using testing::WireTiltedDown;

constexpr double kPi = std::numbers::pi;
constexpr double kL = 0.06;      // wire length, m
constexpr double kD = 0.8e-3;    // wire diameter, m
constexpr double kR = 0.5 * kD;  // wire radius, m
constexpr double kDt = 1e-3;

ContactModel Frictionless() {
  ContactModel m;
  m.friction = 0.0;
  return m;
}

double Lc(const ContactModel& m) { return kL - m.tip_exclusion_m; }

// Lowest z of the wire's collision capsule (its far end is the lowest
// point for the downward-tilted wires used here).
double CapsuleEndBottomZ(const Pose& X_WB, const ContactModel& m) {
  const Vec3 c = X_WB.p_m + (Lc(m) - kR) * (X_WB.q * Vec3::UnitZ());
  return c.z() - kR;
}

// Lowest z of the capsule's surface over the part of the wire whose points
// lie at x >= x_min (a wire lying roughly along +x).
double WireBottomZBeyond(const Pose& X_WB, const ContactModel& m, double x_min) {
  double z = std::numeric_limits<double>::infinity();
  for (int i = 0; i <= 200; ++i) {
    const Vec3 p = X_WB.p_m + (Lc(m) - kR) * i / 200.0 * (X_WB.q * Vec3::UnitZ());
    if (p.x() >= x_min) z = std::min(z, p.z() - kR);
  }
  return z;
}

bool IsZero(const Wrench& w) { return w.force_N == Vec3::Zero() && w.torque_Nm == Vec3::Zero(); }

// ---- Eq 1: free space ---------------------------------------------------

TEST(ContactWorld, FreeSpaceWrenchIsExactlyZeroAtAnyMotion) {
  const ContactModel m;
  ContactWorld w(m, kL, kD);
  w.AddMesh(MakePlane(-0.1, 0.1, -0.1, 0.1), Pose{Vec3(0, 0, -0.2), Quat::Identity()});
  // A smooth wander: per axis A·ω ≤ 0.28 m/s (|v| ≤ 0.5 m/s), rotation up
  // to 4 rad/s, plus one 0.2 m jump; all well away from the plane.
  Pose prev;
  int nonzero = 0;
  for (int k = 0; k <= 600; ++k) {
    const double t = k * kDt;
    Pose X{Vec3(0.02 * std::sin(14.0 * t), 0.015 * std::sin(17.0 * t + 1.0), 0.01 * std::sin(20.0 * t + 2.0)),
           QuatFromRotationVector(Vec3(0.3 * std::sin(8.0 * t), 0.2 * std::sin(11.0 * t + 0.5), 0.4 * std::sin(9.0 * t)))};
    if (k > 300) X.p_m += Vec3(0.2, 0.0, 0.0);  // a jump: still nothing felt
    const Twist V = k == 0 ? Twist{} : GeodesicTwist(prev, X, kDt);
    const ContactOutput o = w.Step(X, V, kDt);
    if (!IsZero(o.coupling_wrench)) ++nonzero;
    EXPECT_EQ(o.X_W_body.p_m, X.p_m) << "tick " << k;
    EXPECT_FALSE(o.in_contact);
    prev = X;
  }
  EXPECT_EQ(nonzero, 0);
}

TEST(ContactWorld, GrazingTheSurfaceWithoutTouchingIsExactlyZero) {
  // A horizontal wire (along +x) 50 µm above the plane (inside Bullet's
  // contact distance, so Bullet runs and reports speculative points), moving
  // across it along y at 0.5 m/s and yawing at up to 5 rad/s: nothing
  // pushes, nothing felt. The plane starts 5 mm beyond the chuck, clear of
  // the driller (radius 10 mm, behind the chuck).
  const ContactModel m;
  ContactWorld w(m, kL, kD);
  w.AddMesh(MakePlane(0.005, 0.3, -0.1, 0.2, 20), Pose{});
  const double z = kR + 50e-6;
  Pose prev{Vec3(0, 0, z), WireAlong(Vec3::UnitX())};
  w.Reset(prev);
  int bullet_ticks = 0;
  for (int k = 1; k <= 200; ++k) {
    const double t = k * kDt;
    const Pose X{Vec3(0.0, 0.5 * t, z),
                 QuatFromRotationVector(Vec3(0, 0, 0.2 * std::sin(25.0 * t))) * WireAlong(Vec3::UnitX())};
    const ContactOutput o = w.Step(X, GeodesicTwist(prev, X, kDt), kDt);
    EXPECT_TRUE(IsZero(o.coupling_wrench)) << "tick " << k << " F = " << o.coupling_wrench.force_N.transpose();
    EXPECT_EQ(o.X_W_body.p_m, X.p_m);
    if (o.substeps > 0) ++bullet_ticks;
    prev = X;
  }
  EXPECT_EQ(bullet_ticks, 200);  // the shortcut did not hide the test
}

// ---- Pressing the shaft: F ≈ stiffness × depth, T = r × F ---------------

TEST(ContactWorld, WireEndPressedStraightDownGivesStiffnessTimesDepth) {
  // Wire pointing down, control point on the plane's normal through the
  // contact: only the translational spring acts, F = (0, 0, K δ), T = 0.
  const ContactModel m = Frictionless();
  ContactWorld w(m, kL, kD);
  w.AddMesh(MakePlane(-0.1, 0.1, -0.1, 0.1), Pose{});
  Pose X0{Vec3(0, 0, Lc(m) + 0.005), WireDown()};
  w.Reset(X0);
  for (double delta : {0.5e-3, 1e-3, 2e-3}) {
    SCOPED_TRACE(delta);
    const Pose X1{Vec3(0, 0, Lc(m) - delta), WireDown()};
    Drive(w, X0, X1, 50);
    const ContactOutput o = Hold(w, X1, 100);
    // K δ = 2000 N/m × δ: 1, 2, 4 N.
    EXPECT_NEAR(o.coupling_wrench.force_N.z(), m.k_trans_Npm * delta, 0.01 * m.k_trans_Npm * delta);
    EXPECT_NEAR(o.coupling_wrench.force_N.head<2>().norm(), 0.0, 1e-3);
    EXPECT_NEAR(o.coupling_wrench.torque_Nm.norm(), 0.0, 1e-4);
    EXPECT_TRUE(o.in_contact);
    EXPECT_LT(o.max_penetration_m, 0.05e-3);
    EXPECT_NEAR(o.p_W_contact_m.norm(), 0.0, 0.05e-3);
    EXPECT_GT(o.n_W_contact.z(), 0.999);
    // The body stays on the surface while the device sinks below it.
    EXPECT_NEAR(o.X_W_body.p_m.z(), Lc(m), 0.05e-3);
    X0 = X1;
  }
}

TEST(ContactWorld, TiltedShaftTorqueIsLeverArmCrossForce) {
  // Wire along +x tilted 30° down; its collision end (capsule centre at
  // Lc − r along the axis) touches the plane at horizontal distance
  // ρ = (Lc − r) cos 30° = 58.6 mm · 0.8660 = 50.75 mm from the control point.
  // Pushing the device δ into the surface, the body both sinks and rotates:
  // springs in series, 1/k = 1/K_T + ρ²/K_R = 5e-4 + 2.5755e-3/7.2 → k =
  // 1165.9 N/m, F = (0, 0, k δ); torque on the device about the control point
  // T = r × F = (0, −ρ F, 0) (x × z = −y).
  const ContactModel m = Frictionless();
  ContactWorld w(m, kL, kD);
  w.AddMesh(MakePlane(-0.1, 0.2, -0.1, 0.1), Pose{});
  const double beta = kPi / 6;
  const double rho = (Lc(m) - kR) * std::cos(beta);
  const double k_eff = 1.0 / (1.0 / m.k_trans_Npm + rho * rho / m.k_rot_Nmprad);
  EXPECT_NEAR(k_eff, 1165.9, 0.1);
  const double h_touch = (Lc(m) - kR) * std::sin(beta) + kR;  // device height at first touch
  Pose X0{Vec3(0, 0, h_touch + 0.005), WireTiltedDown(beta)};
  w.Reset(X0);
  for (double delta : {0.5e-3, 1e-3, 2e-3}) {
    SCOPED_TRACE(delta);
    const Pose X1{Vec3(0, 0, h_touch - delta), WireTiltedDown(beta)};
    Drive(w, X0, X1, 50);
    const ContactOutput o = Hold(w, X1, 150);
    const Vec3 F = o.coupling_wrench.force_N;
    const Vec3 T = o.coupling_wrench.torque_Nm;
    EXPECT_NEAR(F.z(), k_eff * delta, 0.02 * k_eff * delta);
    EXPECT_NEAR(F.head<2>().norm(), 0.0, 2e-3);
    EXPECT_NEAR(T.y(), -rho * F.z(), 0.02 * rho * F.z());
    EXPECT_NEAR(T.x(), 0.0, 1e-4);
    EXPECT_NEAR(T.z(), 0.0, 1e-4);
    // And r × F with r from the control point to the reported contact point.
    const Vec3 r = o.p_W_contact_m - X1.p_m;
    EXPECT_NEAR(r.x(), rho, 1e-3);
    EXPECT_LT((T - r.cross(F)).norm(), 0.01 * T.norm());
    X0 = X1;
  }
}

TEST(ContactWorld, TipExclusionLetsTheTipReachTheSurface) {
  // Wire pointing down. Only the last tip_exclusion_m (1 mm) of the wire is
  // outside the collision shape: the tip may enter the plane by up to 1 mm
  // with nothing felt (that contact belongs to the voxels and FSM #1), and
  // the shaft pushes back only beyond that.
  for (double exclusion : {1e-3, 3e-3}) {
    SCOPED_TRACE(exclusion);
    ContactModel m = Frictionless();
    m.tip_exclusion_m = exclusion;
    ContactWorld w(m, kL, kD);
    w.AddMesh(MakePlane(-0.1, 0.1, -0.1, 0.1), Pose{});
    const Pose above{Vec3(0, 0, kL + 0.005), WireDown()};
    w.Reset(above);
    const Pose tip_on_plane{Vec3(0, 0, kL), WireDown()};
    ContactOutput o = Drive(w, above, tip_on_plane, 20);
    EXPECT_TRUE(IsZero(o.coupling_wrench));
    // Tip 90 % of the exclusion deep.
    const Pose tip_in{Vec3(0, 0, kL - 0.9 * exclusion), WireDown()};
    o = Drive(w, tip_on_plane, tip_in, 20);
    o = Hold(w, tip_in, 20);
    EXPECT_TRUE(IsZero(o.coupling_wrench)) << o.coupling_wrench.force_N.transpose();
    EXPECT_FALSE(o.in_contact);
    EXPECT_EQ(o.X_W_body.p_m, tip_in.p_m);
    // 0.5 mm beyond the exclusion: the shaft is pressed, F = K · 0.5 mm = 1 N.
    const Pose shaft_in{Vec3(0, 0, kL - exclusion - 0.5e-3), WireDown()};
    Drive(w, tip_in, shaft_in, 20);
    o = Hold(w, shaft_in, 100);
    EXPECT_NEAR(o.coupling_wrench.force_N.z(), 1.0, 0.01);
  }
}

// ---- No tunnelling --------------------------------------------------------

TEST(ContactWorld, SlidingAlongTheSurfaceDoesNotTunnel) {
  // The tilted wire pressed 1 mm into a plane of 5 mm cells (3200
  // triangles), then slid at 0.5 m/s along +x, diagonally and along −y, then
  // yawed at 5 rad/s: the capsule never sinks more than 50 µm below the
  // surface and the normal force stays near k δ = 1.166 N (with friction
  // 0.2: the Coulomb drag is μ F_z against the sliding).
  const ContactModel m;  // friction 0.2
  ContactWorld w(m, kL, kD);
  w.AddMesh(MakePlane(-0.1, 0.3, -0.2, 0.2, 40), Pose{});
  const double beta = kPi / 6, delta = 1e-3;
  const double h_touch = (Lc(m) - kR) * std::sin(beta) + kR;
  const Pose above{Vec3(0, 0, h_touch + 0.003), WireTiltedDown(beta)};
  const Pose pressed{Vec3(0, 0, h_touch - delta), WireTiltedDown(beta)};
  w.Reset(above);
  Drive(w, above, pressed, 50);
  const ContactOutput rest = Hold(w, pressed, 100);
  // Friction holds the contact point, so the body cannot both sink and roll
  // as freely as without: the normal force lies between the frictionless
  // series value k δ = 1.166 N and the bare K δ = 2 N.
  const double f_static = rest.coupling_wrench.force_N.z();
  EXPECT_GT(f_static, 1.16);
  EXPECT_LT(f_static, 2.0);

  std::vector<ContactOutput> outs;
  std::vector<Pose> poses;
  const Pose a{Vec3(0.06, 0.0, pressed.p_m.z()), pressed.q};
  const Pose b{Vec3(0.12, 0.06, pressed.p_m.z()), pressed.q};
  const Pose c{Vec3(0.12, -0.04, pressed.p_m.z()), pressed.q};
  Drive(w, pressed, a, 120, kDt, &outs, &poses);                // +x, 0.5 m/s
  Drive(w, a, b, 170, kDt, &outs, &poses);                      // diagonal, 0.5 m/s
  Drive(w, b, c, 200, kDt, &outs, &poses);                      // −y, 0.5 m/s
  const Pose d{c.p_m, QuatFromRotationVector(Vec3(0, 0, 1.0)) * c.q};
  Drive(w, c, d, 200, kDt, &outs, &poses);                      // yaw 5 rad/s: end moves 0.25 m/s
  double lowest = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < outs.size(); ++i) {
    lowest = std::min(lowest, CapsuleEndBottomZ(outs[i].X_W_body, m));
    ASSERT_TRUE(outs[i].in_contact) << "lost contact at tick " << i;
    const bool transient = i < 10 || (i >= 120 && i < 130) || (i >= 290 && i < 300) || (i >= 490 && i < 500);
    if (!transient) {
      EXPECT_NEAR(outs[i].coupling_wrench.force_N.z(), f_static, 0.15 * f_static) << "tick " << i;
    }
  }
  EXPECT_GT(lowest, -50e-6);
  // Steady sliding along +x: Coulomb drag −μ F_z on the device.
  EXPECT_NEAR(outs[100].coupling_wrench.force_N.x(), -m.friction * outs[100].coupling_wrench.force_N.z(), 0.03);
}

TEST(ContactWorld, FastPlungeDoesNotPassThrough) {
  const ContactModel m = Frictionless();
  for (double speed : {0.5, 1.0}) {
    SCOPED_TRACE(speed);
    // (a) End-on: the wire pointing down drives into the plane at `speed`
    // until the device is 3 mm deep; the body stops on the surface,
    // F = K · 3 mm = 6 N.
    {
      ContactWorld w(m, kL, kD);
      w.AddMesh(MakePlane(-0.1, 0.1, -0.1, 0.1), Pose{});
      const Pose from{Vec3(0, 0, Lc(m) + 0.01), WireDown()};
      const Pose to{Vec3(0, 0, Lc(m) - 0.003), WireDown()};
      w.Reset(from);
      std::vector<ContactOutput> outs;
      Drive(w, from, to, int(std::lround(0.013 / speed / kDt)), kDt, &outs);
      for (const auto& o : outs) EXPECT_GT(o.X_W_body.p_m.z() - Lc(m), -50e-6);
      const ContactOutput o = Hold(w, to, 100);
      EXPECT_NEAR(o.coupling_wrench.force_N.z(), 6.0, 0.06);
    }
    // (b) Broadside: the horizontal wire (0.8 mm thick, moving 0.5–1 mm per
    // tick) falls onto a plane that starts 5 mm beyond the chuck, until the
    // device is 3 mm below the surface. The wire pivots on the plane's edge
    // at a = 5 mm from the control point: 1/k = 1/K + a²/K_R = 5e-4 +
    // 3.47e-6 → k = 1986 N/m, F = 5.96 N.
    {
      ContactWorld w(m, kL, kD);
      w.AddMesh(MakePlane(0.005, 0.2, -0.1, 0.1), Pose{});
      const Pose from{Vec3(0, 0, kR + 0.01), WireAlong(Vec3::UnitX())};
      const Pose to{Vec3(0, 0, kR - 0.003), WireAlong(Vec3::UnitX())};
      w.Reset(from);
      std::vector<ContactOutput> outs;
      Drive(w, from, to, int(std::lround(0.013 / speed / kDt)), kDt, &outs);
      for (const auto& o : outs) ASSERT_GT(WireBottomZBeyond(o.X_W_body, m, 0.005), -50e-6);
      const ContactOutput o = Hold(w, to, 150);
      EXPECT_GT(WireBottomZBeyond(o.X_W_body, m, 0.005), -50e-6);
      const double k = 1.0 / (1.0 / m.k_trans_Npm + 0.005 * 0.005 / m.k_rot_Nmprad);
      EXPECT_NEAR(o.coupling_wrench.force_N.z(), k * 0.003, 0.02 * k * 0.003);
    }
  }
}

TEST(ContactWorld, ShaftAcrossASharpRidgeRestsOnItsEdge) {
  // A roof: two faces falling at 45° to either side of a ridge along y at
  // z = 0 (x from −20 to 20 mm). The horizontal wire (along +x) lies across
  // the ridge, 20 mm from the control point, and is pressed 1 mm down. Face
  // contacts alone would let the capsule sink over the ridge by
  // r (1 − 1/√2) = 0.12 mm; the ridge's edge contact holds the core at r
  // above it (within 50 µm).
  const ContactModel m = Frictionless();
  ContactWorld w(m, kL, kD);
  ContactMesh roof;
  roof.vertices_m = {Vec3(0.02, -0.05, 0.0), Vec3(0.02, 0.05, 0.0), Vec3(0.0, -0.05, -0.02), Vec3(0.0, 0.05, -0.02),
                     Vec3(0.04, -0.05, -0.02), Vec3(0.04, 0.05, -0.02)};
  // Counter-clockwise seen from above: near face (x < 20 mm) and far face.
  roof.indices = {2, 0, 1, 2, 1, 3, 0, 4, 5, 0, 5, 1};
  const int id = w.AddMesh(roof, Pose{});
  EXPECT_GT(w.mesh_info(id).sharp_edges, 0u);
  const Pose from{Vec3(0, 0, kR + 0.003), WireAlong(Vec3::UnitX())};
  const Pose to{Vec3(0, 0, kR - 1e-3), WireAlong(Vec3::UnitX())};
  w.Reset(from);
  Drive(w, from, to, 40);
  const ContactOutput o = Hold(w, to, 200);
  // Height of the core above the ridge (x = 20 mm along the wire).
  const Vec3 core_at_ridge = o.X_W_body.p_m + 0.02 * (o.X_W_body.q * Vec3::UnitZ());
  EXPECT_GT(core_at_ridge.z(), kR - 50e-6);
  EXPECT_GT(o.coupling_wrench.force_N.z(), 0.5);
  EXPECT_NEAR(o.p_W_contact_m.x(), 0.02, 0.5e-3);
}

TEST(ContactWorld, SlidingAlongACurvedBoneStaysOutside) {
  // A bone shaft: a closed-looking tube of radius 4 mm along x (0.2 mm
  // facets round, 1.3 mm rings), axis at y = 0.03, z = 0. The wire, pointing
  // along +y and tilted down 20°, presses its collision end 0.5 mm into the
  // tube's top and slides along the shaft at 0.5 m/s: the capsule never sinks
  // into the tube by more than 50 µm and the normal force stays steady.
  const ContactModel m = Frictionless();
  ContactWorld w(m, kL, kD);
  w.AddMesh(testing::MakeTube(0.004, -0.05, 0.15, 128, 150), Pose{Vec3(0, 0.03, 0), Quat::Identity()}, "bone");
  const double beta = 20.0 * kPi / 180.0;
  const Vec3 dir(0.0, std::cos(beta), -std::sin(beta));
  const double end_m = Lc(m) - kR;  // core end along the axis
  // Device so that the core end sits at height 4 mm + r − 0.5 mm above the axis.
  auto device = [&](double x, double press) {
    const Vec3 end(x, 0.03, 0.004 + kR - press);
    return Pose{end - end_m * dir, Quat::FromTwoVectors(Vec3::UnitZ(), dir)};
  };
  w.Reset(device(0.0, -2e-3));
  Drive(w, device(0.0, -2e-3), device(0.0, 0.5e-3), 40);
  const double f0 = Hold(w, device(0.0, 0.5e-3), 100).coupling_wrench.force_N.norm();
  EXPECT_GT(f0, 0.3);
  std::vector<ContactOutput> outs;
  Drive(w, device(0.0, 0.5e-3), device(0.1, 0.5e-3), 200, kDt, &outs);  // 0.5 m/s along the shaft
  double deepest = 0.0;
  for (size_t i = 0; i < outs.size(); ++i) {
    const Vec3 end = outs[i].X_W_body.p_m + end_m * (outs[i].X_W_body.q * Vec3::UnitZ());
    const double r_axis = std::hypot(end.y() - 0.03, end.z());
    deepest = std::max(deepest, 0.004 + kR - r_axis);
    if (i >= 10) {
      EXPECT_NEAR(outs[i].coupling_wrench.force_N.norm(), f0, 0.15 * f0) << "tick " << i;
    }
  }
  EXPECT_LT(deepest, 50e-6 + 0.004 * (1 - std::cos(kPi / 128)));  // + the facets' sag
}

// ---- Moving meshes -----------------------------------------------------------

TEST(ContactWorld, MovingTheMeshMovesTheContact) {
  const ContactModel m = Frictionless();
  ContactWorld w(m, kL, kD);
  const int plane = w.AddMesh(MakePlane(-0.05, 0.05, -0.05, 0.05), Pose{}, "hand");
  // The collision end hovers 0.5 mm above the plane: nothing felt.
  const Pose X{Vec3(0, 0, Lc(m) + 0.5e-3), WireDown()};
  w.Reset(X);
  EXPECT_TRUE(IsZero(Hold(w, X, 10).coupling_wrench));
  // The hand rises 1.5 mm: the plane is 1 mm into the shaft's place, the
  // body is pushed up, F = K · 1 mm = 2 N; the contact is at the new height.
  w.SetMeshPose(plane, Pose{Vec3(0, 0, 1.5e-3), Quat::Identity()});
  ContactOutput o = Hold(w, X, 100);
  EXPECT_NEAR(o.coupling_wrench.force_N.z(), 2.0, 0.02);
  EXPECT_NEAR(o.p_W_contact_m.z(), 1.5e-3, 0.05e-3);
  // Tilted by 10° about y (still 1.5 mm up): the frictionless push follows
  // the new normal (sin 10°, 0, cos 10°).
  const Quat tilt(Eigen::AngleAxisd(10.0 * kPi / 180.0, Vec3::UnitY()));
  w.SetMeshPose(plane, Pose{Vec3(0, 0, 1.5e-3), tilt});
  o = Hold(w, X, 200);
  const Vec3 n = tilt * Vec3::UnitZ();
  EXPECT_GT(o.n_W_contact.dot(n), 0.9995);
  EXPECT_GT(o.coupling_wrench.force_N.normalized().dot(n), 0.998) << o.coupling_wrench.force_N.transpose();
  // The hand moves 0.3 m away sideways. Near the tool the mesh travels at
  // mesh_max_speed_mps (0.5 mm per tick); once its box is clear of the tool
  // (after ~60 mm, < 150 ticks) it jumps the rest. Free again: exactly zero.
  w.SetMeshPose(plane, Pose{Vec3(0.3, 0, 0), Quat::Identity()});
  o = Hold(w, X, 20);
  EXPECT_FALSE(IsZero(o.coupling_wrench));  // 10 mm on: still under the wire
  o = Hold(w, X, 150);
  EXPECT_TRUE(IsZero(o.coupling_wrench));
  EXPECT_EQ(w.state().mode, BodyMode::kCarried);
  EXPECT_EQ(o.X_W_body.p_m, X.p_m);
}

TEST(ContactWorld, ReplaceMeshMovesTheSurface) {
  const ContactModel m = Frictionless();
  ContactWorld w(m, kL, kD);
  const int id = w.AddMesh(MakePlane(-0.05, 0.05, -0.05, 0.05), Pose{});
  const Pose X{Vec3(0, 0, Lc(m) - 1e-3), WireDown()};
  w.Reset(Pose{Vec3(0, 0, Lc(m) + 0.005), WireDown()});
  Drive(w, Pose{Vec3(0, 0, Lc(m) + 0.005), WireDown()}, X, 30);
  EXPECT_NEAR(Hold(w, X, 100).coupling_wrench.force_N.z(), 2.0, 0.02);
  // The re-meshed surface lies 0.5 mm lower: 0.5 mm less push, 1 N.
  ContactMesh lower = MakePlane(-0.05, 0.05, -0.05, 0.05, 4);
  for (Vec3& v : lower.vertices_m) v.z() -= 0.5e-3;
  w.ReplaceMesh(id, ViewOf(lower));
  EXPECT_NEAR(Hold(w, X, 100).coupling_wrench.force_N.z(), 1.0, 0.01);
  EXPECT_THROW(w.ReplaceMesh(7, ViewOf(lower)), std::out_of_range);
}

TEST(ContactWorld, SwappedGeometryMovesTheSurfaceAndTheOldOneComesBack) {
  // The servo's path (SwapMeshGeometry, built elsewhere) does what
  // ReplaceMesh does: the same 1 mm press gives 2 N on the plane, 1 N once a
  // plane 0.5 mm lower is swapped in, 2 N again after swapping back.
  const ContactModel m = Frictionless();
  ContactWorld w(m, kL, kD);
  const int id = w.AddMesh(MakePlane(-0.05, 0.05, -0.05, 0.05), Pose{});
  const Pose X{Vec3(0, 0, Lc(m) - 1e-3), WireDown()};
  w.Reset(Pose{Vec3(0, 0, Lc(m) + 0.005), WireDown()});
  Drive(w, Pose{Vec3(0, 0, Lc(m) + 0.005), WireDown()}, X, 30);
  EXPECT_NEAR(Hold(w, X, 100).coupling_wrench.force_N.z(), 2.0, 0.02);
  ContactMesh lower = MakePlane(-0.05, 0.05, -0.05, 0.05, 4);
  for (Vec3& v : lower.vertices_m) v.z() -= 0.5e-3;
  MeshGeometryPtr g = BuildMeshGeometry(m, ViewOf(lower), "lower");
  EXPECT_EQ(GeometryInfo(*g).triangles, 32u);
  MeshGeometryPtr old = w.SwapMeshGeometry(id, std::move(g));
  ASSERT_TRUE(old != nullptr);
  EXPECT_EQ(GeometryInfo(*old).triangles, 2u);
  EXPECT_EQ(w.mesh_info(id).triangles, 32u);
  EXPECT_NEAR(Hold(w, X, 100).coupling_wrench.force_N.z(), 1.0, 0.01);
  MeshGeometryPtr back = w.SwapMeshGeometry(id, std::move(old));
  EXPECT_NEAR(Hold(w, X, 100).coupling_wrench.force_N.z(), 2.0, 0.02);
  // An unknown id changes nothing and hands the geometry back.
  MeshGeometryPtr refused = w.SwapMeshGeometry(7, std::move(back));
  ASSERT_TRUE(refused != nullptr);
  EXPECT_EQ(GeometryInfo(*refused).triangles, 32u);
  EXPECT_THROW(BuildMeshGeometry(m, ViewOf(ContactMesh{{Vec3::Zero()}, {0, 0}}), "broken"), std::invalid_argument);
}

TEST(ContactWorld, ADrillerOnlyMeshLetsTheWireThroughAndStopsTheDriller) {
  // The skin: the wire goes through it (percutaneous), the driller's nose,
  // at the control point, is stopped by it: K δ = 2000 N/m × 1 mm = 2 N.
  const ContactModel m = Frictionless();
  ContactWorld w(m, kL, kD);
  w.AddMesh(MakePlane(-0.05, 0.05, -0.05, 0.05), Pose{}, "skin", MeshStops::kDrillerOnly);
  const Pose above{Vec3(0, 0, Lc(m) + 0.005), WireDown()};
  const Pose wire_through{Vec3(0, 0, 0.01), WireDown()};  // 49 mm of shaft below the skin
  w.Reset(above);
  std::vector<ContactOutput> outs;
  Drive(w, above, wire_through, 200, kDt, &outs);
  int touching = 0;
  for (const auto& o : outs) touching += o.in_contact || !IsZero(o.coupling_wrench) ? 1 : 0;
  EXPECT_EQ(touching, 0);
  const Pose pressed{Vec3(0, 0, -1e-3), WireDown()};
  Drive(w, wire_through, pressed, 50);
  const ContactOutput o = Hold(w, pressed, 100);
  EXPECT_TRUE(o.in_contact);
  EXPECT_NEAR(o.coupling_wrench.force_N.z(), m.k_trans_Npm * 1e-3, 0.02 * m.k_trans_Npm * 1e-3);
  // The same plane stopping the whole tool stops the wire's shaft end first.
  ContactWorld whole(m, kL, kD);
  whole.AddMesh(MakePlane(-0.05, 0.05, -0.05, 0.05), Pose{}, "bone");
  whole.Reset(above);
  Drive(whole, above, wire_through, 200);
  EXPECT_GT(Hold(whole, wire_through, 100).coupling_wrench.force_N.z(), 10.0);
}

TEST(ContactWorld, TwoMeshesFormAGroove) {
  // Two planes tilted ±30° about x meet in a groove along x (bottom at
  // z = 0); both start 5 mm beyond the chuck. The horizontal wire lies in the
  // groove, centre at height r / cos 30° above the bottom when touching
  // both, and is pressed 1 mm down. By symmetry F_y = 0; each plane pushes
  // along its normal. The pivot on the planes' near edge at a = 5 mm makes
  // k = 1986 N/m as in the broadside plunge: F_z = 1.986 N.
  const ContactModel m = Frictionless();
  ContactWorld w(m, kL, kD);
  const double tilt = kPi / 6;
  const int left = w.AddMesh(MakePlane(0.005, 0.2, 0.0, 0.05), Pose{Vec3::Zero(), Quat(Eigen::AngleAxisd(tilt, Vec3::UnitX()))});
  const int right = w.AddMesh(MakePlane(0.005, 0.2, -0.05, 0.0), Pose{Vec3::Zero(), Quat(Eigen::AngleAxisd(-tilt, Vec3::UnitX()))});
  EXPECT_EQ(left, 0);
  EXPECT_EQ(right, 1);
  EXPECT_EQ(w.mesh_count(), 2);
  const double z_touch = kR / std::cos(tilt);
  const Pose from{Vec3(0, 0, z_touch + 0.003), WireAlong(Vec3::UnitX())};
  const Pose to{Vec3(0, 0, z_touch - 1e-3), WireAlong(Vec3::UnitX())};
  w.Reset(from);
  Drive(w, from, to, 40);
  const ContactOutput o = Hold(w, to, 200);
  const double k = 1.0 / (1.0 / m.k_trans_Npm + 0.005 * 0.005 / m.k_rot_Nmprad);
  EXPECT_NEAR(o.coupling_wrench.force_N.z(), k * 1e-3, 0.03 * k * 1e-3);
  EXPECT_NEAR(o.coupling_wrench.force_N.y(), 0.0, 0.02);
  EXPECT_GE(o.contact_count, 2);
}

// ---- Passivity and leaving contact ----------------------------------------

// Work the coupling does on the device over a run: Σ F_k·Δp + T_k·Δθ, with
// the wrench of tick k held until tick k+1 (zero-order hold, what the device
// renders), and the trapezoid estimate of the continuous-time work.
struct Work {
  double zoh_J = 0.0;
  double trapezoid_J = 0.0;
};

Work CycleWork(ContactWorld& w, const std::vector<Pose>& path) {
  Work work;
  std::vector<Wrench> wrenches;
  for (size_t k = 0; k < path.size(); ++k) {
    const Twist V = k == 0 ? Twist{} : GeodesicTwist(path[k - 1], path[k], kDt);
    wrenches.push_back(w.Step(path[k], V, kDt).coupling_wrench);
  }
  for (size_t k = 0; k + 1 < path.size(); ++k) {
    const Vec3 dp = path[k + 1].p_m - path[k].p_m;
    const Vec3 dth = RotationVector(path[k + 1].q * path[k].q.conjugate());
    work.zoh_J += wrenches[k].force_N.dot(dp) + wrenches[k].torque_Nm.dot(dth);
    const Wrench mid{0.5 * (wrenches[k].force_N + wrenches[k + 1].force_N),
                     0.5 * (wrenches[k].torque_Nm + wrenches[k + 1].torque_Nm)};
    work.trapezoid_J += mid.force_N.dot(dp) + mid.torque_Nm.dot(dth);
  }
  return work;
}

TEST(ContactWorld, PressAndReleaseCyclesReturnNoEnergy) {
  // The device starts 1 mm above first touch, sinks to 2 mm deep and comes
  // back, three cosine cycles (period 200 ms, then 50 ms: peak 0.19 m/s). A
  // spring returning all it took would give 0; the coupling's damping and
  // the inelastic contact must make the work done on the device ≤ 0 (the
  // stored energy at the bottom is ½ K (2 mm)² = 4 mJ).
  for (double period_s : {0.2, 0.05}) {
    SCOPED_TRACE(period_s);
    {
      const ContactModel m = Frictionless();
      ContactWorld w(m, kL, kD);
      w.AddMesh(MakePlane(-0.1, 0.1, -0.1, 0.1), Pose{});
      std::vector<Pose> path;
      const int n = int(std::lround(3 * period_s / kDt));
      for (int k = 0; k <= n; ++k) {
        const double s = 0.5 * (1.0 - std::cos(2 * kPi * k * kDt / period_s));
        path.push_back({Vec3(0, 0, Lc(m) + 1e-3 - 3e-3 * s), WireDown()});
      }
      w.Reset(path.front());
      const Work work = CycleWork(w, path);
      EXPECT_LE(work.zoh_J, 1e-7);
      EXPECT_LE(work.trapezoid_J, 1e-7);
      EXPECT_LT(work.trapezoid_J, -1e-5);  // it did absorb something
    }
    {
      // The tilted wire with friction while the device also rolls ±0.05 rad
      // about the wire-perpendicular horizontal axis: forces and torques.
      const ContactModel m;
      ContactWorld w(m, kL, kD);
      w.AddMesh(MakePlane(-0.1, 0.2, -0.1, 0.1, 8), Pose{});
      const double beta = kPi / 6;
      const double h_touch = (Lc(m) - kR) * std::sin(beta) + kR;
      std::vector<Pose> path;
      const int n = int(std::lround(3 * period_s / kDt));
      for (int k = 0; k <= n; ++k) {
        const double s = 0.5 * (1.0 - std::cos(2 * kPi * k * kDt / period_s));
        const Quat roll(Eigen::AngleAxisd(0.05 * std::sin(2 * kPi * k * kDt / period_s), Vec3::UnitY()));
        path.push_back({Vec3(0.002 * s, 0, h_touch + 1e-3 - 3e-3 * s), roll * WireTiltedDown(beta)});
      }
      w.Reset(path.front());
      const Work work = CycleWork(w, path);
      EXPECT_LE(work.zoh_J, 1e-7);
      EXPECT_LE(work.trapezoid_J, 1e-7);
    }
  }
}

TEST(ContactWorld, LeavingContactDoesNotStick) {
  // Pressed 2 mm, then pulled straight back at 0.5 m/s: the wrench never
  // pulls the device toward the surface by more than 0.05 N, and once the
  // device is back above the contact it is exactly zero within a few ticks.
  const ContactModel m = Frictionless();
  ContactWorld w(m, kL, kD);
  w.AddMesh(MakePlane(-0.1, 0.1, -0.1, 0.1), Pose{});
  const Pose above{Vec3(0, 0, Lc(m) + 0.003), WireDown()};
  const Pose pressed{Vec3(0, 0, Lc(m) - 0.002), WireDown()};
  w.Reset(above);
  Drive(w, above, pressed, 50);
  EXPECT_NEAR(Hold(w, pressed, 100).coupling_wrench.force_N.z(), 4.0, 0.04);
  std::vector<ContactOutput> outs;
  const Pose away{Vec3(0, 0, Lc(m) + 0.008), WireDown()};
  Drive(w, pressed, away, 20, kDt, &outs);  // 10 mm in 20 ms
  for (size_t i = 0; i < outs.size(); ++i) {
    EXPECT_GT(outs[i].coupling_wrench.force_N.z(), -0.05) << "tick " << i;
    // The device passes the contact height after 4 ticks (2 mm at 0.5 mm/tick).
    if (i >= 4 + 6) {
      EXPECT_TRUE(IsZero(outs[i].coupling_wrench)) << "tick " << i;
    }
  }
  EXPECT_EQ(w.state().mode, BodyMode::kCarried);
}

// ---- Tool changes --------------------------------------------------------------

TEST(ContactWorld, SetToolChangesWhereTheShaftEnds) {
  const ContactModel m = Frictionless();
  ContactWorld w(m, kL, kD);
  w.AddMesh(MakePlane(-0.1, 0.1, -0.1, 0.1), Pose{});
  // A 100 mm, 2 mm wire: collision end at 99 mm; 1 mm deeper gives K · 1 mm.
  w.SetTool(0.1, 2e-3);
  EXPECT_EQ(w.wire_length_m(), 0.1);
  EXPECT_NEAR(w.max_substep_travel_m(), m.substep_travel_fraction * 1e-3, 1e-12);
  Pose above{Vec3(0, 0, 0.105), WireDown()};
  Pose pressed{Vec3(0, 0, 0.099 - 1e-3), WireDown()};
  w.Reset(above);
  Drive(w, above, pressed, 50);
  EXPECT_NEAR(Hold(w, pressed, 100).coupling_wrench.force_N.z(), 2.0, 0.02);
  // No wire (discarded): the driller's front face at the control point is
  // what touches; 0.5 mm deep gives 1 N.
  w.SetTool(0.0, 0.0);
  EXPECT_NEAR(w.max_substep_travel_m(), m.substep_travel_fraction * m.driller_radius_m, 1e-12);
  above = {Vec3(0.0, 0, 0.01), WireDown()};
  pressed = {Vec3(0.0, 0, -0.5e-3), WireDown()};
  w.Reset(above);
  Drive(w, above, pressed, 50);
  ContactOutput o = Hold(w, pressed, 100);
  EXPECT_NEAR(o.coupling_wrench.force_N.z(), 1.0, 0.01);
  EXPECT_NEAR(o.coupling_wrench.torque_Nm.norm(), 0.0, 1e-3);
  EXPECT_THROW(w.SetTool(0.06, 10e-3), std::invalid_argument);
}

// ---- Validation -----------------------------------------------------------------

void ExpectMeshRejected(ContactWorld& w, const ContactMesh& mesh, const Pose& X, const std::vector<std::string>& parts) {
  try {
    w.AddMesh(mesh, X, "radius");
    ADD_FAILURE() << "accepted";
  } catch (const std::invalid_argument& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("'radius'"), std::string::npos) << msg;
    for (const auto& p : parts) EXPECT_NE(msg.find(p), std::string::npos) << msg << "\nlacks: " << p;
  }
}

TEST(ContactWorld, BadMeshesAreRejectedNamingTheMeshAndTheValue) {
  ContactWorld w(ContactModel{}, kL, kD);
  ContactMesh bad = MakePlane(-0.01, 0.01, -0.01, 0.01);
  bad.indices[4] = 9;
  ExpectMeshRejected(w, bad, Pose{}, {"indices[4] = 9", "vertex_count = 4"});
  bad = MakePlane(-0.01, 0.01, -0.01, 0.01);
  bad.indices.pop_back();
  ExpectMeshRejected(w, bad, Pose{}, {"index_count = 5"});
  bad = MakePlane(-0.01, 0.01, -0.01, 0.01);
  bad.vertices_m[2].y() = std::numeric_limits<double>::quiet_NaN();
  ExpectMeshRejected(w, bad, Pose{}, {"vertex 2", "nan"});
  bad = MakePlane(-0.01, 0.01, -0.01, 0.01);
  for (Vec3& v : bad.vertices_m) v = Vec3(0.001, 0.002, 0.0);  // all triangles collapse
  ExpectMeshRejected(w, bad, Pose{}, {"no triangle of non-zero area"});
  ExpectMeshRejected(w, MakePlane(-0.01, 0.01, -0.01, 0.01), Pose{Vec3(8.0, 0, 0), Quat::Identity()}, {"+-5 m"});
  EXPECT_EQ(w.mesh_count(), 0);
  EXPECT_THROW(ContactWorld(ContactModel{}, kL, 0.0), std::invalid_argument);
  ContactModel m;
  m.k_trans_Npm = -1.0;
  EXPECT_THROW(ContactWorld(m, kL, kD), std::invalid_argument);
}

TEST(ContactWorld, NonFiniteInputIsIgnored) {
  ContactWorld w(ContactModel{}, kL, kD);
  w.AddMesh(MakePlane(-0.1, 0.1, -0.1, 0.1), Pose{});
  const Pose X{Vec3(0, 0, 0.1), WireDown()};
  w.Reset(X);
  Pose bad = X;
  bad.p_m.x() = std::numeric_limits<double>::quiet_NaN();
  ContactOutput o = w.Step(bad, Twist{}, kDt);
  EXPECT_TRUE(IsZero(o.coupling_wrench));
  EXPECT_EQ(w.state().X_W_body.p_m, X.p_m);
  o = w.Step(X, Twist{}, 0.0);
  EXPECT_TRUE(IsZero(o.coupling_wrench));
  o = w.Step(X, Twist{}, 1.0);  // beyond max_dt_s
  EXPECT_TRUE(IsZero(o.coupling_wrench));
  Twist V;
  V.w_radps.x() = std::numeric_limits<double>::infinity();
  o = w.Step(X, V, kDt);
  EXPECT_TRUE(IsZero(o.coupling_wrench));
  EXPECT_TRUE(AllFinite(w.state().X_W_body));
}

}  // namespace
}  // namespace kwsim::contact
