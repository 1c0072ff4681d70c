#include "client/report/plots.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace kwsim::report {
namespace {

constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
constexpr double kTextScale = 0.45;
constexpr double kTitleScale = 0.6;
const cv::Scalar kInk(30, 30, 30);
const cv::Scalar kGridColor(225, 225, 225);

std::string TickText(double v, double step) {
  // As many decimals as the step needs; -0 printed as 0.
  const int decimals = step >= 1.0 ? 0 : std::min(6, static_cast<int>(std::ceil(-std::log10(step) - 1e-9)));
  if (std::abs(v) < step * 1e-6) v = 0.0;
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

cv::Size TextSize(const std::string& s, double scale) {
  int base = 0;
  return cv::getTextSize(s, kFont, scale, 1, &base);
}

std::vector<double> Scaled(const std::vector<double>& v, double k) {
  std::vector<double> out(v.size());
  for (size_t i = 0; i < v.size(); ++i) out[i] = v[i] * k;
  return out;
}

AxisRange TimeRange(const Series& s) {
  if (s.size() == 0) return NiceRange(0.0, 1.0);
  return NiceRange(s.sim_time_s.front(), s.sim_time_s.back());
}

// The FSM state as background bands, runs of equal state merged.
void StateBands(Plot& p, const Series& s) {
  for (size_t i = 0; i + 1 < s.size();) {
    size_t j = i + 1;
    while (j + 1 < s.size() && s.state[j] == s.state[i]) ++j;
    p.Band(s.sim_time_s[i], s.sim_time_s[j], StateColor(s.state[i]));
    i = j;
  }
  std::vector<bool> seen(6, false);
  for (int st : s.state)
    if (st >= 0 && st < 6) seen[st] = true;
  for (int st = 0; st < 6; ++st)
    if (seen[st]) p.LegendEntry(StateName(st), StateColor(st));
}

void TransitionMarks(Plot& p, const AttemptReport& a) {
  for (const auto& t : a.transitions) {
    char label[16];  // snprintf: GCC 12 warns falsely (-Wrestrict) on "#" + std::to_string
    std::snprintf(label, sizeof label, "#%d", t.number);
    p.VLine(t.sim_time_s, kTransitionColor, label);
  }
}

}  // namespace

AxisRange NiceRange(double lo, double hi, int target_ticks) {
  if (!std::isfinite(lo) || !std::isfinite(hi)) lo = 0.0, hi = 1.0;
  if (hi <= lo) hi = lo + 1.0;
  const double raw = (hi - lo) / std::max(1, target_ticks);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = 10.0 * mag;
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (m * mag >= raw * (1.0 - 1e-9)) {
      step = m * mag;
      break;
    }
  }
  AxisRange r;
  r.step = step;
  r.lo = std::floor(lo / step + 1e-9) * step;
  r.hi = std::ceil(hi / step - 1e-9) * step;
  if (r.hi <= r.lo) r.hi = r.lo + step;
  return r;
}

AxisRange DataRange(const std::vector<double>& values, double scale) {
  double lo = 0.0, hi = 0.0;
  for (double v : values) {
    if (!std::isfinite(v)) continue;
    lo = std::min(lo, v * scale);
    hi = std::max(hi, v * scale);
  }
  const double span = hi - lo;
  if (span <= 0.0) return NiceRange(0.0, 1.0);
  if (hi > 0.0) hi += 0.05 * span;
  if (lo < 0.0) lo -= 0.05 * span;
  return NiceRange(lo, hi);
}

cv::Scalar StateColor(int s) {
  static const cv::Scalar kColors[6] = {
      {245, 245, 245},  // Free: light grey
      {200, 235, 255},  // Point locked: light orange
      {205, 240, 205},  // Axis locked: light green
      {235, 215, 200},  // Fully locked: light blue
      {235, 205, 235},  // Shift wire: light violet
      {200, 245, 245},  // Align wire: light yellow
  };
  return s >= 0 && s < 6 ? kColors[s] : cv::Scalar(255, 255, 255);
}

cv::Scalar SeriesColor(size_t i) {
  static const cv::Scalar kPalette[8] = {kAxialForceColor, {40, 40, 200},  {40, 150, 40}, {30, 120, 230},
                                         {150, 40, 150},   {120, 120, 0}, {0, 0, 0},     {100, 60, 160}};
  return kPalette[i % 8];
}

Plot::Plot(PlotSize size, std::string title, std::string x_label, std::string y_label, Margins margins)
    : img_(std::max(size.height_px, 100), std::max(size.width_px, 200), CV_8UC3, kBackground),
      size_{img_.cols, img_.rows},
      m_(margins),
      title_(std::move(title)),
      x_label_(std::move(x_label)),
      y_label_(std::move(y_label)) {}

void Plot::SetY2(const AxisRange& r, std::string label) {
  y2_ = r;
  y2_label_ = std::move(label);
  has_y2_ = true;
}

void Plot::SetYCategories(std::vector<std::string> names) {
  categories_ = std::move(names);
  y_ = {-0.5, static_cast<double>(categories_.size()) - 0.5, 1.0};
}

int Plot::Col(double x) const {
  const double w = size_.width_px - m_.left - m_.right;
  return m_.left + cvRound((x - x_.lo) / (x_.hi - x_.lo) * w);
}
int Plot::Row(double y) const {
  const double h = size_.height_px - m_.top - m_.bottom;
  return m_.top + cvRound((y_.hi - y) / (y_.hi - y_.lo) * h);
}
int Plot::Row2(double y) const {
  const double h = size_.height_px - m_.top - m_.bottom;
  return m_.top + cvRound((y2_.hi - y) / (y2_.hi - y2_.lo) * h);
}

void Plot::Band(double x0, double x1, const cv::Scalar& color) {
  const int c0 = std::clamp(Col(x0), m_.left, size_.width_px - m_.right);
  const int c1 = std::clamp(Col(x1), m_.left, size_.width_px - m_.right);
  if (c1 <= c0) return;
  cv::rectangle(img_, cv::Point(c0, m_.top), cv::Point(c1, size_.height_px - m_.bottom), color, cv::FILLED);
}

void Plot::Grid() {
  const int x0 = m_.left, x1 = size_.width_px - m_.right, y0 = m_.top, y1 = size_.height_px - m_.bottom;
  for (double x = x_.lo; x <= x_.hi + x_.step * 1e-6; x += x_.step)
    cv::line(img_, cv::Point(Col(x), y0), cv::Point(Col(x), y1), kGridColor, 1);
  for (double y = y_.lo; y <= y_.hi + y_.step * 1e-6; y += y_.step)
    cv::line(img_, cv::Point(x0, Row(y)), cv::Point(x1, Row(y)), kGridColor, 1);
}

void Plot::Line(const std::vector<double>& x, const std::vector<double>& y, const cv::Scalar& color,
                const std::string& legend, bool right_axis, int thickness) {
  const size_t n = std::min(x.size(), y.size());
  std::vector<cv::Point> pts;
  pts.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    if (!std::isfinite(x[i]) || !std::isfinite(y[i])) continue;
    pts.emplace_back(Col(x[i]), right_axis ? Row2(y[i]) : Row(y[i]));
  }
  // Clip to the data area so a line never paints the axes' labels.
  cv::Mat area = img_(cv::Rect(m_.left, m_.top, size_.width_px - m_.left - m_.right + 1,
                               size_.height_px - m_.top - m_.bottom + 1));
  for (auto& p : pts) p -= cv::Point(m_.left, m_.top);
  if (pts.size() == 1) cv::circle(area, pts[0], thickness, color, cv::FILLED, cv::LINE_8);
  if (pts.size() >= 2) cv::polylines(area, pts, false, color, thickness, cv::LINE_8);
  if (!legend.empty()) legend_.push_back({legend, color});
}

void Plot::HBar(double x0, double x1, double y, int half_height_px, const cv::Scalar& color) {
  const int c0 = std::clamp(Col(x0), m_.left, size_.width_px - m_.right);
  const int c1 = std::clamp(Col(x1), m_.left, size_.width_px - m_.right);
  const int r = Row(y);
  cv::rectangle(img_, cv::Point(c0, r - half_height_px), cv::Point(std::max(c1, c0 + 1), r + half_height_px), color,
                cv::FILLED);
}

void Plot::VLine(double x, const cv::Scalar& color, const std::string& label) {
  const int c = Col(x);
  if (c < m_.left || c > size_.width_px - m_.right) return;
  cv::line(img_, cv::Point(c, m_.top), cv::Point(c, size_.height_px - m_.bottom), color, 1, cv::LINE_8);
  if (!label.empty()) {
    // Staggered in three rows so that close transitions stay readable.
    const int row = m_.top + 12 + 13 * (vline_count_++ % 3);
    cv::putText(img_, label, cv::Point(c + 2, row), kFont, 0.4, color, 1, cv::LINE_AA);
  }
}

const cv::Mat& Plot::Finish() {
  const int x0 = m_.left, x1 = size_.width_px - m_.right, y0 = m_.top, y1 = size_.height_px - m_.bottom;
  cv::rectangle(img_, cv::Point(x0, y0), cv::Point(x1, y1), kInk, 1);
  // x ticks and labels.
  for (double x = x_.lo; x <= x_.hi + x_.step * 1e-6; x += x_.step) {
    const int c = Col(x);
    cv::line(img_, cv::Point(c, y1), cv::Point(c, y1 + 5), kInk, 1);
    const std::string t = TickText(x, x_.step);
    const cv::Size ts = TextSize(t, kTextScale);
    cv::putText(img_, t, cv::Point(c - ts.width / 2, y1 + 8 + ts.height), kFont, kTextScale, kInk, 1, cv::LINE_AA);
  }
  {
    const cv::Size ts = TextSize(x_label_, kTextScale);
    cv::putText(img_, x_label_, cv::Point((x0 + x1 - ts.width) / 2, size_.height_px - 8), kFont, kTextScale, kInk, 1,
                cv::LINE_AA);
  }
  // y ticks and labels (numbers or categories).
  auto y_ticks = [&](const AxisRange& r, bool right, auto row_of) {
    // Categories sit on whole numbers, the range's ends half a step off.
    const double first = !right && !categories_.empty() ? 0.0 : r.lo;
    for (double y = first; y <= r.hi + r.step * 1e-6; y += r.step) {
      const int rr = row_of(y);
      const int tick_x = right ? x1 : x0 - 5;
      cv::line(img_, cv::Point(tick_x, rr), cv::Point(tick_x + 5, rr), kInk, 1);
      std::string t;
      if (!right && !categories_.empty()) {
        const long k = std::lround(y);
        if (k < 0 || k >= static_cast<long>(categories_.size())) continue;
        t = categories_[k];
      } else {
        t = TickText(y, r.step);
      }
      const cv::Size ts = TextSize(t, kTextScale);
      const int tx = right ? x1 + 8 : x0 - 8 - ts.width;
      cv::putText(img_, t, cv::Point(tx, rr + ts.height / 2), kFont, kTextScale, kInk, 1, cv::LINE_AA);
    }
  };
  y_ticks(y_, false, [&](double y) { return Row(y); });
  if (has_y2_) y_ticks(y2_, true, [&](double y) { return Row2(y); });
  // Axis titles: written horizontally then rotated into the margin.
  auto vertical_label = [&](const std::string& s, bool right) {
    if (s.empty()) return;
    const cv::Size ts = TextSize(s, kTextScale);
    cv::Mat t(ts.height + 8, ts.width + 4, CV_8UC3, kBackground);
    cv::putText(t, s, cv::Point(2, ts.height + 2), kFont, kTextScale, kInk, 1, cv::LINE_AA);
    cv::Mat r;
    cv::rotate(t, r, right ? cv::ROTATE_90_CLOCKWISE : cv::ROTATE_90_COUNTERCLOCKWISE);
    const int cx = right ? size_.width_px - r.cols - 2 : 2;
    const int cy = std::max(0, (y0 + y1 - r.rows) / 2);
    if (cy + r.rows <= img_.rows && cx + r.cols <= img_.cols) r.copyTo(img_(cv::Rect(cx, cy, r.cols, r.rows)));
  };
  vertical_label(y_label_, false);
  if (has_y2_) vertical_label(y2_label_, true);
  // Title.
  {
    const cv::Size ts = TextSize(title_, kTitleScale);
    cv::putText(img_, title_, cv::Point((size_.width_px - ts.width) / 2, 24), kFont, kTitleScale, kInk, 1, cv::LINE_AA);
  }
  // Legend: one row per entry, top right inside the data area.
  if (!legend_.empty()) {
    int w = 0;
    for (const auto& e : legend_) w = std::max(w, TextSize(e.text, kTextScale).width);
    const int row_h = 16, bw = w + 34, bh = row_h * static_cast<int>(legend_.size()) + 8;
    const int lx = x1 - bw - 6, ly = y0 + 48;
    cv::rectangle(img_, cv::Point(lx, ly), cv::Point(lx + bw, ly + bh), kBackground, cv::FILLED);
    cv::rectangle(img_, cv::Point(lx, ly), cv::Point(lx + bw, ly + bh), kInk, 1);
    for (size_t i = 0; i < legend_.size(); ++i) {
      const int yy = ly + 6 + row_h * static_cast<int>(i);
      cv::rectangle(img_, cv::Point(lx + 6, yy + 2), cv::Point(lx + 24, yy + 11), legend_[i].color, cv::FILLED);
      cv::putText(img_, legend_[i].text, cv::Point(lx + 30, yy + 11), kFont, kTextScale, kInk, 1, cv::LINE_AA);
    }
  }
  return img_;
}

cv::Mat PlotAxialForce(const AttemptReport& a, PlotSize size) {
  const Series& s = a.series;
  Plot p(size, "Axial force and FSM state (cf. paper Fig. 6)", "sim time (s)", "axial force (N)");
  p.SetX(TimeRange(s));
  p.SetY(DataRange(s.axial_force_N));
  StateBands(p, s);
  p.Grid();
  TransitionMarks(p, a);
  p.Line(s.sim_time_s, s.axial_force_N, kAxialForceColor, "axial force (N)");
  return p.Finish().clone();
}

cv::Mat PlotTimeline(const AttemptReport& a, PlotSize size) {
  const Series& s = a.series;
  Margins m;
  m.left = 120;
  Plot p(size, "FSM timeline", "sim time (s)", "", m);
  p.SetX(TimeRange(s));
  std::vector<std::string> names;
  for (int st = 0; st < 6; ++st) names.push_back(StateName(st));
  p.SetYCategories(names);
  p.Grid();
  for (size_t i = 0; i + 1 < s.size();) {
    size_t j = i + 1;
    while (j + 1 < s.size() && s.state[j] == s.state[i]) ++j;
    const cv::Scalar c = StateColor(s.state[i]);
    p.HBar(s.sim_time_s[i], s.sim_time_s[j], s.state[i], 12, c * 0.75);
    i = j;
  }
  TransitionMarks(p, a);
  return p.Finish().clone();
}

cv::Mat PlotWrench(const AttemptReport& a, PlotSize size) {
  const Series& s = a.series;
  Plot p(size, "Rendered wrench", "sim time (s)", "|F| (N)");
  p.SetX(TimeRange(s));
  p.SetY(DataRange(s.force_N));
  p.SetY2(DataRange(s.torque_Nm, 1e3), "|T| (mN m)");
  p.Grid();
  TransitionMarks(p, a);
  p.Line(s.sim_time_s, s.force_N, kAxialForceColor, "|F| (N)");
  p.Line(s.sim_time_s, Scaled(s.torque_Nm, 1e3), kTorqueColor, "|T| (mN m, right axis)", true);
  return p.Finish().clone();
}

cv::Mat PlotFeedThrust(const AttemptReport& a, PlotSize size) {
  const Series& s = a.series;
  Plot p(size, "Feed rate (Eq 12) and thrust", "sim time (s)", "feed rate (mm/s)");
  p.SetX(TimeRange(s));
  p.SetY(DataRange(s.feed_rate_mps, 1e3));
  p.SetY2(DataRange(s.thrust_N), "thrust (N)");
  p.Grid();
  TransitionMarks(p, a);
  p.Line(s.sim_time_s, Scaled(s.feed_rate_mps, 1e3), kAxialForceColor, "feed rate (mm/s)");
  p.Line(s.sim_time_s, s.thrust_N, kThrustColor, "thrust (N, right axis)", true);
  return p.Finish().clone();
}

cv::Mat PlotDepth(const AttemptReport& a, PlotSize size) {
  const Series& s = a.series;
  Plot p(size, "Tip depth past the entry", "sim time (s)", "depth (mm)");
  p.SetX(TimeRange(s));
  p.SetY(DataRange(s.depth_m, 1e3));
  StateBands(p, s);
  p.Grid();
  TransitionMarks(p, a);
  p.Line(s.sim_time_s, Scaled(s.depth_m, 1e3), kAxialForceColor, "depth (mm)");
  return p.Finish().clone();
}

cv::Mat PlotLoad(const AttemptReport& a, PlotSize size) {
  const Series& s = a.series;
  Plot p(size, "Device continuous load and force limit", "sim time (s)", "continuous load (0..1)");
  p.SetX(TimeRange(s));
  p.SetY({0.0, 1.0, 0.2});
  p.SetY2(DataRange(s.force_limit_N), "force limit (N)");
  p.Grid();
  p.Line(s.sim_time_s, s.continuous_load, kAxialForceColor, "continuous load");
  p.Line(s.sim_time_s, s.force_limit_N, kLimitColor, "force limit (N, right axis)", true);
  return p.Finish().clone();
}

cv::Mat PlotForceOverlay(const std::vector<const AttemptReport*>& attempts, const std::vector<std::string>& labels,
                         PlotSize size) {
  Plot p(size, "Axial force, attempts compared (time from each attempt's start)", "time since start (s)",
         "axial force (N)");
  double t_max = 0.0;
  std::vector<double> all;
  for (const auto* a : attempts) {
    const Series& s = a->series;
    if (s.size() > 0) t_max = std::max(t_max, s.sim_time_s.back() - s.sim_time_s.front());
    all.insert(all.end(), s.axial_force_N.begin(), s.axial_force_N.end());
  }
  p.SetX(NiceRange(0.0, t_max > 0.0 ? t_max : 1.0));
  p.SetY(DataRange(all));
  p.Grid();
  for (size_t i = 0; i < attempts.size(); ++i) {
    const Series& s = attempts[i]->series;
    if (s.size() == 0) continue;
    std::vector<double> t(s.sim_time_s);
    for (double& v : t) v -= s.sim_time_s.front();
    p.Line(t, s.axial_force_N, SeriesColor(i), i < labels.size() ? labels[i] : std::to_string(i + 1));
  }
  return p.Finish().clone();
}

std::vector<uint8_t> EncodePng(const cv::Mat& image) {
  std::vector<uint8_t> out;
  if (!cv::imencode(".png", image, out)) throw std::runtime_error("cv::imencode: PNG encoding failed");
  return out;
}

std::vector<NamedPng> RenderPlots(const AttemptReport& a, PlotSize size) {
  return {
      {"force", "Axial force and FSM state", EncodePng(PlotAxialForce(a, size))},
      {"timeline", "FSM timeline", EncodePng(PlotTimeline(a, size))},
      {"wrench", "Rendered wrench |F|, |T|", EncodePng(PlotWrench(a, size))},
      {"feed", "Feed rate and thrust", EncodePng(PlotFeedThrust(a, size))},
      {"depth", "Depth", EncodePng(PlotDepth(a, size))},
      {"load", "Continuous load and force limit", EncodePng(PlotLoad(a, size))},
  };
}

}  // namespace kwsim::report
