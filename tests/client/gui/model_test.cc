// kwsim-gui's model without a window or a server: the command log and its
// 5 s timeout, the dead-man pedal's repeat schedule, the enable rules
// (Start while the server waits, Align only with a wire in the bone), the
// parameter sliders from common/validate's table, the FSM diagram's
// geometry against paper Table 1, the script parser's messages and the
// runner's checks that need no ImGui, and the state JSON written atomically.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include "client/gui/fsm_diagram.h"
#include "client/gui/model.h"
#include "client/gui/script.h"
#include "client/gui/state_json.h"
#include "common/validate/validate.h"

namespace kwsim::gui {
namespace {

TEST(GuiCommandLog, RepliesTimeoutsAndTheStatusLine) {
  CommandLog log;
  log.Sent(1, kwsim_COMMAND_LOAD_SCENARIO, "LOAD_SCENARIO x.json", "session.load", 10.0);
  EXPECT_EQ(log.pending(), 1u);
  EXPECT_EQ(log.status_line(), "LOAD_SCENARIO x.json: sent, waiting for the server's reply");
  ASSERT_TRUE(log.Replied(1, false, "x.json: cannot open file for reading", 10.02));
  EXPECT_EQ(log.pending(), 0u);
  EXPECT_EQ(log.status_state(), CommandState::kRejected);
  EXPECT_EQ(log.status_line(), "LOAD_SCENARIO x.json: rejected: x.json: cannot open file for reading");
  EXPECT_FALSE(log.Replied(99, true, "", 10.1)) << "a reply to a command we never sent";

  // No reply: pending until 5 s have passed, then timed out.
  log.Sent(2, kwsim_COMMAND_SELECT_WIRE, "SELECT_WIRE 2", "wire.select.2", 20.0);
  EXPECT_EQ(log.Expire(20.0 + CommandLog::kTimeout_s - 0.01), 0u);
  EXPECT_EQ(log.Find(2)->state, CommandState::kPending);
  EXPECT_EQ(log.Expire(20.0 + CommandLog::kTimeout_s), 1u);
  EXPECT_EQ(log.Find(2)->state, CommandState::kTimedOut);
  EXPECT_EQ(log.status_line(), "SELECT_WIRE 2: timed out: no reply within 5 s");
  EXPECT_EQ(log.Expire(40.0), 0u) << "timed out once";
  // A late reply is kept and marked late; the id is still asked for.
  EXPECT_EQ(log.PendingIds(), std::vector<uint64_t>{2});
  ASSERT_TRUE(log.Replied(2, true, "", 27.0));
  EXPECT_TRUE(log.Find(2)->late);
  EXPECT_EQ(log.Find(2)->state, CommandState::kAccepted);

  // An accepted repeat of the held pedal leaves the status line alone; a rejected one does not.
  log.Sent(3, kwsim_COMMAND_XRAY_SHOT, "XRAY_SHOT ap", "xray.shot", 30.0);
  log.Replied(3, true, "", 30.004);
  const std::string shot_line = log.status_line();
  EXPECT_EQ(shot_line, "XRAY_SHOT ap: accepted (4 ms)");
  log.Sent(4, kwsim_COMMAND_FLUORO_PEDAL, "FLUORO_PEDAL held (ap)", "xray.pedal", 30.1, "", true);
  EXPECT_EQ(log.status_line(), shot_line);
  log.Replied(4, true, "", 30.11);
  EXPECT_EQ(log.status_line(), shot_line);
  log.Sent(5, kwsim_COMMAND_FLUORO_PEDAL, "FLUORO_PEDAL held (ap)", "xray.pedal", 30.35, "", true);
  log.Replied(5, false, "Command.value: 2 for FLUORO_PEDAL", 30.36);
  EXPECT_EQ(log.status_state(), CommandState::kRejected);

  // Not sent at all (no server matched): said at once.
  log.Sent(0, kwsim_COMMAND_RESET, "RESET", "session.reset", 40.0, "no server matched kwsim/Command");
  EXPECT_EQ(log.entries().back().state, CommandState::kNotSent);
  EXPECT_EQ(log.status_line(), "RESET: not sent: no server matched kwsim/Command");
}

// Frames at `fps` while the pedal is held from 0 to `hold_s`: the times of
// the presses and the release.
struct PedalRun {
  std::vector<double> presses;
  double release = -1;
};
PedalRun RunPedal(double fps, double hold_s, double stall_at = -1, double stall_s = 0) {
  PedalRepeater p;
  PedalRun out;
  double t = 0;
  while (t < hold_s + 0.5) {
    const bool held = t < hold_s;
    const auto send = p.Update(held, t);
    if (send == PedalRepeater::Send::kPress) out.presses.push_back(t);
    if (send == PedalRepeater::Send::kRelease) out.release = t;
    t += (stall_at >= 0 && t >= stall_at && t < stall_at + 1.0 / fps) ? stall_s : 1.0 / fps;
  }
  return out;
}

TEST(GuiPedal, PressedWhenHeldRepeatedEveryQuarterSecondReleasedOnce) {
  const double frame = 1.0 / 30.0;
  const PedalRun r = RunPedal(30.0, 1.0);
  // Pressed at 0, then at the first frame 0.25 s or more after the last
  // press: frames 0, 8, 16, 24 (0.267 s apart), the next would be past the hold.
  ASSERT_EQ(r.presses.size(), 4u);
  EXPECT_EQ(r.presses[0], 0.0);
  for (size_t k = 1; k < r.presses.size(); ++k) EXPECT_NEAR(r.presses[k] - r.presses[k - 1], 8 * frame, 1e-9);
  EXPECT_GE(r.release, 1.0 - 1e-9);
  EXPECT_LT(r.release, 1.0 + frame + 1e-9);
  // A frame stalled 0.6 s: the press comes at once after it; no gap shorter than 0.25 s.
  const PedalRun s = RunPedal(30.0, 2.0, 0.3, 0.6);
  double worst = 0, closest = 1e9;
  for (size_t k = 1; k < s.presses.size(); ++k) {
    worst = std::max(worst, s.presses[k] - s.presses[k - 1]);
    closest = std::min(closest, s.presses[k] - s.presses[k - 1]);
  }
  std::printf("[gui-pedal] 1 s held at 30 Hz: %zu presses, release at %.3f s; with a 0.6 s stall the gaps are %.3f to %.3f s\n",
              r.presses.size(), r.release, closest, worst);
  EXPECT_LE(worst, 0.6 + frame + 1e-9);  // the stall itself, nothing added
  EXPECT_GE(closest, PedalRepeater::kRepeat_s - 1e-9);
}

TEST(GuiRules, StartWhileTheServerWaitsAlignOnlyWithAWireInTheBone) {
  Facts f;
  EXPECT_FALSE(CommandRule(f).enabled);
  EXPECT_NE(CommandRule(f).why.find("no server"), std::string::npos);
  f.liveness = Facts::Liveness::kAlive;
  f.commands_matched = true;
  EXPECT_TRUE(CommandRule(f).enabled);
  EXPECT_FALSE(StartRule(f).enabled) << "no ServerStatus yet";
  f.has_status = true;
  f.phase = kwsim_SERVO_WAITING;
  EXPECT_TRUE(StartRule(f).enabled);
  f.start_outstanding = true;
  EXPECT_FALSE(StartRule(f).enabled);
  f.start_outstanding = false;
  f.phase = kwsim_SERVO_RUNNING;
  EXPECT_FALSE(StartRule(f).enabled);
  EXPECT_NE(StartRule(f).why.find("running"), std::string::npos) << StartRule(f).why;

  f.has_scene = true;
  EXPECT_FALSE(AlignRule(f).enabled);
  EXPECT_NE(AlignRule(f).why.find("no discarded wire"), std::string::npos) << AlignRule(f).why;
  f.discarded_wire = true;
  EXPECT_TRUE(AlignRule(f).enabled);
  f.liveness = Facts::Liveness::kGone;
  EXPECT_FALSE(AlignRule(f).enabled);
  EXPECT_EQ(AlignRule(f).why, "the server is gone");

  GuiModel m;
  m.facts = f;
  m.facts.liveness = Facts::Liveness::kAlive;
  EXPECT_FALSE(RuleFor("xray.custom.primary_deg", m).enabled) << "custom angles need the Custom preset";
  m.preset = XrayPreset::kCustom;
  EXPECT_TRUE(RuleFor("xray.custom.primary_deg", m).enabled);
  EXPECT_TRUE(RuleFor("session.trainee_id", m).enabled);
}

TEST(GuiParams, TheRuntimeParametersOfTheTableWithItsRanges) {
  GuiModel m;
  m.InitParams();
  size_t n = 0;
  const ParameterSpec* specs = ParameterSpecs(&n);
  size_t runtime = 0;
  for (size_t i = 0; i < n; ++i) {
    const ParamSlider* p = m.FindParam(specs[i].name);
    if (!specs[i].runtime) {
      EXPECT_EQ(p, nullptr) << specs[i].name << " is not changeable at run time";
      continue;
    }
    ++runtime;
    ASSERT_NE(p, nullptr) << specs[i].name;
    EXPECT_EQ(p->min, specs[i].min);
    EXPECT_EQ(p->max, specs[i].max);
    EXPECT_FALSE(p->known);
    double lo = 0, hi = 0;
    ASSERT_TRUE(SliderRange(m, "param." + p->name, &lo, &hi));
    EXPECT_EQ(lo, specs[i].min);
    EXPECT_EQ(hi, specs[i].max);
  }
  EXPECT_EQ(m.params.size(), runtime);
  EXPECT_NE(m.FindParam("thrust_scale"), nullptr);
}

bool Overlap(const Rect& a, const Rect& b) {
  return a.x < b.x + b.w && b.x < a.x + a.w && a.y < b.y + b.h && b.y < a.y + a.h;
}

double ToBoundary(const Rect& r, Point2 p) {
  // Distance of p from the rectangle's outline.
  const double dx = std::max({r.x - p.x, 0.0f, p.x - (r.x + r.w)}), dy = std::max({r.y - p.y, 0.0f, p.y - (r.y + r.h)});
  if (dx > 0 || dy > 0) return std::hypot(dx, dy);
  return std::min({p.x - r.x, r.x + r.w - p.x, p.y - r.y, r.y + r.h - p.y});
}

TEST(GuiFsmDiagram, TwelveArrowsOfTable1BetweenTheirBoxesWithLabelsApart) {
  // Paper Table 1 (the IDL's TransitionNumber comments), by number.
  const std::pair<kwsim_DrillState, kwsim_DrillState> table[12] = {
      {kwsim_DRILL_FREE, kwsim_DRILL_POINT_LOCKED},         {kwsim_DRILL_POINT_LOCKED, kwsim_DRILL_AXIS_LOCKED},
      {kwsim_DRILL_AXIS_LOCKED, kwsim_DRILL_FULLY_LOCKED},  {kwsim_DRILL_FULLY_LOCKED, kwsim_DRILL_SHIFT_WIRE},
      {kwsim_DRILL_SHIFT_WIRE, kwsim_DRILL_FREE},           {kwsim_DRILL_FREE, kwsim_DRILL_ALIGN_WIRE},
      {kwsim_DRILL_ALIGN_WIRE, kwsim_DRILL_SHIFT_WIRE},     {kwsim_DRILL_SHIFT_WIRE, kwsim_DRILL_FULLY_LOCKED},
      {kwsim_DRILL_FULLY_LOCKED, kwsim_DRILL_AXIS_LOCKED},  {kwsim_DRILL_AXIS_LOCKED, kwsim_DRILL_POINT_LOCKED},
      {kwsim_DRILL_POINT_LOCKED, kwsim_DRILL_FREE},         {kwsim_DRILL_POINT_LOCKED, kwsim_DRILL_FREE}};
  // The panel's diagram at 1280 x 800 and at 1920 x 1200, labels of the 15 px font.
  for (const Rect area : {Rect{848, 40, 424, 215}, Rect{1272, 40, 636, 322}}) {
    const float lw = 33, lh = 19;
    const FsmLayout L = LayoutFsm(area, lw, lh);
    double worst_end = 0, closest_labels = 1e9;
    for (int n = 1; n <= 12; ++n) {
      const FsmArrow& a = L.arrows[n - 1];
      EXPECT_EQ(a.number, n);
      EXPECT_EQ(a.from, table[n - 1].first) << "#" << n;
      EXPECT_EQ(a.to, table[n - 1].second) << "#" << n;
      EXPECT_EQ(TransitionFrom(n), table[n - 1].first);
      EXPECT_EQ(TransitionTo(n), table[n - 1].second);
      worst_end = std::max({worst_end, ToBoundary(L.nodes[a.from], a.start), ToBoundary(L.nodes[a.to], a.end)});
      for (int s = 0; s < 6; ++s) EXPECT_FALSE(Overlap(a.label, L.nodes[s])) << "#" << n << " label on state " << s;
      for (int k = n + 1; k <= 12; ++k) {
        const Rect& b = L.arrows[k - 1].label;
        EXPECT_FALSE(Overlap(a.label, b)) << "#" << n << " and #" << k << " labels overlap";
        closest_labels = std::min<double>(closest_labels, std::hypot(a.label.cx() - b.cx(), a.label.cy() - b.cy()));
      }
      EXPECT_GE(a.label.x, area.x);
      EXPECT_LE(a.label.x + a.label.w, area.x + area.w);
    }
    for (int s = 0; s < 6; ++s) {
      EXPECT_GE(L.nodes[s].x, area.x);
      EXPECT_LE(L.nodes[s].x + L.nodes[s].w, area.x + area.w);
      EXPECT_GE(L.nodes[s].y, area.y);
      EXPECT_LE(L.nodes[s].y + L.nodes[s].h, area.y + area.h);
      EXPECT_GT(L.nodes[s].w, 1.5 * lw) << "a state's name (\"locked\", 46 px) fits";
      EXPECT_GT(L.nodes[s].h, 1.9 * lh) << "two lines fit";
      for (int t = s + 1; t < 6; ++t) EXPECT_FALSE(Overlap(L.nodes[s], L.nodes[t]));
    }
    std::printf("[gui-fsm] %gx%g: arrow ends at most %.3f px off their boxes; closest label centres %.1f px apart\n", area.w,
                area.h, worst_end, closest_labels);
    EXPECT_LT(worst_end, 0.01);
    EXPECT_GT(closest_labels, lh);
  }
}

std::string ParseError(const std::string& text) {
  try {
    ParseScript(text, "s.json");
  } catch (const ScriptError& e) {
    return e.what();
  }
  return "";
}

TEST(GuiScript, EveryStepKindParsesAndAMalformedOneNamesFileAndStep) {
  const Script s = ParseScript(R"([{"wait_for": "server"}, {"wait_for": "phase", "value": "running", "timeout_s": 5},
      {"wait_s": 0.5}, {"click": "session.start"}, {"hold": "xray.pedal", "for_s": 2.0},
      {"set_text": "session.trainee_id", "value": "t-1"}, {"set_value": "param.thrust_scale", "value": 2.5},
      {"wait_for": "command_readers", "value": 3}, {"screenshot": "/tmp/x.png"}, {"quit": true}])",
                               "ok.json");
  ASSERT_EQ(s.steps.size(), 10u);
  EXPECT_EQ(s.steps[1].text, "running");
  EXPECT_EQ(s.steps[1].timeout_s, 5.0);
  EXPECT_EQ(s.steps[4].number, 2.0);
  EXPECT_EQ(s.steps[6].number, 2.5);
  EXPECT_EQ(s.steps[7].number, 3.0);
  EXPECT_EQ(s.steps[9].kind, ScriptStep::Kind::kQuit);

  EXPECT_EQ(ParseError(R"({"click": "x"})"), "s.json: expected a JSON list of steps, got object");
  EXPECT_EQ(ParseError("[{]"), ParseError("[{]"));  // not JSON: named
  EXPECT_EQ(ParseError("[{]").rfind("s.json: not JSON", 0), 0u) << ParseError("[{]");
  EXPECT_EQ(ParseError(R"([{"wait_s": 1}, {"hold": "xray.pedal"}])"),
            R"(s.json: step 1: "for_s" must be a number in {"hold":"xray.pedal"})");
  EXPECT_EQ(ParseError(R"([{"wait_for": "phase", "value": "started"}])"),
            R"(s.json: step 0: phase "started" is not waiting, running or finished)");
  EXPECT_EQ(ParseError(R"([{"click": "a"}, {"click": "b", "at": 3}])"),
            R"(s.json: step 1: unexpected key "at" in {"at":3,"click":"b"})");
  EXPECT_EQ(ParseError(R"([{"press": "a"}])").rfind("s.json: step 0: no action", 0), 0u);
  EXPECT_EQ(ParseError(R"([{"wait_s": -1}])"), R"(s.json: step 0: "wait_s" -1 is outside [0, 3600])");
  EXPECT_EQ(ParseError(R"([{"quit": false}])"), R"(s.json: step 0: "quit" must be true)");
  EXPECT_EQ(ParseError(R"([{"wait_for": "state", "value": "drilling"}])").rfind("s.json: step 0: state \"drilling\"", 0), 0u);
  try {
    LoadScript("/nonexistent/script.json");
    FAIL();
  } catch (const ScriptError& e) {
    EXPECT_STREQ(e.what(), "/nonexistent/script.json: cannot open the script for reading");
  }
}

// The runner's checks before any touch: a control not drawn, a value outside
// its slider, a text typed in, a wait that times out.
TEST(GuiScript, StepsThatNeedNoImGuiFailOrPassWithTheReasonNamed) {
  GuiModel m;
  m.InitParams();
  ScriptRunner r(ParseScript(R"([{"click": "wire.select.9"}, {"set_value": "param.thrust_scale", "value": 9},
      {"set_text": "session.trainee_id", "value": "alice"}, {"wait_for": "phase", "value": "running", "timeout_s": 1},
      {"set_text": "session.start", "value": "x"}])",
                             "t.json"));
  // A frame drew these controls (as the view records them).
  m.frame = 1;
  m.Record("param.thrust_scale", "thrust_scale", {true, ""}, {10, 10, 100, 48}, true);
  m.Record("session.trainee_id", "trainee id", {true, ""}, {10, 70, 100, 48}, true);
  m.Record("session.start", "Start", {true, ""}, {120, 70, 100, 48}, true);
  std::vector<std::string> lines;
  double t = 0;
  for (int frame = 2; frame < 200 && !r.finished(); ++frame, t += 0.05) {
    m.frame = frame;
    for (auto& [name, c] : m.controls) c.drawn_frame = frame - 1;  // drawn in the last frame
    const MouseInjection inj = r.BeforeFrame(m, t);
    EXPECT_FALSE(inj.active) << "none of these steps touches the screen";
    for (auto& [name, c] : m.controls) c.drawn_frame = frame;
    const auto fx = r.AfterFrame(m, t);
    if (fx.step_done) lines.push_back(fx.message);
  }
  ASSERT_EQ(lines.size(), 5u);
  EXPECT_EQ(lines[0], R"(script t.json step 0 (click "wire.select.9"): FAILED: no control "wire.select.9" is on screen)");
  EXPECT_EQ(lines[1], R"(script t.json step 1 (set_value "param.thrust_scale" to 9): FAILED: value 9 is outside the slider's range [0.5, 5])");
  EXPECT_EQ(lines[2], R"(script t.json step 2 (set_text "session.trainee_id" to "alice"): ok)");
  EXPECT_EQ(m.trainee_id, "alice");
  EXPECT_EQ(lines[3].rfind(R"(script t.json step 3 (wait_for phase running): FAILED: not reached within 1 s (no ServerStatus))", 0), 0u)
      << lines[3];
  EXPECT_EQ(lines[4], R"(script t.json step 4 (set_text "session.start" to "x"): FAILED: "session.start" is not a text field)");
  EXPECT_EQ(r.failures(), 4u);
  EXPECT_EQ(m.script_failures.size(), 4u);
  EXPECT_TRUE(m.pending_values.empty()) << "an out-of-range value never reaches the slider";
}

TEST(GuiStateJson, ControlsLogAndFsmWrittenAtomically) {
  GuiModel m;
  m.frame = 3;
  m.Record("wire.align", "Align wire (#6)", AlignRule(m.facts), {10, 20, 200, 56}, true);
  m.log.Sent(7, kwsim_COMMAND_ALIGN_WIRE, "ALIGN_WIRE last discarded", "wire.align", 1.0);
  m.log.Replied(7, false, "no discarded wire", 1.01);
  m.has_state = true;
  m.state = kwsim_DRILL_AXIS_LOCKED;
  m.fsm_nodes[kwsim_DRILL_AXIS_LOCKED] = {1, 2, 3, 4};
  const std::string path = (std::filesystem::temp_directory_path() / ("kwsim-gui-state-" + std::to_string(getpid()) + ".json")).string();
  WriteJsonAtomically(path, StateJson(m, nullptr));
  std::ifstream in(path);
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j["controls"]["wire.align"]["enabled"], false);
  EXPECT_EQ(j["controls"]["wire.align"]["rect"], nlohmann::json::array({10.0, 20.0, 200.0, 56.0}));
  EXPECT_EQ(j["controls"]["wire.align"]["why_disabled"], "no server: nothing reads kwsim/Command yet");
  EXPECT_EQ(j["commands"][0]["status"], "rejected");
  EXPECT_EQ(j["commands"][0]["reason"], "no discarded wire");
  EXPECT_EQ(j["status_line"]["text"], "ALIGN_WIRE last discarded: rejected: no discarded wire");
  EXPECT_EQ(j["fsm"]["lit"], "Axis locked");
  EXPECT_EQ(j["fsm"]["nodes"][0]["lit"], true);
  // Only the file itself is left (the temporary one was renamed).
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(std::filesystem::temp_directory_path()))
    files += e.path().filename().string().rfind("kwsim-gui-state-" + std::to_string(getpid()), 0) == 0;
  EXPECT_EQ(files, 1);
  std::filesystem::remove(path);
  EXPECT_THROW(WriteJsonAtomically("/nonexistent/dir/state.json", StateJson(m, nullptr)), std::runtime_error);
}

}  // namespace
}  // namespace kwsim::gui
