// PNG → grey GL texture for the X-ray panel.
#include "client/gui/xray_texture.h"

#include <opencv2/imgcodecs.hpp>

namespace kwsim::gui {

GreyTexture::~GreyTexture() {
  if (texture_) glDeleteTextures(1, &texture_);
}

bool GreyTexture::UploadPng(const std::vector<uint8_t>& png, std::string* error) {
  const cv::Mat buf(1, static_cast<int>(png.size()), CV_8UC1, const_cast<uint8_t*>(png.data()));
  const cv::Mat grey = cv::imdecode(buf, cv::IMREAD_GRAYSCALE);
  if (grey.empty() || grey.type() != CV_8UC1) {
    *error = "X-ray image: the PNG (" + std::to_string(png.size()) + " bytes) does not decode";
    return false;
  }
  if (!texture_) {
    glGenTextures(1, &texture_);
    glBindTexture(GL_TEXTURE_2D, texture_);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    // One channel shown as grey: r, r, r, 1.
    const GLint swizzle[4] = {GL_RED, GL_RED, GL_RED, GL_ONE};
    glTexParameteriv(GL_TEXTURE_2D, GL_TEXTURE_SWIZZLE_RGBA, swizzle);
  }
  glBindTexture(GL_TEXTURE_2D, texture_);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glPixelStorei(GL_UNPACK_ROW_LENGTH, static_cast<GLint>(grey.step[0]));
  glTexImage2D(GL_TEXTURE_2D, 0, GL_R8, grey.cols, grey.rows, 0, GL_RED, GL_UNSIGNED_BYTE, grey.data);
  glPixelStorei(GL_UNPACK_ROW_LENGTH, 0);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 4);
  glBindTexture(GL_TEXTURE_2D, 0);
  width_ = grey.cols;
  height_ = grey.rows;
  return true;
}

}  // namespace kwsim::gui
