// kwsim-bench-tracker: kwsim-tracker's work per camera frame — ArUco
// detection, the marker-set pose with outlier rejection, the one-euro
// filter — at 640x480 and 1280x720, on rendered frames of a six-marker
// phantom moving at about 30 cm (the frames are rendered first, untimed).
// Target: one frame within a 30 fps frame period, 33.3 ms (mean and p95).
#include <CLI/CLI.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "bench/support/report.h"
#include "client/tracker/pose_filter.h"
#include "client/tracker/synthetic.h"
#include "client/tracker/tracker.h"

namespace {

using namespace kwsim;
using namespace kwsim::tracker;

const char* kMarkers = R"({
  "marker_set": "bench", "dictionary": "DICT_4X4_50",
  "markers": [
    { "id": 0, "size_mm": 20, "centre_mm": [-25, 15, 0] }, { "id": 1, "size_mm": 20, "centre_mm": [25, 15, 0] },
    { "id": 2, "size_mm": 20, "centre_mm": [-25, -15, 0] }, { "id": 3, "size_mm": 20, "centre_mm": [25, -15, 0] },
    { "id": 4, "size_mm": 18, "centre_mm": [0, 0, 12], "rpy_deg": [20, 0, 0] },
    { "id": 5, "size_mm": 16, "centre_mm": [0, 42, 2] }
  ]
})";

Pose PathAt(double t) {
  const double w = 2 * M_PI;
  const Quat face(Eigen::AngleAxisd(M_PI, Vec3::UnitX()));
  const Quat tilt = Quat(Eigen::AngleAxisd(0.35 * t, Vec3::UnitZ())) *
                    Quat(Eigen::AngleAxisd(0.2 * std::sin(w * 0.2 * t), Vec3::UnitY())) *
                    Quat(Eigen::AngleAxisd(0.25 * std::sin(w * 0.35 * t), Vec3::UnitX()));
  return {Vec3(0.03 * std::sin(w * 0.4 * t), 0.012 * std::sin(w * 0.3 * t), 0.30), (face * tilt).normalized()};
}

void Run(const MarkerSet& set, cv::Size size, double f_px, int frames) {
  const CameraModel cam = PinholeCamera(f_px, 0.5 * (size.width - 1), 0.5 * (size.height - 1), size);
  RenderOptions ro;
  ro.size = size;
  ro.supersample = 2;
  std::vector<cv::Mat> images;
  for (int i = 0; i < frames; ++i) {
    ro.seed = static_cast<uint64_t>(i + 1);
    images.push_back(RenderMarkerSet(set, cam, PathAt(i / 30.0), ro));
  }
  const MarkerSetEstimator est(set, cam);
  PoseFilter filter;
  std::vector<double> ms;
  int tracked = 0;
  for (int rep = 0; rep < 2; ++rep) {  // the first pass warms caches; the second is reported
    ms.clear();
    tracked = 0;
    for (int i = 0; i < frames; ++i) {
      const auto t0 = std::chrono::steady_clock::now();
      const Estimate e = est.Process(images[static_cast<size_t>(i)]);
      if (e.ok) filter.Update(e.X_CM, i / 30.0 + rep * 100.0), ++tracked;
      ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    }
  }
  double mean = 0;
  for (double v : ms) mean += v;
  mean /= static_cast<double>(ms.size());
  const std::string tag = std::to_string(size.width) + "x" + std::to_string(size.height);
  bench::Report("tracker", "frame_" + tag + "_mean_ms", mean, "ms", "<=33.3");
  bench::Report("tracker", "frame_" + tag + "_p95_ms", bench::Quantile(ms, 0.95), "ms", "<=33.3");
  bench::Report("tracker", "frame_" + tag + "_tracked_fraction", static_cast<double>(tracked) / frames, "", ">=1");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"kwsim-bench-tracker: kwsim-tracker frame time (detection + pose + filter)"};
  int frames = 120;
  app.add_option("--frames", frames, "frames per resolution (default 120)")->check(CLI::Range(10, 100000));
  CLI11_PARSE(app, argc, argv);
  const MarkerSet set = ParseMarkerSet(kMarkers, "bench markers");
  Run(set, cv::Size(640, 480), 600.0, frames);    // a typical webcam's ~56° across
  Run(set, cv::Size(1280, 720), 1000.0, frames);  // and an HD one's ~65°
  return 0;
}
