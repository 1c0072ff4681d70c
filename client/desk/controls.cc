// Named actions and their command (controls.h).
#include "client/desk/controls.h"

#include <algorithm>
#include <array>

namespace kwsim::desk {
namespace {

constexpr std::array<const char*, kActionCount> kNames = {
    "forward", "back",     "left",       "right",      "up",        "down", "advance", "retract", "yaw_left", "yaw_right",
    "pitch_up", "pitch_down", "roll_left", "roll_right", "drill", "lever", "fast", "fine", "home"};

double Axis(const ActionSet& held, Action plus, Action minus, double analog) {
  const double keys = (held[static_cast<int>(plus)] ? 1.0 : 0.0) - (held[static_cast<int>(minus)] ? 1.0 : 0.0);
  return std::clamp(keys + analog, -1.0, 1.0);
}

}  // namespace

const char* ActionName(Action a) { return kNames[static_cast<size_t>(a)]; }

std::optional<Action> ActionFromName(std::string_view name) {
  for (int i = 0; i < kActionCount; ++i)
    if (name == kNames[static_cast<size_t>(i)]) return static_cast<Action>(i);
  return std::nullopt;
}

std::string ActionNames() {
  std::string s;
  for (const char* n : kNames) s += (s.empty() ? "" : ", ") + std::string(n);
  return s;
}

OperatorCommand MakeCommand(const ActionSet& held, const AnalogInput& a, const Speeds& sp, const Pose& X_W_cp,
                            double free_length_m) {
  auto on = [&](Action x) { return held[static_cast<int>(x)]; };
  const double scale = (on(Action::kFast) ? sp.fast_factor : 1.0) * (on(Action::kFine) ? sp.fine_factor : 1.0);
  OperatorCommand c;
  c.v_W_mps = sp.translate_mps * scale *
              Vec3(Axis(held, Action::kRight, Action::kLeft, a.right), Axis(held, Action::kForward, Action::kBack, a.forward),
                   Axis(held, Action::kUp, Action::kDown, a.up));
  c.advance_mps = sp.advance_mps * scale * Axis(held, Action::kAdvance, Action::kRetract, a.advance);
  const Vec3 z = X_W_cp.q * Vec3::UnitZ();
  // Yaw left turns counter-clockwise seen from above (+z), pitch up about +x
  // (tips the wire's far end up in the front view), roll right about +z_tool.
  c.w_W_radps = sp.rate_radps * scale *
                    (Axis(held, Action::kYawLeft, Action::kYawRight, a.yaw) * Vec3::UnitZ() +
                     Axis(held, Action::kPitchUp, Action::kPitchDown, a.pitch) * Vec3::UnitX() +
                     Axis(held, Action::kRollRight, Action::kRollLeft, a.roll) * z) +
                a.drag_w_W_radps;
  c.pivot_offset_m = free_length_m;
  const double trigger = std::clamp((on(Action::kDrill) ? 1.0 : 0.0) + a.drill, 0.0, 1.0);
  c.drill_button = trigger > 0.0;
  c.drill_rpm = trigger * sp.drill_rpm;
  c.lever = on(Action::kLever);
  return c;
}

const std::vector<std::string>& KeyMapLines() {
  static const std::vector<std::string> lines = {
      "W / S: forward / back (+y / -y)",
      "A / D: left / right (-x / +x)",
      "R / F: up / down (+z / -z)",
      "E / Q: advance / retract along the wire",
      "arrows, left-drag on a view: yaw / pitch about the tip",
      "Z / X: roll about the wire",
      "Space: drill (button + spindle up)",
      "L: pin-driver lever (held)",
      "H: home (above the planned entry)",
      "Shift: fast x4, Ctrl: fine x0.25",
      "Esc: quit",
      "gamepad: sticks move/turn, LB/RB down/up,",
      "  RT drill, LT advance, B retract, A lever, Y home",
  };
  return lines;
}

}  // namespace kwsim::desk
