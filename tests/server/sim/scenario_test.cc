// Scenario files: the default parses and validates; every malformed input
// names the source, the JSON path (or line:column) and the value.
#include "server/sim/scenario.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

namespace kwsim::sim {
namespace {

void ExpectError(const std::string& text, std::initializer_list<const char*> fragments) {
  try {
    ParseScenario(text, "bad.json");
    FAIL() << "expected an error for " << text.substr(0, 80);
  } catch (const std::invalid_argument& e) {
    for (const char* f : fragments) EXPECT_NE(std::string(e.what()).find(f), std::string::npos) << f << " not in: " << e.what();
  }
}

nlohmann::json DefaultDoc() { return nlohmann::json::parse(DefaultScenarioJson()); }

TEST(Scenario, DefaultIsValidAndInSi) {
  const Scenario s = DefaultScenario();
  EXPECT_EQ(s.name, "default");
  EXPECT_EQ(s.plan.bone, "metacarpal_5");
  EXPECT_NEAR(s.phantom.voxel_size_m, 0.25e-3, 1e-12);
  ASSERT_GE(s.wires.size(), 4u);
  EXPECT_NEAR(s.FindWire(1)->diameter_m, 1.2e-3, 1e-12);
  EXPECT_NEAR(s.drilling.thrust_scale, 2.0, 0.0);
  EXPECT_NEAR(s.device.max_force_peak_N, 10.0, 0.0);
  EXPECT_FALSE(s.timeline.keyframes.empty());
  // The plan frame's +z is the drilling direction: from the ulnar side (−x of
  // H), square to the bone's axis (into the bone along the surface normal).
  const Vec3 dir = s.X_W_plan().q * Vec3::UnitZ();
  EXPECT_LT(dir.x(), -0.95);
  EXPECT_NEAR(dir.dot(volume::FindBone("metacarpal_5").axis()), 0.0, 1e-9);
}

TEST(Scenario, JsonSyntaxErrorNamesLineAndColumn) {
  ExpectError("{\n  \"name\": \"x\",\n  \"plan\": {,\n}", {"bad.json:3:", "invalid JSON"});
}

TEST(Scenario, UnknownFieldIsRejectedWithItsPath) {
  auto j = DefaultDoc();
  j["device"]["peak_froce_N"] = 5;
  ExpectError(j.dump(), {"bad.json", "/device/peak_froce_N", "unknown field"});
}

TEST(Scenario, OutOfRangeAndNonNumericValuesAreNamed) {
  auto j = DefaultDoc();
  j["wires"][1]["diameter_mm"] = 7.5;
  ExpectError(j.dump(), {"/wires/1/diameter_mm", "out of range", "7.5"});
  j = DefaultDoc();
  j["device"]["thrust_scale"] = "two";
  ExpectError(j.dump(), {"/device/thrust_scale", "must be a number", "\"two\""});
  j = DefaultDoc();
  j["fsm"]["max_incidence_deg"] = 120;
  ExpectError(j.dump(), {"/fsm/max_incidence_deg", "120"});
}

TEST(Scenario, UnknownBoneAndMissingWireAreNamed) {
  auto j = DefaultDoc();
  j["plan"]["bone"] = "metacarpal_9";
  ExpectError(j.dump(), {"/plan/bone", "metacarpal_9"});
  j = DefaultDoc();
  j["initial_wire"] = 42;
  ExpectError(j.dump(), {"/initial_wire", "42"});
  j = DefaultDoc();
  j["wires"][2]["id"] = 1;
  ExpectError(j.dump(), {"/wires/2/id", "duplicate"});
  j = DefaultDoc();
  j.erase("plan");
  ExpectError(j.dump(), {"/plan", "missing required field"});
}

TEST(Scenario, TimelineErrorsCarryTheTimelinePath) {
  auto j = DefaultDoc();
  j["timeline"][3]["t_s"] = 0.1;  // before its predecessor
  ExpectError(j.dump(), {"bad.json", "/timeline", "/3/t_s"});
  j = DefaultDoc();
  j["timeline"][5]["drill_rpm"] = -10;
  ExpectError(j.dump(), {"/5/drill_rpm", "-10"});
}

TEST(Scenario, UnreadableFileIsNamed) {
  try {
    LoadScenarioFile("/nonexistent/scenario.json");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/scenario.json"), std::string::npos);
  }
}

TEST(Scenario, FileRoundTripKeepsTheSource) {
  const auto path = std::filesystem::temp_directory_path() / ("kwsim-scn-" + std::to_string(getpid()) + ".json");
  std::ofstream(path) << DefaultScenarioJson();
  const Scenario s = LoadScenarioFile(path.string());
  EXPECT_EQ(s.source, path.string());
  EXPECT_EQ(s.timeline.keyframes.size(), DefaultScenario().timeline.keyframes.size());
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace kwsim::sim

namespace kwsim::sim {
namespace {

// A force-only scripted hand (no position spring, pushes only) is a
// legitimate operator: the reader and the model's validation agree on it.
TEST(Scenario, ForceOnlyOperatorIsAccepted) {
  auto j = nlohmann::json::parse(DefaultScenarioJson());
  j["operator"]["stiffness_N_per_m"] = 0;
  const Scenario s = ParseScenario(j.dump(), "force-only.json");
  EXPECT_EQ(s.op.stiffness_N_per_m, 0.0);
  EXPECT_NO_THROW(s.op.ValidateOrThrow());
  j["operator"]["stiffness_N_per_m"] = -1;
  EXPECT_THROW(ParseScenario(j.dump(), "negative.json"), std::invalid_argument);
}

}  // namespace
}  // namespace kwsim::sim

namespace kwsim::sim {
namespace {

// start_tip_mm places the tip of the mounted wire (its free length beyond
// the chuck), in the plan frame: the default's tip starts 30 mm above the
// planned entry on the planned axis.
TEST(Scenario, StartTipIsTheMountedWiresTip) {
  auto j = nlohmann::json::parse(DefaultScenarioJson());
  j["start_tip_mm"] = {1.0, -2.0, -30.0};
  const Scenario s = ParseScenario(j.dump(), "start.json");
  const WireSpec* w = s.FindWire(s.initial_wire_id);
  ASSERT_NE(w, nullptr);
  const Pose& X_W_cp = s.device_start_X_W_cp;
  const Vec3 tip_W = X_W_cp.p_m + X_W_cp.q * Vec3(0, 0, MountedFreeLength(*w));
  const Vec3 tip_plan = s.X_W_plan().Inverse().Apply(tip_W);
  EXPECT_NEAR(tip_plan.x(), 1.0e-3, 1e-9);
  EXPECT_NEAR(tip_plan.y(), -2.0e-3, 1e-9);
  EXPECT_NEAR(tip_plan.z(), -30.0e-3, 1e-9);
}

}  // namespace
}  // namespace kwsim::sim
