#include "client/xray/drr.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <thread>

namespace kwsim::xray {
namespace {

// Parametric interval where the ray p + t·d (t in [0, 1]) is inside the box [lo, hi].
bool ClipToBox(const Vec3& p, const Vec3& d, const Vec3& lo, const Vec3& hi, double* t0, double* t1) {
  double a = 0.0, b = 1.0;
  for (int k = 0; k < 3; ++k) {
    if (std::abs(d[k]) < 1e-300) {
      if (p[k] < lo[k] || p[k] > hi[k]) return false;
      continue;
    }
    double ta = (lo[k] - p[k]) / d[k], tb = (hi[k] - p[k]) / d[k];
    if (ta > tb) std::swap(ta, tb);
    a = std::max(a, ta);
    b = std::min(b, tb);
    if (a >= b) return false;
  }
  *t0 = a;
  *t1 = b;
  return true;
}

}  // namespace

double AttenuationModel::MuOf(volume::Voxel v) const {
  const volume::Tissue t = volume::LabelOf(v);
  const double rho_gcc = volume::DensityOf_gcc(v);
  switch (t) {
    case volume::Tissue::kAir:
      return 0.0;
    case volume::Tissue::kCortical:
    case volume::Tissue::kCancellous:
      return bone_cm2_per_g * rho_gcc * 100.0;
    default:
      return soft_tissue_cm2_per_g * rho_gcc * 100.0;
  }
}

std::array<float, 65536> MuTable(const AttenuationModel& model) {
  std::array<float, 65536> t{};
  for (size_t v = 0; v < t.size(); ++v) {
    const auto voxel = static_cast<volume::Voxel>(v);
    t[v] = volume::IsValidVoxel(voxel) ? static_cast<float>(model.MuOf(voxel)) : 0.0f;
  }
  return t;
}

double CylinderChord_m(const WireCylinder& c, const Vec3& p0, const Vec3& p1) {
  const Vec3 axis = c.b_W - c.a_W;
  const double len = axis.norm();
  if (!(len > 0.0) || !(c.radius_m > 0.0)) return 0.0;
  const Vec3 a = axis / len;
  const Vec3 d = p1 - p0;
  // Infinite cylinder: |(p0 + t d − A) × a|² = r², a quadratic in t.
  const Vec3 w = p0 - c.a_W;
  const Vec3 dp = d - d.dot(a) * a, wp = w - w.dot(a) * a;
  const double A = dp.squaredNorm(), B = 2.0 * dp.dot(wp), C = wp.squaredNorm() - c.radius_m * c.radius_m;
  double t0 = 0.0, t1 = 1.0;
  if (A < 1e-300) {
    if (C > 0.0) return 0.0;  // parallel to the axis, outside
  } else {
    const double disc = B * B - 4.0 * A * C;
    if (disc <= 0.0) return 0.0;
    const double s = std::sqrt(disc);
    t0 = std::max(t0, (-B - s) / (2.0 * A));
    t1 = std::min(t1, (-B + s) / (2.0 * A));
  }
  // The end caps: 0 <= (p − A)·a <= len.
  const double da = d.dot(a), wa = w.dot(a);
  if (std::abs(da) < 1e-300) {
    if (wa < 0.0 || wa > len) return 0.0;
  } else {
    double ta = (0.0 - wa) / da, tb = (len - wa) / da;
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  return t1 > t0 ? (t1 - t0) * d.norm() : 0.0;
}

std::vector<float> UniformBrickMu(const volume::Volume& vol, const std::array<float, 65536>& mu) {
  std::vector<float> out(static_cast<size_t>(vol.brick_count()), 0.0f);  // unstored: air
  for (int32_t id = 0; id < vol.brick_count(); ++id) {
    const volume::Voxel* d = vol.BrickData(id);
    if (d == nullptr) continue;
    const volume::Voxel v0 = d[0];
    int k = 1;
    while (k < volume::kBrickVoxels && d[k] == v0) ++k;
    out[static_cast<size_t>(id)] = k == volume::kBrickVoxels ? mu[v0] : -1.0f;
  }
  return out;
}

double LineIntegral(const volume::Volume& vol, std::span<const WireCylinder> wires, const AttenuationModel& model,
                    const std::array<float, 65536>& mu, const Vec3& from_W, const Vec3& to_W) {
  return LineIntegral(vol, wires, model, mu, nullptr, from_W, to_W);
}

double LineIntegral(const volume::Volume& vol, std::span<const WireCylinder> wires, const AttenuationModel& model,
                    const std::array<float, 65536>& mu, const float* brick_mu, const Vec3& from_W, const Vec3& to_W) {
  double sum = 0.0;
  const double h = vol.voxel_size_m();
  // In the grid's index space: voxel (i, j, k) is [i, i+1) × ... (V / h).
  const Vec3 p = vol.ToVolume(from_W) / h;
  const Vec3 d = vol.ToVolume(to_W) / h - p;
  const double seg_len_m = (to_W - from_W).norm();
  double t0, t1;
  const Vec3 dims = vol.dims_vox().cast<double>();
  if (ClipToBox(p, d, Vec3::Zero(), dims, &t0, &t1)) {
    const double len_per_t = seg_len_m;  // metres per unit t
    // Start voxel: just inside the entry point.
    const double t_mid = t0 + 1e-9 * (t1 - t0);
    Eigen::Vector3i ijk;
    Eigen::Vector3i step;
    Vec3 t_max, t_delta;
    for (int k = 0; k < 3; ++k) {
      const double x = p[k] + t_mid * d[k];
      ijk[k] = std::clamp(static_cast<int>(std::floor(x)), 0, vol.dims_vox()[k] - 1);
      if (d[k] > 0) {
        step[k] = 1;
        t_delta[k] = 1.0 / d[k];
        t_max[k] = (ijk[k] + 1 - p[k]) / d[k];
      } else if (d[k] < 0) {
        step[k] = -1;
        t_delta[k] = -1.0 / d[k];
        t_max[k] = (ijk[k] - p[k]) / d[k];
      } else {
        step[k] = 0;
        t_delta[k] = std::numeric_limits<double>::infinity();
        t_max[k] = std::numeric_limits<double>::infinity();
      }
    }
    double t = t0;
    const Eigen::Vector3i& n = vol.dims_vox();
    const Eigen::Vector3i& nb = vol.brick_dims();
    // Every step crosses a voxel face or a brick: more than this many means
    // a numerical stall, never a longer ray.
    int budget = 2 * (n.x() + n.y() + n.z()) + 64;
    while (t < t1 && --budget > 0) {
      const Eigen::Vector3i brick = ijk / volume::kBrickEdge;
      const int32_t id = brick.x() + nb.x() * (brick.y() + nb.y() * brick.z());
      const volume::Voxel* data = vol.BrickData(id);
      const float uniform_mu = data == nullptr ? 0.0f : brick_mu ? brick_mu[id] : -1.0f;
      if (uniform_mu >= 0.0f) {
        // All air, or one value throughout: stepping voxel by voxel would
        // cost 8-24 steps per brick; the chord to the brick's exit (its faces
        // are voxel faces) times that μ is the same sum, exactly.
        double t_exit = t1;
        for (int k = 0; k < 3; ++k) {
          if (step[k] == 0) continue;
          const int face = step[k] > 0 ? (brick[k] + 1) * volume::kBrickEdge : brick[k] * volume::kBrickEdge;
          t_exit = std::min(t_exit, (face - p[k]) / d[k]);
        }
        sum += static_cast<double>(uniform_mu) * (std::min(t_exit, t1) - t) * len_per_t;
        if (t_exit >= t1) break;
        t = t_exit;
        const double tn = t + 1e-9;
        for (int k = 0; k < 3; ++k) {
          const double x = p[k] + tn * d[k];
          ijk[k] = static_cast<int>(std::floor(x));
          if (step[k] > 0) t_max[k] = (ijk[k] + 1 - p[k]) / d[k];
          if (step[k] < 0) t_max[k] = (ijk[k] - p[k]) / d[k];
        }
        if ((ijk.array() < 0).any() || (ijk.array() >= n.array()).any()) break;
        continue;
      }
      // Voxel by voxel through this stored brick, until the ray leaves it.
      const Eigen::Vector3i lo = brick * volume::kBrickEdge;
      while (true) {
        int axis = 0;
        if (t_max[1] < t_max[axis]) axis = 1;
        if (t_max[2] < t_max[axis]) axis = 2;
        const double t_next = std::min(t_max[axis], t1);
        const volume::Voxel v = data[volume::BrickVoxelOffset(ijk.x() - lo.x(), ijk.y() - lo.y(), ijk.z() - lo.z())];
        sum += static_cast<double>(mu[v]) * (t_next - t) * len_per_t;
        t = t_next;
        if (t >= t1) break;
        ijk[axis] += step[axis];
        t_max[axis] += t_delta[axis];
        if (ijk[axis] < 0 || ijk[axis] >= n[axis]) {
          t = t1;
          break;
        }
        if (ijk[axis] < lo[axis] || ijk[axis] >= lo[axis] + volume::kBrickEdge) break;  // into the next brick
      }
    }
  }
  for (const WireCylinder& w : wires) {
    const double chord = CylinderChord_m(w, from_W, to_W);
    if (chord <= 0.0) continue;
    // What the wire displaces: the tissue at the middle of its chord.
    const Vec3 a = (w.b_W - w.a_W).normalized();
    const Vec3 dir = (to_W - from_W).normalized();
    // Closest point of the ray to the axis: the chord's middle for a ray that crosses it.
    const Vec3 w0 = from_W - w.a_W;
    const double b = dir.dot(a), dd = dir.dot(w0), e = a.dot(w0);
    const double denom = 1.0 - b * b;
    const double s = denom > 1e-12 ? (b * e - dd) / denom : 0.0;
    const Vec3 mid = from_W + s * dir;
    const Vec3 ijk_mid = vol.ToVolume(mid) / h;
    const Eigen::Vector3i c = ijk_mid.array().floor().cast<int>();
    const double displaced = static_cast<double>(mu[vol.Get(c)]);
    sum += chord * (model.steel_per_m - displaced);
  }
  return sum;
}

LineIntegralImage RenderLineIntegrals(const Projector& pr, const volume::Volume& vol, std::span<const WireCylinder> wires,
                                      const AttenuationModel& model, int threads) {
  LineIntegralImage img;
  img.columns = pr.columns;
  img.rows = pr.rows;
  img.value.assign(static_cast<size_t>(pr.columns) * static_cast<size_t>(pr.rows), 0.0f);
  const auto mu = std::make_unique<std::array<float, 65536>>(MuTable(model));
  const std::vector<float> brick_mu = UniformBrickMu(vol, *mu);
  const int n = std::clamp(threads, 1, 64);
  auto rows = [&](int worker) {
    for (int j = worker; j < pr.rows; j += n)
      for (int i = 0; i < pr.columns; ++i)
        img.value[static_cast<size_t>(j) * static_cast<size_t>(pr.columns) + static_cast<size_t>(i)] =
            static_cast<float>(
                LineIntegral(vol, wires, model, *mu, brick_mu.data(), pr.source_W, pr.DetectorPoint_W(i + 0.5, j + 0.5)));
  };
  std::vector<std::thread> pool;
  for (int w = 1; w < n; ++w) pool.emplace_back(rows, w);
  rows(0);
  for (auto& t : pool) t.join();
  return img;
}

}  // namespace kwsim::xray
