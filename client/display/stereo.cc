#include "client/display/stereo.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace kwsim::display {

StereoMode ParseStereoMode(std::string_view text) {
  for (StereoMode m : {StereoMode::kMono, StereoMode::kLeft, StereoMode::kRight, StereoMode::kSideBySide,
                       StereoMode::kTopBottom, StereoMode::kAnaglyph, StereoMode::kColumns, StereoMode::kRows})
    if (text == ToString(m)) return m;
  throw std::invalid_argument("--stereo '" + std::string(text) +
                              "': expected mono, left, right, side-by-side, top-bottom, anaglyph, columns or rows");
}

const char* ToString(StereoMode m) {
  switch (m) {
    case StereoMode::kMono: return "mono";
    case StereoMode::kLeft: return "left";
    case StereoMode::kRight: return "right";
    case StereoMode::kSideBySide: return "side-by-side";
    case StereoMode::kTopBottom: return "top-bottom";
    case StereoMode::kAnaglyph: return "anaglyph";
    case StereoMode::kColumns: return "columns";
    case StereoMode::kRows: return "rows";
  }
  return "?";
}

void StereoOptions::ValidateOrThrow() const {
  if (!(eye_separation_m >= 0.0 && eye_separation_m <= 0.5))
    throw std::invalid_argument("--eye-separation-mm " + std::to_string(eye_separation_m * 1e3) + ": outside [0, 500]");
  if (!(convergence_m == 0.0 || (convergence_m >= 1e-3 && convergence_m <= 100.0)))
    throw std::invalid_argument("--convergence-mm " + std::to_string(convergence_m * 1e3) +
                                ": outside [1, 100000] (or 0: the distance to the target)");
  if (interleave_phase != 0 && interleave_phase != 1)
    throw std::invalid_argument("--interleave-phase " + std::to_string(interleave_phase) + ": expected 0 or 1");
}

std::vector<EyeSpec> EyesOf(const StereoOptions& o, int w, int h) {
  const double half = 0.5 * o.eye_separation_m * (o.swap_eyes ? -1.0 : 1.0);
  switch (o.mode) {
    case StereoMode::kMono: return {{0, 0.0, w, h}};
    case StereoMode::kLeft: return {{0, -half, w, h}};
    case StereoMode::kRight: return {{0, +half, w, h}};
    case StereoMode::kSideBySide: return {{0, -half, w / 2, h}, {1, +half, w - w / 2, h}};
    case StereoMode::kTopBottom: return {{0, -half, w, h / 2}, {1, +half, w, h - h / 2}};
    case StereoMode::kAnaglyph:
    case StereoMode::kColumns:
    case StereoMode::kRows: return {{0, -half, w, h}, {1, +half, w, h}};
  }
  return {};
}

}  // namespace kwsim::display
