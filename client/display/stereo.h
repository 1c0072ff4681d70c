// Stereo output modes of kwsim-display: which eyes are rendered, at what
// size, and how the composition pass writes each output pixel from them
// (the eye geometry is in camera.h). Output pixels as in camera.h: column
// x from the left, row y from the top of the W × H output image (the PNG).
//
//   mono          one camera (δ = 0) at W × H
//   left, right   one eye (δ = ∓e/2) at W × H: two instances drive the two
//                 projectors of a passive-stereo wall
//   side-by-side  left eye at floor(W/2) × H in the left half, right eye at
//                 (W − floor(W/2)) × H in the right half
//   top-bottom    left eye at W × floor(H/2) in the top half, right eye at
//                 W × (H − floor(H/2)) in the bottom half
//   anaglyph      both at W × H; out = (left.red, right.green, right.blue)
//   columns       both at W × H; column x shows the left eye where
//                 (x + phase) % 2 == 0, else the right eye (lenticular and
//                 parallax-barrier autostereo monitors)
//   rows          the same by row y (counted from the top)
// --swap-eyes exchanges the two eye positions (the left slot then shows
// the eye at +e/2), for a monitor or projector pair wired the other way.
//
// Thread: any; plain values. Not real-time (the parser throws).
#pragma once

#include <string_view>
#include <vector>

namespace kwsim::display {

enum class StereoMode { kMono, kLeft, kRight, kSideBySide, kTopBottom, kAnaglyph, kColumns, kRows };

// "mono", "left", "right", "side-by-side", "top-bottom", "anaglyph",
// "columns", "rows"; throws std::invalid_argument naming the text.
StereoMode ParseStereoMode(std::string_view text);
const char* ToString(StereoMode m);

struct StereoOptions {
  StereoMode mode = StereoMode::kMono;
  double eye_separation_m = 0.063;
  double convergence_m = 0.0;  // 0: the camera's distance to its target
  int interleave_phase = 0;    // 0 or 1
  bool swap_eyes = false;
  // Throws std::invalid_argument naming the option: separation in [0, 0.5] m,
  // convergence 0 or in [1 mm, 100 m], phase 0 or 1.
  void ValidateOrThrow() const;
};

// One eye image to render.
struct EyeSpec {
  int slot = 0;         // 0: the left slot (or the only one), 1: the right slot
  double offset_m = 0;  // δ along the camera's right vector
  int width_px = 0, height_px = 0;
};
// The eyes of `o.mode` for a W × H output, in slot order.
std::vector<EyeSpec> EyesOf(const StereoOptions& o, int width_px, int height_px);

}  // namespace kwsim::display
