// Digitally reconstructed radiographs (issue: kwsim-xray): Beer–Lambert
// line integrals ∫ μ dl from the point source to every detector pixel
// centre, through the voxel volume, plus the K-wires as analytic steel
// cylinders.
//
// Method: exact voxel traversal (Amanatides & Woo 1987): the ray is clipped
// to the grid, then stepped voxel by voxel; each voxel contributes its μ
// times the exact length of the ray inside it, so a line integral is exact
// for the voxelised object (what the simulator drills), with no sampling
// step to choose. Bricks the volume does not store (all air) are crossed
// in one step each. A wire adds its chord length × (μ_steel − μ of the
// tissue it displaces, taken at the chord's midpoint): it occupies what its
// bore would hold.
//
// Attenuation: μ = (μ/ρ)(label) · ρ, with the voxel's density ρ and mass
// attenuation coefficients at about 60 keV: soft tissue (and tendon, nerve,
// vessel) 0.205 cm²/g, bone (cortical, cancellous) 0.315 cm²/g — cortical
// bone at 1.9 g/cc is then 0.060 /mm — and steel 0.95 /mm.
//
// Thread: RenderLineIntegrals splits the rows over `threads` worker threads
// and reads the volume (the caller keeps writers away). Not real-time.
#pragma once

#include <array>
#include <span>
#include <vector>

#include "client/xray/carm.h"
#include "common/volume/volume.h"

namespace kwsim::xray {

struct AttenuationModel {
  double soft_tissue_cm2_per_g = 0.205;
  double bone_cm2_per_g = 0.315;
  double steel_per_m = 950.0;  // 0.95 /mm
  // μ in 1/m of one voxel value.
  double MuOf(volume::Voxel v) const;
};

struct WireCylinder {
  Vec3 a_W, b_W;  // axis end points (the rear end and the tip)
  double radius_m = 0.0;
};

// One image's line integrals, row-major (rows × columns), in nepers (∫ μ dl,
// dimensionless): intensity = I0 · exp(−value).
struct LineIntegralImage {
  int columns = 0, rows = 0;
  std::vector<float> value;
  float at(int i, int j) const { return value[static_cast<size_t>(j) * static_cast<size_t>(columns) + static_cast<size_t>(i)]; }
};

// ∫ μ dl along the segment from `from_W` to `to_W` through the volume (the
// exact traversal above) and the wires.
double LineIntegral(const volume::Volume& volume, std::span<const WireCylinder> wires, const AttenuationModel& model,
                    const std::array<float, 65536>& mu_table, const Vec3& from_W, const Vec3& to_W);

// The same, crossing in one step every brick whose voxels all have one
// value: brick_mu[id] is that μ (0 for an unstored, all-air brick), or < 0
// for a brick with more than one value (UniformBrickMu).
double LineIntegral(const volume::Volume& volume, std::span<const WireCylinder> wires, const AttenuationModel& model,
                    const std::array<float, 65536>& mu_table, const float* brick_mu, const Vec3& from_W, const Vec3& to_W);
std::vector<float> UniformBrickMu(const volume::Volume& volume, const std::array<float, 65536>& mu_table);

// μ for every voxel value (a 256 KB table looked up per voxel).
std::array<float, 65536> MuTable(const AttenuationModel& model);

// Chord length of the segment p0→p1 inside the finite cylinder.
double CylinderChord_m(const WireCylinder& c, const Vec3& p0_W, const Vec3& p1_W);

LineIntegralImage RenderLineIntegrals(const Projector& projector, const volume::Volume& volume,
                                      std::span<const WireCylinder> wires, const AttenuationModel& model, int threads);

}  // namespace kwsim::xray
