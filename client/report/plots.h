// kwsim-report's plots (OpenCV drawing into a cv::Mat, PNG by cv::imencode):
// a small 2D plotting module (nice axis ranges, ticks, labels, polylines,
// background bands, vertical markers, legend) and the report's figures,
// after the paper's Fig. 6: axial force over time with the FSM state as
// coloured bands and each transition marked with its number; the FSM
// timeline; |F| and |T|; feed rate and thrust; depth; continuous load and
// force limit; and an overlay of several attempts' axial force.
//
// Thread: any (no shared state). Real-time safe: no.
#pragma once

#include <opencv2/core.hpp>
#include <cstdint>
#include <string>
#include <vector>

#include "client/report/analyzer.h"

namespace kwsim::report {

// An axis range [lo, hi] in whole steps; step is 1, 2 or 5 x 10^k.
struct AxisRange {
  double lo = 0.0;
  double hi = 1.0;
  double step = 0.2;
};
// The smallest such step at least (hi - lo) / target_ticks, lo and hi rounded
// out to whole steps. hi <= lo: [lo, lo + 1].
AxisRange NiceRange(double lo, double hi, int target_ticks = 6);
// NiceRange of the data's extent with 5 % headroom beyond the data on a side
// away from zero, and zero always included (forces, depths read from 0).
AxisRange DataRange(const std::vector<double>& values, double scale = 1.0);

struct PlotSize {
  int width_px = 1200;
  int height_px = 500;
};

// Plot area margins (pixels): the data area is [kLeft, width - kRight) x
// [kTop, height - kBottom); x maps linearly left to right, y bottom to top.
struct Margins {
  int left = 80;
  int right = 80;
  int top = 40;
  int bottom = 55;
};

// Colours (BGR). Lines are drawn without anti-aliasing, so a test can find
// the exact colour of a series in the image.
inline const cv::Scalar kBackground(255, 255, 255);
inline const cv::Scalar kAxialForceColor(170, 70, 0);   // dark blue
inline const cv::Scalar kTorqueColor(30, 120, 230);     // orange
inline const cv::Scalar kThrustColor(40, 40, 200);      // red
inline const cv::Scalar kLimitColor(40, 40, 200);       // red
inline const cv::Scalar kTransitionColor(90, 90, 90);   // grey markers
cv::Scalar StateColor(int drill_state);                  // light band colour per FSM state
cv::Scalar SeriesColor(size_t index);                    // overlay palette (index 0 = kAxialForceColor)

class Plot {
 public:
  Plot(PlotSize size, std::string title, std::string x_label, std::string y_label, Margins margins = {});
  void SetX(const AxisRange& r) { x_ = r; }
  void SetY(const AxisRange& r) { y_ = r; }
  void SetY2(const AxisRange& r, std::string label);  // a second y axis on the right
  // Tick labels for y = 0, 1, ... instead of numbers (the FSM timeline).
  void SetYCategories(std::vector<std::string> names);

  int Col(double x) const;
  int Row(double y) const;
  int Row2(double y) const;

  // Draw calls, in the order they should stack: bands, grid, data, markers.
  void Band(double x0, double x1, const cv::Scalar& color);
  void Grid();
  void Line(const std::vector<double>& x, const std::vector<double>& y, const cv::Scalar& color,
            const std::string& legend, bool right_axis = false, int thickness = 2);
  void HBar(double x0, double x1, double y, int half_height_px, const cv::Scalar& color);
  void VLine(double x, const cv::Scalar& color, const std::string& label);
  void LegendEntry(const std::string& text, const cv::Scalar& color) { legend_.push_back({text, color}); }
  // Axes, ticks, labels, title and legend on top; returns the image.
  const cv::Mat& Finish();
  const cv::Mat& image() const { return img_; }

 private:
  struct Entry {
    std::string text;
    cv::Scalar color;
  };
  cv::Mat img_;
  PlotSize size_;
  Margins m_;
  std::string title_, x_label_, y_label_, y2_label_;
  AxisRange x_, y_, y2_;
  bool has_y2_ = false;
  std::vector<std::string> categories_;
  std::vector<Entry> legend_;
  int vline_count_ = 0;
};

// The report's figures for one attempt.
cv::Mat PlotAxialForce(const AttemptReport& a, PlotSize size);
cv::Mat PlotTimeline(const AttemptReport& a, PlotSize size);
cv::Mat PlotWrench(const AttemptReport& a, PlotSize size);
cv::Mat PlotFeedThrust(const AttemptReport& a, PlotSize size);
cv::Mat PlotDepth(const AttemptReport& a, PlotSize size);
cv::Mat PlotLoad(const AttemptReport& a, PlotSize size);
// Several attempts' axial force over time since each one's first sample.
cv::Mat PlotForceOverlay(const std::vector<const AttemptReport*>& attempts, const std::vector<std::string>& labels,
                         PlotSize size);

struct NamedPng {
  std::string name;   // "force", "timeline", "wrench", "feed", "depth", "load"
  std::string title;
  std::vector<uint8_t> png;
};
std::vector<uint8_t> EncodePng(const cv::Mat& image);  // throws std::runtime_error when OpenCV cannot
std::vector<NamedPng> RenderPlots(const AttemptReport& a, PlotSize size);

}  // namespace kwsim::report
