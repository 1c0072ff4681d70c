// Desk-device scripts: a good file parses into its steps; every malformed
// one is refused naming the file and the step index (and kwsim-desk-device
// exits 2 with that message); the runner holds and releases on time, and a
// wait_for_state that times out fails naming the state seen (the program
// exits 1 with it; with no server the state seen is none).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "client/desk/script.h"
#include "tests/support/subprocess.h"
#include "tests/support/xvfb.h"

namespace kwsim::desk {
namespace {

using namespace std::chrono_literals;

std::string ErrorOf(const std::string& text) {
  try {
    ParseScript(text, "s.json");
  } catch (const ScriptError& e) {
    return e.what();
  }
  return "";
}

TEST(DeskScript, AGoodScriptParsesIntoItsSteps) {
  const Script s = ParseScript(R"([
    {"wait_for": "scene"}, {"press": "home"}, {"wait_for": "home", "timeout_s": 5},
    {"hold": "advance", "for_s": 1.2}, {"hold": ["advance", "drill"], "for_s": 3.0}, {"release": "drill"},
    {"wait_for_state": "Axis locked", "timeout_s": 20}, {"wait_s": 0.5}, {"press": ["lever", "fine"]},
    {"release": "all"}, {"quit": true}])", "s.json");
  ASSERT_EQ(s.steps.size(), 11u);
  using K = ScriptStep::Kind;
  EXPECT_EQ(s.steps[0].kind, K::kWaitFor);
  EXPECT_EQ(s.steps[0].target, "scene");
  EXPECT_TRUE(s.steps[1].home);
  EXPECT_TRUE(s.steps[1].actions.none());
  EXPECT_DOUBLE_EQ(s.steps[2].timeout_s, 5.0);
  EXPECT_EQ(s.steps[3].kind, K::kHold);
  EXPECT_DOUBLE_EQ(s.steps[3].seconds, 1.2);
  EXPECT_TRUE(s.steps[4].actions[static_cast<size_t>(Action::kAdvance)] && s.steps[4].actions[static_cast<size_t>(Action::kDrill)]);
  EXPECT_EQ(s.steps[4].actions.count(), 2u);
  EXPECT_EQ(s.steps[6].target, "Axis locked");
  EXPECT_DOUBLE_EQ(s.steps[7].seconds, 0.5);
  EXPECT_EQ(s.steps[9].actions.count(), static_cast<size_t>(kActionCount));
  EXPECT_EQ(s.steps[10].kind, K::kQuit);
  // The {"steps": [...]} form too.
  EXPECT_EQ(ParseScript(R"({"steps": [{"quit": true}]})", "s.json").steps.size(), 1u);
}

TEST(DeskScript, EveryMalformedStepIsNamedByFileAndIndex) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {R"([{"wait_s": 1}, {"hold": "advnce", "for_s": 1}])", "s.json: steps[1]: hold: unknown action 'advnce'"},
      {R"([{"hold": "advance"}])", "s.json: steps[0]: hold needs for_s"},
      {R"([{"quit": true}, {"jump": 1}])", "s.json: steps[1]: no verb"},
      {R"([{"wait_s": 1, "press": "home"}])", "s.json: steps[0]: one verb per step"},
      {R"([{"wait_s": -1}])", "s.json: steps[0]: wait_s must be in [0, 3600] s"},
      {R"([{"wait_s": "1"}])", "s.json: steps[0]: wait_s must be a number"},
      {R"([{"press": "home"}, {"wait_for_state": "Axis lock"}])", "s.json: steps[1]: wait_for_state must name an FSM state"},
      {R"([{"wait_for": "server"}])", "s.json: steps[0]: wait_for must be"},
      {R"([{"hold": "home", "for_s": 1}])", "s.json: steps[0]: hold: 'home' is momentary"},
      {R"([{"release": "drill", "for_s": 1}])", "s.json: steps[0]: 'for_s' does not belong to a 'release' step"},
      {R"([{"quit": 1}])", "s.json: steps[0]: quit must be true"},
      {R"([{"press": []}])", "s.json: steps[0]: press: no action given"},
      {R"([7])", "s.json: steps[0]: a step is an object"},
      {"[\n {\"wait_s\": 1},\n {\"quit\": true\n]", "s.json:4:1: not valid JSON"},
      {R"({"wait_s": 1})", "s.json: expected an array of steps"},
      {R"([])", "s.json: no steps"},
  };
  for (const auto& [text, want] : cases) {
    const std::string got = ErrorOf(text);
    EXPECT_EQ(got.rfind(want, 0), 0u) << "script " << text << "\n  gave '" << got << "'\n  want '" << want << "...'";
  }
}

TEST(DeskScript, TheRunnerHoldsReleasesAndTimesOutNamingTheStateSeen) {
  ScriptRunner r(ParseScript(R"([{"press": "home"}, {"hold": ["advance", "drill"], "for_s": 1.0},
                                 {"wait_for_state": "Axis locked", "timeout_s": 2}])", "s.json"));
  ActionSet held;
  uint32_t homes = 0;
  ScriptWorld w;
  w.state = "Free";
  EXPECT_EQ(r.Update(w, &held, &homes), ScriptRunner::Outcome::kRunning);
  EXPECT_EQ(homes, 1u);
  EXPECT_TRUE(held[static_cast<size_t>(Action::kAdvance)]);
  w.now_s = 0.999;
  r.Update(w, &held, &homes);
  EXPECT_TRUE(held[static_cast<size_t>(Action::kDrill)]) << "released early";
  w.now_s = 1.0;
  r.Update(w, &held, &homes);
  EXPECT_TRUE(held.none()) << "the hold ends after for_s";
  w.now_s = 2.9;
  w.state = "Point locked";
  EXPECT_EQ(r.Update(w, &held, &homes), ScriptRunner::Outcome::kRunning);
  w.now_s = 3.1;
  EXPECT_EQ(r.Update(w, &held, &homes), ScriptRunner::Outcome::kFailed);
  EXPECT_EQ(r.failure(), "s.json: steps[2]: wait_for_state 'Axis locked' timed out after 2 s; the state seen was 'Point locked'");
}

class DeskScriptProgram : public ::testing::Test {
 protected:
  void SetUp() override {
    test::IsolatedDomain();
    dir_ = std::filesystem::temp_directory_path() / ("kwsim-desk-script-" + std::to_string(getpid()));
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  // Runs the program with stderr folded into stdout; returns its exit code.
  int Run(const std::string& script_text, std::string* output) {
    const std::string path = (dir_ / "s.json").string();
    std::ofstream(path) << script_text;
    test::Subprocess p({"/bin/sh", "-c",
                        test::BinPath("kwsim-desk-device") + " --headless --width 400 --height 300 --script " + path + " 2>&1"});
    const int code = p.Wait(30s);
    *output = p.output();
    return code;
  }
  std::filesystem::path dir_;
};

TEST_F(DeskScriptProgram, AMalformedScriptExits2NamingTheFileAndStep) {
  std::string out;
  const int code = Run(R"([{"wait_for": "scene"}, {"hold": "advance", "for": 1}])", &out);
  std::printf("[script] exit %d: %s", code, out.c_str());
  EXPECT_EQ(code, 2);
  const std::string want = (dir_ / "s.json").string() + ": steps[1]: 'for' does not belong to a 'hold' step";
  EXPECT_NE(out.find(want), std::string::npos) << out;
}

TEST_F(DeskScriptProgram, AWaitForStateThatTimesOutExits1NamingTheStateSeen) {
  test::Xvfb xvfb;
  std::string out;
  const int code = Run(R"([{"wait_s": 0.1}, {"wait_for_state": "Axis locked", "timeout_s": 0.5}])", &out);
  std::printf("[script] exit %d: %s", code, out.c_str());
  EXPECT_EQ(code, 1);
  EXPECT_NE(out.find("steps[1]: wait_for_state 'Axis locked' timed out after 0.5 s; the state seen was 'none (no ToolState)'"),
            std::string::npos)
      << out;
}

}  // namespace
}  // namespace kwsim::desk
