// The operator's controls, whatever they come from (keyboard, gamepad, a
// script): named actions, held or pressed, plus analog axes, turned into the
// OperatorCommand the publisher integrates (motion.h).
//
// The view frame is the desk's: right = world +x, forward = world +y,
// up = world +z; the window's two views are its top (x right, y up) and
// front (x right, z up) projections, so a key moves the tool the way it
// moves on the screen.
//
// Thread: the input (main) thread. Pure; not real-time (names are strings).
#pragma once

#include <bitset>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "client/desk/motion.h"

namespace kwsim::desk {

enum class Action {
  kForward, kBack, kLeft, kRight, kUp, kDown,  // translate the wire tip in the view frame
  kAdvance, kRetract,                          // along the tool axis
  kYawLeft, kYawRight, kPitchUp, kPitchDown,   // about the view frame's up and right axes, pivot at the tip
  kRollLeft, kRollRight,                       // about the tool axis
  kDrill,                                      // trigger: button + spindle up to the drilling speed
  kLever,                                      // pin-driver lever held
  kFast, kFine,                                // speed modifiers
  kHome,                                       // momentary: go to the planned approach pose
  kCount
};
inline constexpr int kActionCount = static_cast<int>(Action::kCount);
using ActionSet = std::bitset<kActionCount>;

// Script and key-map names ("advance", "drill", "home", ...).
const char* ActionName(Action a);
std::optional<Action> ActionFromName(std::string_view name);
std::string ActionNames();  // "forward, back, ..." for error messages

// Analog input on top of the held actions (gamepad sticks and triggers, the
// mouse): each axis in [-1, 1] of the configured speed, added to the keys'.
struct AnalogInput {
  double right = 0, forward = 0, up = 0, advance = 0;
  double yaw = 0, pitch = 0, roll = 0;
  double drill = 0;                  // trigger, 0..1 of the drilling speed
  Vec3 drag_w_W_radps = Vec3::Zero();  // mouse drag, already a rate
};

struct Speeds {
  double translate_mps = 0.02;
  double advance_mps = 0.005;
  double rate_radps = 0.5;
  double drill_rpm = 1500.0;         // the default scenario's drilling speed
  double fast_factor = 4.0;
  double fine_factor = 0.25;
};

// The motion and buttons part of the command (home and place are the
// caller's): the tool axis is `X_W_cp`'s z, the pivot `free_length_m` along it.
OperatorCommand MakeCommand(const ActionSet& held, const AnalogInput& analog, const Speeds& speeds, const Pose& X_W_cp,
                            double free_length_m);

// The key map as shown in the window, one "keys: what" line each.
const std::vector<std::string>& KeyMapLines();

}  // namespace kwsim::desk
