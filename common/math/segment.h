// Closest points of two segments, shared by the server's contact (capsule
// against triangle edges) and the report (wire shaft against risk-structure
// tubes). Pure. Real-time safe: yes.
#pragma once

#include <algorithm>

#include "common/math/spatial.h"

namespace kwsim {

// Closest points between segments p0–p1 and q0–q1: parameters s, t in [0, 1]
// of the closest pair p0 + s (p1 − p0), q0 + t (q1 − q0).
inline void ClosestSegmentParameters(const Vec3& p0, const Vec3& p1, const Vec3& q0, const Vec3& q1, double* s_out,
                              double* t_out) noexcept {
  // Minimises |p0 + s d1 − q0 − t d2|² over the unit square (the classic
  // clamped solution of the 2×2 normal equations).
  constexpr double kTiny = 1e-24;
  const Vec3 d1 = p1 - p0, d2 = q1 - q0, r = p0 - q0;
  const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  double s = 0.0, t = 0.0;
  if (a <= kTiny && e <= kTiny) {
    // both points
  } else if (a <= kTiny) {
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = d1.dot(r);
    if (e <= kTiny) {
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = d1.dot(d2);
      const double denom = a * e - b * b;  // ≥ 0; 0 when parallel
      s = denom > kTiny * a * e ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0.0) {
        t = 0.0;
        s = std::clamp(-c / a, 0.0, 1.0);
      } else if (t > 1.0) {
        t = 1.0;
        s = std::clamp((b - c) / a, 0.0, 1.0);
      }
    }
  }
  *s_out = s;
  *t_out = t;
}

// The distance between segments p0–p1 and q0–q1 (*s_p: where on p).
inline double SegmentSegmentDistance(const Vec3& p0, const Vec3& p1, const Vec3& q0, const Vec3& q1,
                                     double* s_p = nullptr) noexcept {
  double s = 0.0, t = 0.0;
  ClosestSegmentParameters(p0, p1, q0, q1, &s, &t);
  if (s_p) *s_p = s;
  return ((p0 + s * (p1 - p0)) - (q0 + t * (q1 - q0))).norm();
}

}  // namespace kwsim
