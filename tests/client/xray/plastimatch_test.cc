// Our DRR against an independent one: plastimatch's `drr` (Debian 1.9.4,
// /usr/bin/plastimatch), the same volume, the same C-arm geometry, the line
// integrals compared by normalised cross-correlation (NCC) and by the ratio
// of their means, for AP, lateral and LAO30,CRAN10.
//
// Volume: the default hand phantom (cortical and cancellous bone, soft
// tissue, tendons, nerves, vessels, air) built at 0.5 mm voxels instead of
// 0.25 mm so that the test is fast (180 x 354 x 60 voxels), posed in world
// by a translation only (plastimatch's ray tracer ignores a volume's
// direction cosines, so the volume's axes must be the world's), with one
// hole 3 mm across drilled dorsal → palmar through the 4th metacarpal.
// The files handed to plastimatch carry one brick (8 voxels) of air on
// every side: plastimatch 1.9.x's ray_trace_exact (base/ray_trace_exact.cxx)
// leaves its loop when the index reaches the travel limit *before* calling
// back for that step, so it drops the chord of the last voxel of every ray.
// Without the margin, the rays leaving through the wrist cut (soft tissue
// up to the grid's face), a band of rows near the image's bottom, came out
// up to 0.0074 nepers (AP; 0.8 % of the image's maximum) and 0.0096 nepers
// (lateral) lower in plastimatch, every other pixel agreeing as below; our
// traversal counts that voxel, as it should. With the margin it is air in
// both.
//
// Attenuation (plastimatch src/plastimatch/reconstruct/drr.cxx, 1.9.x,
// read in the upstream source: attenuation_lookup_hu, applied per voxel
// with the default -P preprocess, and drr_ray_trace_image):
//   μ_pm [1/mm] = 0.022 · (1 + HU / 1000) for HU > −800, 0 for HU ≤ −800,
//   output pixel = Σ (chord length in mm · μ_pm) / 10,
// i.e. a water-like μ/ρ of 0.22 cm²/g for every voxel, and the image in
// nepers divided by 10. Ours: μ = (μ/ρ)(label) · ρ with 0.205 cm²/g for soft
// tissue and 0.315 cm²/g for bone (AttenuationModel{}). So the file handed to
// plastimatch is a copy of the volume whose every voxel carries the density
// ρ' = μ_ours / (22 /m) (labels unchanged; MakeVoxel rounds ρ' to 1 mg/cc,
// a μ error ≤ 1.1e-5 /mm, ≤ 0.08 % of any tissue here), written by our own
// WriteMetaImage(kHounsfield), whose HU = (ρ' − 1) · 1000 and air −1000.
// Then μ_pm = 0.022 · ρ' /mm = μ_ours up to that rounding, and our nepers
// = 10 × plastimatch's pixel. Every tissue's ρ' lies well above the −800 HU
// cut (ρ' > 0.2; cancellous bone has the lowest, 0.644), and air (−1000 HU)
// is 0 in both: the test asserts that. Found: NCC 1.000000 (six digits) in
// all three views, mean ratio ours/plastimatch 1.00028 in each (the
// rounding of ρ'), max |difference| 0.0002–0.0006 nepers (≤ 0.03 % of the
// image's maximum); asserted: NCC ≥ 0.99, ratio within ±0.5 %, max
// |difference| ≤ 0.2 % of the maximum. A second case hands plastimatch the
// plain export (WriteMetaImage kHounsfield of the phantom itself, HU =
// (ρ − 1) · 1000, exact integers) and compares it with our DRR under a model
// of 0.22 cm²/g for every label: the same mapping from the other side, the
// exporter's HU read as our densities. Found: identical to float precision
// (ratio 1.000000, max |difference| < 1e-5 nepers).
//
// Geometry (ours: client/xray/carm.h; plastimatch: drr.cxx
// drr_render_volume, create_matrix_and_drr, base/proj_matrix.cxx
// Proj_matrix::set; all lengths in mm, plastimatch's room frame = our world
// frame, the MetaImage's Offset being the first voxel's centre in both):
//   -o  isocentre_W                       (tgt)
//   -n  d_W, isocentre → source           (cam = tgt + sad · nrm)
//   --sad source_isocentre_m, --sid source_detector_m
//                                         (detector centre = cam − sid · nrm)
//   --vup −v_W = R · y_H: plastimatch's column step is prt = vup × nrm and its
//         row step pdn = −(vup ⊥ nrm); with vup = −v and nrm = d these are
//         (−v) × d = u (as v × d = −u for our frame u = Rx, v = −Ry, d = Rz)
//         and v: its columns and rows run along ours, no flip.
//   -r "columns rows", -z "width height" (mm), -c "columns/2 − 0.5
//         rows/2 − 0.5": the help text says "row col", but the code puts the
//         first number on the column (fast) axis for all three (image
//         resolution [0] is the column count, ps[0] the column step, ic[0]
//         the column centre); the test's image is not square (160 × 288) so a
//         transposition could not pass. Its pixel (c, r) centre is at
//         (c − ic[0]) · ps[0] along prt from the detector centre, ours at
//         (i + 0.5 − columns/2) · pixel_u, hence the −0.5.
//   -t raw: float32, native (little-endian) order, row-major with the
//         column fastest, row 0 first = the top row (the ul_room corner):
//         pixel (c, r) = our (i, j) = (c, r).
//   -i exact (voxel traversal, like ours), -A cpu, no -e (no exponential).
// Negative control: every view is also compared with plastimatch's image
// upside down (rows reversed, as a row axis taken the wrong way would give;
// a wrong --vup sign turns the image by 180°, both axes): its NCC must fall
// below 0.99, so the figure this test asserts can tell a broken mapping from
// a right one. NCC alone is blind to small errors (the image centre off by
// half a pixel still gave NCC 0.988–0.996), the max |difference| bound is
// not.
#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

#include "client/xray/carm.h"
#include "client/xray/drr.h"
#include "common/volume/phantom.h"
#include "common/volume/volume.h"
#include "common/volume/volume_io.h"
#include "tests/support/subprocess.h"

namespace kwsim {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

constexpr const char* kPlastimatch = "/usr/bin/plastimatch";
constexpr double kMuWaterPerM = 22.0;  // plastimatch's mu_h2o, 0.022 /mm
constexpr double kVoxelM = 0.5e-3;

std::string Mm3(const Vec3& v_m) {
  char buf[128];
  std::snprintf(buf, sizeof buf, "%.6f %.6f %.6f", v_m.x() * 1e3, v_m.y() * 1e3, v_m.z() * 1e3);
  return buf;
}
std::string Unit3(const Vec3& v) {
  char buf[128];
  std::snprintf(buf, sizeof buf, "%.9f %.9f %.9f", v.x(), v.y(), v.z());
  return buf;
}
std::string Num2(double a, double b) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.6f %.6f", a, b);
  return buf;
}

xray::CArmGeometry Geometry(const volume::Volume& vol, const char* pose) {
  xray::CArmGeometry g;  // SDD 1000 mm, SOD 750 mm
  g.columns = 160;       // not square: a transposed mapping cannot pass
  g.rows = 288;
  g.detector_width_m = 0.160;  // 1 mm pixels at the detector, 0.75 mm at the isocentre
  g.detector_height_m = 0.288;
  g.angles = xray::ParsePose(pose);
  g.isocentre_W = vol.ToWorld(0.5 * vol.extent_m());
  return g;
}

// The figures of one comparison, all over every pixel.
struct Agreement {
  double ncc = 0.0;
  double mean_ratio = 0.0;    // mean(ours) / mean(theirs)
  double max_abs_diff = 0.0;  // nepers
  double max_value = 0.0;     // of ours, nepers
};

Agreement Compare(const std::vector<float>& ours, const std::vector<float>& theirs) {
  const size_t n = ours.size();
  double ma = 0, mb = 0;
  Agreement a;
  for (size_t k = 0; k < n; ++k) {
    ma += ours[k];
    mb += theirs[k];
    a.max_abs_diff = std::max(a.max_abs_diff, static_cast<double>(std::abs(ours[k] - theirs[k])));
    a.max_value = std::max(a.max_value, static_cast<double>(ours[k]));
  }
  ma /= static_cast<double>(n);
  mb /= static_cast<double>(n);
  double sab = 0, saa = 0, sbb = 0;
  for (size_t k = 0; k < n; ++k) {
    const double da = ours[k] - ma, db = theirs[k] - mb;
    sab += da * db;
    saa += da * da;
    sbb += db * db;
  }
  a.ncc = saa > 0 && sbb > 0 ? sab / std::sqrt(saa * sbb) : 0.0;
  a.mean_ratio = mb > 0 ? ma / mb : 0.0;
  return a;
}

// A copy of `v` with one brick of air added on every side (the same voxels
// in world: its grid starts kBrickEdge voxels earlier along each axis) and
// every non-air voxel passed through `map`.
template <typename Map>
volume::Volume PaddedCopy(const volume::Volume& v, Map map) {
  const double h = v.voxel_size_m();
  const Eigen::Vector3i pad = Eigen::Vector3i::Constant(volume::kBrickEdge);
  volume::Volume out(v.dims_vox() + 2 * pad, h, v.X_WV() * Pose{-pad.cast<double>() * h, Quat::Identity()});
  std::array<volume::Voxel, volume::kBrickVoxels> brick{};
  for (int32_t id = 0; id < v.brick_count(); ++id) {
    if (!v.BrickStored(id)) continue;
    v.CopyBrick(id, brick);
    for (volume::Voxel& x : brick)
      if (x != 0) x = map(x);
    out.SetBrick(out.BrickId(v.BrickCoords(id) + Eigen::Vector3i::Ones()), brick);
  }
  return out;
}

std::vector<float> FlipRows(const std::vector<float>& img, int columns, int rows) {
  std::vector<float> out(img.size());
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < columns; ++c)
      out[static_cast<size_t>(r) * columns + c] = img[static_cast<size_t>(rows - 1 - r) * columns + c];
  return out;
}

class Plastimatch : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!fs::exists(kPlastimatch)) return;
    dir_ = new fs::path(fs::temp_directory_path() / ("kwsim-plastimatch-" + std::to_string(getpid())));
    fs::create_directories(*dir_);
    volume::PhantomParams p;
    p.voxel_size_m = kVoxelM;
    p.X_WH = Pose{Vec3(0.031, -0.047, 0.113), Quat::Identity()};
    vol_ = new volume::Volume(volume::BuildHandPhantom(p));
    // The drilled hole: 1.5 mm radius, dorsal → palmar through the 4th
    // metacarpal 20 mm from its base (the bone only, as a wire cores it).
    const volume::BoneSegment& mc4 = volume::FindBone("metacarpal_4");
    const Vec3 dorsal_H = volume::BoneSurfacePoint_H(mc4, 0.020, Vec3::UnitZ());
    const Vec3 palmar_H = volume::BoneSurfacePoint_H(mc4, 0.020, -Vec3::UnitZ());
    std::array<int32_t, 4096> ids{};
    volume::BrickIdSink sink(ids);
    hole_ = vol_->ErodeCapsule(p.X_WH.Apply(dorsal_H + Vec3(0, 0, 1e-3)), p.X_WH.Apply(palmar_H - Vec3(0, 0, 1e-3)),
                               1.5e-3, volume::kBoneMask, sink);
    // The μ-equivalent copy (see the top comment) and the plain export,
    // each with its air margin.
    const xray::AttenuationModel model;
    const volume::Volume mu_eq = PaddedCopy(*vol_, [&](volume::Voxel v) {
      const volume::Voxel w = volume::MakeVoxel(volume::LabelOf(v), model.MuOf(v) / kMuWaterPerM);
      if (volume::VoxelToHu(w) <= -800) ++below_cut_;
      return w;
    });
    volume::WriteMetaImage(mu_eq, *dir_ / "mu_equivalent.mha", volume::VolumeFileEncoding::kHounsfield);
    volume::WriteMetaImage(PaddedCopy(*vol_, [](volume::Voxel v) { return v; }), *dir_ / "plain.mha",
                           volume::VolumeFileEncoding::kHounsfield);
    std::printf("[plastimatch] phantom %d x %d x %d voxels of %.2f mm, hole %lld voxels\n", vol_->dims_vox().x(),
                vol_->dims_vox().y(), vol_->dims_vox().z(), kVoxelM * 1e3,
                static_cast<long long>(hole_.voxels_removed));
  }
  static void TearDownTestSuite() {
    if (dir_ != nullptr) fs::remove_all(*dir_);
    delete dir_;
    delete vol_;
    dir_ = nullptr;
    vol_ = nullptr;
  }
  void SetUp() override {
    if (!fs::exists(kPlastimatch))
      GTEST_SKIP() << kPlastimatch << " is missing: install Debian's plastimatch (apt-get install plastimatch) to "
                   << "compare our DRR with its drr";
  }

  // plastimatch drr of `mha` in `g`'s geometry, in nepers (× 10, see the top
  // comment), as our LineIntegralImage lays pixels out.
  static std::vector<float> RunPlastimatch(const fs::path& mha, const xray::CArmGeometry& g, const std::string& tag) {
    const xray::Projector pr = xray::MakeProjector(g, vol_->X_WV());
    const fs::path prefix = *dir_ / tag;
    const std::vector<std::pair<std::string, std::string>> options = {
        {"-A", "cpu"},
        {"-i", "exact"},
        {"-P", "preprocess"},
        {"-t", "raw"},
        {"-r", std::to_string(g.columns) + " " + std::to_string(g.rows)},
        {"-z", Num2(g.detector_width_m * 1e3, g.detector_height_m * 1e3)},
        {"-c", Num2(0.5 * g.columns - 0.5, 0.5 * g.rows - 0.5)},
        {"--sad", std::to_string(g.source_isocentre_m * 1e3)},
        {"--sid", std::to_string(g.source_detector_m * 1e3)},
        {"-n", Unit3(pr.d_W)},
        {"--vup", Unit3(-pr.v_W)},
        {"-o", Mm3(g.isocentre_W)},
        {"-O", prefix.string()},
    };
    std::vector<std::string> argv = {kPlastimatch, "drr"};
    for (const auto& [flag, value] : options) {
      argv.push_back(flag);
      argv.push_back(value);
    }
    argv.push_back(mha.string());
    test::Subprocess p(argv);
    const int rc = p.Wait(120s);
    EXPECT_EQ(rc, 0) << p.output();
    const fs::path raw = prefix.string() + "0000.raw";
    const size_t n = static_cast<size_t>(g.columns) * static_cast<size_t>(g.rows);
    std::vector<float> img(n, 0.0f);
    std::ifstream in(raw, std::ios::binary);
    EXPECT_TRUE(in) << "no " << raw << ": " << p.output();
    in.read(reinterpret_cast<char*>(img.data()), static_cast<std::streamsize>(n * sizeof(float)));
    EXPECT_EQ(in.gcount(), static_cast<std::streamsize>(n * sizeof(float))) << raw;
    for (float& v : img) v *= 10.0f;  // plastimatch divides ∫μ dl by 10
    return img;
  }

  static fs::path* dir_;
  static volume::Volume* vol_;
  static volume::ErodeResult hole_;
  static long below_cut_;
};
fs::path* Plastimatch::dir_ = nullptr;
volume::Volume* Plastimatch::vol_ = nullptr;
volume::ErodeResult Plastimatch::hole_{};
long Plastimatch::below_cut_ = 0;

TEST_F(Plastimatch, LineIntegralsAgreeInApLateralAndOblique) {
  EXPECT_GT(hole_.voxels_removed, 100) << "the hole missed the 4th metacarpal";
  EXPECT_EQ(below_cut_, 0) << "voxels whose μ-equivalent HU plastimatch would zero (≤ −800)";
  for (const char* pose : {"ap", "lateral", "LAO30,CRAN10"}) {
    SCOPED_TRACE(pose);
    const xray::CArmGeometry g = Geometry(*vol_, pose);
    const xray::LineIntegralImage ours =
        xray::RenderLineIntegrals(xray::MakeProjector(g, vol_->X_WV()), *vol_, {}, xray::AttenuationModel{}, 2);
    const std::vector<float> theirs = RunPlastimatch(*dir_ / "mu_equivalent.mha", g, std::string("mu_") + pose);
    const Agreement a = Compare(ours.value, theirs);
    const Agreement flipped = Compare(ours.value, FlipRows(theirs, g.columns, g.rows));
    std::printf(
        "[plastimatch] %-12s NCC %.6f  mean ratio %.6f  max |diff| %.5f of max %.3f nepers  "
        "(rows flipped: NCC %.4f)\n",
        pose, a.ncc, a.mean_ratio, a.max_abs_diff, a.max_value, flipped.ncc);
    EXPECT_GE(a.ncc, 0.99);
    EXPECT_NEAR(a.mean_ratio, 1.0, 0.005);
    EXPECT_LE(a.max_abs_diff, 0.002 * a.max_value);
    EXPECT_GT(a.max_value, 0.5);  // tissue in the view: not an empty image agreeing with an empty one
    EXPECT_LT(flipped.ncc, 0.99);
  }
}

// The plain export (HU from density alone) under a water-like model in ours:
// 0.22 cm²/g for every label is plastimatch's 0.022 · (1 + HU/1000) /mm.
TEST_F(Plastimatch, ThePlainHounsfieldExportReadsAsOurDensities) {
  xray::AttenuationModel water_like;
  water_like.soft_tissue_cm2_per_g = 0.22;
  water_like.bone_cm2_per_g = 0.22;
  const xray::CArmGeometry g = Geometry(*vol_, "ap");
  const xray::LineIntegralImage ours =
      xray::RenderLineIntegrals(xray::MakeProjector(g, vol_->X_WV()), *vol_, {}, water_like, 2);
  const std::vector<float> theirs = RunPlastimatch(*dir_ / "plain.mha", g, "plain_ap");
  const Agreement a = Compare(ours.value, theirs);
  std::printf("[plastimatch] plain export, ap: NCC %.6f  mean ratio %.6f  max |diff| %.5f of max %.3f nepers\n", a.ncc,
              a.mean_ratio, a.max_abs_diff, a.max_value);
  EXPECT_GE(a.ncc, 0.99);
  EXPECT_NEAR(a.mean_ratio, 1.0, 0.005);
  EXPECT_LE(a.max_abs_diff, 0.002 * a.max_value);
  EXPECT_GT(a.max_value, 0.5);
}

}  // namespace
}  // namespace kwsim
