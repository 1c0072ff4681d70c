// kwsim-display's text overlay (Dear ImGui): the FSM state, |force| and
// |torque| against the device limits, depth, rpm, thrust, the last
// transitions, server liveness and the volume hash check. OverlayLines is
// pure (the text as a function of the snapshot); Overlay draws it, built
// once per frame and drawn into each eye's image (the same place in both:
// it sits on the screen plane).
//
// Thread: the GL thread (Overlay); OverlayLines any. Not real-time.
#pragma once

#include <string>
#include <vector>

#include "client/display/scene.h"
#include "client/gl/gl.h"

namespace kwsim::display {

struct FrameFigures {
  double frame_ms = 0.0;
  uint64_t chunks_uploaded = 0;
  const char* stereo = "mono";
  const char* camera = "";
};

std::vector<std::string> OverlayLines(const MirrorSnapshot& s, const FrameFigures& f);

class Overlay {
 public:
  // Creates the ImGui context with its GLFW (installing its callbacks after
  // the window's own, which it chains to) and OpenGL 3 backends.
  explicit Overlay(GLFWwindow* window);
  ~Overlay();
  Overlay(const Overlay&) = delete;
  Overlay& operator=(const Overlay&) = delete;
  // Lays out `lines` for a width × height image (once per frame).
  void Build(const std::vector<std::string>& lines, int width_px, int height_px);
  // Draws the frame's overlay into the bound framebuffer.
  void Render();
  bool wants_mouse() const;
};

}  // namespace kwsim::display
