// The GL clients' window under Xvfb + Mesa: a 3.3 core context comes up
// hidden, an offscreen framebuffer is drawn into and read back with the
// rows top to bottom, and a PNG written of it decodes to the same pixels.
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <filesystem>

#include "client/gl/window.h"
#include "tests/support/xvfb.h"

namespace kwsim::gl {
namespace {

TEST(GlWindow, HiddenCoreContextDrawsOffscreenAndReadsBackTopRowFirst) {
  test::Xvfb xvfb;
  Window window({.title = "test", .width_px = 64, .height_px = 48, .visible = false});
  GLint major = 0, minor = 0, profile = 0;
  glGetIntegerv(GL_MAJOR_VERSION, &major);
  glGetIntegerv(GL_MINOR_VERSION, &minor);
  glGetIntegerv(GL_CONTEXT_PROFILE_MASK, &profile);
  std::printf("renderer: %s\n", window.RendererDescription().c_str());
  EXPECT_GE(major * 10 + minor, 33);
  EXPECT_TRUE(profile & GL_CONTEXT_CORE_PROFILE_BIT);
  EXPECT_TRUE(window.software_renderer()) << "the tests expect Mesa's software rasteriser under Xvfb";

  Framebuffer fb(40, 30);
  fb.Bind();
  glClearColor(0.0f, 0.0f, 1.0f, 1.0f);
  glClear(GL_COLOR_BUFFER_BIT);
  // The bottom 10 rows (GL's origin) red: in the image they are the last rows.
  glEnable(GL_SCISSOR_TEST);
  glScissor(0, 0, 40, 10);
  glClearColor(1.0f, 0.0f, 0.0f, 1.0f);
  glClear(GL_COLOR_BUFFER_BIT);
  glDisable(GL_SCISSOR_TEST);
  const Image image = ReadPixels(fb.id(), fb.width_px(), fb.height_px());
  ASSERT_EQ(image.width, 40);
  ASSERT_EQ(image.height, 30);
  EXPECT_EQ(image.at(5, 0)[2], 255);   // top: blue
  EXPECT_EQ(image.at(5, 0)[0], 0);
  EXPECT_EQ(image.at(5, 29)[0], 255);  // bottom: red
  EXPECT_EQ(image.at(5, 29)[2], 0);
  EXPECT_EQ(image.at(5, 19)[2], 255);  // row 19 is the 11th from the bottom: blue
  EXPECT_EQ(image.at(5, 20)[0], 255);  // row 20, the 10th from the bottom: red

  const std::string path = (std::filesystem::temp_directory_path() / "kwsim_gl_window_test.png").string();
  WritePng(path, image);
  cv::Mat back = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_EQ(back.cols, 40);
  EXPECT_EQ(back.at<cv::Vec3b>(29, 5)[2], 255);  // BGR: red at the bottom
  EXPECT_EQ(back.at<cv::Vec3b>(0, 5)[0], 255);   // blue at the top
  std::filesystem::remove(path);
}

TEST(GlWindow, ABadShaderIsRejectedWithItsStageNamed) {
  test::Xvfb xvfb;
  Window window({.width_px = 16, .height_px = 16, .visible = false});
  try {
    CompileProgram("#version 330 core\nvoid main() { gl_Position = vec4(0); }\n",
                   "#version 330 core\nout vec4 c; void main() { c = undefined_thing; }\n", "test program");
    FAIL() << "a fragment shader with an undefined name compiled";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("test program: fragment shader"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace kwsim::gl
