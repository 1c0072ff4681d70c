// Scripted operator input for kwsim-desk-device (--script FILE): a JSON
// timeline of steps, fed through the same held-action set as the keyboard,
// so a script exercises the real integration and the 1 kHz publisher.
//
// The file is an array of steps (or {"steps": [...]}); each step is one
// object with one verb:
//   {"wait_for": "scene" | "trusted" | "home", "timeout_s": 30}
//       scene: the Scene and a ToolState arrived and the device publishes;
//       trusted: ToolState.device_health is OK; home: a Home motion ended
//   {"press": "home" | action | [actions]}   home is momentary, others stay held
//   {"hold": action | [actions], "for_s": T}  held for T seconds, then released
//   {"release": action | [actions] | "all"}
//   {"wait_for_state": "Axis locked", "timeout_s": 20}  FSM state from ToolState
//   {"wait_s": 0.5}
//   {"quit": true}
// A malformed file is a ScriptError naming the file and the step index; a
// wait that times out fails the run (exit 1) naming what was seen.
//
// Thread: the main thread. Not real-time.
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

#include "client/desk/controls.h"

namespace kwsim::desk {

class ScriptError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct ScriptStep {
  enum class Kind { kWaitFor, kPress, kHold, kRelease, kWaitForState, kWaitS, kQuit };
  Kind kind = Kind::kWaitS;
  ActionSet actions;       // press, hold, release
  bool home = false;       // press: home
  double seconds = 0.0;    // hold: for_s; wait_s
  double timeout_s = 30.0; // wait_for, wait_for_state
  std::string target;      // wait_for: scene | trusted | home; wait_for_state: the state's name
};

struct Script {
  std::string path;
  std::vector<ScriptStep> steps;
};

// Throws ScriptError "FILE: steps[i]: what is wrong" (or "FILE: ..." for the
// file as a whole: unreadable, not JSON, no steps).
Script ParseScript(const std::string& text, const std::string& path);
Script LoadScript(const std::string& path);

// What the runner sees of the world each frame.
struct ScriptWorld {
  double now_s = 0.0;
  bool scene = false;
  bool trusted = false;
  bool home_done = false;  // the last Home press was taken up and its motion ended
  std::string state;       // FSM state name from ToolState ("" before one)
};

class ScriptRunner {
 public:
  enum class Outcome { kRunning, kFinished, kQuit, kFailed };
  explicit ScriptRunner(Script script) : script_(std::move(script)) {}

  // Advances through every step whose condition holds now; sets the held
  // actions and counts Home presses into *home_presses.
  Outcome Update(const ScriptWorld& w, ActionSet* held, uint32_t* home_presses);
  const std::string& failure() const { return failure_; }
  size_t step() const { return index_; }
  size_t steps() const { return script_.steps.size(); }
  std::string Describe() const;  // "step 3/9: hold advance" for the window

 private:
  Script script_;
  size_t index_ = 0;
  bool step_started_ = false;
  double step_t0_s_ = 0.0;
  std::string failure_;
};

}  // namespace kwsim::desk
