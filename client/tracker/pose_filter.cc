#include "client/tracker/pose_filter.h"

#include <algorithm>
#include <cmath>

namespace kwsim::tracker {

double PoseFilter::Alpha(double cutoff_hz, double dt_s) {
  const double tau = 1.0 / (2.0 * M_PI * cutoff_hz);
  return 1.0 / (1.0 + tau / dt_s);
}

Pose PoseFilter::Update(const Pose& measured, double t_s) {
  Pose m{measured.p_m, measured.q.normalized()};
  const double dt = t_s - t_s_;
  if (!o_.enabled || !have_ || !(dt > 0) || dt > o_.reset_after_s) {
    have_ = true;
    t_s_ = t_s;
    x_ = m;
    v_mps_.setZero();
    w_radps_ = 0.0;
    return x_;
  }
  t_s_ = t_s;
  // Translation: filtered speed sets the cutoff.
  const double ad = Alpha(o_.derivative_cutoff_hz, dt);
  v_mps_ = v_mps_ + ad * ((m.p_m - x_.p_m) / dt - v_mps_);
  const double at = Alpha(o_.min_cutoff_hz + o_.beta_translation * v_mps_.norm(), dt);
  x_.p_m = x_.p_m + at * (m.p_m - x_.p_m);
  // Orientation: the same on the angle between filtered and measured.
  if (x_.q.dot(m.q) < 0) m.q.coeffs() *= -1.0;  // same hemisphere: slerp the short way
  const double angle = 2.0 * std::asin(std::min(1.0, (x_.q.conjugate() * m.q).vec().norm()));
  w_radps_ = w_radps_ + ad * (angle / dt - w_radps_);
  const double ar = Alpha(o_.min_cutoff_hz + o_.beta_rotation * w_radps_, dt);
  x_.q = x_.q.slerp(ar, m.q).normalized();
  return x_;
}

}  // namespace kwsim::tracker
