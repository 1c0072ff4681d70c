// An X server for GL tests: Xvfb on a display number it picks itself
// (-displayfd, so parallel ctest jobs never collide), with Mesa's software
// rasteriser behind GLX. Sets DISPLAY in this process, so GLFW here and
// every child program started afterwards draws on it. Test-only.
#pragma once

#include <string>

namespace kwsim::test {

class Xvfb {
 public:
  // Starts Xvfb with one screen of the given size (24-bit); throws
  // std::runtime_error when Xvfb is missing or does not come up in 10 s.
  explicit Xvfb(int width_px = 1920, int height_px = 1200);
  ~Xvfb();  // stops the server; DISPLAY is restored
  Xvfb(const Xvfb&) = delete;
  Xvfb& operator=(const Xvfb&) = delete;
  const std::string& display() const { return display_; }  // ":N"

 private:
  int pid_ = -1;
  std::string display_;
  std::string previous_display_;
  bool had_display_ = false;
};

}  // namespace kwsim::test
