// The device's continuous-force limit (DESIGN section 6, paper section 4):
// a 30 s push at the Table 3 thrust on the Virtuose 6D Desktop (3 N
// continuous, 10 N peak) derates smoothly toward 3 N and says so; the same
// push on the Virtuose 6D (9.5 N continuous) does not derate at all.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "server/device/thermal.h"
#include "tests/server/sim/sim_test_support.h"

namespace kwsim::sim {
namespace {

using test::MakePlate;
using test::ReadingWithTip;

// Table 3's thrust (17.77 N, deploy/calibration/paper-table3.csv) at the
// handle of a device with thrust scale 2.
constexpr double kHandForce_N = 17.77 / 2.0;

struct PushResult {
  double min_force_limit_N = 1e9;
  double max_load = 0.0;
  double max_rendered_N = 0.0;
  double last_rendered_N = 0.0;
  double max_step_N = 0.0;
  double derated_s = 0.0;
};

PushResult PushFor30s(const std::string& profile) {
  auto j = nlohmann::json::parse(DefaultScenarioJson());
  j["device"] = {{"profile", profile}};  // the profile's limits, nothing overridden
  Scenario sc = ParseScenario(j.dump(), profile + ".json");
  sc.plan.entry_H_m = Vec3::Zero();
  sc.plan.direction_H = -Vec3::UnitZ();
  sc.timeline = {};
  // A 20 mm cortical block: 30 s of drilling do not get through it.
  auto model = MakeSimModel(sc, MakePlate(20e-3, 2.4195, 0.2e-3));
  SimState state(*model);
  test::Driver d(*model, state);
  const double L = state.drill.free_length_m;
  for (double z = 1.5e-3; z > -1e-3 && state.fsm == physics::DrillState::kFree; z -= 2e-6)
    d.Step(ReadingWithTip({0, 0, z}, -Vec3::UnitZ(), L));
  EXPECT_EQ(state.fsm, physics::DrillState::kPointLocked);
  PushResult r;
  Vec3 last = d.out.wrench.force_N;
  for (int k = 0; k < 30000; ++k) {
    const PlacedWire& b = state.wires[static_cast<size_t>(state.drill.bore)];
    // A hand that keeps its push whatever the device renders (the spring
    // compression is set for the hand force; the device may render less).
    // It leans in over the first half second (a hand does not jump).
    const double lean = std::min(1.0, k / 500.0);
    const double dev_depth = b.tip_depth_m + lean * kHandForce_N / state.ramp.current.k_axial_Npm;
    d.Step(ReadingWithTip(-Vec3::UnitZ() * dev_depth, -Vec3::UnitZ(), L, 1500.0));
    r.min_force_limit_N = std::min(r.min_force_limit_N, d.out.force_limit_N);
    r.max_load = std::max(r.max_load, d.out.continuous_load);
    r.max_rendered_N = std::max(r.max_rendered_N, d.out.wrench.force_N.norm());
    // (The first second holds the hand's own step onto the push.)
    if (k >= 1000) r.max_step_N = std::max(r.max_step_N, (d.out.wrench.force_N - last).norm());
    last = d.out.wrench.force_N;
    EXPECT_LE(d.out.wrench.force_N.norm(), d.out.force_limit_N + 1e-9) << "tick " << k;
  }
  r.last_rendered_N = last.norm();
  r.derated_s = state.counters.derated_s;
  std::printf("[continuous] %s: force limit down to %.2f N, load up to %.3f, rendered max %.2f N, last %.2f N, "
              "largest step %.4f N, derated %.1f s\n",
              profile.c_str(), r.min_force_limit_N, r.max_load, r.max_rendered_N, r.last_rendered_N, r.max_step_N,
              r.derated_s);
  return r;
}

TEST(ContinuousLimit, DesktopDeviceDeratesSmoothlyDuringA30sPushAtTheTable3Thrust) {
  const PushResult r = PushFor30s("virtuose-6d-desktop");
  EXPECT_LT(r.min_force_limit_N, 0.5 * kHandForce_N);    // derated well below the push
  EXPECT_GE(r.min_force_limit_N, 3.0 - 1e-9);            // never below the continuous limit
  EXPECT_GT(r.max_load, 0.9);
  EXPECT_LE(r.max_load, 1.0);
  EXPECT_NEAR(r.last_rendered_N, 3.0, 0.3);              // settles at the continuous force
  EXPECT_LE(r.max_rendered_N, 10.0 + 1e-9);
  EXPECT_LE(r.max_step_N, 0.05);                         // derating is smooth, no force step
  EXPECT_GT(r.derated_s, 10.0);
}

TEST(ContinuousLimit, Virtuose6DCarriesTheSamePushWithoutDerating) {
  const PushResult r = PushFor30s("virtuose-6d");
  EXPECT_DOUBLE_EQ(r.min_force_limit_N, 35.0);
  // About its 9.5 N continuous force: barely warm, far from derating.
  EXPECT_LT(r.max_load, 0.1);
  EXPECT_EQ(r.derated_s, 0.0);
  // What the desktop device could keep for ~7 s only, it keeps for 30 s.
  EXPECT_GT(r.last_rendered_N, kHandForce_N);
  // (Less only by the damping row on the handle that follows the feed.)
  EXPECT_NEAR(r.last_rendered_N, r.max_rendered_N, 0.02 * r.max_rendered_N);
}

// The I²t model against hand values: desktop capacity (10² − 3²)·10 s =
// 910 N²s; at 8.885 N the heat grows by 8.885² − 9 = 69.94 N² per second.
TEST(ContinuousLimit, ThermalModelMatchesHandValues) {
  physics::DeviceLimits d;  // 10 N / 3 N, 10 s, derating from 0.7
  EXPECT_NEAR(device::ThermalCapacity_N2s(d), 910.0, 1e-9);
  device::ThermalState s;
  for (int k = 0; k < 1000; ++k) s = device::ThermalStep(d, s, kHandForce_N, 1e-3);
  EXPECT_NEAR(s.heat_N2s, kHandForce_N * kHandForce_N - 9.0, 1e-6);
  EXPECT_DOUBLE_EQ(device::ThermalAllowedForce_N(d, s), 10.0);  // load 0.077: below derate_from
  s.heat_N2s = 0.85 * 910.0;                                    // halfway through derating
  EXPECT_NEAR(device::ThermalAllowedForce_N(d, s), 10.0 - 7.0 * 0.5, 1e-9);
  s.heat_N2s = 910.0;
  EXPECT_NEAR(device::ThermalAllowedForce_N(d, s), 3.0, 1e-12);
  for (int k = 0; k < 1000; ++k) s = device::ThermalStep(d, s, 0.0, 1e-3);  // cooling at 9 N²/s
  EXPECT_NEAR(s.heat_N2s, 901.0, 1e-6);
}

TEST(ContinuousLimit, ProfilesAndAGenericDeviceAreReadFromTheScenario) {
  auto j = nlohmann::json::parse(DefaultScenarioJson());
  j["device"] = {{"profile", "virtuose-6d"}};
  Scenario s = ParseScenario(j.dump(), "p.json");
  EXPECT_EQ(s.fixtures.device.peak_force_N, 35.0);
  EXPECT_EQ(s.fixtures.device.continuous_force_N, 9.5);
  j["device"] = {{"profile", "generic"}, {"peak_force_N", 12.0}, {"continuous_force_N", 4.0}, {"peak_torque_Nm", 0.8}};
  s = ParseScenario(j.dump(), "g.json");
  EXPECT_EQ(s.fixtures.device.peak_force_N, 12.0);
  EXPECT_EQ(s.fixtures.device.continuous_force_N, 4.0);
  j["device"] = {{"profile", "generic"}, {"peak_force_N", 12.0}};
  try {
    ParseScenario(j.dump(), "g.json");
    FAIL() << "a generic device without all its limits was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("continuous_force_N"), std::string::npos) << e.what();
  }
  j["device"] = {{"profile", "phantom-omni"}};
  try {
    ParseScenario(j.dump(), "u.json");
    FAIL() << "an unknown profile was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("phantom-omni"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("/device/profile"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace kwsim::sim
