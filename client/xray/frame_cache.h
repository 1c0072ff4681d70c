// Fluoroscopy frame after frame (issue: kwsim-xray): the C-arm stays where it
// is while the trainee drills, so a frame's volume line integrals differ from
// the last frame's only on the rays that cross a brick edited since. The
// cache keeps the last frame's volume image (no wires) and re-traces only the
// pixels inside the projected bounding box of each edited brick (a brick is
// convex: every ray through it meets the detector inside the convex hull of
// its projected corners, so inside their bounding box); a new projector, a
// moved volume or a new attempt renders in full. The wires, which move every
// frame, are added analytically afterwards (WithWires), pixel by pixel
// inside each wire's projected bounding box.
//
// Thread: one thread calls Update; it spreads the tracing over `threads`.
// Not real-time.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "client/xray/carm.h"
#include "client/xray/drr.h"
#include "common/volume/volume.h"

namespace kwsim::xray {

struct FrameCacheStats {
  bool full = false;              // rendered in full
  size_t retraced_pixels = 0;     // rays traced this update
  size_t changed_bricks = 0;
};

class FrameCache {
 public:
  explicit FrameCache(AttenuationModel model = {});

  // The volume's line integrals (no wires) for `projector`. `changed_bricks`:
  // the bricks written since the previous Update of the same volume (the
  // session mirror's MirrorChanges.changed_bricks, accumulated).
  const LineIntegralImage& Update(const Projector& projector, const volume::Volume& volume,
                                  std::span<const int32_t> changed_bricks, int threads);
  // The next Update renders in full (a new attempt or session: another volume).
  void Invalidate() { valid_ = false; }
  const FrameCacheStats& last() const { return stats_; }
  // μ per voxel value for this cache's model (MuTable), built once.
  const std::array<float, 65536>& mu_table() const { return *mu_; }

 private:
  bool SameView(const Projector& p, const volume::Volume& v) const;

  AttenuationModel model_;
  std::unique_ptr<std::array<float, 65536>> mu_;
  bool valid_ = false;
  Projector projector_;
  Pose X_WV_;
  Eigen::Vector3i dims_ = Eigen::Vector3i::Zero();
  double voxel_m_ = 0.0;
  LineIntegralImage image_;
  DrrIndex index_;  // rebuilt per incremental update (the volume changed)
  std::vector<uint8_t> mask_;
  FrameCacheStats stats_;
};

// `volume_image` plus every wire's steel (less what it displaces) on the
// pixels its chord can reach; the same sum RenderLineIntegrals gives.
LineIntegralImage WithWires(const LineIntegralImage& volume_image, const Projector& projector, const volume::Volume& volume,
                            std::span<const WireCylinder> wires, const AttenuationModel& model,
                            const std::array<float, 65536>& mu_table);

}  // namespace kwsim::xray
