#include "client/gl/window.h"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <cstdlib>
#include <stdexcept>

namespace kwsim::gl {
namespace {

std::string g_last_glfw_error;

void OnGlfwError(int code, const char* description) {
  g_last_glfw_error = "GLFW error " + std::to_string(code) + ": " + (description ? description : "?");
}

// GLFW is initialised once per X display: when DISPLAY names another
// server than the one GLFW was initialised on (a test starting a new Xvfb),
// it is terminated first. Otherwise it stays up until the process exits, so
// the GL driver is never unloaded while the process runs.
bool g_glfw_up = false;
std::string g_glfw_display;

void InitGlfw() {
  const char* env = std::getenv("DISPLAY");
  const std::string display = env ? env : "";
  if (g_glfw_up && display == g_glfw_display) return;
  if (g_glfw_up) {
    glfwTerminate();
    g_glfw_up = false;
  }
  glfwSetErrorCallback(OnGlfwError);
  if (glfwInit() != GLFW_TRUE) {
    throw std::runtime_error("cannot initialise GLFW (" + g_last_glfw_error + "); DISPLAY=" +
                             (env ? display : std::string("(unset)")) +
                             " — run under an X server, e.g. Xvfb for headless use");
  }
  g_glfw_up = true;
  g_glfw_display = display;
}

}  // namespace

Window::Window(const WindowOptions& o) {
  InitGlfw();
  int monitor_count = 0;
  GLFWmonitor** monitors = glfwGetMonitors(&monitor_count);
  if (o.monitor >= monitor_count) {
    throw std::runtime_error("monitor " + std::to_string(o.monitor) + " does not exist (GLFW sees " +
                             std::to_string(monitor_count) + ")");
  }
  GLFWmonitor* monitor = o.monitor >= 0 ? monitors[o.monitor] : glfwGetPrimaryMonitor();
  glfwDefaultWindowHints();
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
  glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
  glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
  glfwWindowHint(GLFW_VISIBLE, o.visible ? GLFW_TRUE : GLFW_FALSE);
  glfwWindowHint(GLFW_SRGB_CAPABLE, GLFW_FALSE);
  GLFWmonitor* full = nullptr;
  int w = o.width_px, h = o.height_px;
  if (o.fullscreen && o.visible && monitor) {
    const GLFWvidmode* mode = glfwGetVideoMode(monitor);
    full = monitor;
    w = mode->width;
    h = mode->height;
  }
  window_ = glfwCreateWindow(w, h, o.title.c_str(), full, nullptr);
  if (!window_) throw std::runtime_error("cannot create a " + std::to_string(w) + "x" + std::to_string(h) +
                                         " window with an OpenGL 3.3 core context (" + g_last_glfw_error + ")");
  if (!full && o.visible) {
    int x = o.x_px, y = o.y_px;
    if (o.monitor >= 0 && x < 0 && y < 0) glfwGetMonitorPos(monitors[o.monitor], &x, &y);
    if (x >= 0 || y >= 0) glfwSetWindowPos(window_, x < 0 ? 0 : x, y < 0 ? 0 : y);
  }
  glfwMakeContextCurrent(window_);
  glfwSwapInterval(o.vsync && o.visible ? 1 : 0);
}

Window::~Window() { glfwDestroyWindow(window_); }

bool Window::ShouldClose() const { return glfwWindowShouldClose(window_) == GLFW_TRUE; }
void Window::SwapBuffers() { glfwSwapBuffers(window_); }
int Window::framebuffer_width_px() const {
  int w = 0, h = 0;
  glfwGetFramebufferSize(window_, &w, &h);
  return w;
}
int Window::framebuffer_height_px() const {
  int w = 0, h = 0;
  glfwGetFramebufferSize(window_, &w, &h);
  return h;
}

std::string Window::RendererDescription() const {
  auto str = [](GLenum e) {
    const GLubyte* s = glGetString(e);
    return std::string(s ? reinterpret_cast<const char*>(s) : "?");
  };
  return "OpenGL " + str(GL_VERSION) + " · " + str(GL_RENDERER);
}

bool Window::software_renderer() const {
  const std::string r = RendererDescription();
  return r.find("llvmpipe") != std::string::npos || r.find("softpipe") != std::string::npos ||
         r.find("swrast") != std::string::npos;
}

std::vector<std::string> ListMonitors() {
  InitGlfw();
  int n = 0;
  GLFWmonitor** monitors = glfwGetMonitors(&n);
  std::vector<std::string> out;
  for (int i = 0; i < n; ++i) {
    int x = 0, y = 0;
    glfwGetMonitorPos(monitors[i], &x, &y);
    const GLFWvidmode* m = glfwGetVideoMode(monitors[i]);
    const char* name = glfwGetMonitorName(monitors[i]);
    out.push_back(std::to_string(i) + ": " + (name ? name : "?") + " " + std::to_string(m ? m->width : 0) + "x" +
                  std::to_string(m ? m->height : 0) + "+" + std::to_string(x) + "+" + std::to_string(y));
  }
  return out;
}

Framebuffer::Framebuffer(int width_px, int height_px) : width_(width_px), height_(height_px) { Create(); }
Framebuffer::~Framebuffer() { Destroy(); }

void Framebuffer::Resize(int width_px, int height_px) {
  if (width_px == width_ && height_px == height_) return;
  Destroy();
  width_ = width_px;
  height_ = height_px;
  Create();
}

void Framebuffer::Create() {
  if (width_ <= 0 || height_ <= 0) throw std::runtime_error("framebuffer size " + std::to_string(width_) + "x" +
                                                            std::to_string(height_) + " is not positive");
  glGenTextures(1, &texture_);
  glBindTexture(GL_TEXTURE_2D, texture_);
  glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, width_, height_, 0, GL_RGBA, GL_UNSIGNED_BYTE, nullptr);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  glGenRenderbuffers(1, &depth_);
  glBindRenderbuffer(GL_RENDERBUFFER, depth_);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT24, width_, height_);
  glGenFramebuffers(1, &fbo_);
  glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
  glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, texture_, 0);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth_);
  const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  if (status != GL_FRAMEBUFFER_COMPLETE) {
    Destroy();
    throw std::runtime_error("offscreen framebuffer incomplete (status 0x" + std::to_string(status) + ")");
  }
}

void Framebuffer::Destroy() {
  if (fbo_) glDeleteFramebuffers(1, &fbo_);
  if (depth_) glDeleteRenderbuffers(1, &depth_);
  if (texture_) glDeleteTextures(1, &texture_);
  fbo_ = depth_ = texture_ = 0;
}

void Framebuffer::Bind() const {
  glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
  glViewport(0, 0, width_, height_);
}

Image ReadPixels(GLuint fbo, int width_px, int height_px) {
  Image image;
  image.width = width_px;
  image.height = height_px;
  image.rgb.resize(static_cast<size_t>(width_px) * height_px * 3);
  std::vector<uint8_t> bottom_up(image.rgb.size());
  glBindFramebuffer(GL_READ_FRAMEBUFFER, fbo);
  if (fbo == 0) glReadBuffer(GL_BACK);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, width_px, height_px, GL_RGB, GL_UNSIGNED_BYTE, bottom_up.data());
  const size_t row = static_cast<size_t>(width_px) * 3;
  for (int y = 0; y < height_px; ++y) {
    std::copy_n(&bottom_up[static_cast<size_t>(height_px - 1 - y) * row], row, &image.rgb[static_cast<size_t>(y) * row]);
  }
  return image;
}

void WritePng(const std::string& path, const Image& image) {
  cv::Mat rgb(image.height, image.width, CV_8UC3, const_cast<uint8_t*>(image.rgb.data()));
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  if (!cv::imwrite(path, bgr, {cv::IMWRITE_PNG_COMPRESSION, 1})) {
    throw std::runtime_error("cannot write PNG " + path);
  }
}

namespace {
GLuint CompileStage(GLenum stage, const char* source, const char* what) {
  GLuint s = glCreateShader(stage);
  glShaderSource(s, 1, &source, nullptr);
  glCompileShader(s);
  GLint ok = 0;
  glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[2048] = {};
    glGetShaderInfoLog(s, sizeof log, nullptr, log);
    glDeleteShader(s);
    throw std::runtime_error(std::string(what) + ": " + (stage == GL_VERTEX_SHADER ? "vertex" : "fragment") +
                             " shader does not compile: " + log);
  }
  return s;
}
}  // namespace

GLuint CompileProgram(const char* vertex_source, const char* fragment_source, const char* what) {
  const GLuint vs = CompileStage(GL_VERTEX_SHADER, vertex_source, what);
  const GLuint fs = CompileStage(GL_FRAGMENT_SHADER, fragment_source, what);
  GLuint p = glCreateProgram();
  glAttachShader(p, vs);
  glAttachShader(p, fs);
  glLinkProgram(p);
  glDeleteShader(vs);
  glDeleteShader(fs);
  GLint ok = 0;
  glGetProgramiv(p, GL_LINK_STATUS, &ok);
  if (!ok) {
    char log[2048] = {};
    glGetProgramInfoLog(p, sizeof log, nullptr, log);
    glDeleteProgram(p);
    throw std::runtime_error(std::string(what) + ": program does not link: " + log);
  }
  return p;
}

}  // namespace kwsim::gl
