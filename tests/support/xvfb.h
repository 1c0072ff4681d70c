// An X server for GL tests: Xvfb on a display number it picks itself
// (-displayfd, so parallel ctest jobs never collide), with Mesa's software
// rasteriser behind GLX. Sets DISPLAY in this process, so GLFW here and
// every child program started afterwards draws on it. One server per test
// process: the first Xvfb object starts it, it lives until the process
// exits (GLFW stays initialised on one display for the process' life).
// Test-only.
#pragma once

#include <string>

namespace kwsim::test {

class Xvfb {
 public:
  // Starts Xvfb (the first time) with one screen of 1920x1200x24; throws
  // std::runtime_error when Xvfb is missing or does not come up in 10 s.
  Xvfb();
  Xvfb(const Xvfb&) = delete;
  Xvfb& operator=(const Xvfb&) = delete;
  const std::string& display() const;  // ":N"
};

}  // namespace kwsim::test
