// SessionAnalyzer on scripted sessions with answers worked out by hand from
// the geometry below (no value is computed with the code under test).
//
// World geometry (metres). The volume frame V sits at t = (0.01, 0, 0) turned
// 90 deg about z: p_W = (-p_V.y + 0.01, p_V.x, p_V.z), so p_V = (p_W.y,
// 0.01 - p_W.x, p_W.z). The planned bone "mc5" runs along world y through
// x = 0.01, z = 0 with a 4 mm shaft radius; the plan enters at
// (0.01, 0, 0.004) (the top of the shaft) straight down (0, 0, -1).
// The trainee's entry E = (0.01, 0.002, 0.004) is 2 mm off along the bone and
// the wire axis a = (0, sin 10deg, -cos 10deg) is 10 deg off the plan. The
// line E + s a leaves the cylinder where its height z = 0.004 - s cos 10deg
// reaches -0.004 (x stays on the bone axis): s_exit = 8 mm / cos 10deg; a tip
// at E + (s_exit + 3 mm) a is 3 mm past the far cortex.
#include <gtest/gtest.h>

#include <cmath>

#include "client/report/analyzer.h"
#include "tests/client/report/scripted.h"

namespace kwsim::report {
namespace {

using namespace kwsim::report::test;

constexpr double kDeg = 3.14159265358979323846 / 180.0;
constexpr uint64_t kSession = 0xabcdef0123456789ull;

kwsim_Vec3 ToVolume(double x, double y, double z) { return V3(y, 0.01 - x, z); }
kwsim_Vec3 Add(kwsim_Vec3 p, kwsim_Vec3 d, double s) { return V3(p.x + s * d.x, p.y + s * d.y, p.z + s * d.z); }

SceneSample MakeScene(uint32_t attempt) {
  SceneSample s;
  s.scene.schema_version = 4;
  s.scene.session_id = kSession;
  s.scene.attempt_id = attempt;
  std::snprintf(s.scene.scenario_name, sizeof s.scene.scenario_name, "scripted");
  s.scene.volume.volume_pose.position_m = V3(0.01, 0.0, 0.0);
  s.scene.volume.volume_pose.orientation = {std::cos(45 * kDeg), 0.0, 0.0, std::sin(45 * kDeg)};
  s.bones.push_back(Bone("other", ToVolume(0.05, -0.02, 0), ToVolume(0.05, 0.02, 0), 0.004));
  s.bones.push_back(Bone("mc5", ToVolume(0.01, -0.02, 0), ToVolume(0.01, 0.02, 0), 0.004));
  std::snprintf(s.scene.plan.bone, sizeof s.scene.plan.bone, "mc5");
  s.scene.plan.entry_m = V3(0.01, 0.0, 0.004);
  s.scene.plan.direction = V3(0, 0, -1);
  s.wires.push_back(Wire(1, 0, 0.001, kwsim_WIRE_IN_CATALOGUE));
  return s;
}

class ScriptedSession : public ::testing::Test {
 protected:
  const kwsim_Vec3 E = V3(0.01, 0.002, 0.004);
  const kwsim_Vec3 S = V3(0.015, 0.0, 0.004);  // where the first touch slips
  const kwsim_Vec3 down = V3(0, 0, -1);
  const kwsim_Vec3 a = V3(0.0, std::sin(10 * kDeg), -std::cos(10 * kDeg));
  const double s_exit = 0.008 / std::cos(10 * kDeg);

  // Attempt 1: wire passes two nerves (0.5 mm and 1.5 mm), slips (#12),
  // enters 2 mm off at 10 deg (#1, #2), drills 3 mm past the far cortex,
  // retracts (#10) and pulls out (#11).
  void RunAttempt1(SessionAnalyzer& an) {
    SceneSample sc = MakeScene(1);
    // Nerves along world y at z = 0.03: 1.5 mm and 2.5 mm from the axis of a
    // wire standing at x = 0.03; minus tube and wire radii (0.5 mm each).
    sc.risks.push_back(Risk("nerve_close", kwsim_TISSUE_NERVE, ToVolume(0.0315, -0.01, 0.03),
                            ToVolume(0.0315, 0.01, 0.03), 0.0005));
    sc.risks.push_back(Risk("nerve_far", kwsim_TISSUE_NERVE, ToVolume(0.0275, -0.01, 0.03),
                            ToVolume(0.0275, 0.01, 0.03), 0.0005));
    an.Add(sc.get());
    an.Add(Status(kSession, 1, "alice", kwsim_SERVO_RUNNING));

    an.Add(Tool(0.0, kwsim_DRILL_FREE, V3(0.04, 0, 0.01), down));
    an.Add(Tool(0.5, kwsim_DRILL_FREE, V3(0.03, 0, 0.01), down));  // shaft x = 0.03, z 0.01..0.06
    an.Add(Tool(1.0, kwsim_DRILL_FREE, S, down));
    an.Add(Transition(1, 1, 1, 1.0, S));
    an.Add(Tool(1.5, kwsim_DRILL_POINT_LOCKED, S, down));
    an.Add(Transition(2, 1, 12, 1.6, S));
    an.Add(Tool(2.0, kwsim_DRILL_FREE, E, down));
    an.Add(Transition(3, 1, 1, 2.0, E));
    an.Add(Tool(2.5, kwsim_DRILL_POINT_LOCKED, E, a));
    an.Add(Transition(4, 1, 2, 3.0, E));  // before its ToolState: the axis is taken from the next sample
    an.Add(Tool(3.0, kwsim_DRILL_AXIS_LOCKED, E, a));
    an.Add(Tool(4.0, kwsim_DRILL_AXIS_LOCKED, Add(E, a, s_exit), a));
    kwsim_ToolState deep = Tool(5.0, kwsim_DRILL_AXIS_LOCKED, Add(E, a, s_exit + 0.003), a);
    // 4 N against the axis plus 3 N across it: |F| = 5 N, axial 4 N.
    deep.force_N = V3(3.0, -4.0 * a.y, -4.0 * a.z);
    deep.torque_Nm = V3(0, 0, 0.002);
    deep.continuous_load = 0.3;
    an.Add(deep);
    kwsim_ToolState back = Tool(6.0, kwsim_DRILL_AXIS_LOCKED, Add(E, a, s_exit + 0.001), a);
    back.continuous_load = 0.6;
    an.Add(back);
    an.Add(Transition(5, 1, 10, 6.5, E));
    an.Add(Tool(7.0, kwsim_DRILL_POINT_LOCKED, Add(E, a, 0.001), a));
    an.Add(Transition(6, 1, 11, 7.5, E));
    an.Add(Tool(8.0, kwsim_DRILL_FREE, Add(E, a, -0.01), a));
    // After #11: out of the bore, so never an overshoot (10 mm past the exit).
    an.Add(Tool(9.0, kwsim_DRILL_FREE, Add(E, a, s_exit + 0.010), a));

    kwsim_XrayImage x1{};
    x1.session_id = kSession;
    x1.attempt_id = 1;
    x1.shots_total = 1;
    x1.exposure_time_s = 0.1;
    an.Add(x1);
    kwsim_XrayImage x2 = x1;
    x2.shots_total = 2;
    x2.fluoro_frames_total = 10;
    x2.exposure_time_s = 0.7;
    an.Add(x2);
    for (double removed : {1e-9, 2.5e-9, 0.5e-9}) {
      kwsim_VoxelEdit e{};
      e.attempt_id = 1;
      e.removed_bone_m3 = removed;
      an.Add(e);
    }
  }

  // Attempt 2: a wire left in the bone 0.2 mm from a tendon, one touch (#1)
  // 1 mm off with the wire 20 deg off the plan and no drilling.
  void RunAttempt2(SessionAnalyzer& an) {
    SceneSample sc = MakeScene(2);
    // Placed wire along z at x = y = 0; tendon along y at x = 1.2 mm:
    // 1.2 - 0.5 (tube) - 0.5 (wire) = 0.2 mm.
    sc.wires.push_back(Wire(1, 1, 0.001, kwsim_WIRE_DISCARDED, V3(0, 0, 0), V3(0, 0, 0.05)));
    sc.risks.push_back(Risk("tendon", kwsim_TISSUE_TENDON, ToVolume(0.0012, -0.01, 0.02),
                            ToVolume(0.0012, 0.01, 0.02), 0.0005));
    an.Add(sc.get());
    // A late 1 Hz status of the older attempt does not make it current again.
    an.Add(Status(kSession, 1, "alice", kwsim_SERVO_RUNNING));
    const kwsim_Vec3 b = V3(std::sin(20 * kDeg), 0.0, -std::cos(20 * kDeg));
    kwsim_ToolState t0 = Tool(10.0, kwsim_DRILL_FREE, V3(0.011, 0, 0.01), down);
    t0.wire_id = 0;
    an.Add(t0);
    kwsim_ToolState t1 = Tool(11.0, kwsim_DRILL_FREE, V3(0.011, 0, 0.004), b);
    t1.wire_id = 0;
    an.Add(t1);
    an.Add(Transition(7, 2, 1, 11.0, V3(0.011, 0, 0.004)));
    kwsim_ToolState t2 = Tool(12.0, kwsim_DRILL_POINT_LOCKED, V3(0.011, 0, 0.004), b);
    t2.wire_id = 0;
    an.Add(t2);
  }
};

TEST_F(ScriptedSession, EntryAngleSlipOvershootRiskTimesExposureAndBoneRemovedHaveTheHandComputedValues) {
  SessionAnalyzer an;
  RunAttempt1(an);
  ASSERT_EQ(an.attempts().size(), 1u);
  const Metrics& m = an.attempts()[0].metrics;
  EXPECT_EQ(m.session_id, kSession);
  EXPECT_EQ(m.attempt_id, 1u);
  EXPECT_EQ(m.scenario_name, "scripted");
  EXPECT_EQ(m.trainee_id, "alice");
  EXPECT_FALSE(m.complete);
  EXPECT_FALSE(m.replayed);

  // The first #1 slipped (#12): the entry is the second #1, the one drilled.
  EXPECT_EQ(m.entries, 2u);
  EXPECT_EQ(m.slips, 1u);
  EXPECT_EQ(m.transitions, 6u);
  EXPECT_EQ(m.transition_counts[1], 2u);
  EXPECT_EQ(m.transition_counts[2], 1u);
  EXPECT_EQ(m.transition_counts[10], 1u);
  EXPECT_EQ(m.transition_counts[11], 1u);
  EXPECT_EQ(m.transition_counts[12], 1u);
  EXPECT_EQ(m.wires_placed, 0u);
  ASSERT_TRUE(m.entry_measured);
  std::printf("[report] entry error %.6f mm, angle error %.6f deg, overshoot %.6f mm\n", m.entry_error_m * 1e3,
              m.angle_error_rad / kDeg, m.far_cortex_overshoot_m * 1e3);
  EXPECT_NEAR(m.entry_error_m * 1e3, 2.000, 1e-6);
  EXPECT_NEAR(m.angle_error_rad / kDeg, 10.000, 1e-6);
  EXPECT_NEAR(m.far_cortex_overshoot_m * 1e3, 3.000, 1e-6);

  // Deltas credited to the earlier sample's state (hand-made timeline):
  // Free 0-0.5-1.0-1.5, 2.0-2.5, 8-9 = 3 s; Point 1.5-2.0, 2.5-3.0, 7-8 = 2 s;
  // Axis 3-4-5-6-7 = 4 s.
  EXPECT_NEAR(m.duration_s, 9.0, 1e-12);
  EXPECT_NEAR(m.time_in_state_s[kwsim_DRILL_FREE], 3.0, 1e-12);
  EXPECT_NEAR(m.time_in_state_s[kwsim_DRILL_POINT_LOCKED], 2.0, 1e-12);
  EXPECT_NEAR(m.time_in_state_s[kwsim_DRILL_AXIS_LOCKED], 4.0, 1e-12);
  EXPECT_EQ(m.time_in_state_s[kwsim_DRILL_FULLY_LOCKED], 0.0);

  EXPECT_NEAR(m.max_force_N, 5.0, 1e-12);
  EXPECT_NEAR(m.max_axial_force_N, 4.0, 1e-12);
  EXPECT_NEAR(m.max_torque_Nm, 0.002, 1e-15);
  EXPECT_NEAR(m.max_continuous_load, 0.6, 1e-15);

  // Only the 0.5 mm nerve is within the 1 mm margin.
  ASSERT_EQ(m.risk_structures.size(), 1u);
  std::printf("[report] %s at %.6f mm (t %.3f s)\n", m.risk_structures[0].name.c_str(),
              m.risk_structures[0].min_distance_m * 1e3, m.risk_structures[0].at_sim_time_s);
  EXPECT_EQ(m.risk_structures[0].name, "nerve_close");
  EXPECT_EQ(m.risk_structures[0].label, kwsim_TISSUE_NERVE);
  EXPECT_NEAR(m.risk_structures[0].min_distance_m * 1e3, 0.5, 1e-9);
  EXPECT_DOUBLE_EQ(m.risk_structures[0].at_sim_time_s, 0.5);
  EXPECT_DOUBLE_EQ(m.risk_margin_m, 1e-3);

  EXPECT_EQ(m.xray_shots, 2u);  // the last image's counters
  EXPECT_EQ(m.fluoro_frames, 10u);
  EXPECT_DOUBLE_EQ(m.exposure_time_s, 0.7);
  EXPECT_NEAR(m.bone_removed_m3, 4e-9, 1e-21);

  const auto& tr = an.attempts()[0].transitions;
  ASSERT_EQ(tr.size(), 6u);
  EXPECT_EQ(tr[5].number, 11);
  EXPECT_EQ(tr[5].from_state, kwsim_DRILL_POINT_LOCKED);
  EXPECT_DOUBLE_EQ(tr[5].sim_time_s, 7.5);
}

TEST_F(ScriptedSession, ASecondAttemptIsKeptApartAndCompletesTheFirst) {
  SessionAnalyzer an;
  RunAttempt1(an);
  RunAttempt2(an);
  ASSERT_EQ(an.attempts().size(), 2u);
  const Metrics& m1 = an.attempts()[0].metrics;
  const Metrics& m2 = an.attempts()[1].metrics;
  EXPECT_TRUE(m1.complete);  // a later attempt began
  EXPECT_FALSE(m2.complete);
  EXPECT_EQ(m2.attempt_id, 2u);
  // Nothing of attempt 2 leaked into attempt 1.
  EXPECT_NEAR(m1.duration_s, 9.0, 1e-12);
  EXPECT_EQ(m1.transitions, 6u);
  EXPECT_EQ(m1.risk_structures.size(), 1u);
  // Attempt 2: its own times, one #1 without #2 (axis taken at the #1).
  EXPECT_NEAR(m2.duration_s, 2.0, 1e-12);
  EXPECT_NEAR(m2.time_in_state_s[kwsim_DRILL_FREE], 2.0, 1e-12);
  EXPECT_EQ(m2.transitions, 1u);
  EXPECT_EQ(m2.entries, 1u);
  ASSERT_TRUE(m2.entry_measured);
  EXPECT_NEAR(m2.entry_error_m * 1e3, 1.0, 1e-9);
  EXPECT_NEAR(m2.angle_error_rad / kDeg, 20.0, 1e-9);
  EXPECT_EQ(m2.far_cortex_overshoot_m, 0.0);
  EXPECT_EQ(m2.xray_shots, 0u);
  EXPECT_EQ(m2.bone_removed_m3, 0.0);
  // The placed wire counts at the time its Scene arrived (no ToolState yet: 0).
  ASSERT_EQ(m2.risk_structures.size(), 1u);
  EXPECT_EQ(m2.risk_structures[0].name, "tendon");
  EXPECT_NEAR(m2.risk_structures[0].min_distance_m * 1e3, 0.2, 1e-9);
  EXPECT_EQ(m2.risk_structures[0].at_sim_time_s, 0.0);

  an.Finish();
  EXPECT_TRUE(an.attempts()[1].metrics.complete);
}

TEST_F(ScriptedSession, AToolStateWrittenAfterTheTransitionOfItsSimTimeStillCounts) {
  // The server's publisher may write a ToolState after the communication
  // thread wrote a later transition: the overshoot window is by sim time.
  SessionAnalyzer an;
  SceneSample sc = MakeScene(1);
  an.Add(sc.get());
  an.Add(Tool(2.0, kwsim_DRILL_FREE, E, a));
  an.Add(Transition(1, 1, 1, 2.0, E));
  an.Add(Transition(2, 1, 2, 3.0, E));
  an.Add(Tool(3.0, kwsim_DRILL_AXIS_LOCKED, E, a));
  an.Add(Transition(3, 1, 11, 7.5, E));
  an.Add(Tool(5.0, kwsim_DRILL_AXIS_LOCKED, Add(E, a, s_exit + 0.003), a));  // before #11 in sim time: counts
  an.Add(Tool(8.0, kwsim_DRILL_FREE, Add(E, a, s_exit + 0.005), a));         // after it: does not
  EXPECT_NEAR(an.attempts()[0].metrics.far_cortex_overshoot_m * 1e3, 3.0, 1e-6);
}

TEST_F(ScriptedSession, ServoFinishedCompletesTheAttemptAndReplayIsFlagged) {
  SessionAnalyzer an;
  RunAttempt1(an);
  kwsim_ServerStatus st = Status(kSession, 1, "", kwsim_SERVO_FINISHED);
  st.replay = true;
  an.Add(st);
  EXPECT_TRUE(an.attempts()[0].metrics.complete);
  EXPECT_TRUE(an.attempts()[0].metrics.replayed);
  EXPECT_EQ(an.attempts()[0].metrics.trainee_id, "alice");  // an empty id does not erase it
}

TEST_F(ScriptedSession, ToAssessmentCarriesEveryField) {
  SessionAnalyzer an;
  RunAttempt1(an);
  const AttemptReport& r = an.attempts()[0];
  const Metrics& m = r.metrics;
  std::vector<kwsim_RiskApproach> storage;
  const kwsim_Assessment a = ToAssessment(r, storage);
  EXPECT_EQ(a.session_id, kSession);
  EXPECT_EQ(a.attempt_id, 1u);
  EXPECT_STREQ(a.trainee_id, "alice");
  EXPECT_STREQ(a.scenario_name, "scripted");
  EXPECT_EQ(a.replayed, m.replayed);
  EXPECT_EQ(a.complete, m.complete);
  EXPECT_EQ(a.duration_s, m.duration_s);
  for (int k = 0; k < 6; ++k) EXPECT_EQ(a.time_in_state_s[k], m.time_in_state_s[k]) << k;
  EXPECT_EQ(a.transitions, 6u);
  for (int k = 0; k < 13; ++k) EXPECT_EQ(a.transition_counts[k], m.transition_counts[k]) << k;
  EXPECT_EQ(a.entries, 2u);
  EXPECT_EQ(a.slips, 1u);
  EXPECT_EQ(a.wires_placed, 0u);
  EXPECT_EQ(a.xray_shots, 2u);
  EXPECT_EQ(a.fluoro_frames, 10u);
  EXPECT_EQ(a.exposure_time_s, 0.7);
  EXPECT_TRUE(a.entry_measured);
  EXPECT_EQ(a.entry_error_m, m.entry_error_m);
  EXPECT_EQ(a.angle_error_rad, m.angle_error_rad);
  EXPECT_EQ(a.far_cortex_overshoot_m, m.far_cortex_overshoot_m);
  EXPECT_EQ(a.max_force_N, m.max_force_N);
  EXPECT_EQ(a.max_torque_Nm, m.max_torque_Nm);
  EXPECT_EQ(a.max_axial_force_N, m.max_axial_force_N);
  EXPECT_EQ(a.max_continuous_load, m.max_continuous_load);
  EXPECT_EQ(a.bone_removed_m3, m.bone_removed_m3);
  EXPECT_EQ(a.risk_margin_m, 1e-3);
  ASSERT_EQ(a.risk_structures._length, 1u);
  ASSERT_EQ(a.risk_structures._buffer, storage.data());
  EXPECT_STREQ(a.risk_structures._buffer[0].name, "nerve_close");
  EXPECT_EQ(a.risk_structures._buffer[0].label, kwsim_TISSUE_NERVE);
  EXPECT_EQ(a.risk_structures._buffer[0].min_distance_m, m.risk_structures[0].min_distance_m);
  EXPECT_EQ(a.risk_structures._buffer[0].at_sim_time_s, 0.5);
}

TEST(SessionAnalyzer, TransitionsBeforeTheFirstSceneAreHeldAndCredited) {
  SessionAnalyzer an;
  an.Add(Transition(1, 3, 1, 0.5, V3(0, 0, 0)));
  kwsim_VoxelEdit e{};
  e.attempt_id = 3;
  e.removed_bone_m3 = 2e-9;
  an.Add(e);
  EXPECT_TRUE(an.attempts().empty());
  an.Add(Status(kSession, 3, "bob", kwsim_SERVO_RUNNING));
  ASSERT_EQ(an.attempts().size(), 1u);
  EXPECT_EQ(an.attempts()[0].metrics.attempt_id, 3u);
  EXPECT_EQ(an.attempts()[0].metrics.entries, 1u);
  EXPECT_EQ(an.attempts()[0].metrics.bone_removed_m3, 2e-9);
}

TEST(SessionAnalyzer, TheSeriesStaysBoundedOverALongSession) {
  AnalyzerOptions o;
  o.series_max_points = 1000;
  SessionAnalyzer an(o);
  an.Add(Status(kSession, 1, "", kwsim_SERVO_RUNNING));
  // 30 minutes at 1 kHz.
  for (int k = 0; k <= 1800000; ++k) an.Add(Tool(k * 1e-3, kwsim_DRILL_FREE, V3(0, 0, 0), V3(0, 0, -1)));
  const Series& s = an.attempts()[0].series;
  std::printf("[report] 1.8e6 ToolStates: %zu series points, spacing >= %.3f s\n", s.size(), s.min_dt_s);
  EXPECT_LE(s.size(), 1000u);
  EXPECT_GE(s.size(), 500u);
  EXPECT_NEAR(s.min_dt_s, 2.048, 1e-12);  // 2 ms doubled ten times: 1.8e6 samples / 2^10 < 1000 points
  for (size_t k = 1; k < s.size(); ++k) ASSERT_GE(s.sim_time_s[k] - s.sim_time_s[k - 1], 2e-3 - 1e-9);
  EXPECT_NEAR(an.attempts()[0].metrics.duration_s, 1800.0, 1e-6);
}

TEST(Geometry, SegmentDistancesAndTheCylinderExitByHand) {
  // Skew segments 1 apart in z, crossing in projection.
  EXPECT_NEAR(SegmentSegmentDistance(Vec3(-1, 0, 0), Vec3(1, 0, 0), Vec3(0, -1, 1), Vec3(0, 1, 1)), 1.0, 1e-15);
  // Parallel, offset 2, overlapping.
  EXPECT_NEAR(SegmentSegmentDistance(Vec3(0, 0, 0), Vec3(0, 0, 1), Vec3(2, 0, 0.5), Vec3(2, 0, 3)), 2.0, 1e-15);
  // Closest at endpoints: (1,0,0) to (3,0,0).
  EXPECT_NEAR(SegmentSegmentDistance(Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(3, 0, 0), Vec3(3, 0, 0)), 2.0, 1e-15);
  // From the top of a unit cylinder about y, straight down: leaves at s = 2.
  double s = 0;
  ASSERT_TRUE(LineCylinderExit(Vec3(0, 0, 1), Vec3(0, 0, -1), Vec3(0, -5, 0), Vec3(0, 5, 0), 1.0, &s));
  EXPECT_NEAR(s, 2.0, 1e-15);
  EXPECT_FALSE(LineCylinderExit(Vec3(0, 0, 3), Vec3(1, 0, 0), Vec3(0, -5, 0), Vec3(0, 5, 0), 1.0, &s));
  EXPECT_FALSE(LineCylinderExit(Vec3(0, 0, 0), Vec3(0, 1, 0), Vec3(0, -5, 0), Vec3(0, 5, 0), 1.0, &s));
}

}  // namespace
}  // namespace kwsim::report
