// Keyboard, mouse and gamepad of the desk device's window, polled each frame
// into the held actions and analog axes of controls.h (key map: KeyMapLines).
//
// Thread: the main thread (GLFW). Not real-time.
#pragma once

#include <string>

#include "client/desk/controls.h"
#include "client/gl/gl.h"

namespace kwsim::desk {

struct PolledInput {
  ActionSet held;
  AnalogInput analog;
  bool home_pressed = false;  // an edge: H or the gamepad's Y went down this frame
  bool quit = false;          // Esc
  std::string gamepad;        // its name, "" when none
};

class GlfwInput {
 public:
  explicit GlfwInput(GLFWwindow* window) : window_(window) {}
  // `drag_px`: the mouse's motion over the views this frame while the left
  // button is held there (ImGui tells); turned into a rate over dt_s.
  PolledInput Poll(double dt_s, double drag_dx_px, double drag_dy_px, double rad_per_px);

 private:
  GLFWwindow* window_;
  bool home_was_down_ = false;
};

}  // namespace kwsim::desk
