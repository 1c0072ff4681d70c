// Layout and arrow geometry of the force views (view.h).
#include "client/desk/view.h"

#include <algorithm>

namespace kwsim::desk {

Layout ComputeLayout(int width_px, int height_px) {
  const double W = width_px, H = height_px, m = 8.0;
  Layout l;
  const double panel_w = std::clamp(0.32 * W, 220.0, 440.0);
  const double gauges_h = 96.0;
  l.panel = {W - panel_w, 0, panel_w, H};
  const double area_w = W - panel_w, area_h = std::max(H - gauges_h, 2 * m + 1);
  const double side = std::max(1.0, std::min(0.5 * area_w, area_h) - 2 * m);
  l.top = {m, m, side, side};
  l.front = {0.5 * area_w + m, m, side, side};
  l.gauges = {m, side + 2 * m, area_w - 2 * m, gauges_h - 2 * m};
  l.ring_px = 0.42 * side;
  return l;
}

Eigen::Vector2d ArrowTip(const ViewAxes& axes, const Rect& view, double ring_px, const Vec3& v, double full_scale) {
  const Eigen::Vector2d c = view.center();
  if (!(full_scale > 0)) return c;
  Eigen::Vector2d d(v.dot(axes.right), -v.dot(axes.up));  // screen y runs down
  d *= ring_px / full_scale;
  if (d.norm() > ring_px) d *= ring_px / d.norm();
  return c + d;
}

}  // namespace kwsim::desk
