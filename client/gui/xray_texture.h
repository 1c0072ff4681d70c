// The X-ray image panel's texture: an XrayImage's PNG decoded with OpenCV
// (cv::imdecode) into a GL_R8 texture whose swizzle shows it grey through
// ImGui's RGBA shader.
//
// Thread: the GUI's main thread (its GL context). Not real-time.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "client/gl/gl.h"

namespace kwsim::gui {

class GreyTexture {
 public:
  GreyTexture() = default;
  ~GreyTexture();
  GreyTexture(const GreyTexture&) = delete;
  GreyTexture& operator=(const GreyTexture&) = delete;

  // Decodes `png` (8-bit grey, or anything OpenCV reads, as grey) and
  // uploads it; false with `error` set when it does not decode.
  bool UploadPng(const std::vector<uint8_t>& png, std::string* error);

  GLuint id() const { return texture_; }
  int width() const { return width_; }
  int height() const { return height_; }

 private:
  GLuint texture_ = 0;
  int width_ = 0, height_ = 0;
};

}  // namespace kwsim::gui
