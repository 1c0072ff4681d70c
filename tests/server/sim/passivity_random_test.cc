// Passivity over whole procedures with a randomised operator: the default
// script with its tilt (some beyond 45°: slips), pushes, drilling depths,
// lever and align times drawn per seed. The energy the rendered wrench
// delivered to the handle plus what the active fixture holds in its springs
// (the stored energy it could still hand back) never rises above a small
// bound: whatever the fixtures and transitions do, the simulation does not
// hand the user energy it did not take from them.
#include <gtest/gtest.h>

#include <array>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include "server/physics/fixtures.h"
#include "tests/server/sim/sim_test_support.h"

namespace kwsim::sim {
namespace {

using physics::DrillState;

// What the active fixture's springs hold now (computed here from the state,
// with the fixture equations' springs: ½ eᵀ K e + ½ k_rot θ²).
double StoredSpringEnergy_J(const SimModel& m, const SimState& s, const Pose& X_W_cp) {
  const auto& g = s.ramp.current;
  const double L = s.drill.free_length_m;
  const Vec3 a_cp = X_W_cp.q * Vec3::UnitZ();
  const auto spring = [](const Mat3& K, const Vec3& e) { return 0.5 * e.dot(K * e); };
  const PlacedWire* b = s.drill.bore >= 0 ? &s.wires[static_cast<size_t>(s.drill.bore)] : nullptr;
  switch (s.fsm) {
    case DrillState::kFree: {
      const auto& cs = s.contact->state();
      // Only a body on its coupling holds energy (carried, it is the device).
      if (cs.mode != contact::BodyMode::kCoupled || s.contact_tool_stale) return 0.0;
      const contact::CouplingGains k = m.contact.Gains();
      const double dp = (cs.X_W_body.p_m - X_W_cp.p_m).norm();
      const double th = cs.X_W_body.q.angularDistance(X_W_cp.q);
      return 0.5 * k.k_trans_Npm * dp * dp + 0.5 * k.k_rot_Nmprad * th * th;
    }
    case DrillState::kPointLocked: {
      const Vec3 lock = s.X_W_hand.Apply(s.drill.lock_H_m);
      const Vec3 tip = X_W_cp.p_m + a_cp * L;
      return spring(physics::WireFrameMatrix_W(g.k_lateral_Npm, g.k_axial_Npm, X_W_cp.q), lock - tip);
    }
    case DrillState::kAxisLocked:
    case DrillState::kFullyLocked: {
      const Vec3 axis = s.X_W_hand.q * b->axis_H;
      const Vec3 proxy = s.X_W_hand.Apply(b->entry_H_m + b->axis_H * b->tip_depth_m) - axis * L;
      const Quat q_p = (s.X_W_hand.q * s.drill.proxy_H.q).normalized();
      const double th = s.fsm == DrillState::kAxisLocked
                            ? std::atan2(a_cp.cross(q_p * Vec3::UnitZ()).norm(), a_cp.dot(q_p * Vec3::UnitZ()))
                            : q_p.angularDistance(X_W_cp.q);
      return spring(physics::WireFrameMatrix_W(g.k_lateral_Npm, g.k_axial_Npm, q_p), proxy - X_W_cp.p_m) +
             0.5 * g.k_rot_Nmprad * th * th;
    }
    case DrillState::kShiftWire: {
      const Vec3 axis = s.X_W_hand.q * b->axis_H;
      const Vec3 tip = s.X_W_hand.Apply(b->entry_H_m + b->axis_H * b->tip_depth_m);
      const Vec3 off = (X_W_cp.p_m - tip) - (X_W_cp.p_m - tip).dot(axis) * axis;
      const double th = std::atan2(a_cp.cross(axis).norm(), a_cp.dot(axis));
      return 0.5 * g.k_lateral_Npm * off.squaredNorm() + 0.5 * g.k_rot_Nmprad * th * th;
    }
    case DrillState::kAlignWire: {
      const Pose rp = s.X_W_hand * physics::AlignPathPose(s.align_path, s.align_s);
      return spring(physics::WireFrameMatrix_W(g.k_lateral_Npm, g.k_axial_Npm, rp.q), rp.p_m - X_W_cp.p_m) +
             0.5 * g.k_rot_Nmprad * std::pow(rp.q.angularDistance(X_W_cp.q), 2);
    }
  }
  return 0.0;
}

struct RandomRun {
  double max_surplus_J = 0.0;   // max over time of delivered + stored
  double min_observer_J = 0.0;  // the passivity observer's lowest energy
  uint64_t pc_ticks = 0;
  uint32_t slips = 0;
  bool aligned = false;
  int transitions = 0;
};

RandomRun RunSeed(unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Scenario sc = test::CoarseDefaultScenario();
  auto& kf = sc.timeline.keyframes;
  // The tilt at 3.5 s: 0–60° about a random horizontal axis (beyond 45°: #12).
  const double tilt = u(rng) * 60.0 * M_PI / 180.0, az = u(rng) * 2 * M_PI;
  kf[3].target->X_F_target.q = Quat(Eigen::AngleAxisd(tilt, Vec3(std::cos(az), std::sin(az), 0)));
  // Lateral jitter of the touch point and of each drilling target (±1 mm).
  for (size_t i = 1; i < kf.size(); ++i)
    if (kf[i].target && kf[i].target->point == device::TargetPoint::kWireTip)
      kf[i].target->X_F_target.p_m += Vec3((u(rng) - 0.5) * 2e-3, (u(rng) - 0.5) * 2e-3, 0);
  // Pushes from 0.5x to 3x the script's, drilling depths 0.5x–1.3x.
  for (auto& k : kf)
    if (k.push_N && *k.push_N > 0) *k.push_N *= 0.5 + 2.5 * u(rng);
  for (size_t i : {6, 7, 8}) kf[i].target->X_F_target.p_m.z() *= 0.5 + 0.8 * u(rng);
  // Timing jitter (keyframes stay in order: each moves by < half its gap).
  for (size_t i = 1; i < kf.size(); ++i) {
    const double gap = kf[i].t_s - kf[i - 1].t_s;
    kf[i].t_s -= 0.4 * gap * u(rng);
  }
  sc.timeline.ValidateOrThrow("random timeline");
  auto model = MakeSimModel(sc);
  SimState state(*model);
  RandomRun r;
  ProcedureOptions opt;
  opt.on_tick = [&](const SimState& st, const SimOutput& out, const device::SimulatedDevice& dev) {
    const double stored = StoredSpringEnergy_J(*model, st, dev.State().X_W_cp);
    r.max_surplus_J = std::max(r.max_surplus_J, dev.Energy().energy_J + stored);
    r.min_observer_J = std::min(r.min_observer_J, out.passivity_energy_J);
    r.pc_ticks = out.passivity_active_ticks;
    r.aligned = r.aligned || st.fsm == DrillState::kAlignWire;
  };
  const ProcedureResult res = RunProcedure(*model, &state, opt);
  r.slips = res.counters.slips;
  r.transitions = static_cast<int>(res.counters.transitions);
  return r;
}

// Under AddressSanitizer a seed takes ~13 s: that build runs four of the
// sixteen, three of which slip (the Release build runs all of them).
#if defined(__SANITIZE_ADDRESS__)
constexpr std::array<unsigned, 4> kSeedList = {1, 2, 14, 15};
#else
constexpr std::array<unsigned, 16> kSeedList = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16};
#endif

TEST(PassivityRandom, NoSeedHandsTheUserEnergyBeyondASmallBound) {
  constexpr int kSeeds = static_cast<int>(kSeedList.size());
  int slipped = 0, aligned = 0;
  double worst_surplus = 0.0, worst_observer = 0.0;
  uint64_t pc_ticks = 0;
  for (unsigned seed : kSeedList) {
    const RandomRun r = RunSeed(seed);
    slipped += r.slips > 0;
    aligned += r.aligned;
    pc_ticks += r.pc_ticks;
    worst_surplus = std::max(worst_surplus, r.max_surplus_J);
    worst_observer = std::min(worst_observer, r.min_observer_J);
    EXPECT_LE(r.max_surplus_J, 1e-3) << "seed " << seed;
    EXPECT_GE(r.transitions, 3) << "seed " << seed;
  }
  std::printf("[passivity] %d random operators (%d slipped, %d aligned): delivered + stored at most %+.5f J, "
              "observer at least %+.5f J, controller active %llu ticks in all\n",
              kSeeds, slipped, aligned, worst_surplus, worst_observer, static_cast<unsigned long long>(pc_ticks));
  // The draws do reach the cases that matter.
  EXPECT_GE(slipped, 2);
  EXPECT_GE(aligned, 2);
  EXPECT_LE(worst_surplus, 1e-3);
  EXPECT_GE(worst_observer, -2e-3);
  // The controller trims; it does not take over: under 1 % of the ticks.
  EXPECT_LT(pc_ticks, static_cast<uint64_t>(kSeeds) * 100000u / 100u);
}

}  // namespace
}  // namespace kwsim::sim
