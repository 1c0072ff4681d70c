// One-euro filter (Casiez et al., CHI 2012) for a pose: translation as a
// vector, orientation by slerp, each with a cutoff that rises with speed
// (little jitter at rest, little lag when moving).
// Thread: one filter per stream. Real-time safe: yes (no allocation).
#pragma once

#include "common/math/spatial.h"

namespace kwsim::tracker {

struct PoseFilterOptions {
  bool enabled = true;
  double min_cutoff_hz = 3.0;       // cutoff at rest
  double beta_translation = 30.0;   // Hz per m/s of speed
  double beta_rotation = 2.0;       // Hz per rad/s of angular speed
  double derivative_cutoff_hz = 2.0;
  double reset_after_s = 0.5;       // a gap this long (markers lost): start afresh, no smoothing across it
};

class PoseFilter {
 public:
  explicit PoseFilter(PoseFilterOptions o = {}) : o_(o) {}
  // A measurement at time t_s (seconds, increasing); returns the filtered pose.
  Pose Update(const Pose& measured, double t_s);
  void Reset() { have_ = false; }
  const PoseFilterOptions& options() const { return o_; }

 private:
  static double Alpha(double cutoff_hz, double dt_s);
  PoseFilterOptions o_;
  bool have_ = false;
  double t_s_ = 0.0;
  Pose x_;
  Vec3 v_mps_ = Vec3::Zero();
  double w_radps_ = 0.0;
};

}  // namespace kwsim::tracker
