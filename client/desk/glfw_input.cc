// Keyboard, mouse drag and gamepad polling (glfw_input.h).
#include "client/desk/glfw_input.h"

#include <cmath>
#include <utility>

namespace kwsim::desk {
namespace {

// Sticks rest a little off centre.
double Dead(double v, double zone = 0.15) {
  if (std::abs(v) < zone) return 0.0;
  return (v - std::copysign(zone, v)) / (1.0 - zone);
}
// Triggers read -1 released, +1 pulled.
double Trigger(float v) { return Dead(0.5 * (static_cast<double>(v) + 1.0), 0.05); }

}  // namespace

PolledInput GlfwInput::Poll(double dt_s, double drag_dx_px, double drag_dy_px, double rad_per_px) {
  PolledInput in;
  auto key = [&](int k) { return glfwGetKey(window_, k) == GLFW_PRESS; };
  static const std::pair<int, Action> kKeys[] = {
      {GLFW_KEY_W, Action::kForward},      {GLFW_KEY_S, Action::kBack},        {GLFW_KEY_A, Action::kLeft},
      {GLFW_KEY_D, Action::kRight},        {GLFW_KEY_R, Action::kUp},          {GLFW_KEY_F, Action::kDown},
      {GLFW_KEY_E, Action::kAdvance},      {GLFW_KEY_Q, Action::kRetract},     {GLFW_KEY_LEFT, Action::kYawLeft},
      {GLFW_KEY_RIGHT, Action::kYawRight}, {GLFW_KEY_UP, Action::kPitchUp},    {GLFW_KEY_DOWN, Action::kPitchDown},
      {GLFW_KEY_Z, Action::kRollLeft},     {GLFW_KEY_X, Action::kRollRight},   {GLFW_KEY_SPACE, Action::kDrill},
      {GLFW_KEY_L, Action::kLever},        {GLFW_KEY_LEFT_SHIFT, Action::kFast}, {GLFW_KEY_RIGHT_SHIFT, Action::kFast},
      {GLFW_KEY_LEFT_CONTROL, Action::kFine}, {GLFW_KEY_RIGHT_CONTROL, Action::kFine},
  };
  for (const auto& [k, a] : kKeys)
    if (key(k)) in.held.set(static_cast<size_t>(a));
  bool home_down = key(GLFW_KEY_H);
  in.quit = key(GLFW_KEY_ESCAPE);

  // Mouse drag on a view: right = yaw right (about -z), down = pitch down.
  if (dt_s > 0 && (drag_dx_px != 0 || drag_dy_px != 0))
    in.analog.drag_w_W_radps = (-drag_dx_px * Vec3::UnitZ() - drag_dy_px * Vec3::UnitX()) * (rad_per_px / dt_s);

  for (int j = GLFW_JOYSTICK_1; j <= GLFW_JOYSTICK_LAST; ++j) {
    GLFWgamepadstate g;
    if (!glfwJoystickIsGamepad(j) || !glfwGetGamepadState(j, &g)) continue;
    in.gamepad = glfwGetGamepadName(j) ? glfwGetGamepadName(j) : "gamepad";
    AnalogInput& a = in.analog;
    a.right = Dead(g.axes[GLFW_GAMEPAD_AXIS_LEFT_X]);
    a.forward = -Dead(g.axes[GLFW_GAMEPAD_AXIS_LEFT_Y]);  // stick up reads negative
    a.yaw = -Dead(g.axes[GLFW_GAMEPAD_AXIS_RIGHT_X]);
    a.pitch = -Dead(g.axes[GLFW_GAMEPAD_AXIS_RIGHT_Y]);
    a.up = (g.buttons[GLFW_GAMEPAD_BUTTON_RIGHT_BUMPER] ? 1.0 : 0.0) - (g.buttons[GLFW_GAMEPAD_BUTTON_LEFT_BUMPER] ? 1.0 : 0.0);
    a.roll = (g.buttons[GLFW_GAMEPAD_BUTTON_DPAD_RIGHT] ? 1.0 : 0.0) - (g.buttons[GLFW_GAMEPAD_BUTTON_DPAD_LEFT] ? 1.0 : 0.0);
    a.advance = Trigger(g.axes[GLFW_GAMEPAD_AXIS_LEFT_TRIGGER]) - (g.buttons[GLFW_GAMEPAD_BUTTON_B] ? 1.0 : 0.0);
    a.drill = Trigger(g.axes[GLFW_GAMEPAD_AXIS_RIGHT_TRIGGER]);
    if (g.buttons[GLFW_GAMEPAD_BUTTON_A]) in.held.set(static_cast<size_t>(Action::kLever));
    if (g.buttons[GLFW_GAMEPAD_BUTTON_X]) in.held.set(static_cast<size_t>(Action::kFine));
    home_down = home_down || g.buttons[GLFW_GAMEPAD_BUTTON_Y];
    break;  // the first gamepad only
  }
  in.home_pressed = home_down && !home_was_down_;
  home_was_down_ = home_down;
  return in;
}

}  // namespace kwsim::desk
