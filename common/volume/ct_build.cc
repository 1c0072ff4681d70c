// The conversion every CT reader shares: source values on the file's grid →
// Volume (calibration, labels, crop, resampling) and the named bones' shapes.
// Contract in volume_io.h.
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

#include "common/volume/ct_source.h"

namespace kwsim::volume::detail {
namespace fs = std::filesystem;
namespace {

std::string Vec(const Vec3& v) {
  std::ostringstream s;
  s << v.x() << " " << v.y() << " " << v.z();
  return s.str();
}

// Orthonormal columns (Gram–Schmidt) from directions checked to be close to it.
Mat3 CheckedDirections(const SourceImage& img) {
  const Mat3& d = img.dirs;
  std::ostringstream text;
  text << Vec(d.col(0)) << " | " << Vec(d.col(1)) << " | " << Vec(d.col(2));
  if (!d.allFinite() || !((d.transpose() * d - Mat3::Identity()).cwiseAbs().maxCoeff() < 1e-4)) {
    Fail(img.file, img.dirs_line, img.dirs_field, text.str(), "axis directions must be orthonormal (no shear)");
  }
  Mat3 q;
  q.col(0) = d.col(0).normalized();
  q.col(1) = (d.col(1) - q.col(0) * q.col(0).dot(d.col(1))).normalized();
  q.col(2) = d.col(2) - q.col(0) * q.col(0).dot(d.col(2));
  q.col(2) = (q.col(2) - q.col(1) * q.col(1).dot(q.col(2))).normalized();
  return q;
}

// A label volume ready for nearest-neighbour lookups at world points (mm).
struct LabelLookup {
  SourceImage img;
  Mat3 inv_dirs;  // transpose of orthonormal directions (reflections allowed)
  std::optional<int> At(const Vec3& p_mm) const {
    const Vec3 u = (inv_dirs * (p_mm - img.origin_mm)).cwiseQuotient(img.spacing_mm);
    Eigen::Vector3i i;
    for (int d = 0; d < 3; ++d) {
      const double r = std::round(u[d]);
      if (!(r >= 0.0 && r < img.dims[d])) return std::nullopt;
      i[d] = static_cast<int>(r);
    }
    const size_t k = static_cast<size_t>(i.x()) + static_cast<size_t>(img.dims.x()) * (static_cast<size_t>(i.y()) + static_cast<size_t>(img.dims.y()) * i.z());
    return static_cast<int>(std::lround(img.values[k]));
  }
};

struct BoneAccumulator {
  std::vector<Vec3> points_m;
  std::vector<bool> cortical;
};

CtBone EstimateBone(const std::string& name, const BoneAccumulator& acc) {
  CtBone b;
  b.name = name;
  b.voxels = static_cast<int64_t>(acc.points_m.size());
  Vec3 mean = Vec3::Zero();
  for (const Vec3& p : acc.points_m) mean += p;
  mean /= static_cast<double>(acc.points_m.size());
  Mat3 cov = Mat3::Zero();
  for (const Vec3& p : acc.points_m) cov += (p - mean) * (p - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Mat3> es(cov);
  Vec3 axis = es.eigenvectors().col(2).normalized();  // largest eigenvalue last
  Eigen::Index big = 0;
  axis.cwiseAbs().maxCoeff(&big);
  if (axis[big] < 0) axis = -axis;
  double tmin = 1e300, tmax = -1e300;
  for (const Vec3& p : acc.points_m) {
    const double t = axis.dot(p - mean);
    tmin = std::min(tmin, t);
    tmax = std::max(tmax, t);
  }
  b.base_m = mean + axis * tmin;
  b.head_m = mean + axis * tmax;
  const double t0 = tmin + (tmax - tmin) / 3.0, t1 = tmin + 2.0 * (tmax - tmin) / 3.0;
  double r2 = 0.0;
  int64_t n = 0, cort = 0;
  for (size_t i = 0; i < acc.points_m.size(); ++i) {
    const Vec3 d = acc.points_m[i] - mean;
    const double t = axis.dot(d);
    if (t < t0 || t > t1) continue;
    r2 += (d - axis * t).squaredNorm();
    ++n;
    if (acc.cortical[i]) ++cort;
  }
  if (n > 0) {
    b.shaft_radius_m = std::sqrt(2.0 * r2 / static_cast<double>(n));
    const double f = static_cast<double>(cort) / static_cast<double>(n);
    b.cortex_thickness_m = b.shaft_radius_m * (1.0 - std::sqrt(std::max(0.0, 1.0 - f)));
  }
  return b;
}

}  // namespace

ImportedCt BuildVolume(const SourceImage& img, const VolumeReadOptions& opt) {
  opt.hu.ValidateOrThrow();
  opt.calibration.ValidateOrThrow();
  if (!std::isfinite(opt.voxel_size_m) || opt.voxel_size_m < 0.0) {
    throw std::invalid_argument("VolumeReadOptions.voxel_size_m = " + std::to_string(opt.voxel_size_m) +
                                " must be 0 (file spacing) or positive");
  }
  const Eigen::Vector3i n = img.dims;
  if (static_cast<size_t>(n.x()) * n.y() * n.z() != img.values.size()) {
    Fail(img.file, 0, "dimensions", Vec(n.cast<double>()), "do not match the values read");
  }
  const std::string sp = Vec(img.spacing_mm);
  for (int d = 0; d < 3; ++d) {
    if (!std::isfinite(img.spacing_mm[d]) || !(img.spacing_mm[d] > 0.0)) {
      Fail(img.file, img.spacing_line, img.spacing_field, sp, "spacing must be finite and positive");
    }
  }
  if (!img.origin_mm.allFinite()) Fail(img.file, 0, "origin", Vec(img.origin_mm), "not finite");
  Mat3 D = CheckedDirections(img);
  Vec3 origin = img.origin_mm;
  const Vec3 s = img.spacing_mm;
  // A left-handed grid: reverse index x (same world positions).
  const bool flip = D.determinant() < 0.0;
  if (flip) {
    origin += D.col(0) * ((n.x() - 1) * s.x());
    D.col(0) = -D.col(0);
  }

  // Crop: [lo, hi) in the (possibly reversed) index space.
  Eigen::Vector3i lo = Eigen::Vector3i::Zero(), hi = n;
  if (opt.crop.kind == CropBox::Kind::kIndex) {
    const auto& c = opt.crop;
    std::ostringstream t;  // (not "[" + std::string: gcc 12's -Wrestrict false positive)
    t << "[" << Vec(c.lo.cast<double>()) << "] .. [" << Vec(c.hi.cast<double>()) << ")";
    const std::string text = t.str();
    if (!((c.lo.array() >= 0).all() && (c.lo.array() < c.hi.array()).all() && (c.hi.array() <= n.array()).all())) {
      Fail(img.file, 0, "crop index box", text, "must satisfy 0 <= lo < hi <= dims (" + Vec(n.cast<double>()) + ")");
    }
    lo = c.lo;
    hi = c.hi;
    if (flip) {
      lo.x() = n.x() - c.hi.x();
      hi.x() = n.x() - c.lo.x();
    }
  } else if (opt.crop.kind == CropBox::Kind::kWorld) {
    const auto& c = opt.crop;
    std::ostringstream t;
    t << "[" << Vec(c.min_mm) << "] .. [" << Vec(c.max_mm) << "] mm";
    const std::string text = t.str();
    if (!c.min_mm.allFinite() || !c.max_mm.allFinite() || !(c.min_mm.array() < c.max_mm.array()).all()) {
      Fail(img.file, 0, "crop box", text, "needs finite min < max on every axis");
    }
    Vec3 umin = Vec3::Constant(1e300), umax = Vec3::Constant(-1e300);
    for (int k = 0; k < 8; ++k) {
      const Vec3 p((k & 1) ? c.max_mm.x() : c.min_mm.x(), (k & 2) ? c.max_mm.y() : c.min_mm.y(),
                   (k & 4) ? c.max_mm.z() : c.min_mm.z());
      const Vec3 u = (D.transpose() * (p - origin)).cwiseQuotient(s);
      umin = umin.cwiseMin(u);
      umax = umax.cwiseMax(u);
    }
    for (int d = 0; d < 3; ++d) {
      // Voxel i spans [i − ½, i + ½] in index units.
      lo[d] = static_cast<int>(std::clamp(std::floor(umin[d] - 0.5) + 1.0, 0.0, static_cast<double>(n[d])));
      hi[d] = static_cast<int>(std::clamp(std::ceil(umax[d] + 0.5), 0.0, static_cast<double>(n[d])));
      if (lo[d] >= hi[d]) Fail(img.file, 0, "crop box", text, "misses the volume");
    }
  }

  const Vec3 spacing_m = s * 1e-3;
  const bool isotropic = spacing_m.maxCoeff() - spacing_m.minCoeff() <= 1e-6 * spacing_m.maxCoeff();
  const bool resample =
      opt.voxel_size_m > 0.0 && !(isotropic && std::abs(opt.voxel_size_m - spacing_m.x()) <= 1e-9 * spacing_m.x());
  if (!resample && !isotropic) {
    Fail(img.file, img.spacing_line, img.spacing_field, sp,
         "anisotropic spacing: set VolumeReadOptions.voxel_size_m to resample to cubes");
  }
  const double vox = resample ? opt.voxel_size_m : spacing_m.x();
  if (vox < 1e-6 || vox > 1.0) Fail(img.file, img.spacing_line, img.spacing_field, sp, "voxel size outside [1 µm, 1 m]");
  const Eigen::Vector3i kept = hi - lo;
  Eigen::Vector3i m = kept;
  if (resample) {
    for (int d = 0; d < 3; ++d) {
      const double cells = std::round(kept[d] * spacing_m[d] / vox);
      if (cells > kMaxDim) Fail(img.file, img.spacing_line, img.spacing_field, sp, "resampled grid exceeds 16384 voxels per axis");
      m[d] = std::max(1, static_cast<int>(cells));
    }
  }
  if (static_cast<int64_t>(m.x()) * m.y() * m.z() > kMaxOutputVoxels) {
    Fail(img.file, img.spacing_line, img.spacing_field, sp, "the volume would exceed 2^31 voxels (the import bound)");
  }
  const Quat q(D);
  const Vec3 corner_mm = origin + D * ((lo.cast<double>() - Vec3::Constant(0.5)).cwiseProduct(s));
  const Pose X_WV{corner_mm * 1e-3, q};

  std::optional<LabelLookup> labels;
  if (!opt.labels.file.empty()) {
    LabelLookup l{ReadSource(opt.labels.file, "", ""), Mat3::Identity()};
    l.inv_dirs = CheckedDirections(l.img).transpose();  // orthonormal: the inverse (a reflection stays one)
    labels.emplace(std::move(l));
  }

  const float slope = static_cast<float>(opt.hu.rescale_slope), intercept = static_cast<float>(opt.hu.rescale_intercept);
  auto hu_at = [&](int x, int y, int z) -> double {
    if (flip) x = n.x() - 1 - x;
    const size_t i = static_cast<size_t>(x) + static_cast<size_t>(n.x()) * (static_cast<size_t>(y) + static_cast<size_t>(n.y()) * z);
    return static_cast<double>(slope) * img.values[i] + intercept;
  };
  // World centre (mm) of output voxel (x, y, z).
  const double vox_mm = vox * 1e3;
  auto centre_mm = [&](int x, int y, int z) { return Vec3(corner_mm + D * ((Vec3(x, y, z).array() + 0.5) * vox_mm).matrix()); };
  auto tissue_at = [&](double hu, int x, int y, int z) {
    if (labels) {
      if (const auto v = labels->At(centre_mm(x, y, z))) {
        const auto it = opt.labels.tissue_of.find(*v);
        if (it != opt.labels.tissue_of.end()) return it->second;
      }
    }
    return HuToTissue(hu, opt.hu);
  };

  Volume vol(m, vox, X_WV);
  for (int z = 0; z < m.z(); ++z) {
    for (int y = 0; y < m.y(); ++y) {
      for (int x = 0; x < m.x(); ++x) {
        double hu = 0.0;
        if (!resample) {
          hu = hu_at(x + lo.x(), y + lo.y(), z + lo.z());
        } else {
          // Trilinear between source voxel centres, clamped at the faces of the kept box.
          const Vec3 c = (Vec3(x, y, z).array() + 0.5) * vox;
          std::array<int, 3> i0{}, i1{};
          std::array<double, 3> w{};
          for (int d = 0; d < 3; ++d) {
            const double u = std::clamp(c[d] / spacing_m[d] - 0.5, 0.0, static_cast<double>(kept[d] - 1));
            const auto k = static_cast<size_t>(d);
            i0[k] = static_cast<int>(std::floor(u));
            i1[k] = std::min(i0[k] + 1, kept[d] - 1);
            w[k] = u - i0[k];
            i0[k] += lo[d];
            i1[k] += lo[d];
          }
          for (int k = 0; k < 8; ++k) {
            const int ix = (k & 1) ? i1[0] : i0[0], iy = (k & 2) ? i1[1] : i0[1], iz = (k & 4) ? i1[2] : i0[2];
            const double wk = ((k & 1) ? w[0] : 1 - w[0]) * ((k & 2) ? w[1] : 1 - w[1]) * ((k & 4) ? w[2] : 1 - w[2]);
            if (wk != 0.0) hu += wk * hu_at(ix, iy, iz);
          }
        }
        const Tissue t = tissue_at(hu, x, y, z);
        if (t == Tissue::kAir) continue;
        const Voxel out = MakeVoxel(t, opt.calibration.Density_gcc(hu));
        if (out != 0) vol.Set({x, y, z}, out);
      }
    }
  }

  // Named bones.
  std::vector<BoneAccumulator> acc(opt.bones.size());
  std::unordered_map<int, size_t> by_label;
  for (size_t b = 0; b < opt.bones.size(); ++b) {
    const BoneSpec& spec = opt.bones[b];
    if (spec.label_value) {
      if (!labels) {
        throw std::runtime_error(img.file.string() + ": bone '" + spec.name + "': label value " +
                                 std::to_string(*spec.label_value) + " needs a label volume");
      }
      by_label[*spec.label_value] = b;
    }
  }
  if (!by_label.empty()) {
    for (int z = 0; z < m.z(); ++z)
      for (int y = 0; y < m.y(); ++y)
        for (int x = 0; x < m.x(); ++x) {
          const Voxel v = vol.Get({x, y, z});
          if (v == 0) continue;
          const Vec3 c = centre_mm(x, y, z);
          const auto lv = labels->At(c);
          if (!lv) continue;
          const auto it = by_label.find(*lv);
          if (it == by_label.end()) continue;
          acc[it->second].points_m.push_back(c * 1e-3);
          acc[it->second].cortical.push_back(LabelOf(v) == Tissue::kCortical);
        }
  }
  for (size_t b = 0; b < opt.bones.size(); ++b) {
    const BoneSpec& spec = opt.bones[b];
    if (spec.label_value || !spec.region_mm) continue;
    const Eigen::AlignedBox3d& box = *spec.region_mm;
    // The region's index bounding box in the output grid.
    Vec3 umin = Vec3::Constant(1e300), umax = Vec3::Constant(-1e300);
    for (int k = 0; k < 8; ++k) {
      const Vec3 u = D.transpose() * (box.corner(static_cast<Eigen::AlignedBox3d::CornerType>(k)) - corner_mm) / vox_mm;
      umin = umin.cwiseMin(u);
      umax = umax.cwiseMax(u);
    }
    Eigen::Vector3i a, e;
    for (int d = 0; d < 3; ++d) {
      a[d] = static_cast<int>(std::clamp(std::floor(umin[d]), 0.0, static_cast<double>(m[d])));
      e[d] = static_cast<int>(std::clamp(std::ceil(umax[d]), 0.0, static_cast<double>(m[d])));
    }
    for (int z = a.z(); z < e.z(); ++z)
      for (int y = a.y(); y < e.y(); ++y)
        for (int x = a.x(); x < e.x(); ++x) {
          const Voxel v = vol.Get({x, y, z});
          if (!InMask(kBoneMask, LabelOf(v))) continue;
          const Vec3 c = centre_mm(x, y, z);
          if (!box.contains(c)) continue;
          acc[b].points_m.push_back(c * 1e-3);
          acc[b].cortical.push_back(LabelOf(v) == Tissue::kCortical);
        }
  }
  std::vector<CtBone> bones;
  for (size_t b = 0; b < opt.bones.size(); ++b) {
    const BoneSpec& spec = opt.bones[b];
    if (acc[b].points_m.empty()) {
      const std::string what = spec.label_value ? "label value " + std::to_string(*spec.label_value)
                                                : std::string("bone voxels in its region");
      throw std::runtime_error(img.file.string() + ": bone '" + spec.name + "': no " + what);
    }
    bones.push_back(EstimateBone(spec.name, acc[b]));
  }
  return {std::move(vol), std::move(bones)};
}

}  // namespace kwsim::volume::detail
