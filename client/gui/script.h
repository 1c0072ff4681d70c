// Scripted touches for tests and demos (kwsim-gui --script FILE): a JSON list
// of steps run one after another in the frame loop.
//
//   {"wait_for": "server" | "scene" | "replies" | "gone"}
//   {"wait_for": "phase", "value": "waiting" | "running" | "finished"}
//   {"wait_for": "state", "value": "free" | "point_locked" | ... | "align_wire"}
//   {"wait_for": "enabled", "value": "<control>"}     {"wait_for": "image"}
//   {"wait_for": "command_readers", "value": N}  (N Command readers matched: the
//       server, X-ray clients, a test listening; a Command is volatile)
//       (each wait: optional "timeout_s", default 30)
//   {"wait_s": 0.5}
//   {"click": "<control>"}       {"hold": "<control>", "for_s": 2.0}
//   {"set_text": "<control>", "value": "..."}   {"set_value": "<control>", "value": 2.5}
//   {"screenshot": "PATH"}       {"quit": true}
//
// A click goes through ImGui's own hit-testing: the mouse is put at the
// centre of the control's rectangle as drawn in the last frame, pressed for
// one frame and released the next, so a disabled control does not fire and
// the step fails naming the control and why (a control not on screen fails
// without a click). set_text / set_value act as a touch keyboard would on
// an enabled, visible field (a value outside a slider's range fails).
// A failed step does not stop the script; the program exits 1 at the end.
//
// Thread: the GUI's main thread. Not real-time.
#pragma once

#include <cstddef>
#include <stdexcept>
#include <string>
#include <vector>

#include "client/gui/model.h"

namespace kwsim::gui {

// A malformed script: "<file>: step <i>: <what>" (kwsim-gui exits 2).
struct ScriptError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct ScriptStep {
  enum class Kind { kWaitFor, kWaitS, kClick, kHold, kSetText, kSetValue, kScreenshot, kQuit };
  Kind kind = Kind::kQuit;
  size_t index = 0;      // position in the file, from 0
  std::string target;    // the control, or the wait_for condition
  std::string text;      // set_text's value, wait_for's value, screenshot's path
  double number = 0.0;   // set_value's value, wait_s, hold's for_s
  double timeout_s = 30.0;
  std::string Describe() const;  // `click "session.start"`
};

struct Script {
  std::string path;
  std::vector<ScriptStep> steps;
};

Script ParseScript(const std::string& json_text, const std::string& path);
Script LoadScript(const std::string& path);  // throws ScriptError, also for an unreadable file

// The mouse for one frame: inactive leaves the real one (or none) alone.
struct MouseInjection {
  bool active = false;
  float x = 0, y = 0;
  bool down = false;
};

class ScriptRunner {
 public:
  explicit ScriptRunner(Script script);

  // Before ImGui's frame starts.
  MouseInjection BeforeFrame(GuiModel& m, double now_s);

  struct Effects {
    bool step_done = false;   // a step finished (the state JSON is written)
    std::string screenshot;   // write one of this frame to this path
    bool quit = false;
    std::string message;      // the finished step's line for stdout
  };
  // After the frame was drawn and its commands sent.
  Effects AfterFrame(GuiModel& m, double now_s);

  bool finished() const { return next_ >= script_.steps.size(); }
  size_t next_step() const { return next_; }
  size_t failures() const { return failures_; }
  const Script& script() const { return script_; }

 private:
  enum class Phase { kStart, kDown, kHolding, kUp, kCheck };
  void Finish(GuiModel& m, bool ok, const std::string& why, Effects* fx);
  bool WaitMet(const ScriptStep& s, const GuiModel& m, std::string* now_is) const;

  Script script_;
  size_t next_ = 0;
  Phase phase_ = Phase::kStart;
  double started_s_ = 0.0;
  uint64_t fired_before_ = 0;
  bool enabled_before_ = false;
  std::string why_before_;
  float x_ = 0, y_ = 0;
  uint64_t active_frames_ = 0;
  uint64_t held_frames_ = 0;  // frames the touch was down
  size_t failures_ = 0;
  std::string pending_failure_;  // a check made before the frame, reported after it
};

// The slider range of a control (param.<name> from the parameter table, the
// custom C-arm angles in degrees); false when `control` is not a slider.
bool SliderRange(const GuiModel& m, const std::string& control, double* min, double* max);
// The text a text field edits; nullptr when `control` is not one.
std::string* TextField(GuiModel& m, const std::string& control);

}  // namespace kwsim::gui
