#include "client/xray/drr.h"

#include <algorithm>
#include <atomic>
#include <bit>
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

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr int kEdge = volume::kBrickEdge;
static_assert(kEdge == 8, "runs are 8-bit column masks");
constexpr int kVoxelStride[3] = {1, kEdge, kEdge * kEdge};  // BrickVoxelOffset

// The two axes other than `a`, in increasing order.
constexpr int OtherB(int a) { return a == 0 ? 1 : 0; }
constexpr int OtherC(int a) { return a == 2 ? 1 : 2; }

// DrrIndex::columns of one brick along axis A (64 words into `out`); true
// (and nothing written) when the brick has one value.
template <int A>
bool BrickColumns(const volume::Voxel* d, uint64_t* out) {
  constexpr int B = OtherB(A), C = OtherC(A);
  constexpr int sa = kVoxelStride[A], sb = kVoxelStride[B], sc = kVoxelStride[C];
  uint8_t m[kEdge * kEdge] = {};
  for (int k = 0; k + 1 < kEdge; ++k)
    for (int c = 0; c < kEdge; ++c)
      for (int b = 0; b < kEdge; ++b) {
        const int o = b * sb + c * sc + k * sa;
        m[b + kEdge * c] = static_cast<uint8_t>(m[b + kEdge * c] | ((d[o] != d[o + sa]) << k));
      }
  uint8_t any = 0;
  bool flat = true;  // the first voxel of every column alike
  for (int c = 0; c < kEdge; ++c)
    for (int b = 0; b < kEdge; ++b) {
      any = static_cast<uint8_t>(any | m[b + kEdge * c]);
      flat &= d[b * sb + c * sc] == d[0];
    }
  if (any == 0 && flat) return true;
  for (int c = 0; c < kEdge; ++c)
    for (int b = 0; b < kEdge; ++b) {
      const int o = b * sb + c * sc;
      out[b + kEdge * c] = uint64_t{m[b + kEdge * c]} | uint64_t{d[o]} << 16 | uint64_t{d[o + (kEdge - 1) * sa]} << 32;
    }
  return false;
}

// floor(x) for x > -8 (the callers clamp the result to a range at or above
// -1): a truncation, without a call.
inline int FloorNear(double x) { return static_cast<int>(x + 8.0) - 8; }

// Σ μ Δt over one column of a mixed brick (`word`: its DrrIndex::columns
// word), from t to te (t <= te), starting in voxel ia of the column. qa: the
// ray's origin along the main axis in the brick's voxel units, base: the
// column's first voxel in the brick's data.
inline double ColumnSum(const volume::Volume& vol, int32_t id, uint64_t word, int base, int stride_a, const float* mu,
                        double qa, double inv_da, bool up, int ia, double t, double te) {
  const unsigned runs = static_cast<unsigned>(word & 0xFFu);
  // μ of voxel ia: the first and last runs' are in the word, others in the brick.
  auto mu_at = [&](int i) {
    const volume::Voxel v = (runs & ((1u << i) - 1u)) == 0 ? static_cast<volume::Voxel>(word >> 16)
                            : (runs >> i) == 0             ? static_cast<volume::Voxel>(word >> 32)
                                                           : vol.BrickData(id)[base + i * stride_a];
    return static_cast<double>(mu[v]);
  };
  double sum = 0.0;
  if (up) {
    while (true) {
      const double m = mu_at(ia);
      const unsigned rest = runs >> ia;
      if (rest == 0) return sum + m * (te - t);  // the column's last run
      const int e = ia + std::countr_zero(rest);  // the run ends with voxel e
      const double t_end = (e + 1 - qa) * inv_da;
      if (t_end >= te) return sum + m * (te - t);
      sum += m * (t_end - t);
      t = t_end;
      ia = e + 1;
    }
  }
  while (true) {
    const double m = mu_at(ia);
    const unsigned below = runs & ((1u << ia) - 1u);
    if (below == 0) return sum + m * (te - t);  // the column's first run
    const int k = std::bit_width(below) - 1;    // the run starts with voxel k + 1
    const double t_end = (k + 1 - qa) * inv_da;
    if (t_end >= te) return sum + m * (te - t);
    sum += m * (t_end - t);
    t = t_end;
    ia = k;
  }
}

// Σ μ Δt of the ray p + t d (voxel units, d[main axis] != 0) over [t0, t1]
// (inside the stored bricks' box) by the run traversal, brick by brick: the
// ray's column of voxels along the main axis a changes where it crosses a
// voxel face across a (a cut); a run of bricks of one value is crossed in
// one step up to where the ray leaves the run's column of bricks (the cuts
// inside it cost no more than advancing the column), and a mixed brick one
// column piece at a time (between cuts), each a run of equal voxels at a
// time.
double RunTraversal(const volume::Volume& vol, const DrrIndex& ix, const float* mu, const Vec3& p, const Vec3& d,
                    const double inv[3], double t0, double t1) {
  const Eigen::Vector3i& nb = vol.brick_dims();
  const int a = ix.main_axis, b = OtherB(a), c = OtherC(a);
  const int id_stride[3] = {1, nb.x(), nb.x() * nb.y()};
  const int sid_a = id_stride[a], sid_b = id_stride[b], sid_c = id_stride[c];
  const int stride_a = kVoxelStride[a], stride_b = kVoxelStride[b], stride_c = kVoxelStride[c];
  const int lo_a = static_cast<int>(ix.lo_vox[a]), hi_a = static_cast<int>(ix.hi_vox[a]);
  const int lo_b = static_cast<int>(ix.lo_vox[b]), hi_b = static_cast<int>(ix.hi_vox[b]);
  const int lo_c = static_cast<int>(ix.lo_vox[c]), hi_c = static_cast<int>(ix.hi_vox[c]);
  const double pa = p[a], pb = p[b], pc = p[c], da = d[a], db = d[b], dc = d[c];
  const double inv_a = inv[a];
  const bool up = da > 0.0;
  const int sa = up ? 1 : -1;
  const int run_shift = up ? 0 : 16;
  const DrrIndex::Brick* bricks = ix.bricks.data();
  const uint64_t* columns = ix.columns.data();
  // The column at the entry (a little inside, away from the face it enters by).
  const double t_in = t0 + 1e-9 * (t1 - t0);
  int vb = std::clamp(FloorNear(pb - lo_b + t_in * db) + lo_b, lo_b, hi_b - 1);
  int vc = std::clamp(FloorNear(pc - lo_c + t_in * dc) + lo_c, lo_c, hi_c - 1);
  const int sb = db > 0 ? 1 : db < 0 ? -1 : 0, sc = dc > 0 ? 1 : dc < 0 ? -1 : 0;
  const double inv_b = inv[b], inv_c = inv[c];
  double tnb = sb > 0 ? (vb + 1 - pb) * inv_b : sb < 0 ? (vb - pb) * inv_b : kInf;
  double tnc = sc > 0 ? (vc + 1 - pc) * inv_c : sc < 0 ? (vc - pc) * inv_c : kInf;
  const double dtb = std::abs(inv_b), dtc = std::abs(inv_c);
  // The voxel along a that holds the ray at time t (clamped to the box).
  auto voxel_a = [&](double t) { return std::clamp(FloorNear(pa - lo_a + t * da) + lo_a, lo_a, hi_a - 1); };
  int va = voxel_a(t_in);
  int ba = va / kEdge, ia = va & (kEdge - 1);
  double t = t0, sum = 0.0;
  // The next cut before `te`, if any: advances (vb, vc) through the cuts that
  // stay in brick column (vb / 8, vc / 8); returns the time of the one that
  // leaves it (the column not yet advanced; its axis in *leave_b), or te.
  // Out of the box can only be rounding (t1 is the box's exit): the column
  // stays.
  auto cuts_in_brick_column = [&](double te, bool* leave_b) {
    while (true) {
      const bool step_b = tnb <= tnc;
      const double tn = step_b ? tnb : tnc;
      if (tn >= te) return te;
      if (step_b) {
        const int n = vb + sb;
        if (n < lo_b || n >= hi_b) {
          tnb = kInf;
          continue;
        }
        if ((n ^ vb) >= kEdge) {  // another brick (vb, n >= 0 differ in their bits above 3)
          *leave_b = true;
          return tn;
        }
        vb = n;
        tnb += dtb;
      } else {
        const int n = vc + sc;
        if (n < lo_c || n >= hi_c) {
          tnc = kInf;
          continue;
        }
        if ((n ^ vc) >= kEdge) {
          *leave_b = false;
          return tn;
        }
        vc = n;
        tnc += dtc;
      }
    }
  };
  // Past the cut at t that leaves the brick column.
  auto leave_column = [&](bool leave_b) {
    if (leave_b) {
      vb += sb;
      tnb += dtb;
    } else {
      vc += sc;
      tnc += dtc;
    }
    va = voxel_a(t);
    ba = va / kEdge;
    ia = va & (kEdge - 1);
  };
  while (true) {
    const int32_t id = ba * sid_a + (vb / kEdge) * sid_b + (vc / kEdge) * sid_c;
    const DrrIndex::Brick brick = bricks[static_cast<size_t>(id)];
    const float bm = brick.mu;
    if (bm >= 0.0f) {
      // A run of bricks of this one value.
      const int n = static_cast<int>((brick.aux >> run_shift) & 0xFFu);
      const int face = up ? (ba + n) * kEdge : (ba - n + 1) * kEdge;
      const double te_a = std::min((face - pa) * inv_a, t1);
      bool leave_b = false;
      const double te = cuts_in_brick_column(te_a, &leave_b);
      sum += static_cast<double>(bm) * (te - t);
      if (te >= t1) break;
      t = te;
      if (te < te_a) {
        leave_column(leave_b);
        continue;
      }
      ba += sa * n;
    } else {
      // A mixed brick: one column piece (between cuts) at a time.
      const int face = up ? (ba + 1) * kEdge : ba * kEdge;
      const double te_a = std::min((face - pa) * inv_a, t1);
      const double qa = pa - ba * kEdge;
      const uint64_t* words = columns + brick.aux;
      const int bb = vb / kEdge, bc = vc / kEdge;
      {
        // The next brick along a is most often where the ray goes on: its
        // word (a likely cache miss) on the way while this one is summed.
        const int nba = ba + sa;
        if (nba >= 0 && nba * kEdge < hi_a) {
          const DrrIndex::Brick next = bricks[static_cast<size_t>(id + sa * sid_a)];
          if (next.mu < 0.0f)
            __builtin_prefetch(columns + next.aux + ((vb & (kEdge - 1)) + kEdge * (vc & (kEdge - 1))));
        }
      }
      bool through_a = true;  // leaves by its face across a (or ends in it)
      while (true) {
        const bool step_b = tnb <= tnc;
        const double tn = std::min(step_b ? tnb : tnc, te_a);
        const int ib = vb & (kEdge - 1), ic = vc & (kEdge - 1);
        sum += ColumnSum(vol, id, words[ib + kEdge * ic], ib * stride_b + ic * stride_c, stride_a, mu, qa, inv_a, up,
                         ia, t, tn);
        if (tn >= te_a) break;
        t = tn;
        if (step_b) {
          const int n = vb + sb;
          if (n < lo_b || n >= hi_b) {
            tnb = kInf;
          } else {
            vb = n;
            tnb += dtb;
          }
        } else {
          const int n = vc + sc;
          if (n < lo_c || n >= hi_c) {
            tnc = kInf;
          } else {
            vc = n;
            tnc += dtc;
          }
        }
        va = voxel_a(t);
        if (vb / kEdge != bb || vc / kEdge != bc) {  // into another brick column
          ba = va / kEdge;
          ia = va & (kEdge - 1);
          through_a = false;
          break;
        }
        ia = std::clamp(va - ba * kEdge, 0, kEdge - 1);  // in this brick (but for rounding)
      }
      if (!through_a) continue;
      if (te_a >= t1) break;
      t = te_a;
      ba += sa;
    }
    if (ba * kEdge < lo_a || ba * kEdge >= hi_a) break;  // out of the box: rounding, air beyond
    ia = up ? 0 : kEdge - 1;
  }
  return sum;
}

// The wires' term of a line integral (see the top of drr.h).
double WireSum(const volume::Volume& vol, std::span<const WireCylinder> wires, const AttenuationModel& model,
               const std::array<float, 65536>& mu, const Vec3& from_W, const Vec3& to_W) {
  double sum = 0.0;
  const double h = vol.voxel_size_m();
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
  return sum + WireSum(vol, wires, model, mu, from_W, to_W);
}

void BuildDrrIndex(const volume::Volume& vol, const std::array<float, 65536>& mu, int main_axis, int threads,
                   DrrIndex* into) {
  DrrIndex& ix = *into;
  ix.main_axis = std::clamp(main_axis, 0, 2);
  const Eigen::Vector3i& nb = vol.brick_dims();
  const int32_t n = vol.brick_count();
  ix.bricks.assign(static_cast<size_t>(n), DrrIndex::Brick{});  // unstored: air
  // Every stored brick gets room for its words (only mixed ones fill them),
  // and the stored bricks' box.
  uint32_t stored = 0;
  Eigen::Vector3i lo = nb, hi = Eigen::Vector3i::Zero();
  for (int bz = 0, id = 0; bz < nb.z(); ++bz)
    for (int by = 0; by < nb.y(); ++by)
      for (int bx = 0; bx < nb.x(); ++bx, ++id) {
        if (!vol.BrickStored(id)) continue;
        ix.bricks[static_cast<size_t>(id)].aux = stored;
        stored += kEdge * kEdge;
        const Eigen::Vector3i b(bx, by, bz);
        lo = lo.cwiseMin(b);
        hi = hi.cwiseMax(b + Eigen::Vector3i::Ones());
      }
  ix.lo_vox = ix.hi_vox = Vec3::Zero();
  if (stored > 0) {
    ix.lo_vox = (lo * kEdge).cast<double>();
    ix.hi_vox = (hi * kEdge).cwiseMin(vol.dims_vox()).cast<double>();
  }
  if (ix.columns.size() < stored) ix.columns.resize(stored);
  const int workers = std::clamp(threads, 1, 64);
  auto part = [&](int w) {
    const auto begin = static_cast<int32_t>(int64_t{n} * w / workers);
    const auto end = static_cast<int32_t>(int64_t{n} * (w + 1) / workers);
    for (int32_t id = begin; id < end; ++id) {
      const volume::Voxel* d = vol.BrickData(id);
      if (d == nullptr) continue;
      DrrIndex::Brick& brick = ix.bricks[static_cast<size_t>(id)];
      uint64_t* out = ix.columns.data() + brick.aux;
      const bool one = ix.main_axis == 0   ? BrickColumns<0>(d, out)
                       : ix.main_axis == 1 ? BrickColumns<1>(d, out)
                                           : BrickColumns<2>(d, out);
      brick.mu = one ? mu[d[0]] : -1.0f;
    }
  };
  std::vector<std::thread> pool;
  for (int w = 1; w < workers; ++w) pool.emplace_back(part, w);
  part(0);
  for (auto& t : pool) t.join();
  // Runs of bricks of one value along the main axis.
  const int a = ix.main_axis, b = OtherB(a), c = OtherC(a);
  const int32_t id_stride[3] = {1, nb.x(), nb.x() * nb.y()};
  const int32_t sa = id_stride[a];
  for (int bc = 0; bc < nb[c]; ++bc)
    for (int bb = 0; bb < nb[b]; ++bb) {
      DrrIndex::Brick* col = ix.bricks.data() + bb * id_stride[b] + bc * id_stride[c];
      uint32_t run = 0;  // along −a: the bricks below of this one's value
      for (int ba = 0; ba < nb[a]; ++ba) {
        DrrIndex::Brick& x = col[ba * sa];
        if (x.mu < 0.0f) continue;
        run = ba > 0 && col[(ba - 1) * sa].mu == x.mu ? std::min(255u, run + 1) : 1;
        x.aux = run << 16;
      }
      run = 0;
      for (int ba = nb[a] - 1; ba >= 0; --ba) {
        DrrIndex::Brick& x = col[ba * sa];
        if (x.mu < 0.0f) continue;
        run = ba + 1 < nb[a] && col[(ba + 1) * sa].mu == x.mu ? std::min(255u, run + 1) : 1;
        x.aux |= run;
      }
    }
}

DrrIndex BuildDrrIndex(const volume::Volume& vol, const std::array<float, 65536>& mu, int main_axis, int threads) {
  DrrIndex ix;
  BuildDrrIndex(vol, mu, main_axis, threads, &ix);
  return ix;
}

int MainAxis(const volume::Volume& vol, const Vec3& direction_W) {
  const Vec3 d = (vol.X_WV().q.conjugate() * direction_W).cwiseAbs();
  int a = 0;
  if (d[1] > d[a]) a = 1;
  if (d[2] > d[a]) a = 2;
  return a;
}

namespace {

// Σ μ dl (no wires) of the ray p + t d, t in [0, 1], in voxel units; seg_len_m
// its length in metres.
double VolumeSum(const volume::Volume& vol, const DrrIndex& ix, const std::array<float, 65536>& mu, const Vec3& p,
                 const Vec3& d, double seg_len_m) {
  if (d[ix.main_axis] == 0.0) {  // no runs to follow: voxel by voxel
    const double h = vol.voxel_size_m();
    return LineIntegral(vol, {}, AttenuationModel{}, mu, nullptr, vol.ToWorld(p * h), vol.ToWorld((p + d) * h));
  }
  // Clipped to the stored bricks' box.
  double inv[3], t0 = 0.0, t1 = 1.0;
  for (int k = 0; k < 3; ++k) {
    if (d[k] == 0.0) {
      inv[k] = 0.0;
      if (p[k] < ix.lo_vox[k] || p[k] > ix.hi_vox[k]) return 0.0;
      continue;
    }
    inv[k] = 1.0 / d[k];
    double ta = (ix.lo_vox[k] - p[k]) * inv[k], tb = (ix.hi_vox[k] - p[k]) * inv[k];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  if (!(t0 < t1)) return 0.0;
  return RunTraversal(vol, ix, mu.data(), p, d, inv, t0, t1) * seg_len_m;
}

}  // namespace

double LineIntegral(const volume::Volume& vol, std::span<const WireCylinder> wires, const AttenuationModel& model,
                    const std::array<float, 65536>& mu, const DrrIndex& index, const Vec3& from_W, const Vec3& to_W) {
  const double h = vol.voxel_size_m();
  const Vec3 p = vol.ToVolume(from_W) / h;
  const Vec3 d = vol.ToVolume(to_W) / h - p;
  return VolumeSum(vol, index, mu, p, d, (to_W - from_W).norm()) + WireSum(vol, wires, model, mu, from_W, to_W);
}

double WireLineIntegral(const volume::Volume& vol, std::span<const WireCylinder> wires, const AttenuationModel& model,
                        const std::array<float, 65536>& mu, const Vec3& from_W, const Vec3& to_W) {
  return WireSum(vol, wires, model, mu, from_W, to_W);
}

LineIntegralImage RenderLineIntegrals(const Projector& pr, const volume::Volume& vol, std::span<const WireCylinder> wires,
                                      const AttenuationModel& model, int threads) {
  LineIntegralImage img;
  img.columns = pr.columns;
  img.rows = pr.rows;
  img.value.assign(static_cast<size_t>(pr.columns) * static_cast<size_t>(pr.rows), 0.0f);
  // Kept per calling thread from one image to the next: the μ table while
  // the model is the same (a function of the model alone) and the index's
  // storage (rebuilt every image: the volume may have changed).
  struct Scratch {
    AttenuationModel model;
    std::unique_ptr<std::array<float, 65536>> mu;
    DrrIndex index;
  };
  thread_local Scratch scratch;
  if (!scratch.mu || scratch.model.soft_tissue_cm2_per_g != model.soft_tissue_cm2_per_g ||
      scratch.model.bone_cm2_per_g != model.bone_cm2_per_g || scratch.model.steel_per_m != model.steel_per_m) {
    scratch.mu = std::make_unique<std::array<float, 65536>>(MuTable(model));
    scratch.model = model;
  }
  const std::array<float, 65536>* mu = scratch.mu.get();
  const int n = std::clamp(threads, 1, 64);
  BuildDrrIndex(vol, *mu, MainAxis(vol, pr.d_W), n, &scratch.index);
  const DrrIndex& ix = scratch.index;
  // The pixels whose rays can meet a stored brick: the box of the projected
  // corners of the stored bricks' box (a pixel more on every side); the rest
  // are 0 but for the wires.
  int i_lo = 0, i_hi = pr.columns, j_lo = 0, j_hi = pr.rows;
  const double h = vol.voxel_size_m();
  if ((ix.hi_vox.array() > ix.lo_vox.array()).all()) {
    double u0 = kInf, u1 = -kInf, v0 = kInf, v1 = -kInf;
    bool all = true;
    for (int corner = 0; corner < 8 && all; ++corner) {
      const Vec3 c_vox((corner & 1) ? ix.hi_vox.x() : ix.lo_vox.x(), (corner & 2) ? ix.hi_vox.y() : ix.lo_vox.y(),
                       (corner & 4) ? ix.hi_vox.z() : ix.lo_vox.z());
      const auto uv = pr.Project(vol.ToWorld(c_vox * h));
      if (!uv) {
        all = false;
        break;
      }
      u0 = std::min(u0, uv->x()), u1 = std::max(u1, uv->x());
      v0 = std::min(v0, uv->y()), v1 = std::max(v1, uv->y());
    }
    if (all) {
      auto clampi = [](double x, int hi) { return static_cast<int>(std::clamp(x, 0.0, static_cast<double>(hi))); };
      i_lo = clampi(std::floor(u0) - 1, pr.columns), i_hi = clampi(std::ceil(u1) + 2, pr.columns);
      j_lo = clampi(std::floor(v0) - 1, pr.rows), j_hi = clampi(std::ceil(v1) + 2, pr.rows);
    }
  } else {
    i_hi = j_hi = 0;  // all air
  }
  // Each pixel exactly as LineIntegral(…, ix, source, detector point) would
  // compute it (the same value to the bit, for callers that trace single
  // pixels again).
  const Vec3 p = vol.ToVolume(pr.source_W) / h;
  // Rows handed out one at a time, in order, to whichever worker is free
  // (neighbouring rows, at the same time, cross the same bricks; the rows
  // outside the stored bricks' box cost nothing, and a worker another
  // process slows takes fewer).
  std::atomic<int> next_row{wires.empty() ? j_lo : 0};
  const int end_row = wires.empty() ? j_hi : pr.rows;
  auto rows = [&](int) {
    for (int j; (j = next_row.fetch_add(1, std::memory_order_relaxed)) < end_row;) {
      float* row = img.value.data() + static_cast<size_t>(j) * static_cast<size_t>(pr.columns);
      const bool in_rows = j >= j_lo && j < j_hi;
      if (!in_rows && wires.empty()) continue;
      for (int i = wires.empty() ? i_lo : 0; i < (wires.empty() ? i_hi : pr.columns); ++i) {
        const Vec3 to_W = pr.DetectorPoint_W(i + 0.5, j + 0.5);
        double v = 0.0;
        if (in_rows && i >= i_lo && i < i_hi)
          v = VolumeSum(vol, ix, *mu, p, vol.ToVolume(to_W) / h - p, (to_W - pr.source_W).norm());
        if (!wires.empty()) v += WireSum(vol, wires, model, *mu, pr.source_W, to_W);
        row[i] = static_cast<float>(v);
      }
    }
  };
  std::vector<std::thread> pool;
  for (int w = 1; w < n; ++w) pool.emplace_back(rows, w);
  rows(0);
  for (auto& t : pool) t.join();
  return img;
}

}  // namespace kwsim::xray
