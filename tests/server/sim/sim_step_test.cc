// SimStep driven by a scripted operator that sets the device pose per tick:
// Eq 12 drilling time through a plate, slip (#12), refusals, device faults,
// bore re-entry, bone-meal friction, a moving hand.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "server/device/sim_device.h"
#include "server/physics/feed_model.h"
#include "tests/server/sim/sim_test_support.h"

namespace kwsim::sim {
namespace {

using physics::DrillState;
using test::Driver;
using test::ReadingWithTip;

constexpr double kCorticalRho = 2.4195;

struct PlateRig {
  explicit PlateRig(double thickness_m, double h_m = 0.05e-3, const Scenario& scenario = test::PlateScenario())
      : model(MakeSimModel(scenario, test::MakePlate(thickness_m, kCorticalRho, h_m))),
        state(*model),
        d(*model, state) {}
  double L() const { return state.drill.free_length_m; }

  // Lowers the vertical wire onto the plate until #1 fires.
  void Touch() {
    for (double z = 1.5e-3; z > -1e-3 && state.fsm == DrillState::kFree; z -= 2e-6)
      d.Step(ReadingWithTip({0, 0, z}, -Vec3::UnitZ(), L()));
    ASSERT_EQ(state.fsm, DrillState::kPointLocked);
  }

  // Holds the device tip so far ahead of the tip proxy that the axial spring
  // carries exactly `user_force_N` (a force-controlled hand); returns the
  // proxy's world z.
  double PushTick(double user_force_N, double rpm) {
    const PlacedWire& b = state.wires[static_cast<size_t>(state.drill.bore)];
    const double k = state.ramp.current.k_axial_Npm;
    const double dev_depth = b.tip_depth_m + user_force_N / k;
    const Vec3 tip = Vec3(0, 0, 0) + Vec3(b.entry_H_m.x(), b.entry_H_m.y(), b.entry_H_m.z()) - Vec3::UnitZ() * dev_depth;
    d.Step(ReadingWithTip(tip, -Vec3::UnitZ(), L(), rpm));
    return d.out.p_W_tip_m.z();
  }

  std::unique_ptr<SimModel> model;
  SimState state;
  Driver d;
};

// DESIGN section 8: simulated cortical drilling time within 5 % of
// thickness / Eq-12 feed.
struct PlateCase {
  double thickness_mm, thrust_N, rpm;
};
class PlateDrilling : public ::testing::TestWithParam<PlateCase> {};

TEST_P(PlateDrilling, TakesThicknessOverEq12Feed) {
  const PlateCase c = GetParam();
  PlateRig rig(c.thickness_mm * 1e-3);
  rig.Touch();
  const double scale = rig.model->scenario.drilling.thrust_scale;
  double t_top = -1, t_bottom = -1;
  for (int k = 0; k < 200000 && t_bottom < 0; ++k) {
    const double z = rig.PushTick(c.thrust_N / scale, c.rpm);
    if (t_top < 0 && z <= 0.0) t_top = rig.d.t;
    if (t_top >= 0 && z <= -c.thickness_mm * 1e-3) t_bottom = rig.d.t;
  }
  ASSERT_GT(t_top, 0);
  ASSERT_GT(t_bottom, 0) << "never got through";
  // The thrust is what the device renders: a push beyond its peak force
  // drills at the peak's feed, not faster (paper section 2.5).
  const double peak_thrust_N = rig.model->scenario.fixtures.device.peak_force_N * scale;
  const double thrust_N = std::min(c.thrust_N, peak_thrust_N);
  const double expected_s = c.thickness_mm * 1e-3 / physics::FeedRate_mps(thrust_N, c.rpm, kCorticalRho);
  const double measured_s = t_bottom - t_top;
  std::printf("[plate] x=%.2f mm pushed %.1f N (rendered at most %.1f) N=%.0f rpm: measured %.3f s, x/f %.3f s, ratio %.4f\n",
              c.thickness_mm, c.thrust_N, peak_thrust_N, c.rpm, measured_s, expected_s, measured_s / expected_s);
  EXPECT_NEAR(measured_s / expected_s, 1.0, 0.05);
  // The bore was eroded through: no cortical voxel is left on the axis.
  EXPECT_EQ(rig.state.volume.LabelAt({0, 0, -c.thickness_mm * 0.5e-3}), volume::Tissue::kAir);
  EXPECT_GT(rig.state.counters.removed_bone_m3, 0.0);
  // Through a plate thicker than the cutting tip the FSM went Point locked
  // -> Axis locked (#2); a thinner one is crossed before #2 can fire.
  const double cutting_tip_m = rig.model->scenario.FindWire(rig.state.drill.wire_id)->cutting_tip_m;
  if (c.thickness_mm * 1e-3 > cutting_tip_m) {
    EXPECT_EQ(rig.state.fsm, DrillState::kAxisLocked);
  }
}

// #1 locks the tip on the surface (the trocar point meets bone, not a
// wire-radius sphere 0.5 mm above it) and #2 fires when the cutting tip is
// immersed: at the cutting-tip length below the surface (paper Table 1).
TEST(SimStep, EntryOnTheSurfaceAndTransition2AtTheCuttingTipLength) {
  for (const double h : {0.25e-3, 0.1e-3, 0.05e-3}) {
    PlateRig rig(3e-3, h);
    rig.Touch();
    const PlacedWire& b = rig.state.wires[static_cast<size_t>(rig.state.drill.bore)];
    const double entry_z = b.entry_H_m.z();
    for (int k = 0; k < 60000 && rig.state.fsm == DrillState::kPointLocked; ++k) rig.PushTick(12.0, 1500);
    ASSERT_EQ(rig.state.fsm, DrillState::kAxisLocked);
    const SimEvent* e = nullptr;
    for (const auto& ev : rig.d.events)
      if (ev.kind == SimEventKind::kTransition && ev.fsm.number == 2) e = &ev;
    ASSERT_NE(e, nullptr);
    const double tip_m = rig.model->scenario.FindWire(rig.state.drill.wire_id)->cutting_tip_m;
    std::printf("[sim] h %.2f mm: entry %+.4f mm from the surface, #2 at %.4f mm deep (cutting tip %.2f mm)\n", h * 1e3,
                entry_z * 1e3, e->depth_m * 1e3, tip_m * 1e3);
    EXPECT_NEAR(entry_z, 0.0, 0.02e-3);                       // on the surface (the plate's top is z = 0)
    EXPECT_GE(e->depth_m, tip_m);                             // fully immersed ...
    EXPECT_LE(e->depth_m, tip_m + 0.02e-3);                   // ... and no deeper than a few ticks' feed
    EXPECT_NEAR(-(b.entry_H_m.z() - e->depth_m), tip_m, 0.03e-3);  // in world: cutting tip below z = 0
  }
}

INSTANTIATE_TEST_SUITE_P(ThreeTriples, PlateDrilling,
                         ::testing::Values(PlateCase{1.5, 20.0, 1500.0}, PlateCase{2.5, 15.0, 1800.0},
                                           PlateCase{2.0, 25.0, 1200.0},
                                           // 15 N at the handle against the desktop device's 10 N peak
                                           PlateCase{2.0, 30.0, 1500.0}));

TEST(SimStep, NoProgressWithoutRotation) {
  PlateRig rig(2e-3, 0.1e-3);
  rig.Touch();
  double z = 0;
  for (int k = 0; k < 3000; ++k) z = rig.PushTick(5.0, 0.0);
  // The tip presses on the plate but cuts nothing.
  EXPECT_GT(z, -0.1e-3);
  EXPECT_EQ(rig.state.counters.removed_bone_m3, 0.0);
  EXPECT_EQ(rig.state.fsm, DrillState::kPointLocked);
}

TEST(SimStep, TiltBeyond45DegreesSlipsWithTransition12) {
  PlateRig rig(2e-3, 0.1e-3);
  rig.Touch();
  const Vec3 tip = rig.d.out.p_W_tip_m;
  double slipped_at_deg = -1;
  for (int k = 0; k <= 600 && slipped_at_deg < 0; ++k) {
    const double a = k * 0.1 * M_PI / 180.0;  // 0.1° per tick about y
    const Vec3 axis(std::sin(a), 0, -std::cos(a));
    rig.d.Step(ReadingWithTip(tip, axis, rig.L()));
    if (rig.state.fsm == DrillState::kFree) slipped_at_deg = k * 0.1;
  }
  ASSERT_GT(slipped_at_deg, 0) << "no slip";
  EXPECT_NEAR(slipped_at_deg, 45.0, 1.0);
  // The slip is felt: in the tick of #12 the rendered force is Free's
  // (Eq 1, or the shaft's contact), not a fading copy of the lock.
  if (!rig.d.out.contact) {
    EXPECT_EQ(rig.d.out.wrench.force_N.norm(), 0.0);
    EXPECT_EQ(rig.d.out.wrench.torque_Nm.norm(), 0.0);
  }
  EXPECT_EQ(rig.d.Transitions().back(), 12);
  EXPECT_EQ(rig.state.counters.slips, 1u);
  // Still touching at 50°: the tip skids, #1 does not lock it again.
  for (int k = 0; k < 50; ++k) rig.d.Step(ReadingWithTip(tip, Vec3(std::sin(0.9), 0, -std::cos(0.9)), rig.L()));
  EXPECT_EQ(rig.state.fsm, DrillState::kFree);
  // Just under the slip angle it still skids (3° re-lock margin, no chatter
  // between #12 and #1); clearly under it, the tip holds again (#1).
  const double a43 = 43.5 * M_PI / 180.0, a40 = 40.0 * M_PI / 180.0;
  for (int k = 0; k < 50; ++k) rig.d.Step(ReadingWithTip(tip, Vec3(std::sin(a43), 0, -std::cos(a43)), rig.L()));
  EXPECT_EQ(rig.state.fsm, DrillState::kFree);
  for (int k = 0; k < 50; ++k) rig.d.Step(ReadingWithTip(tip, Vec3(std::sin(a40), 0, -std::cos(a40)), rig.L()));
  EXPECT_EQ(rig.state.fsm, DrillState::kPointLocked);
  EXPECT_EQ(rig.d.Transitions().back(), 1);
}

TEST(SimStep, CommandsThatDoNotApplyAreRefusedAndChangeNothing) {
  PlateRig rig(2e-3, 0.1e-3);
  for (int k = 0; k < 30; ++k) rig.d.Step(ReadingWithTip({0, 0, 5e-3}, -Vec3::UnitZ(), rig.L()));  // device trusted
  // Align with no discarded wire: refused in Free.
  SimCommand align;
  align.kind = SimCommand::Kind::kAlignWire;
  rig.d.Step(ReadingWithTip({0, 0, 5e-3}, -Vec3::UnitZ(), rig.L()), align);
  EXPECT_FALSE(rig.d.out.command_accepted);
  EXPECT_EQ(rig.d.out.command_refusal, physics::FsmRefusal::kNoDiscardedWire);
  EXPECT_EQ(rig.state.fsm, DrillState::kFree);
  rig.Touch();
  // Select another wire while the tip is locked: refused.
  SimCommand select;
  select.kind = SimCommand::Kind::kSelectWire;
  select.wire_id = 2;
  const int wire_before = rig.state.drill.wire_id;
  rig.d.Step(ReadingWithTip(rig.d.out.p_W_tip_m, -Vec3::UnitZ(), rig.L()), select);
  EXPECT_FALSE(rig.d.out.command_accepted);
  EXPECT_STRNE(rig.d.out.command_reason, "");
  EXPECT_EQ(rig.state.drill.wire_id, wire_before);
  EXPECT_EQ(rig.state.fsm, DrillState::kPointLocked);
  // An unknown wire id is refused too.
  select.wire_id = 99;
  rig.d.Step(ReadingWithTip(rig.d.out.p_W_tip_m, -Vec3::UnitZ(), rig.L()), select);
  EXPECT_FALSE(rig.d.out.command_accepted);
}

TEST(SimStep, NonFiniteDevicePoseGivesZeroWrenchAndAFaultEvent) {
  PlateRig rig(2e-3, 0.1e-3);
  rig.Touch();
  for (int k = 0; k < 100; ++k) rig.PushTick(3.0, 0.0);  // pressing: a real force
  ASSERT_GT(rig.d.out.wrench.force_N.norm(), 1.0);
  auto bad = ReadingWithTip(rig.d.out.p_W_tip_m, -Vec3::UnitZ(), rig.L());
  bad.X_W_cp.p_m.x() = std::nan("");
  rig.d.Step(bad);
  EXPECT_EQ(rig.d.out.wrench.force_N.norm(), 0.0);
  EXPECT_EQ(rig.d.out.wrench.torque_Nm.norm(), 0.0);
  EXPECT_EQ(rig.d.out.fault, device::DeviceFault::kNonFinite);
  const SimEvent* fault = rig.d.First(SimEventKind::kDeviceFault);
  ASSERT_NE(fault, nullptr);
  EXPECT_EQ(fault->fault, device::DeviceFault::kNonFinite);
  // A command while the device is not trusted is deferred, not refused.
  SimCommand select;
  select.kind = SimCommand::Kind::kSelectWire;
  select.wire_id = 2;
  rig.d.Step(bad, select);
  EXPECT_TRUE(rig.d.out.command_deferred);
  EXPECT_FALSE(rig.d.out.command_accepted);
  // Good samples again: the wrench comes back through the ramp, no jump.
  double max_step = 0;
  Vec3 last = rig.d.out.wrench.force_N;
  for (int k = 0; k < 400; ++k) {
    rig.PushTick(3.0, 0.0);
    max_step = std::max(max_step, (rig.d.out.wrench.force_N - last).norm());
    last = rig.d.out.wrench.force_N;
  }
  EXPECT_GT(last.norm(), 1.0);
  EXPECT_LE(max_step, 0.05);
  EXPECT_NE(rig.d.First(SimEventKind::kDeviceRecovered), nullptr);
}

// The watchdog's first qualification of a device (20 ms of good samples) is
// not a recovery: no device_recovered event without a fault before it.
TEST(SimStep, AFreshDeviceQualifiesWithoutARecoveredEvent) {
  PlateRig rig(2e-3, 0.1e-3);
  for (int k = 0; k < 100; ++k) rig.d.Step(ReadingWithTip({0, 0, 5e-3}, -Vec3::UnitZ(), rig.L()));
  EXPECT_EQ(rig.d.out.fault, device::DeviceFault::kNone);  // trusted by now
  EXPECT_EQ(rig.d.First(SimEventKind::kDeviceFault), nullptr);
  EXPECT_EQ(rig.d.First(SimEventKind::kDeviceRecovered), nullptr);
}

TEST(SimStep, StaleDeviceGivesZeroWrenchWithin5ms) {
  PlateRig rig(2e-3, 0.1e-3);
  rig.Touch();
  for (int k = 0; k < 100; ++k) rig.PushTick(3.0, 0.0);
  ASSERT_GT(rig.d.out.wrench.force_N.norm(), 1.0);
  // The same sample (same seq) keeps arriving: the device stopped answering.
  SimInput in;
  in.reading = ReadingWithTip(rig.d.out.p_W_tip_m, -Vec3::UnitZ(), rig.L());
  in.reading.seq = rig.d.seq;
  in.reading.time_s = rig.d.t;
  int zero_after_ticks = -1;
  for (int k = 1; k <= 20 && zero_after_ticks < 0; ++k) {
    in.now_s = rig.d.t + k * 1e-3;
    SimStep(*rig.model, in, &rig.state, &rig.d.out);
    if (rig.d.out.wrench.force_N.norm() == 0.0) zero_after_ticks = k;
  }
  ASSERT_GT(zero_after_ticks, 0);
  EXPECT_LE(zero_after_ticks, 6);  // > 5 ms old: stale
  EXPECT_EQ(rig.d.out.fault, device::DeviceFault::kStale);
}

// #2 and #10 with the hand pushing sideways (0.4 mm off the bore) and the
// wire tilted 2°: where the tip spring (Eq 2) becomes the hinge (Eq 6) and
// back, the proxies are initialised so the wrench carries on — no step in
// force or torque in the tick of the transition beyond what one tick of the
// motion itself changes.
// The largest force step from the tick of #2 to 50 ticks later, with the
// hand pushing sideways, for a scenario (the Eq 7 ramp on or off).
double ForceStepAfter2(const Scenario& scenario) {
  PlateRig rig(4e-3, 0.05e-3, scenario);
  rig.Touch();
  const double tilt = 2.0 * M_PI / 180.0;
  const Vec3 axis(std::sin(tilt), 0, -std::cos(tilt));
  double worst = 0.0;
  int after = -1;
  Vec3 last = Vec3::Zero();
  for (int k = 0; k < 60000 && after < 50; ++k) {
    const PlacedWire& b = rig.state.wires[static_cast<size_t>(rig.state.drill.bore)];
    const double depth = b.tip_depth_m + 10.0 / rig.state.ramp.current.k_axial_Npm;
    const double lean = std::min(1.0, k / 300.0);
    rig.d.Step(ReadingWithTip(Vec3(0, 0, -depth * lean) + lean * Vec3(0.4e-3, 0, 0), axis, rig.L(), k < 500 ? 0.0 : 1500.0));
    if (after < 0 && rig.state.fsm == DrillState::kAxisLocked) after = 0;
    if (after >= 0) {
      worst = std::max(worst, (rig.d.out.wrench.force_N - last).norm());
      ++after;
    }
    last = rig.d.out.wrench.force_N;
  }
  return worst;
}

// Eq 7's ramp is what keeps #2 smooth when the lateral gain rises from
// Eq 5's K_tip to K_T^max under a sideways push: switched in one tick, the
// force jumps.
TEST(SimStep, WithoutTheRampTransition2Jerks) {
  Scenario instant = test::PlateScenario();
  instant.fixtures.gain_ramp_time_constant_s = 0.0;
  const double with_ramp = ForceStepAfter2(test::PlateScenario()), without = ForceStepAfter2(instant);
  std::printf("[sim] #2 with a sideways push: largest force step within 50 ticks %.4f N with the ramp, %.4f N with "
              "alpha = 0\n",
              with_ramp, without);
  EXPECT_LE(with_ramp, 0.05);
  EXPECT_GT(without, 0.05);
}

TEST(SimStep, TipSpringBecomesAHingeAndBackWithoutAStep) {
  PlateRig rig(4e-3, 0.05e-3);  // thicker than the cutting tip: #2 is not the breakthrough
  rig.Touch();
  const double tilt = 2.0 * M_PI / 180.0;
  const Vec3 axis(std::sin(tilt), 0, -std::cos(tilt));
  const Vec3 side(0.4e-3, 0, 0);
  Wrench before, at;
  int number = 0;
  double force_step_N = 0, torque_step_Nm = 0, lever_torque_Nm = 0;
  const auto watch = [&](int n) {
    const Wrench w = rig.d.out.wrench;
    const auto t = rig.d.Transitions();
    if (!t.empty() && t.back() == n && number != n) {
      number = n;
      at = w;
      force_step_N = (at.force_N - before.force_N).norm();
      torque_step_Nm = (at.torque_Nm - before.torque_Nm).norm();
      lever_torque_Nm = before.torque_Nm.norm();
    }
    before = w;
  };
  // In with rotation, pushing 10 N, until the cutting tip is immersed (#2).
  double depth = 0.0;
  for (int k = 0; k < 60000 && rig.state.fsm == DrillState::kPointLocked; ++k) {
    const PlacedWire& b = rig.state.wires[static_cast<size_t>(rig.state.drill.bore)];
    depth = b.tip_depth_m + 10.0 / rig.state.ramp.current.k_axial_Npm;
    // The hand leans in and sideways first, then starts the drill (so the
    // bore keeps one axis: a tip that changes course while cutting drops
    // into what it cut before, a step of its own).
    const double lean = std::min(1.0, k / 300.0);
    rig.d.Step(ReadingWithTip(Vec3(0, 0, -depth * lean) + lean * side, axis, rig.L(), k < 500 ? 0.0 : 1500.0));
    watch(2);
  }
  ASSERT_EQ(number, 2);
  std::printf("[sim] #2 with a sideways push: torque before %.4f N*m, step %.5f N*m, force step %.4f N\n",
              lever_torque_Nm, torque_step_Nm, force_step_N);
  EXPECT_GT(lever_torque_Nm, 0.005);  // the tip spring did hold a lever torque
  EXPECT_LE(torque_step_Nm, 0.02 * lever_torque_Nm);  // without the leaning rest axis: all of it
  EXPECT_LE(force_step_N, 0.05);
  // Out again, still sideways, without rotation, until #10.
  const double d0 = depth;
  for (int k = 0; k < 20000 && rig.state.fsm != DrillState::kPointLocked; ++k) {
    depth = d0 - k * 2e-6;  // 2 mm/s back
    rig.d.Step(ReadingWithTip(Vec3(0, 0, -depth) + side, axis, rig.L(), 1500));
    watch(10);
  }
  ASSERT_EQ(number, 10);
  // (The hinge's torque is let go at #10: the shallow tip pivots. Only the
  // force must carry on.)
  std::printf("[sim] #10 with a sideways push: force step %.4f N\n", force_step_N);
  EXPECT_LE(force_step_N, 0.05);
}

// Randomised steep approaches: the wire comes in steeper than the lock
// angle (it skids), is pushed into the plate, then tilted back under the
// lock angle and drilled. The entry must be on the surface (not where the
// pushed-in device tip was: that bone would never be cut, the wire would
// tunnel), and no bone may be left on the bore's axis behind the tip.
TEST(SimStep, RandomSteepApproachesEnterOnTheSurfaceAndLeaveNoBoneInTheBore) {
  std::mt19937 rng(20261215);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double deepest_entry_m = 0.0, worst_skid_depth_m = 0.0;
  int uneroded = 0, checked = 0;
  for (int seed = 0; seed < 12; ++seed) {
    PlateRig rig(5e-3, 0.1e-3);
    const double steep = (50.0 + 25.0 * u(rng)) * M_PI / 180.0;
    const double az = 2 * M_PI * u(rng);
    // How far the device tip is driven into the bone. (An entry left at the
    // pushed-in tip is caught by the entry check below: it lies at most
    // 0.9 mm deep, and the swept capsule also erodes up to 2 r behind an
    // entry, so the bore check guards the erosion along the bore and across
    // it, not this.)
    const double push_in = (0.5 + 2.5 * u(rng)) * 1e-3;
    const double back = (30.0 * u(rng)) * M_PI / 180.0;
    const Vec3 side(std::cos(az), std::sin(az), 0);
    const auto axis_at = [&](double a) { return Vec3(side * std::sin(a) - Vec3::UnitZ() * std::cos(a)); };
    // Down along the steep axis from 3 mm above to push_in below the surface.
    for (double z = 3e-3; z > -push_in; z -= 5e-6) {
      rig.d.Step(ReadingWithTip({0, 0, z}, axis_at(steep), rig.L()));
      ASSERT_EQ(rig.state.fsm, DrillState::kFree) << "seed " << seed << ": locked while steeper than the lock angle";
      if (z < 0 && rig.d.out.contact) worst_skid_depth_m = std::max(worst_skid_depth_m, -z);
    }
    // Tilt back about the (pushed-in) device tip until #1 locks.
    for (int k = 0; k <= 1000 && rig.state.fsm == DrillState::kFree; ++k) {
      const double a = steep + (back - steep) * k / 1000.0;
      rig.d.Step(ReadingWithTip({0, 0, -push_in}, axis_at(a), rig.L()));
    }
    ASSERT_EQ(rig.state.fsm, DrillState::kPointLocked) << "seed " << seed;
    const PlacedWire& b = rig.state.wires[static_cast<size_t>(rig.state.drill.bore)];
    deepest_entry_m = std::max(deepest_entry_m, -b.entry_H_m.z());
    EXPECT_GE(b.entry_H_m.z(), -0.05e-3) << "seed " << seed << ": entry below the surface";
    // Drill 1.5 mm along the bore.
    for (int k = 0; k < 90000 && b.tip_depth_m < 1.5e-3; ++k) {
      const Vec3 a = rig.state.X_W_hand.q * b.axis_H;
      const double dev = b.tip_depth_m + 10.0 / rig.state.ramp.current.k_axial_Npm;
      rig.d.Step(ReadingWithTip(rig.state.X_W_hand.Apply(b.entry_H_m) + a * dev, a, rig.L(), 1500));
    }
    ASSERT_GE(b.tip_depth_m, 1.5e-3) << "seed " << seed;
    // The bore from the plate's surface (z = 0, above a deep entry) to
    // 0.2 mm behind the tip, on its axis and on a ring at 0.6 r round it
    // (the voxel holding a ring point has its centre within 0.6 r + h √3/2
    // of the axis, inside the wire's cylinder): no bone left. An erosion
    // with a wrong radius leaves the ring; one that misses ticks, the axis.
    const double d_surface = std::min(0.0, -b.entry_H_m.z() / b.axis_H.z());
    const double r = 0.5 * rig.model->scenario.FindWire(b.catalogue_id)->diameter_m;
    ASSERT_GT(0.4 * r, 0.5 * std::sqrt(3.0) * 0.1e-3);
    const Vec3 e1 = b.axis_H.unitOrthogonal(), e2 = b.axis_H.cross(e1);
    for (double d = d_surface + 0.05e-3; d < b.tip_depth_m - 0.2e-3; d += 0.05e-3) {
      for (int k = -1; k < 8; ++k) {
        const double t = 2 * M_PI * k / 8;
        const Vec3 off = k < 0 ? Vec3::Zero() : Vec3(0.6 * r * (std::cos(t) * e1 + std::sin(t) * e2));
        const Vec3 p = rig.state.X_W_hand.Apply(b.entry_H_m + b.axis_H * d + off);
        ++checked;
        if (volume::InMask(volume::kBoneMask, rig.state.volume.LabelAt(p))) ++uneroded;
      }
    }
  }
  std::printf("[sim] 12 steep approaches (50-75 deg, pushed 0.5-3 mm in, tilted back): deepest entry %.3f mm below "
              "the surface, %d of %d points on the bores' axes and 0.6 r rings still bone\n",
              deepest_entry_m * 1e3, uneroded, checked);
  EXPECT_LE(deepest_entry_m, 0.05e-3);
  EXPECT_EQ(uneroded, 0);
  EXPECT_GT(checked, 100);
}

// Colgate's condition for a sampled spring: the handle's own damping b must
// exceed K·T/2 (1 N·s/m at K_T^max and 1 kHz) or the zero-order hold feeds
// energy in. A handle with b = 0.1 N·s/m and no friction, its velocity
// estimated from positions as a device driver does, is held Fully locked at
// the maximum gains and knocked 1 mm sideways, nobody holding it. The
// fixture's damper (B_T^max) makes the loop passive; with the damper
// removed (B = 0, a fixture made deliberately weak) only the passivity
// controller stands between it and a sustained oscillation.
struct KnockResult {
  double late_amplitude_m = 0.0;  // peak lateral offset in the last 0.5 s
  uint64_t pc_ticks = 0;
};

KnockResult KnockFullyLocked(double b_fixture_Nspm, bool controller) {
  Scenario sc = test::PlateScenario();
  sc.fixtures.b_trans_max_Nspm = b_fixture_Nspm;
  sc.fixtures.passivity.enabled = controller;
  PlateRig rig(4e-3, 0.1e-3, sc);
  rig.Touch();
  for (int k = 0; k < 60000 && rig.state.fsm == DrillState::kPointLocked; ++k) rig.PushTick(10.0, 1500);
  for (int k = 0; k < 2500; ++k) rig.PushTick(0.0, 0.0);  // drill released: Fully locked, gains at the maximum
  EXPECT_EQ(rig.state.fsm, DrillState::kFullyLocked);
  device::SimDeviceModel handle;
  handle.mass_kg = 0.25;
  handle.damping_N_s_per_m = 0.1;  // a tenth of K T / 2 = 1 N*s/m
  handle.friction_N = handle.friction_Nm = 0.0;
  device::SimDeviceState hs;
  hs.X_W_cp = rig.d.out.X_W_cp;
  hs.X_W_cp.p_m.x() += 1e-3;  // the knock
  const Vec3 rest = rig.d.out.X_W_cp.p_m;
  KnockResult r;
  const int n = 3000;
  for (int k = 0; k < n; ++k) {
    device::DeviceReading reading;
    reading.X_W_cp = hs.X_W_cp;  // no velocity: the driver estimates it from positions
    rig.d.Step(reading);
    hs = device::SimDeviceStep(handle, hs, rig.d.out.wrench, Wrench{}, rig.model->dt_s);
    if (k >= n - 500) r.late_amplitude_m = std::max(r.late_amplitude_m, std::abs(hs.X_W_cp.p_m.x() - rest.x()));
  }
  r.pc_ticks = rig.d.out.passivity_active_ticks;
  return r;
}

TEST(SimStep, ColgateHandleBelowKTOver2StaysStableFullyLocked) {
  const KnockResult fixture = KnockFullyLocked(10.0, true);
  const KnockResult weak_pc = KnockFullyLocked(1e-6, true);
  const KnockResult weak_off = KnockFullyLocked(1e-6, false);
  std::printf("[sim] knocked 1 mm, handle b = 0.1 N*s/m < K T/2: amplitude in the last 0.5 s %.4f mm (B_T^max), "
              "%.4f mm (B = 0, passivity controller, %llu ticks damped), %.4f mm (B = 0, no controller)\n",
              fixture.late_amplitude_m * 1e3, weak_pc.late_amplitude_m * 1e3,
              static_cast<unsigned long long>(weak_pc.pc_ticks), weak_off.late_amplitude_m * 1e3);
  EXPECT_LT(fixture.late_amplitude_m, 0.01e-3);
  EXPECT_LT(weak_pc.late_amplitude_m, 0.1e-3);
  EXPECT_GT(weak_pc.pc_ticks, 0u);
  EXPECT_GT(weak_off.late_amplitude_m, 0.5e-3);  // sustained (growing) without anything passive
}

// A wire left in the bone (#5) is an obstacle in Free: the next wire's
// shaft, swept sideways into the protruding part, is pushed back.
TEST(SimStep, ADiscardedWireIsAColliderInFree) {
  PlateRig rig(4e-3, 0.1e-3);
  rig.Touch();
  for (int k = 0; k < 60000 && rig.d.out.depth_m < 2.6e-3; ++k) rig.PushTick(10.0, 1500);
  ASSERT_EQ(rig.state.fsm, DrillState::kAxisLocked);
  for (int k = 0; k < 50; ++k) rig.PushTick(0.0, 0.0);  // #3
  ASSERT_EQ(rig.state.fsm, DrillState::kFullyLocked);
  Vec3 tip = rig.d.out.p_W_tip_m;
  const double depth = rig.d.out.depth_m;
  // Lever pressed (#4); the chuck slides back up the wire until it leaves it (#5).
  double L = rig.L();
  for (int k = 0; k < 2000 && rig.state.fsm != DrillState::kFree; ++k) {
    rig.d.Step(ReadingWithTip(tip, -Vec3::UnitZ(), L, 0.0, true));
    L += 0.05e-3;
  }
  ASSERT_EQ(rig.state.fsm, DrillState::kFree);
  ASSERT_TRUE(rig.state.contact_wires_stale);  // #5 left a wire behind
  RefreshContactTool(*rig.model, &rig.state);  // between ticks, as the server does
  SimCommand select;
  select.kind = SimCommand::Kind::kSelectWire;
  select.wire_id = 1;
  const Vec3 away(8e-3, 0, 40e-3);
  // The empty chuck moves up and aside (no jump: the watchdog would hold it).
  const Vec3 cp0 = tip + Vec3(0, 0, L);
  for (int k = 1; k <= 400; ++k)
    rig.d.Step(ReadingWithTip(cp0 + (away + Vec3(0, 0, 0.07) - cp0) * (k / 400.0), -Vec3::UnitZ(), 0.0));
  for (int k = 0; k < 5; ++k) rig.d.Step(ReadingWithTip(away, -Vec3::UnitZ(), 0.07), k == 0 ? select : SimCommand{});
  ASSERT_NE(rig.state.drill.wire_id, 0);
  if (rig.state.contact_tool_stale) RefreshContactTool(*rig.model, &rig.state);
  // Sweep the new wire (vertical, tip 40 mm above the plate) toward the old one.
  double max_push_N = 0.0, closest_m = 1.0;
  bool contact = false;
  for (double x = 8e-3; x > 0.0; x -= 0.01e-3) {
    rig.d.Step(ReadingWithTip(Vec3(x, 0, 40e-3), -Vec3::UnitZ(), rig.L()));
    max_push_N = std::max(max_push_N, rig.d.out.wrench.force_N.x());
    contact = contact || rig.d.out.contact;
    closest_m = std::min(closest_m, rig.d.out.X_W_driller.p_m.x());
  }
  std::printf("[sim] discarded wire (%.2f mm deep): the new wire's body stopped %.2f mm from its axis, push %.2f N\n",
              depth * 1e3, closest_m * 1e3, max_push_N);
  EXPECT_GT(depth, 2.5e-3);  // the discarded wire stands in its bore
  EXPECT_TRUE(contact);
  EXPECT_GT(max_push_N, 1.0);         // pushed back (+x), hard
  EXPECT_GT(closest_m, 0.9e-3);       // the two 1.2 mm wires do not pass through each other
}

// Drills through, pulls out with rotation (bone meal felt), re-enters.
TEST(SimStep, PullOutWithRotationFeelsBoneMealAndReentryFollowsTheBore) {
  PlateRig rig(2e-3, 0.1e-3);
  rig.Touch();
  for (int k = 0; k < 40000 && rig.d.out.p_W_tip_m.z() > -2.6e-3; ++k) rig.PushTick(12.0, 1500);
  ASSERT_EQ(rig.state.fsm, DrillState::kAxisLocked);
  const double removed = rig.state.counters.removed_bone_m3;
  const PlacedWire bore = rig.state.wires[static_cast<size_t>(rig.state.drill.bore)];
  // Pull back at 5 mm/s with rotation: the axial force holds the bone-meal
  // friction (pointing back into the bone, −z on the device).
  Vec3 tip = rig.d.out.p_W_tip_m;
  std::vector<double> axial;
  for (int k = 0; k < 2000 && rig.state.fsm != DrillState::kFree; ++k) {
    tip.z() += 5e-6;
    rig.d.Step(ReadingWithTip(tip, -Vec3::UnitZ(), rig.L(), 1500));
    if (rig.state.fsm == DrillState::kAxisLocked && k > 100) axial.push_back(rig.d.out.wrench.force_N.z());
  }
  ASSERT_FALSE(axial.empty());
  const double friction = rig.model->scenario.drilling.bone_meal_friction_N;
  EXPECT_NEAR(axial[axial.size() / 2], -friction, 0.15 * friction);
  const auto t = rig.d.Transitions();
  ASSERT_GE(t.size(), 4u);
  EXPECT_EQ(t[t.size() - 2], 10);
  EXPECT_EQ(t.back(), 11);
  EXPECT_EQ(rig.state.fsm, DrillState::kFree);
  // Back in along the same axis: the tip finds the bore, follows it without
  // cutting (no bone removed), and only the plate's far side would resist.
  for (double z = tip.z(); z > -1.5e-3; z -= 5e-6) rig.d.Step(ReadingWithTip({0, 0, z}, -Vec3::UnitZ(), rig.L(), 0));
  EXPECT_NE(rig.state.fsm, DrillState::kFree);
  EXPECT_LT(rig.d.out.p_W_tip_m.z(), -1.0e-3);
  EXPECT_EQ(rig.state.counters.removed_bone_m3, removed);
  EXPECT_LE(-rig.d.out.p_W_tip_m.z(), bore.bore_depth_m + 1e-3);
}

TEST(SimStep, FixtureFollowsTheHandWhenItMoves) {
  PlateRig rig(2e-3, 0.1e-3);
  rig.Touch();
  for (int k = 0; k < 60000 && rig.state.fsm == DrillState::kPointLocked; ++k) rig.PushTick(10.0, 1500);
  ASSERT_EQ(rig.state.fsm, DrillState::kAxisLocked);
  // Stop the drill: Fully locked, hold still.
  Vec3 tip = rig.d.out.p_W_tip_m;
  for (int k = 0; k < 3000; ++k) rig.d.Step(ReadingWithTip(tip, -Vec3::UnitZ(), rig.L(), 0));
  ASSERT_EQ(rig.state.fsm, DrillState::kFullyLocked);
  const double held_force = rig.d.out.wrench.force_N.norm();
  // The tracked hand moves 3 mm along x in 1 s and the user's hand moves with it.
  double max_force = 0;
  for (int k = 1; k <= 1000; ++k) {
    const Vec3 shift(3e-3 * k / 1000.0, 0, 0);
    SimInput in;
    in.reading = ReadingWithTip(tip + shift, -Vec3::UnitZ(), rig.L(), 0);
    in.reading.seq = ++rig.d.seq;
    rig.d.t += 1e-3;
    in.reading.time_s = in.now_s = rig.d.t;
    in.X_W_hand = Pose{shift, Quat::Identity()};
    SimStep(*rig.model, in, &rig.state, &rig.d.out);
    max_force = std::max(max_force, rig.d.out.wrench.force_N.norm());
  }
  EXPECT_LT(max_force - held_force, 0.3);  // the lock moved with the bone
  EXPECT_NEAR(rig.d.out.p_W_tip_m.x(), 3e-3, 1e-6);
  // Had the device stayed put, the lock would pull it 3 mm: K_T^max · 3 mm = 6 N.
  SimInput in;
  in.reading = ReadingWithTip(tip, -Vec3::UnitZ(), rig.L(), 0);
  in.reading.seq = ++rig.d.seq;
  rig.d.t += 1e-3;
  in.reading.time_s = in.now_s = rig.d.t;
  SimStep(*rig.model, in, &rig.state, &rig.d.out);
  EXPECT_GT(rig.d.out.wrench.force_N.x(), 0.0);
}

}  // namespace
}  // namespace kwsim::sim
