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
// RenderLineIntegrals takes the same sums a faster way, the run traversal
// (DrrIndex below): equal to the voxel-by-voxel sum but for rounding (tested
// to 1e-6 relative; in practice the float of the result).
//
// Thread: RenderLineIntegrals hands the rows out to `threads` worker threads
// and reads the volume (the caller keeps writers away). Not real-time.
#pragma once

#include <array>
#include <cstdint>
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

// What the run traversal below reads besides the volume, built once per
// image (RenderLineIntegrals) from the volume as it is then: any edit of the
// volume afterwards makes it stale (rebuild it; it costs about one read of
// every stored brick).
//   main_axis: the axis (0 x, 1 y, 2 z) the rays run most along;
//   bricks: per brick id, mu >= 0 for a brick of one value (0 for an
//     unstored one, all air), with aux = run_up | run_down << 16: how many
//     bricks from it on (itself included, at most 255) along +main axis and
//     along −main axis have that same value; mu < 0 for a mixed brick, with
//     aux = the index of its first of 64 words in `columns`;
//   columns: per mixed brick, one word per column of 8 voxels along the main
//     axis (column b + 8 c, b and c the other two axes in increasing order,
//     in voxels inside the brick): bits 0-7 the runs (bit k set when voxels
//     k and k + 1 of the column differ), bits 16-31 the column's first voxel
//     and bits 32-47 its last (so a column of one or two runs needs no read
//     of the brick);
//   lo_vox, hi_vox: the box of the stored bricks in voxel units (clipped to
//     the grid); all air outside it.
// The traversal follows the columns of voxels along the main axis that the
// ray passes through (it is cut where it crosses a voxel face across the
// main axis: few cuts, as rays run nearly along it); it crosses a run of
// bricks of one value in one step, up to where it leaves the run's column of
// bricks (cuts inside that column only move it to the next column of
// voxels), and a mixed brick one piece between cuts at a time, each a run of
// equal voxels at a time, each adding its μ times the ray's exact length in
// it: the same sum as voxel by voxel (Amanatides–Woo), exactly but for
// rounding, in far fewer steps.
struct DrrIndex {
  struct Brick {
    float mu = 0.0f;
    uint32_t aux = 0;
  };
  int main_axis = 2;
  std::vector<Brick> bricks;
  std::vector<uint64_t> columns;
  Vec3 lo_vox = Vec3::Zero(), hi_vox = Vec3::Zero();
};
// `threads` workers share the bricks. The second form reuses `into`'s
// storage.
DrrIndex BuildDrrIndex(const volume::Volume& volume, const std::array<float, 65536>& mu_table, int main_axis,
                       int threads = 1);
void BuildDrrIndex(const volume::Volume& volume, const std::array<float, 65536>& mu_table, int main_axis, int threads,
                   DrrIndex* into);
// The axis of a direction (in V or W: the volume's frame is taken from
// `volume`) with the largest component in the volume's frame.
int MainAxis(const volume::Volume& volume, const Vec3& direction_W);

// ∫ μ dl by the run traversal of `index` (built from this volume and table);
// the same value as the voxel-by-voxel LineIntegral but for rounding, and
// for from_W = the source and to_W = DetectorPoint_W(i + 0.5, j + 0.5) the
// same float, to the bit, as RenderLineIntegrals gives pixel (i, j).
double LineIntegral(const volume::Volume& volume, std::span<const WireCylinder> wires, const AttenuationModel& model,
                    const std::array<float, 65536>& mu_table, const DrrIndex& index, const Vec3& from_W,
                    const Vec3& to_W);

// The wires' term alone of LineIntegral (chord × (μ_steel − μ displaced)).
double WireLineIntegral(const volume::Volume& volume, std::span<const WireCylinder> wires, const AttenuationModel& model,
                        const std::array<float, 65536>& mu_table, const Vec3& from_W, const Vec3& to_W);

// μ for every voxel value (a 256 KB table looked up per voxel).
std::array<float, 65536> MuTable(const AttenuationModel& model);

// Chord length of the segment p0→p1 inside the finite cylinder.
double CylinderChord_m(const WireCylinder& c, const Vec3& p0_W, const Vec3& p1_W);

LineIntegralImage RenderLineIntegrals(const Projector& projector, const volume::Volume& volume,
                                      std::span<const WireCylinder> wires, const AttenuationModel& model, int threads);

}  // namespace kwsim::xray
