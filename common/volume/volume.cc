#include "common/volume/volume.h"

#include <zstd.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>

namespace kwsim::volume {
namespace {

constexpr uint64_t kHashSeed = 0x6B7773696D766F6Cull;  // "kwsimvol"
constexpr uint64_t kHashMul = 0x9E3779B97F4A7C15ull;

// Each step is a bijection of h for a fixed word and the word enters by xor,
// so two inputs that differ in exactly one word always hash differently.
constexpr uint64_t HashStep(uint64_t h, uint64_t w) {
  h ^= w;
  h *= kHashMul;
  h ^= h >> 32;
  return h;
}
// splitmix64's finaliser: spreads every input bit over the output.
constexpr uint64_t Avalanche(uint64_t x) {
  x ^= x >> 30;
  x *= 0xBF58476D1CE4E5B9ull;
  x ^= x >> 27;
  x *= 0x94D049BB133111EBull;
  x ^= x >> 31;
  return x;
}

uint64_t HashVoxels(const Voxel* v) noexcept {
  uint64_t h = kHashSeed;
  for (int i = 0; i < kBrickVoxels; i += 4) {
    // Explicit little-endian packing: the same hash on any host.
    const uint64_t w = static_cast<uint64_t>(v[i]) | (static_cast<uint64_t>(v[i + 1]) << 16) |
                       (static_cast<uint64_t>(v[i + 2]) << 32) | (static_cast<uint64_t>(v[i + 3]) << 48);
    h = HashStep(h, w);
  }
  return Avalanche(h);
}

const std::array<Voxel, kBrickVoxels>& AirBrick() {
  static const std::array<Voxel, kBrickVoxels> air{};
  return air;
}

uint64_t AirBrickHash() {
  static const uint64_t h = HashVoxels(AirBrick().data());
  return h;
}

std::string Ijk(const Eigen::Vector3i& v) {
  std::ostringstream s;
  s << "(" << v.x() << ", " << v.y() << ", " << v.z() << ")";
  return s.str();
}

// Squared distance from point p to segment a–b (all in voxel units).
inline double DistSqToSegment(const Vec3& p, const Vec3& a, const Vec3& ab, double ab2) noexcept {
  const Vec3 d = p - a;
  double t = ab2 > 0.0 ? d.dot(ab) / ab2 : 0.0;
  t = std::clamp(t, 0.0, 1.0);
  return (d - t * ab).squaredNorm();
}

struct Interval {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -std::numeric_limits<double>::infinity();
  bool empty() const { return !(lo <= hi); }
  void Hull(double l, double h) {
    lo = std::min(lo, l);
    hi = std::max(hi, h);
  }
};

// The x-interval where the row {(x, yc, zc)} lies inside the capsule a–b of
// radius r. The capsule is convex, so the row meets it in one interval: the
// hull of the row's intersections with the two end spheres and with the
// cylinder between them.
Interval RowInterval(const Vec3& a, const Vec3& b, const Vec3& ab, double ab2, double r, double yc,
                     double zc) noexcept {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  Interval out;
  const double r2 = r * r;
  for (const Vec3* c : {&a, &b}) {
    const double dy = yc - c->y();
    const double dz = zc - c->z();
    const double rhs = r2 - dy * dy - dz * dz;
    if (rhs >= 0.0) {
      const double s = std::sqrt(rhs);
      out.Hull(c->x() - s, c->x() + s);
    }
  }
  if (ab2 <= 0.0) return out;
  const Vec3 w0(-a.x(), yc - a.y(), zc - a.z());  // row point at x = 0, from a
  const double w0ab = w0.dot(ab);
  // Slab 0 <= t <= 1 with t(x) = (w0·ab + x·ab.x) / |ab|².
  double slo = -kInf;
  double shi = kInf;
  if (std::abs(ab.x()) > 1e-12) {
    const double x0 = -w0ab / ab.x();
    const double x1 = (ab2 - w0ab) / ab.x();
    slo = std::min(x0, x1);
    shi = std::max(x0, x1);
  } else {
    const double t = w0ab / ab2;
    if (t < 0.0 || t > 1.0) return out;
  }
  // Distance to the axis line: |u + x v|² <= r².
  const Vec3 u = w0 - (w0ab / ab2) * ab;
  const Vec3 v = Vec3::UnitX() - (ab.x() / ab2) * ab;
  const double A = v.squaredNorm();
  const double B = u.dot(v);
  const double C = u.squaredNorm() - r2;
  double clo = -kInf;
  double chi = kInf;
  if (A < 1e-12) {
    if (C > 0.0) return out;
  } else {
    const double disc = B * B - A * C;
    if (disc < 0.0) return out;
    const double sq = std::sqrt(disc);
    clo = (-B - sq) / A;
    chi = (-B + sq) / A;
  }
  const double lo = std::max(slo, clo);
  const double hi = std::min(shi, chi);
  if (lo <= hi) out.Hull(lo, hi);
  return out;
}

inline int ClampToInt(double v, int lo, int hi) {
  if (!(v >= lo)) return lo;  // also NaN
  if (v > hi) return hi;
  return static_cast<int>(v);
}

// Calls visit(x, y, z) for every voxel whose centre lies inside the capsule
// a–b of radius r, all in voxel units (voxel centres at integer + 0.5),
// row by row; stops early when visit returns false. The row interval only
// narrows the candidates (widened by one voxel); the per-voxel distance test
// decides, so the result does not depend on the interval's rounding.
template <class F>
void ForEachVoxelInCapsule(const Vec3& a, const Vec3& b, double r, const Eigen::Vector3i& dims, F&& visit) {
  if (!a.allFinite() || !b.allFinite() || !std::isfinite(r) || r < 0.0) return;
  const Vec3 ab = b - a;
  const double ab2 = ab.squaredNorm();
  const double r2 = r * r;
  const Vec3 lo = a.cwiseMin(b).array() - r;
  const Vec3 hi = a.cwiseMax(b).array() + r;
  Eigen::Vector3i i0, i1;
  for (int d = 0; d < 3; ++d) {
    i0[d] = ClampToInt(std::ceil(lo[d] - 0.5), 0, dims[d]);
    i1[d] = ClampToInt(std::floor(hi[d] - 0.5), -1, dims[d] - 1);
    if (i0[d] > i1[d]) return;
  }
  for (int z = i0.z(); z <= i1.z(); ++z) {
    const double zc = z + 0.5;
    for (int y = i0.y(); y <= i1.y(); ++y) {
      const double yc = y + 0.5;
      const Interval row = RowInterval(a, b, ab, ab2, r, yc, zc);
      if (row.empty()) continue;
      const int x0 = ClampToInt(std::ceil(row.lo - 0.5) - 1.0, i0.x(), i1.x());
      const int x1 = ClampToInt(std::floor(row.hi - 0.5) + 1.0, i0.x(), i1.x());
      for (int x = x0; x <= x1; ++x) {
        if (DistSqToSegment(Vec3(x + 0.5, yc, zc), a, ab, ab2) <= r2) {
          if (!visit(x, y, z)) return;
        }
      }
    }
  }
}

}  // namespace

const char* TissueName(Tissue t) {
  switch (t) {
    case Tissue::kAir: return "air";
    case Tissue::kSoftTissue: return "soft_tissue";
    case Tissue::kCancellous: return "cancellous";
    case Tissue::kCortical: return "cortical";
    case Tissue::kTendon: return "tendon";
    case Tissue::kNerve: return "nerve";
    case Tissue::kVessel: return "vessel";
    case Tissue::kMetal: return "metal";
  }
  return "unknown";
}

Voxel MakeVoxel(Tissue t, double density_gcc) noexcept {
  if (t == Tissue::kAir) return 0;
  double mg = std::isfinite(density_gcc) ? density_gcc * 1000.0 : 0.0;
  mg = std::clamp(mg, 0.0, static_cast<double>(kMaxDensity_mgcc));
  return PackVoxel(t, static_cast<uint16_t>(std::lround(mg)));
}

Volume::Volume(const Eigen::Vector3i& dims_vox, double voxel_size_m, const Pose& X_WV) : dims_(dims_vox), h_(voxel_size_m) {
  for (int d = 0; d < 3; ++d) {
    if (dims_vox[d] < 1 || dims_vox[d] > 16384) {
      throw std::invalid_argument("Volume: dims_vox[" + std::to_string(d) + "] = " + std::to_string(dims_vox[d]) +
                                  " is outside [1, 16384]");
    }
  }
  const double voxels = static_cast<double>(dims_vox.x()) * dims_vox.y() * dims_vox.z();
  if (voxels > 17179869184.0) {
    throw std::invalid_argument("Volume: dims_vox " + Ijk(dims_vox) + " hold more than 2^34 voxels");
  }
  if (!std::isfinite(voxel_size_m) || voxel_size_m < 1e-6 || voxel_size_m > 1.0) {
    throw std::invalid_argument("Volume: voxel_size_m = " + std::to_string(voxel_size_m) +
                                " is not a finite size in [1e-6, 1] m");
  }
  if (!AllFinite(X_WV) || X_WV.q.norm() < 1e-9) {
    throw std::invalid_argument("Volume: X_WV is not a finite pose");
  }
  brick_dims_ = (dims_.array() + kBrickEdge - 1) / kBrickEdge;
  table_.assign(static_cast<size_t>(brick_dims_.x()) * brick_dims_.y() * brick_dims_.z(), -1);
  set_X_WV(X_WV);
}

void Volume::set_X_WV(const Pose& X_WV) noexcept {
  X_WV_ = {X_WV.p_m, X_WV.q.normalized()};
  X_VW_ = X_WV_.Inverse();
}

Eigen::Vector3i Volume::BrickCoords(int32_t id) const noexcept {
  const int bx = id % brick_dims_.x();
  const int rest = id / brick_dims_.x();
  return {bx, rest % brick_dims_.y(), rest / brick_dims_.y()};
}

Voxel Volume::GetUnchecked(int x, int y, int z) const noexcept {
  const int32_t id = (x / kBrickEdge) + brick_dims_.x() * ((y / kBrickEdge) + brick_dims_.y() * (z / kBrickEdge));
  const Voxel* b = BrickData(id);
  return b == nullptr ? Voxel{0} : b[BrickVoxelOffset(x % kBrickEdge, y % kBrickEdge, z % kBrickEdge)];
}

Voxel Volume::Get(const Eigen::Vector3i& ijk) const noexcept {
  return InBounds(ijk) ? GetUnchecked(ijk.x(), ijk.y(), ijk.z()) : Voxel{0};
}

Voxel* Volume::AllocateBrick(int32_t id) {
  const size_t slot = storage_.size() / kBrickVoxels;
  storage_.resize(storage_.size() + kBrickVoxels, Voxel{0});
  table_[static_cast<size_t>(id)] = static_cast<int32_t>(slot);
  return storage_.data() + slot * kBrickVoxels;
}

void Volume::Set(const Eigen::Vector3i& ijk, Voxel v) {
  if (!InBounds(ijk)) {
    throw std::out_of_range("Volume::Set: voxel " + Ijk(ijk) + " is outside the grid " + Ijk(dims_));
  }
  if (!IsValidVoxel(v)) {
    throw std::invalid_argument("Volume::Set: voxel " + Ijk(ijk) + " value " + std::to_string(v) +
                                " has label " + std::to_string(v >> 12) + " (labels are 0..7, air has density 0)");
  }
  const Eigen::Vector3i b = ijk / kBrickEdge;
  const int32_t id = BrickId(b);
  const int32_t slot = table_[static_cast<size_t>(id)];
  Voxel* data = nullptr;
  if (slot < 0) {
    if (v == 0) return;  // air into a missing brick: nothing to store
    data = AllocateBrick(id);
  } else {
    data = storage_.data() + static_cast<size_t>(slot) * kBrickVoxels;
  }
  const Eigen::Vector3i l = ijk - b * kBrickEdge;
  data[BrickVoxelOffset(l.x(), l.y(), l.z())] = v;
}

void Volume::CopyBrick(int32_t id, std::span<Voxel, kBrickVoxels> out) const noexcept {
  const Voxel* b = BrickData(id);
  if (b == nullptr) {
    std::fill(out.begin(), out.end(), Voxel{0});
  } else {
    std::copy(b, b + kBrickVoxels, out.begin());
  }
}

void Volume::SetBrick(int32_t id, std::span<const Voxel, kBrickVoxels> voxels) {
  if (id < 0 || id >= brick_count()) {
    throw std::out_of_range("Volume::SetBrick: brick id " + std::to_string(id) + " is outside [0, " +
                            std::to_string(brick_count()) + ")");
  }
  const Eigen::Vector3i origin = BrickCoords(id) * kBrickEdge;
  bool all_air = true;
  for (int z = 0; z < kBrickEdge; ++z) {
    for (int y = 0; y < kBrickEdge; ++y) {
      for (int x = 0; x < kBrickEdge; ++x) {
        const Voxel v = voxels[static_cast<size_t>(BrickVoxelOffset(x, y, z))];
        if (v == 0) continue;
        all_air = false;
        const Eigen::Vector3i g = origin + Eigen::Vector3i(x, y, z);
        if (!IsValidVoxel(v)) {
          throw std::invalid_argument("Volume::SetBrick: brick " + std::to_string(id) + " voxel " + Ijk(g) +
                                      " value " + std::to_string(v) + " is not a valid voxel (label " +
                                      std::to_string(v >> 12) + ")");
        }
        if (!InBounds(g)) {
          throw std::invalid_argument("Volume::SetBrick: brick " + std::to_string(id) + " voxel " + Ijk(g) +
                                      " lies outside the grid " + Ijk(dims_) + " but is not air");
        }
      }
    }
  }
  const int32_t slot = table_[static_cast<size_t>(id)];
  if (slot < 0 && all_air) return;
  Voxel* data = slot < 0 ? AllocateBrick(id) : storage_.data() + static_cast<size_t>(slot) * kBrickVoxels;
  std::copy(voxels.begin(), voxels.end(), data);
}

void Volume::ReserveBricks(int32_t n) { storage_.reserve(static_cast<size_t>(std::max(n, 0)) * kBrickVoxels); }

void Volume::ShrinkToFit() {
  storage_.shrink_to_fit();
  table_.shrink_to_fit();
}

Tissue Volume::LabelAt(const Vec3& p_W) const noexcept {
  const Vec3 u = ToVolume(p_W) / h_;
  if (!u.allFinite()) return Tissue::kAir;
  const Eigen::Vector3i ijk(ClampToInt(std::floor(u.x()), -1, dims_.x()), ClampToInt(std::floor(u.y()), -1, dims_.y()),
                            ClampToInt(std::floor(u.z()), -1, dims_.z()));
  return LabelOf(Get(ijk));
}

double Volume::DensityAt_gcc(const Vec3& p_W) const noexcept {
  // Continuous index with voxel centres at integers.
  const Vec3 u = ToVolume(p_W) / h_ - Vec3::Constant(0.5);
  if (!u.allFinite()) return 0.0;
  const Vec3 f0 = u.array().floor();
  // Points further than one voxel outside only see air.
  if ((f0.array() < -1.0).any() || (f0.array() >= dims_.cast<double>().array()).any()) return 0.0;
  const Eigen::Vector3i i0 = f0.cast<int>();
  const Vec3 f = u - f0;
  double acc = 0.0;
  for (int c = 0; c < 8; ++c) {
    const int dx = c & 1, dy = (c >> 1) & 1, dz = (c >> 2) & 1;
    const double w = (dx ? f.x() : 1.0 - f.x()) * (dy ? f.y() : 1.0 - f.y()) * (dz ? f.z() : 1.0 - f.z());
    if (w == 0.0) continue;
    acc += w * DensityOf_gcc(Get(i0 + Eigen::Vector3i(dx, dy, dz)));
  }
  return acc;
}

SegmentProbe Volume::ProbeSegment(const Vec3& p0_W, const Vec3& p1_W, TissueMask hit_mask) const noexcept {
  SegmentProbe out;
  const Vec3 a = ToVolume(p0_W) / h_;
  const Vec3 b = ToVolume(p1_W) / h_;
  if (!a.allFinite() || !b.allFinite()) return out;
  const double len = (b - a).norm();
  // Half-voxel steps; capped so a wild segment cannot stall the tick.
  const int n = static_cast<int>(std::min(std::ceil(len / 0.5), 1e6));
  bool first_max = true;
  for (int k = 0; k <= n; ++k) {
    const double t = n == 0 ? 0.0 : static_cast<double>(k) / n;
    const Vec3 p = a + t * (b - a);
    const Eigen::Vector3i ijk(ClampToInt(std::floor(p.x()), -1, dims_.x()), ClampToInt(std::floor(p.y()), -1, dims_.y()),
                              ClampToInt(std::floor(p.z()), -1, dims_.z()));
    const Voxel v = Get(ijk);
    const Tissue label = LabelOf(v);
    out.labels_seen |= MaskOf(label);
    const double rho = DensityOf_gcc(v);
    if (first_max || rho > out.max_density_gcc) {
      out.max_density_gcc = rho;
      out.label_at_max = label;
      first_max = false;
    }
    if (out.first_hit_fraction < 0.0 && InMask(hit_mask, label)) out.first_hit_fraction = t;
  }
  return out;
}

TissueMask Volume::CapsuleLabels(const Vec3& p0_W, const Vec3& p1_W, double radius_m) const noexcept {
  TissueMask seen = 0;
  ForEachVoxelInCapsule(ToVolume(p0_W) / h_, ToVolume(p1_W) / h_, radius_m / h_, dims_, [&](int x, int y, int z) {
    seen |= MaskOf(LabelOf(GetUnchecked(x, y, z)));
    return true;
  });
  return seen;
}

bool Volume::CapsuleTouches(const Vec3& p0_W, const Vec3& p1_W, double radius_m, TissueMask mask) const noexcept {
  bool hit = false;
  ForEachVoxelInCapsule(ToVolume(p0_W) / h_, ToVolume(p1_W) / h_, radius_m / h_, dims_, [&](int x, int y, int z) {
    hit = InMask(mask, LabelOf(GetUnchecked(x, y, z)));
    return !hit;
  });
  return hit;
}

int64_t Volume::CountInCapsule(const Vec3& p0_W, const Vec3& p1_W, double radius_m, TissueMask mask) const noexcept {
  int64_t n = 0;
  ForEachVoxelInCapsule(ToVolume(p0_W) / h_, ToVolume(p1_W) / h_, radius_m / h_, dims_, [&](int x, int y, int z) {
    n += InMask(mask, LabelOf(GetUnchecked(x, y, z))) ? 1 : 0;
    return true;
  });
  return n;
}

double Volume::DepthInside_m(const Vec3& p_W, TissueMask mask, double max_search_m) const noexcept {
  const Vec3 p = ToVolume(p_W) / h_;
  if (!p.allFinite() || !(max_search_m > 0.0)) return 0.0;
  const Eigen::Vector3i c(ClampToInt(std::floor(p.x()), -1, dims_.x()), ClampToInt(std::floor(p.y()), -1, dims_.y()),
                          ClampToInt(std::floor(p.z()), -1, dims_.z()));
  if (!InMask(mask, LabelOf(Get(c)))) return 0.0;
  const double max_vox = std::min(max_search_m / h_, 1e4);
  double best2 = max_vox * max_vox;
  const int kmax = static_cast<int>(std::ceil(max_vox + 0.5));
  auto consider = [&](int dx, int dy, int dz) {
    const Eigen::Vector3i q = c + Eigen::Vector3i(dx, dy, dz);
    if (InMask(mask, LabelOf(Get(q)))) return;
    const double d2 = (q.cast<double>() + Vec3::Constant(0.5) - p).squaredNorm();
    best2 = std::min(best2, d2);
  };
  // Chebyshev shells outwards: every voxel of shell k+1 and beyond is at
  // least k + 0.5 voxels away, so stop once the best is that close.
  for (int k = 1; k <= kmax; ++k) {
    for (int dz = -k; dz <= k; ++dz) {
      for (int dy = -k; dy <= k; ++dy) {
        if (std::abs(dz) == k || std::abs(dy) == k) {
          for (int dx = -k; dx <= k; ++dx) consider(dx, dy, dz);
        } else {
          consider(-k, dy, dz);
          consider(k, dy, dz);
        }
      }
    }
    if (best2 <= (k + 0.5) * (k + 0.5)) break;
  }
  return std::sqrt(best2) * h_;
}

ErodeResult Volume::ErodeCapsule(const Vec3& p0_W, const Vec3& p1_W, double radius_m, TissueMask erode_mask,
                                 BrickIdSink& sink) noexcept {
  ErodeResult out;
  uint64_t removed_mgcc_total = 0;  // Σ density in mg/cc
  int32_t last_id = -1;
  const TissueMask mask = static_cast<TissueMask>(erode_mask & ~MaskOf(Tissue::kAir));
  ForEachVoxelInCapsule(ToVolume(p0_W) / h_, ToVolume(p1_W) / h_, radius_m / h_, dims_, [&](int x, int y, int z) {
    const int32_t id = (x / kBrickEdge) + brick_dims_.x() * ((y / kBrickEdge) + brick_dims_.y() * (z / kBrickEdge));
    const int32_t slot = table_[static_cast<size_t>(id)];
    if (slot < 0) return true;
    Voxel& v = storage_[static_cast<size_t>(slot) * kBrickVoxels +
                        static_cast<size_t>(BrickVoxelOffset(x % kBrickEdge, y % kBrickEdge, z % kBrickEdge))];
    if (!InMask(mask, LabelOf(v))) return true;
    removed_mgcc_total += DensityOf_mgcc(v);
    v = 0;
    ++out.voxels_removed;
    // Rows walk x, so consecutive removals mostly share a brick.
    if (id != last_id) {
      last_id = id;
      if (!sink.Add(id)) out.sink_overflowed = true;
    }
    return true;
  });
  const double voxel_m3 = h_ * h_ * h_;
  out.removed_m3 = static_cast<double>(out.voxels_removed) * voxel_m3;
  // mg/cc → kg/m³ is ×1.
  out.removed_mass_kg = static_cast<double>(removed_mgcc_total) * voxel_m3;
  return out;
}

uint64_t Volume::HashBrickVoxels(std::span<const Voxel, kBrickVoxels> voxels) noexcept { return HashVoxels(voxels.data()); }

uint64_t Volume::BrickHash(int32_t id) const noexcept {
  const Voxel* b = BrickData(id);
  return b == nullptr ? AirBrickHash() : HashVoxels(b);
}

namespace {
uint64_t CombineBrickHashes(const Eigen::Vector3i& dims, double h_m, std::span<const uint64_t> brick_hashes) noexcept {
  uint64_t h = kHashSeed;
  h = HashStep(h, static_cast<uint64_t>(static_cast<uint32_t>(dims.x())) |
                      (static_cast<uint64_t>(static_cast<uint32_t>(dims.y())) << 32));
  h = HashStep(h, static_cast<uint64_t>(static_cast<uint32_t>(dims.z())));
  h = HashStep(h, std::bit_cast<uint64_t>(h_m));
  for (const uint64_t b : brick_hashes) h = HashStep(h, b);
  return Avalanche(h);
}
}  // namespace

uint64_t Volume::ContentHash() const { return ContentHasher(*this).Value(); }

std::string HexHash(uint64_t v) {
  char buf[19];
  std::snprintf(buf, sizeof buf, "0x%016llx", static_cast<unsigned long long>(v));
  return buf;
}

ContentHasher::ContentHasher(const Volume& v)
    : dims_(v.dims_vox()), h_(v.voxel_size_m()), brick_hashes_(static_cast<size_t>(v.brick_count())) {
  for (int32_t id = 0; id < v.brick_count(); ++id) brick_hashes_[static_cast<size_t>(id)] = v.BrickHash(id);
}

ContentHasher::ContentHasher(const Eigen::Vector3i& dims_vox, double voxel_size_m)
    : dims_(dims_vox),
      h_(voxel_size_m),
      brick_hashes_(static_cast<size_t>(((dims_vox.array() + kBrickEdge - 1) / kBrickEdge).prod()), AirBrickHash()) {}

bool ContentHasher::Update(int32_t id, uint64_t brick_hash) noexcept {
  if (id < 0 || static_cast<size_t>(id) >= brick_hashes_.size()) return false;
  brick_hashes_[static_cast<size_t>(id)] = brick_hash;
  return true;
}

uint64_t ContentHasher::Value() const noexcept { return CombineBrickHashes(dims_, h_, brick_hashes_); }

std::vector<uint8_t> Volume::EncodeBrickVoxels(std::span<const Voxel, kBrickVoxels> voxels) {
  std::array<uint8_t, kBrickRawBytes> raw;
  for (int i = 0; i < kBrickVoxels; ++i) {
    raw[2 * static_cast<size_t>(i)] = static_cast<uint8_t>(voxels[static_cast<size_t>(i)] & 0xFF);
    raw[2 * static_cast<size_t>(i) + 1] = static_cast<uint8_t>(voxels[static_cast<size_t>(i)] >> 8);
  }
  std::vector<uint8_t> out(ZSTD_compressBound(raw.size()));
  const size_t n = ZSTD_compress(out.data(), out.size(), raw.data(), raw.size(), 3);
  if (ZSTD_isError(n)) {
    throw std::runtime_error(std::string("EncodeBrick: zstd failed: ") + ZSTD_getErrorName(n));
  }
  out.resize(n);
  return out;
}

std::vector<uint8_t> Volume::EncodeBrick(int32_t id) const {
  if (id < 0 || id >= brick_count()) {
    throw std::out_of_range("Volume::EncodeBrick: brick id " + std::to_string(id) + " is outside [0, " +
                            std::to_string(brick_count()) + ")");
  }
  const Voxel* b = BrickData(id);
  return EncodeBrickVoxels(std::span<const Voxel, kBrickVoxels>(b == nullptr ? AirBrick().data() : b, kBrickVoxels));
}

void Volume::DecodeBrickInto(int32_t id, std::span<const uint8_t> bytes) {
  if (id < 0 || id >= brick_count()) {
    throw std::out_of_range("Volume::DecodeBrickInto: brick id " + std::to_string(id) + " is outside [0, " +
                            std::to_string(brick_count()) + ")");
  }
  const std::string where =
      "Volume::DecodeBrickInto: brick " + std::to_string(id) + " (" + std::to_string(bytes.size()) + " bytes): ";
  if (bytes.empty()) throw std::runtime_error(where + "no data");
  const unsigned long long content = ZSTD_getFrameContentSize(bytes.data(), bytes.size());
  if (content == ZSTD_CONTENTSIZE_ERROR) throw std::runtime_error(where + "not a zstd frame");
  if (content != ZSTD_CONTENTSIZE_UNKNOWN && content != kBrickRawBytes) {
    throw std::runtime_error(where + "frame holds " + std::to_string(content) + " bytes, a brick is " +
                             std::to_string(kBrickRawBytes));
  }
  const size_t frame = ZSTD_findFrameCompressedSize(bytes.data(), bytes.size());
  if (ZSTD_isError(frame)) {
    throw std::runtime_error(where + "truncated or corrupt zstd frame (" + ZSTD_getErrorName(frame) + ")");
  }
  if (frame != bytes.size()) {
    throw std::runtime_error(where + std::to_string(bytes.size() - frame) + " bytes after the zstd frame");
  }
  std::array<uint8_t, kBrickRawBytes> raw;
  const size_t n = ZSTD_decompress(raw.data(), raw.size(), bytes.data(), bytes.size());
  if (ZSTD_isError(n)) {
    throw std::runtime_error(where + "zstd: " + ZSTD_getErrorName(n));
  }
  if (n != kBrickRawBytes) {
    throw std::runtime_error(where + "decompressed to " + std::to_string(n) + " bytes, a brick is " +
                             std::to_string(kBrickRawBytes));
  }
  std::array<Voxel, kBrickVoxels> voxels;
  for (size_t i = 0; i < voxels.size(); ++i) {
    voxels[i] = static_cast<Voxel>(raw[2 * i] | (raw[2 * i + 1] << 8));
  }
  try {
    SetBrick(id, voxels);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(where + e.what());
  }
}

size_t Volume::StoredBytes() const noexcept {
  return storage_.capacity() * sizeof(Voxel) + table_.capacity() * sizeof(int32_t);
}

}  // namespace kwsim::volume
