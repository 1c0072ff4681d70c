#include "server/contact/capsule_triangle.h"

#include <algorithm>
#include <cmath>

namespace kwsim::contact {

int CapsuleTriangleContacts(const Vec3& a, const Vec3& b, double radius_m, const Vec3 v[3],
                            const TriangleEdgeInfo& edges, double max_distance_m, double max_depth_m,
                            CapsuleContact* out) noexcept {
  const Vec3 e[3] = {v[1] - v[0], v[2] - v[1], v[0] - v[2]};
  Vec3 n = e[0].cross(v[2] - v[0]);
  const double n_len = n.norm();
  if (!(n_len > 0.0)) return 0;
  n /= n_len;
  int count = 0;
  const Vec3 ab = b - a;

  // Face: clip the core (parameter t in [0, 1]) to the prism. n × e_k points
  // into the triangle from edge k (counter-clockwise seen from n).
  double t0 = 0.0, t1 = 1.0;
  bool inside = true;
  for (int k = 0; k < 3 && inside; ++k) {
    const Vec3 m = n.cross(e[k]);
    const double at_a = m.dot(a - v[k]);
    const double rate = m.dot(ab);
    if (rate == 0.0) {
      inside = at_a >= 0.0;
    } else if (rate > 0.0) {
      t0 = std::max(t0, -at_a / rate);
    } else {
      t1 = std::min(t1, -at_a / rate);
    }
    inside = inside && t0 <= t1;
  }
  if (inside) {
    // One point when the clipped part is a point (within 1e-9 of the core).
    const int ends = (t1 - t0) * ab.norm() > 1e-9 * (1.0 + ab.norm()) ? 2 : 1;
    for (int i = 0; i < ends; ++i) {
      const Vec3 p = a + (i == 0 ? t0 : t1) * ab;
      const double h = n.dot(p - v[0]);
      if (h < -max_depth_m) continue;  // the far side of a solid
      const double d = h - radius_m;
      if (d > max_distance_m) continue;
      out[count++] = {p - h * n, n, d};
    }
  }

  // Sharp convex or open edges, in their Voronoi region only.
  for (int k = 0; k < 3; ++k) {
    if (((edges.sharp_mask >> k) & 1u) == 0) continue;
    const Vec3& q0 = v[k];
    const Vec3& q1 = v[(k + 1) % 3];
    double s = 0.0, t = 0.0;
    ClosestSegmentParameters(a, b, q0, q1, &s, &t);
    const Vec3 c = a + s * ab;
    const Vec3 q = q0 + t * (q1 - q0);
    const Vec3 diff = c - q;
    const double dist = diff.norm();
    if (!(dist > 1e-12 * (1.0 + ab.norm()))) continue;  // core through the edge: faces decide
    const double d = dist - radius_m;
    if (d > max_distance_m) continue;
    const Vec3 dir = diff / dist;
    if (dir.dot(n) <= 0.0) continue;               // below this face: not ours
    if (dir.dot(n.cross(e[k])) >= 0.0) continue;   // inside this face's prism: a face contact
    if ((edges.neighbour_mask >> k) & 1u) {
      const Vec3 into(edges.into_neighbour[k][0], edges.into_neighbour[k][1], edges.into_neighbour[k][2]);
      if (dir.dot(into) >= 0.0) continue;  // over the neighbour: its face contact
    }
    out[count++] = {q, dir, d};
  }
  return count;
}

}  // namespace kwsim::contact
