#include "client/xray/look.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <vector>

namespace kwsim::xray {

cv::Mat DetectorLog(const LineIntegralImage& image, const LookOptions& look) {
  cv::Mat L(image.rows, image.columns, CV_32FC1, const_cast<float*>(image.value.data()));
  const bool effects = look.noise > 0.0 || look.focal_blur_px > 0.0 || look.vignetting > 0.0;
  if (!effects) return L.clone();
  cv::Mat I;
  cv::exp(-L, I);
  if (look.focal_blur_px > 0.0) cv::GaussianBlur(I, I, cv::Size(0, 0), look.focal_blur_px);
  if (look.vignetting > 0.0) {
    const double cx = 0.5 * image.columns, cy = 0.5 * image.rows, r2 = cx * cx + cy * cy;
    for (int j = 0; j < image.rows; ++j) {
      auto* row = I.ptr<float>(j);
      for (int i = 0; i < image.columns; ++i) {
        const double dx = i + 0.5 - cx, dy = j + 0.5 - cy;
        row[i] = static_cast<float>(row[i] * (1.0 - look.vignetting * (dx * dx + dy * dy) / r2));
      }
    }
  }
  if (look.noise > 0.0) {
    cv::RNG rng(look.seed);
    cv::Mat n(I.size(), CV_32FC1);
    rng.fill(n, cv::RNG::NORMAL, 0.0, 1.0);
    cv::Mat s;
    cv::sqrt(cv::max(I, 0.0), s);
    I += look.noise * s.mul(n);
  }
  cv::Mat out;
  cv::log(cv::max(I, 1e-6), out);
  return -out;
}

cv::Mat Fluoroscopy8(const LineIntegralImage& image, const LookOptions& look) {
  const cv::Mat L = DetectorLog(image, look);
  double lo, hi;
  if (look.window > 0.0) {
    lo = look.level - 0.5 * look.window;
    hi = look.level + 0.5 * look.window;
  } else {
    std::vector<float> v(L.begin<float>(), L.end<float>());
    const size_t a = v.size() / 200, b = v.size() - 1 - v.size() / 200;
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(a), v.end());
    lo = v[a];
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(b), v.end());
    hi = v[b];
    if (!(hi > lo)) hi = lo + 1.0;
  }
  cv::Mat out;
  // Bone (a long path, a large integral) bright: 255 at `hi`.
  L.convertTo(out, CV_8UC1, 255.0 / (hi - lo), -255.0 * lo / (hi - lo));
  if (look.invert) out = 255 - out;
  return out;
}

}  // namespace kwsim::xray
