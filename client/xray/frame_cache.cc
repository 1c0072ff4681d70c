#include "client/xray/frame_cache.h"

#include <algorithm>
#include <cmath>
#include <thread>

namespace kwsim::xray {
namespace {

// Pixel rectangle [i0, i1] x [j0, j1] (inclusive) whose pixel centres can see
// the convex hull of `corners`, one pixel of margin; false when a corner does
// not project (behind the source): the caller must then trace everything.
bool PixelBox(const Projector& pr, std::span<const Vec3> corners, int* i0, int* i1, int* j0, int* j1) {
  double u0 = 1e300, u1 = -1e300, v0 = 1e300, v1 = -1e300;
  for (const Vec3& c : corners) {
    const auto q = pr.Project(c);
    if (!q) return false;
    u0 = std::min(u0, q->x());
    u1 = std::max(u1, q->x());
    v0 = std::min(v0, q->y());
    v1 = std::max(v1, q->y());
  }
  // Pixel i's ray goes through detector coordinate i + 0.5.
  *i0 = std::max(0, static_cast<int>(std::floor(u0 - 0.5)) - 1);
  *i1 = std::min(pr.columns - 1, static_cast<int>(std::ceil(u1 - 0.5)) + 1);
  *j0 = std::max(0, static_cast<int>(std::floor(v0 - 0.5)) - 1);
  *j1 = std::min(pr.rows - 1, static_cast<int>(std::ceil(v1 - 0.5)) + 1);
  return true;
}

template <typename Fn>
void ParallelRows(int rows, int threads, Fn&& fn) {
  const int n = std::clamp(threads, 1, 64);
  std::vector<std::thread> pool;
  for (int w = 1; w < n; ++w) pool.emplace_back([&, w] {
    for (int j = w; j < rows; j += n) fn(j);
  });
  for (int j = 0; j < rows; j += n) fn(j);
  for (auto& t : pool) t.join();
}

}  // namespace

FrameCache::FrameCache(AttenuationModel model)
    : model_(model), mu_(std::make_unique<std::array<float, 65536>>(MuTable(model))) {}

bool FrameCache::SameView(const Projector& p, const volume::Volume& v) const {
  const Projector& q = projector_;
  return valid_ && p.columns == q.columns && p.rows == q.rows && p.source_W == q.source_W &&
         p.detector_centre_W == q.detector_centre_W && p.u_W == q.u_W && p.v_W == q.v_W && p.pixel_u_m == q.pixel_u_m &&
         p.pixel_v_m == q.pixel_v_m && v.dims_vox() == dims_ && v.voxel_size_m() == voxel_m_ &&
         v.X_WV().p_m == X_WV_.p_m && v.X_WV().q.coeffs() == X_WV_.q.coeffs();
}

const LineIntegralImage& FrameCache::Update(const Projector& pr, const volume::Volume& vol,
                                            std::span<const int32_t> changed, int threads) {
  stats_ = {};
  stats_.changed_bricks = changed.size();
  bool full = !SameView(pr, vol);
  if (!full && !changed.empty()) {
    mask_.assign(static_cast<size_t>(pr.columns) * static_cast<size_t>(pr.rows), 0);
    const Eigen::Vector3i& nb = vol.brick_dims();
    const double edge_m = volume::kBrickEdge * vol.voxel_size_m();
    for (const int32_t id : changed) {
      if (id < 0 || id >= vol.brick_count()) continue;
      const Eigen::Vector3i b(id % nb.x(), (id / nb.x()) % nb.y(), id / (nb.x() * nb.y()));
      std::array<Vec3, 8> corners;
      for (int k = 0; k < 8; ++k) {
        const Vec3 lo = b.cast<double>() * edge_m;
        corners[static_cast<size_t>(k)] =
            vol.ToWorld(lo + Vec3((k & 1) ? edge_m : 0.0, (k & 2) ? edge_m : 0.0, (k & 4) ? edge_m : 0.0));
      }
      int i0, i1, j0, j1;
      if (!PixelBox(pr, corners, &i0, &i1, &j0, &j1)) {
        full = true;
        break;
      }
      for (int j = j0; j <= j1; ++j)
        std::fill(mask_.begin() + static_cast<std::ptrdiff_t>(j) * pr.columns + i0,
                  mask_.begin() + static_cast<std::ptrdiff_t>(j) * pr.columns + i1 + 1, uint8_t{1});
    }
  }
  if (!full && changed.empty()) return image_;  // nothing new
  if (full) {
    image_ = RenderLineIntegrals(pr, vol, {}, model_, threads);
    stats_.retraced_pixels = image_.value.size();
  } else {
    // The same traversal and index as RenderLineIntegrals: the same float per pixel.
    BuildDrrIndex(vol, *mu_, MainAxis(vol, pr.detector_centre_W - pr.source_W), threads, &index_);
    std::vector<size_t> traced(static_cast<size_t>(std::clamp(threads, 1, 64)), 0);
    ParallelRows(pr.rows, threads, [&](int j) {
      size_t n = 0;
      for (int i = 0; i < pr.columns; ++i) {
        const size_t at = static_cast<size_t>(j) * static_cast<size_t>(pr.columns) + static_cast<size_t>(i);
        if (!mask_[at]) continue;
        image_.value[at] = static_cast<float>(
            LineIntegral(vol, {}, model_, *mu_, index_, pr.source_W, pr.DetectorPoint_W(i + 0.5, j + 0.5)));
        ++n;
      }
      traced[static_cast<size_t>(j % static_cast<int>(traced.size()))] += n;
    });
    for (size_t n : traced) stats_.retraced_pixels += n;
  }
  stats_.full = full;
  valid_ = true;
  projector_ = pr;
  X_WV_ = vol.X_WV();
  dims_ = vol.dims_vox();
  voxel_m_ = vol.voxel_size_m();
  return image_;
}

LineIntegralImage WithWires(const LineIntegralImage& volume_image, const Projector& pr, const volume::Volume& vol,
                            std::span<const WireCylinder> wires, const AttenuationModel& model,
                            const std::array<float, 65536>& mu) {
  LineIntegralImage out = volume_image;
  if (wires.empty()) return out;
  for (const WireCylinder& w : wires) {
    // The cylinder's axis-aligned box contains it; its projection contains the wire's.
    std::array<Vec3, 8> corners;
    const Vec3 lo = w.a_W.cwiseMin(w.b_W) - Vec3::Constant(w.radius_m), hi = w.a_W.cwiseMax(w.b_W) + Vec3::Constant(w.radius_m);
    for (int k = 0; k < 8; ++k)
      corners[static_cast<size_t>(k)] = Vec3((k & 1) ? hi.x() : lo.x(), (k & 2) ? hi.y() : lo.y(), (k & 4) ? hi.z() : lo.z());
    int i0 = 0, i1 = pr.columns - 1, j0 = 0, j1 = pr.rows - 1;
    PixelBox(pr, corners, &i0, &i1, &j0, &j1);  // a corner behind the source: every pixel
    const std::span<const WireCylinder> one(&w, 1);
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i)
        out.value[static_cast<size_t>(j) * static_cast<size_t>(pr.columns) + static_cast<size_t>(i)] +=
            static_cast<float>(WireLineIntegral(vol, one, model, mu, pr.source_W, pr.DetectorPoint_W(i + 0.5, j + 0.5)));
  }
  return out;
}

}  // namespace kwsim::xray
