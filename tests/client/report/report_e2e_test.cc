// kwsim-report on real sessions: a scripted operator drives kwsim-server
// (virtual clock, the default scenario on 0.5 mm voxels), kwsim-record
// records every topic to MCAP, kwsim-report reads the file; its metrics must
// equal what the script and the server's own --summary-json say.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <string>
#include <vector>

#include "client/mcap/mcap.h"
#include "common/dds/cdr.h"
#include "common/dds/topics.h"
#include "common/volume/phantom.h"
#include "server/sim/scenario.h"
#include "tests/server/app/server_fixture.h"
#include "tests/support/subprocess.h"

namespace kwsim {
namespace {

using namespace std::chrono_literals;
using nlohmann::json;
using test::Subprocess;

constexpr double kDeg = std::numbers::pi / 180.0;

json ReadJson(const std::filesystem::path& path) {
  std::ifstream f(path);
  json j = json::parse(f, nullptr, false);
  EXPECT_FALSE(j.is_discarded()) << path << ": not JSON";
  return j;
}

struct Session {
  json summary;  // kwsim-server --summary-json
  json attempt;  // kwsim-report --json: attempts[0]
  json metrics;  // attempt["metrics"]
  std::string mcap;
};

// The recorded ToolStates (world) in log-time order, and per recorded
// FsmTransition how many ToolStates of its sim time or later were logged
// before it (the report looks for "the first ToolState at or after" a
// transition among the 256 latest it has seen).
struct ToolSample {
  double sim_time_s;
  int state;
  Vec3 axis_W, tip_W;
};
struct Recording {
  std::vector<ToolSample> tools;
  std::vector<int> numbers;
  std::vector<double> transition_s;
  std::vector<Vec3> transition_axis_W;  // FsmTransition.wire_axis
  std::vector<size_t> logged_after;  // ToolStates at/after the transition's sim time logged before it
};
Recording ReadRecording(const std::string& path) {
  mcap::Reader r = mcap::Reader::Open(path);
  int tool_channel = -1, fsm_channel = -1;
  for (const auto& c : r.channels()) {
    if (c.topic == dds::TopicTraits<kwsim_ToolState>::kName) tool_channel = c.id;
    if (c.topic == dds::TopicTraits<kwsim_FsmTransition>::kName) fsm_channel = c.id;
  }
  Recording out;
  r.ReadMessages(0, UINT64_MAX, [&](const mcap::MessageView& m) {
    if (m.channel_id == tool_channel) {
      dds::DecodedSample<kwsim_ToolState> d;
      EXPECT_EQ(d.Decode(m.data), "") << path << ": ToolState message " << m.sequence;
      const kwsim_ToolState& t = d.get();
      out.tools.push_back({t.sim_time_s, static_cast<int>(t.state), Vec3(t.wire_axis.x, t.wire_axis.y, t.wire_axis.z),
                           Vec3(t.wire_tip_m.x, t.wire_tip_m.y, t.wire_tip_m.z)});
    } else if (m.channel_id == fsm_channel) {
      dds::DecodedSample<kwsim_FsmTransition> d;
      EXPECT_EQ(d.Decode(m.data), "") << path << ": FsmTransition message " << m.sequence;
      out.numbers.push_back(static_cast<int>(d.get().number));
      out.transition_s.push_back(d.get().sim_time_s);
      out.transition_axis_W.push_back(Vec3(d.get().wire_axis.x, d.get().wire_axis.y, d.get().wire_axis.z));
      size_t after = 0;
      for (const auto& t : out.tools) after += t.sim_time_s >= d.get().sim_time_s ? 1 : 0;
      out.logged_after.push_back(after);
    }
    return true;
  });
  return out;
}

// The plan frame (z into the bone, origin at the planned entry on the bone
// surface) and the planned bone, from the scenario as kwsim-server reads it.
struct PlanGeometry {
  Pose X_H_plan;
  Vec3 base_H_m, axis_H;  // the bone's axis
  double shaft_radius_m;
};

PlanGeometry GeometryOf(const std::string& scenario_path) {
  const sim::Scenario sc = sim::LoadScenario(scenario_path);
  const volume::BoneSegment& bone = volume::FindBone(sc.plan.bone);
  return {sc.X_W_hand.Inverse() * sc.X_W_plan(), bone.base_m, bone.axis(), bone.shaft_radius_m};
}

// First point where the line p + t·d (plan frame, t from -inf) meets the
// shaft cylinder: |w⊥ + t·d⊥|² = r² with ⊥ taken across the bone's axis,
// the smaller root. Returns the point in the plan frame.
Vec3 FirstShaftHit_plan(const PlanGeometry& g, const Vec3& p_plan, const Vec3& d_plan) {
  const Vec3 a = g.axis_H;
  const Vec3 w = g.X_H_plan.Apply(p_plan) - g.base_H_m;
  const Vec3 d = g.X_H_plan.q * d_plan;
  const Vec3 wp = w - a * a.dot(w), dp = d - a * a.dot(d);
  const double A = dp.squaredNorm(), B = 2 * wp.dot(dp), C = wp.squaredNorm() - g.shaft_radius_m * g.shaft_radius_m;
  const double disc = B * B - 4 * A * C;
  EXPECT_GT(disc, 0.0) << "the line misses the shaft";
  const double t = (-B - std::sqrt(std::max(0.0, disc))) / (2 * A);
  return p_plan + d_plan * t;
}

class ReportE2E : public test::ServerFixture {
 protected:
  // The fixture's scenario with `edit` applied, written next to it.
  void WriteScenario(const std::string& name, const std::function<void(json*)>& edit) {
    std::ifstream in(scenario_);
    json j = json::parse(in);
    edit(&j);
    scenario_ = (dir_ / (name + ".json")).string();
    std::ofstream(scenario_) << j.dump(2);
  }

  // Records the scenario's whole timeline, then reports the recording.
  void RunSession(const std::string& name, Session* s) {
    const auto mcap = dir_ / (name + ".mcap");
    const auto summary = dir_ / (name + "-summary.json");
    const auto report = dir_ / (name + "-report.json");
    auto rec = std::make_unique<Subprocess>(std::vector<std::string>{
        test::BinPath("kwsim-record"), "-o", mcap.string(), "--until-server-finished", "--status-interval", "0"});
    ASSERT_TRUE(rec->WaitForLine("kwsim-record: recording", 20s)) << rec->output();
    // --start-after 1: ToolState is volatile best effort, and a virtual-clock
    // servo runs the first seconds of the procedure in milliseconds; started
    // at once, its first ticks can go out before discovery has matched the
    // recorder's reader. Twice in a row after a full suite the report's peak
    // came out 7 % short of the server's, the same value both times (the
    // same ticks missing, not random loss).
    auto server = Server({"--clock", "virtual", "--start-after", "1", "--linger", "4", "--summary-json", summary.string()});
    ASSERT_EQ(server->Wait(120s), 0) << server->output();
    ASSERT_EQ(rec->Wait(30s), 0) << rec->output();
    Subprocess rep({test::BinPath("kwsim-report"), mcap.string(), "--out", (dir_ / (name + "-report")).string(),
                    "--json", report.string(), "--width", "900", "--height", "400"});
    ASSERT_EQ(rep.Wait(60s), 0) << rep.output();
    s->mcap = mcap.string();
    s->summary = ReadJson(summary);
    const json r = ReadJson(report);
    ASSERT_EQ(r["attempts"].size(), 1u) << r.dump(1);
    s->attempt = r["attempts"][0];
    s->metrics = s->attempt["metrics"];
  }
};

std::vector<int> Numbers(const json& transitions) {
  std::vector<int> n;
  for (const auto& t : transitions) n.push_back(t["number"].get<int>());
  return n;
}

std::string Join(const std::vector<int>& v) {
  std::string s;
  for (int n : v) s += (s.empty() ? "#" : " #") + std::to_string(n);
  return s;
}

TEST_F(ReportE2E, TheDefaultProcedureReportsTheServersAccounting) {
  Session s;
  ASSERT_NO_FATAL_FAILURE(RunSession("default", &s));
  const json& m = s.metrics;
  const std::vector<int> server_numbers = Numbers(s.summary["transitions"]);
  const std::vector<int> report_numbers = Numbers(s.attempt["transitions"]);
  const double server_bone_mm3 = s.summary["removed_bone_mm3"].get<double>();
  const double report_bone_mm3 = m["bone_removed_m3"].get<double>() * 1e9;
  const double server_peak_N = s.summary["peak_force_N"].get<double>();
  const double report_max_N = m["max_force_N"].get<double>();
  const double server_overshoot_mm = s.summary["far_cortex_overshoot_mm"].get<double>();
  const double report_overshoot_mm = m["far_cortex_overshoot_m"].get<double>() * 1e3;
  const double entry_mm = m["entry_error_m"].get<double>() * 1e3;
  const double angle_deg = m["angle_error_rad"].get<double>() / kDeg;
  std::printf("[report-e2e] default: transitions server %s, report %s\n", Join(server_numbers).c_str(),
              Join(report_numbers).c_str());
  std::printf("[report-e2e] default: slips server %d report %d; bone removed server %.9g mm^3 report %.9g mm^3\n",
              s.summary["slips"].get<int>(), m["slips"].get<int>(), server_bone_mm3, report_bone_mm3);
  std::printf("[report-e2e] default: peak |F| server %.6f N report %.6f N (%.2f %% below)\n", server_peak_N,
              report_max_N, 100.0 * (server_peak_N - report_max_N) / server_peak_N);
  std::printf("[report-e2e] default: far-cortex overshoot server %.4f mm report %.4f mm\n", server_overshoot_mm,
              report_overshoot_mm);
  std::printf("[report-e2e] default: entry error %.4f mm, angle error %.4f deg\n", entry_mm, angle_deg);

  // The default procedure: #1..#11 once each, in order.
  EXPECT_EQ(server_numbers, (std::vector<int>{1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11}));
  EXPECT_EQ(report_numbers, server_numbers);
  EXPECT_EQ(m["slips"].get<int>(), s.summary["slips"].get<int>());
  EXPECT_EQ(m["slips"].get<int>(), 0);
  EXPECT_EQ(m["complete"].get<bool>(), true);
  // Both sum the same erosions (VoxelEdit is reliable, keep-all).
  EXPECT_GT(server_bone_mm3, 1.0);
  EXPECT_NEAR(report_bone_mm3, server_bone_mm3, 1e-9 * server_bone_mm3);
  // The report sees only the published (every 4th tick), best-effort
  // ToolStates: never above the servo's peak, and not far below it.
  EXPECT_LE(report_max_N, server_peak_N + 1e-9);
  EXPECT_GE(report_max_N, 0.95 * server_peak_N);
  // Different definitions: the server takes the bore depth past the depth
  // where the voxel ahead of the tip stopped being bone (0.5 mm voxels,
  // every tick); the report takes (tip - exit)·axis with the exit where the
  // drilled line leaves the analytic shaft cylinder, at the ToolStates only.
  EXPECT_GT(server_overshoot_mm, 1.0);
  EXPECT_NEAR(report_overshoot_mm, server_overshoot_mm, 0.5);
  // The default operator aims at the plan.
  EXPECT_EQ(m["entry_measured"].get<bool>(), true);
  EXPECT_LT(entry_mm, 0.5);
  EXPECT_LT(angle_deg, 2.0);
}

// The operator of the default timeline, moved: the tip comes in along a wire
// tilted 10° about the plan's x axis, aimed at the shaft surface point 2 mm
// along the plan's x from the planned entry. The keyframes up to the end of
// the drilling (t < 58 s) follow that line at the default's depths; the
// rest (stop, lever, pull back, realign, second drilling) stay as they are.
TEST_F(ReportE2E, AnEntryTwoMillimetresOffAndTenDegreesOffAxisIsReportedSo) {
  constexpr double kOffset_m = 2e-3, kTilt_rad = 10 * kDeg;
  const PlanGeometry g = GeometryOf(scenario_);
  // By hand: plan z is square to the bone's axis a (the plan is "side"
  // made perpendicular to it), plan x is not quite (x·a = 0.19 here), so
  // the 2 mm offset is d⊥ = 2 mm·sqrt(1 - (x·a)²) across the bone and the
  // line x = 2 mm along plan z meets the shaft (radius r) at
  // z_e = r - sqrt(r² - d⊥²); the entry is sqrt((2 mm)² + z_e²) from the
  // plan's. With r = 4.3 mm, x·a = 0.1909: d⊥ = 1.9632 mm,
  // z_e = 4.3 - sqrt(18.49 - 3.8542) = 0.4743 mm, 2.0555 mm.
  const double plan_x_along_bone = (g.X_H_plan.q * Vec3::UnitX()).dot(g.axis_H);
  const double plan_z_along_bone = (g.X_H_plan.q * Vec3::UnitZ()).dot(g.axis_H);
  const double r = g.shaft_radius_m;
  const double across_m = kOffset_m * std::sqrt(1.0 - plan_x_along_bone * plan_x_along_bone);
  const double z_e_m = r - std::sqrt(r * r - across_m * across_m);
  const Vec3 E_plan(kOffset_m, 0.0, z_e_m);
  // The same point by the general line–cylinder intersection.
  const Vec3 hit_plan = FirstShaftHit_plan(g, Vec3(kOffset_m, 0, -30e-3), Vec3::UnitZ());
  const double expected_entry_m = E_plan.norm();
  std::printf("[report-e2e] off-plan: shaft radius %.4f mm, plan x·bone axis %.4f, plan z·bone axis %.1e, across %.4f mm, "
              "z_e %.4f mm (line-cylinder %.4f mm), expected entry error %.4f mm\n",
              r * 1e3, plan_x_along_bone, plan_z_along_bone, across_m * 1e3, z_e_m * 1e3, hit_plan.z() * 1e3,
              expected_entry_m * 1e3);
  ASSERT_LT(std::abs(plan_z_along_bone), 1e-9) << "plan z is not square to the bone: the hand formula does not apply";
  ASSERT_NEAR(r, 4.3e-3, 1e-12);
  ASSERT_NEAR(plan_x_along_bone, 0.1909, 1e-4);
  ASSERT_NEAR(z_e_m, 0.4743e-3, 1e-7);
  ASSERT_NEAR(expected_entry_m, 2.0555e-3, 1e-7);
  ASSERT_NEAR(hit_plan.z(), z_e_m, 1e-9);
  ASSERT_NEAR(hit_plan.x(), kOffset_m, 1e-12);

  // Rx(10°) takes the plan's z to the wire's axis (0, -sin 10°, cos 10°).
  const Vec3 axis_plan(0.0, -std::sin(kTilt_rad), std::cos(kTilt_rad));
  auto on_line_mm = [&](double depth_mm) {
    const Vec3 p = (E_plan + axis_plan * depth_mm * 1e-3) * 1e3;
    return json::array({p.x(), p.y(), p.z()});
  };
  WriteScenario("off-plan", [&](json* j) {
    (*j)["start_tip_mm"] = on_line_mm(-30);
    for (auto& k : (*j)["timeline"]) {
      if (k["t_s"].get<double>() >= 58.0 || !k.contains("target")) continue;
      json& t = k["target"];
      ASSERT_EQ(t["frame"], "plan");
      ASSERT_FALSE(t.contains("point")) << "the default's approach targets the tip";
      // Depth past the planned entry in the default: its plan z.
      t["position_mm"] = on_line_mm(t["position_mm"][2].get<double>());
      t["rpy_deg"] = json::array({kTilt_rad / kDeg, 0.0, 0.0});
    }
  });
  Session s;
  ASSERT_NO_FATAL_FAILURE(RunSession("off-plan", &s));
  const json& m = s.metrics;
  const double entry_m = m["entry_error_m"].get<double>();
  const double angle_rad = m["angle_error_rad"].get<double>();
  const std::vector<int> numbers = Numbers(s.attempt["transitions"]);
  // What the report should have taken: the first recorded ToolState at or
  // after the #2 (read from the file here, in sim-time order).
  const sim::Scenario sc = sim::LoadScenario(scenario_);
  const Vec3 dir_W = sc.X_W_plan().q * Vec3::UnitZ();
  const Recording rec = ReadRecording(s.mcap);
  ASSERT_GE(rec.numbers.size(), 2u);
  ASSERT_EQ(rec.numbers[1], 2);
  double first_after_s = -1, recorded_angle_rad = -1;
  for (const auto& t : rec.tools) {
    if (t.sim_time_s >= rec.transition_s[1] && (first_after_s < 0 || t.sim_time_s < first_after_s)) {
      first_after_s = t.sim_time_s;
      recorded_angle_rad = std::atan2(t.axis_W.cross(dir_W).norm(), t.axis_W.dot(dir_W));
    }
  }
  std::printf("[report-e2e] off-plan: transitions %s; entry error %.4f mm (expected %.4f mm, %+.4f mm)\n",
              Join(numbers).c_str(), entry_m * 1e3, expected_entry_m * 1e3, (entry_m - expected_entry_m) * 1e3);
  std::printf("[report-e2e] off-plan: #2 at %.3f s, logged after %zu ToolStates of its time or later; the first "
              "ToolState after it (%.3f s) is %.4f deg off the plan; the report's angle error %.4f deg\n",
              rec.transition_s[1], rec.logged_after[1], first_after_s, recorded_angle_rad / kDeg, angle_rad / kDeg);
  ASSERT_GE(first_after_s, rec.transition_s[1]);
  ASSERT_GE(numbers.size(), 2u);
  EXPECT_EQ(numbers[0], 1);
  EXPECT_EQ(numbers[1], 2);
  EXPECT_EQ(m["slips"].get<int>(), 0);
  EXPECT_EQ(m["entry_measured"].get<bool>(), true);
  EXPECT_NEAR(entry_m, kOffset_m, 0.3e-3);
  // Tightened from ±0.3 mm: the hand-computed surface point, and the default
  // session (aimed at the plan) measures 0.053 mm of touch detection and lag.
  EXPECT_NEAR(entry_m, expected_entry_m, 0.1e-3);
  EXPECT_NEAR(angle_rad, kTilt_rad, 0.25 * kDeg);
  // The report takes the axis the #2 carries (FsmTransition.wire_axis, the
  // tick's), not a ToolState near it: a #2 is often logged after thousands
  // of later ToolStates under the virtual clock (the recorder drains its
  // readers separately), and a look-back could miss it.
  const Vec3 axis2_W = rec.transition_axis_W[1];
  const double transition_angle_rad = std::atan2(axis2_W.cross(dir_W).norm(), axis2_W.dot(dir_W));
  std::printf("[report-e2e] off-plan: the #2's own axis is %.4f deg off the plan\n", transition_angle_rad / kDeg);
  EXPECT_NEAR(axis2_W.norm(), 1.0, 1e-9);
  EXPECT_NEAR(angle_rad, transition_angle_rad, 1e-9);
  // By the script 10°; the tip held in Point locked while the hole deepens
  // lets the wire settle 0.12° short of it (9.884° recorded).
  EXPECT_NEAR(transition_angle_rad, kTilt_rad, 0.25 * kDeg);
  // The ToolState right after agrees, where the recorder kept one (under
  // the virtual clock a loaded machine drops best-effort ToolStates).
  if (first_after_s - rec.transition_s[1] < 0.05) {
    EXPECT_NEAR(transition_angle_rad, recorded_angle_rad, 0.05 * kDeg) << "the ToolState after the #2 agrees";
  }
}

}  // namespace
}  // namespace kwsim
