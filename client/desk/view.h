// What the desk device's window shows, as plain values (the MuJoCo split:
// this is the abstract scene, ui.cc draws it with ImGui): the layout of the
// two orthogonal force views, the projection of a world vector into each and
// the arrow it becomes, and the figures of the side panel.
//
// Views (the desk's view frame, controls.h): "top" looks down -z with x to
// the right and y up the screen; "front" looks along +y with x to the right
// and z up. An arrow starts at the view's centre; its length is the vector's
// magnitude over `full_scale` (the device's peak) times the ring radius,
// clamped to the ring.
//
// Thread: any. Pure.
#pragma once

#include <string>

#include "common/math/spatial.h"

namespace kwsim::desk {

struct ViewAxes {
  const char* name;
  Vec3 right;  // world direction drawn to the screen's right
  Vec3 up;     // world direction drawn up the screen
};
inline const ViewAxes kTopView{"top (x right, y up)", Vec3::UnitX(), Vec3::UnitY()};
inline const ViewAxes kFrontView{"front (x right, z up)", Vec3::UnitX(), Vec3::UnitZ()};

struct Rect {
  double x = 0, y = 0, w = 0, h = 0;  // pixels, y down from the window's top
  Eigen::Vector2d center() const { return {x + 0.5 * w, y + 0.5 * h}; }
};

struct Layout {
  Rect top, front;  // the two square views
  Rect gauges;      // under the views
  Rect panel;       // the figures and the key map, on the right
  double ring_px = 0;  // radius of the full-scale ring in each view
};

// The layout for a window of w × h pixels.
Layout ComputeLayout(int width_px, int height_px);

// The screen point (pixels, y down) of an arrow for `v` drawn from the
// view's centre; `full_scale` maps to the ring (longer vectors stop there).
Eigen::Vector2d ArrowTip(const ViewAxes& axes, const Rect& view, double ring_px, const Vec3& v, double full_scale);

}  // namespace kwsim::desk
