// The fluoroscopy look of a DRR (issue: kwsim-xray), with OpenCV: from the
// line integrals to the intensity a detector sees (I = I0 · exp(−∫μ dl)),
// optional quantum noise, the focal spot's blur and vignetting, then the log
// transform back and a window/level to 8 bits; bone bright as on a
// radiograph, or inverted as many C-arm monitors show it.
//
// Thread: any. Not real-time.
#pragma once

#include <opencv2/core.hpp>
#include <cstdint>

#include "client/xray/drr.h"

namespace kwsim::xray {

struct LookOptions {
  // Window and level on the log image (nepers); window 0: from the image's
  // own range (its 0.5 % and 99.5 % quantiles).
  double window = 0.0;
  double level = 0.0;
  bool invert = false;           // bone dark
  double noise = 0.0;            // quantum noise: σ of I at I0 (0.01 = 1 %); σ ∝ √I
  double focal_blur_px = 0.0;    // Gaussian σ of the focal spot's blur, in pixels
  double vignetting = 0.0;       // intensity lost at the detector's corners (0.2 = 20 %)
  uint64_t seed = 1;             // noise
};

// The log image after the detector effects (CV_32FC1, nepers).
cv::Mat DetectorLog(const LineIntegralImage& image, const LookOptions& look);
// CV_8UC1 for display and PNG.
cv::Mat Fluoroscopy8(const LineIntegralImage& image, const LookOptions& look);

}  // namespace kwsim::xray
