// FSM diagram geometry: boxes on a 3 x 2 ring, arrows clipped to the boxes.
#include "client/gui/fsm_diagram.h"

#include <algorithm>
#include <cmath>

namespace kwsim::gui {
namespace {

struct Edge {
  kwsim_DrillState from, to;
  float offset;  // across the line between the boxes, in units of the lane spacing
  float at;      // where along the visible segment the label sits (0..1)
};

// Table 1; lane offsets keep the pairs (and #1, #11, #12) apart, so that
// their labels, each on its own line, never share a spot.
constexpr Edge kEdges[12] = {
    {kwsim_DRILL_FREE, kwsim_DRILL_POINT_LOCKED, 1.0f, 0.5f},           // #1
    {kwsim_DRILL_POINT_LOCKED, kwsim_DRILL_AXIS_LOCKED, 0.5f, 0.5f},    // #2
    {kwsim_DRILL_AXIS_LOCKED, kwsim_DRILL_FULLY_LOCKED, 1.0f, 0.5f},    // #3
    {kwsim_DRILL_FULLY_LOCKED, kwsim_DRILL_SHIFT_WIRE, 0.5f, 0.5f},     // #4
    {kwsim_DRILL_SHIFT_WIRE, kwsim_DRILL_FREE, 0.0f, 0.5f},             // #5
    {kwsim_DRILL_FREE, kwsim_DRILL_ALIGN_WIRE, 0.0f, 0.5f},             // #6
    {kwsim_DRILL_ALIGN_WIRE, kwsim_DRILL_SHIFT_WIRE, 0.0f, 0.5f},       // #7
    {kwsim_DRILL_SHIFT_WIRE, kwsim_DRILL_FULLY_LOCKED, -0.5f, 0.5f},    // #8
    {kwsim_DRILL_FULLY_LOCKED, kwsim_DRILL_AXIS_LOCKED, -1.0f, 0.5f},   // #9
    {kwsim_DRILL_AXIS_LOCKED, kwsim_DRILL_POINT_LOCKED, -0.5f, 0.5f},   // #10
    {kwsim_DRILL_POINT_LOCKED, kwsim_DRILL_FREE, 0.0f, 0.5f},           // #11
    {kwsim_DRILL_POINT_LOCKED, kwsim_DRILL_FREE, -1.0f, 0.5f},          // #12
};

// Ring positions (column, row).
constexpr int kColumn[6] = {0, 1, 2, 2, 1, 0};  // Free, Point, Axis, Fully, Shift, Align
constexpr int kRow[6] = {0, 0, 0, 1, 1, 1};

// Where the ray from the box centre c along unit d leaves the box.
Point2 Exit(const Rect& r, Point2 c, Point2 d) {
  const float hx = 0.5f * r.w, hy = 0.5f * r.h;
  // A ray that starts off-centre (a lane) still leaves through the box side.
  float t = 1e9f;
  if (std::abs(d.x) > 1e-6f) t = std::min(t, ((d.x > 0 ? r.cx() + hx : r.cx() - hx) - c.x) / d.x);
  if (std::abs(d.y) > 1e-6f) t = std::min(t, ((d.y > 0 ? r.cy() + hy : r.cy() - hy) - c.y) / d.y);
  return {c.x + t * d.x, c.y + t * d.y};
}

}  // namespace

kwsim_DrillState TransitionFrom(int number) { return kEdges[number - 1].from; }
kwsim_DrillState TransitionTo(int number) { return kEdges[number - 1].to; }

FsmLayout LayoutFsm(const Rect& area, float label_w, float label_h) {
  FsmLayout out;
  const float col_w = area.w / 3.0f, row_h = area.h / 2.0f;
  // Columns leave a label and a half between boxes; rows room for two lines of arrows.
  const float node_w = std::min(col_w - 1.5f * label_w, 4.0f * label_w), node_h = std::min(0.42f * row_h, 3.4f * label_h);
  for (int s = 0; s < 6; ++s) {
    const float cx = area.x + (kColumn[s] + 0.5f) * col_w;
    // Rows sit a little inside the area so the outer labels fit.
    const float cy = area.y + (kRow[s] == 0 ? 0.27f : 0.73f) * area.h;
    out.nodes[s] = {cx - 0.5f * node_w, cy - 0.5f * node_h, node_w, node_h};
  }
  const float lane = 1.05f * label_h;  // lanes one label apart
  for (int n = 1; n <= 12; ++n) {
    const Edge& e = kEdges[n - 1];
    const Rect& a = out.nodes[e.from];
    const Rect& b = out.nodes[e.to];
    // Lanes are across the pair's canonical direction (lower state first), so
    // the two directions of one pair land on opposite sides.
    const bool forward = e.from < e.to;
    const Rect& lo = forward ? a : b;
    const Rect& hi = forward ? b : a;
    Point2 d{hi.cx() - lo.cx(), hi.cy() - lo.cy()};
    const float len = std::hypot(d.x, d.y);
    d = {d.x / len, d.y / len};
    const Point2 perp{-d.y, d.x};
    // A lane stays inside both boxes (the arrow leaves through a side).
    const float half = std::abs(d.x) > std::abs(d.y) ? 0.5f * node_h : 0.5f * node_w;
    const float off = std::clamp(e.offset * lane, -(half - 3.0f), half - 3.0f);
    const Point2 ca{a.cx() + perp.x * off, a.cy() + perp.y * off};
    const Point2 cb{b.cx() + perp.x * off, b.cy() + perp.y * off};
    Point2 dir{cb.x - ca.x, cb.y - ca.y};
    const float l2 = std::hypot(dir.x, dir.y);
    dir = {dir.x / l2, dir.y / l2};
    FsmArrow& arrow = out.arrows[n - 1];
    arrow.number = n;
    arrow.from = e.from;
    arrow.to = e.to;
    arrow.start = Exit(a, ca, dir);
    arrow.end = Exit(b, cb, {-dir.x, -dir.y});
    const float t = e.at;
    const Point2 m{arrow.start.x + t * (arrow.end.x - arrow.start.x), arrow.start.y + t * (arrow.end.y - arrow.start.y)};
    // The label sits on its line (drawn over it on a backing box).
    arrow.label = {m.x - 0.5f * label_w, m.y - 0.5f * label_h, label_w, label_h};
  }
  return out;
}

}  // namespace kwsim::gui
