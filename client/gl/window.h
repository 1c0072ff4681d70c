// The GL clients' window: GLFW with an OpenGL 3.3 core context, visible on
// a chosen monitor (a multi-screen lab gives each instance its own) or
// hidden for headless runs under Xvfb + Mesa, where every frame is drawn
// into an offscreen Framebuffer and read back with ReadPixels.
//
// Thread: the main thread, for every call (GLFW and GL
// contexts are bound to it). Not real-time.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "client/gl/gl.h"

namespace kwsim::gl {

struct WindowOptions {
  std::string title = "kwsim";
  int width_px = 1280;
  int height_px = 720;
  bool visible = true;     // false: a hidden window (headless; render offscreen)
  int monitor = -1;        // index into glfwGetMonitors(); -1: the window manager decides
  bool fullscreen = false; // on `monitor` (the primary one when -1), at its current mode
  int x_px = -1, y_px = -1;  // window position on the desktop; -1: default
  bool vsync = true;
};

class Window {
 public:
  // Throws std::runtime_error naming what failed (no DISPLAY, no GL 3.3
  // context, a monitor index out of range ...).
  explicit Window(const WindowOptions& options);
  ~Window();
  Window(const Window&) = delete;
  Window& operator=(const Window&) = delete;

  GLFWwindow* handle() const { return window_; }
  bool ShouldClose() const;
  void SwapBuffers();
  int framebuffer_width_px() const;
  int framebuffer_height_px() const;
  // "OpenGL 4.5 (Core Profile) Mesa 22.3.6 · llvmpipe (LLVM 15.0.6, 256 bits)"
  std::string RendererDescription() const;
  bool software_renderer() const;  // llvmpipe / softpipe / swrast

 private:
  GLFWwindow* window_ = nullptr;
};

// Names the monitors GLFW sees ("0: DP-1 2560x1440+0+0"), for --list-monitors.
std::vector<std::string> ListMonitors();

// An RGB8 image, rows top to bottom.
struct Image {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;
  const uint8_t* at(int x, int y) const { return &rgb[3 * (static_cast<size_t>(y) * width + x)]; }
};

// An offscreen render target: RGBA8 colour texture + 24-bit depth, optional
// multisampling resolved into the texture by Resolve().
class Framebuffer {
 public:
  Framebuffer(int width_px, int height_px);
  ~Framebuffer();
  Framebuffer(const Framebuffer&) = delete;
  Framebuffer& operator=(const Framebuffer&) = delete;
  void Resize(int width_px, int height_px);
  void Bind() const;  // as draw and read target, viewport set to its size
  GLuint texture() const { return texture_; }
  GLuint id() const { return fbo_; }
  int width_px() const { return width_; }
  int height_px() const { return height_; }

 private:
  void Create();
  void Destroy();
  int width_ = 0, height_ = 0;
  GLuint fbo_ = 0, texture_ = 0, depth_ = 0;
};

// Reads the colour of framebuffer `fbo` (0: the window's) as rows top to bottom.
Image ReadPixels(GLuint fbo, int width_px, int height_px);
// PNG through OpenCV; throws std::runtime_error naming the path.
void WritePng(const std::string& path, const Image& image);

// Compiles and links a program; throws std::runtime_error with the info log
// and the stage that failed.
GLuint CompileProgram(const char* vertex_source, const char* fragment_source, const char* what);

}  // namespace kwsim::gl
