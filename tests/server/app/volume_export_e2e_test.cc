// The drilled-volume export end to end: kwsim-server runs the default
// procedure (virtual clock, the fixture's 0.5 mm voxels), kwsim-command asks
// for COMMAND_EXPORT_VOLUME, and plastimatch (ITK's NRRD reader, an
// independent one) reads the files back at world points taken from the
// scenario's plan, not from the export code: along the planned axis,
// entry + k·direction, the bore; beside it, 2 mm along the bone's own axis,
// bone. Before drilling, the phantom (built here from the scenario) has
// bone on the axis points: the holes are the drilling's.
// - The run cut at 62.5 s, between #5 (the wire left in the bone, 61.4 s)
//   and #6 (64 s): the bore holds the discarded wire, exported as metal.
// Behind the entry (outside the bone) a wire left in the bone shows as metal
// where it sticks out; a wire pulled out leaves nothing there.
// - The whole run (the wire pulled out at #11, 77 s): the bore is air, in
//   the file --export-dir writes when the run ends by itself, and in the one
//   written on SIGTERM.
// - Bad paths are refused with a reply naming them; the server goes on.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "common/volume/phantom.h"
#include "server/sim/scenario.h"
#include "tests/common/volume/plastimatch_probe.h"
#include "tests/server/app/server_fixture.h"

namespace kwsim {
namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;
using test::Subprocess;

class VolumeExportE2E : public test::ServerFixture {
 protected:
  void SetUp() override {
    ServerFixture::SetUp();
    out_ = dir_ / "export";
    fs::create_directories(out_);
    const sim::Scenario sc = sim::LoadScenarioFile(scenario_);
    const Pose X_W_plan = sc.X_W_plan();
    entry_W_ = X_W_plan.p_m;
    dir_W_ = X_W_plan.q * Vec3::UnitZ();
    const volume::BoneSegment& bone = volume::FindBone(sc.plan.bone);
    bone_axis_W_ = sc.X_W_hand.q * bone.axis();
    // The axis points in bone before drilling (every 0.5 mm, 0.5..9 mm deep).
    const volume::Volume pristine = volume::BuildHandPhantom(sc.phantom);
    for (double k_mm = 0.5; k_mm <= 9.0; k_mm += 0.5) {
      const Vec3 p = entry_W_ + dir_W_ * (k_mm * 1e-3);
      if (volume::InMask(volume::kBoneMask, pristine.LabelAt(p)) &&
          volume::InMask(volume::kBoneMask, pristine.LabelAt(Beside(p, +1))) &&
          volume::InMask(volume::kBoneMask, pristine.LabelAt(Beside(p, -1))))
        axis_W_.push_back(p);
    }
    // Behind the entry, outside the bone (where a wire left in the bone
    // sticks out; inside the grid).
    for (double k_mm = 1.0; k_mm <= 3.0; k_mm += 1.0) {
      const Vec3 p = entry_W_ - dir_W_ * (k_mm * 1e-3);
      if (!volume::InMask(volume::kBoneMask, pristine.LabelAt(p)) &&
          pristine.InBounds((pristine.ToVolume(p) / pristine.voxel_size_m()).array().floor().cast<int>().matrix()))
        behind_W_.push_back(p);
    }
  }

  Vec3 Beside(const Vec3& p, int side) const { return p + side * 2e-3 * bone_axis_W_; }

  std::unique_ptr<Subprocess> Command(std::vector<std::string> args) {
    args.insert(args.begin(), test::BinPath("kwsim-command"));
    return std::make_unique<Subprocess>(args);
  }

  struct Probed {
    std::vector<double> axis_hu, beside_hu, axis_label, beside_label, behind_label;
  };
  // HU and labels on the axis points and beside them (both sides).
  Probed Probe(const fs::path& image) {
    std::vector<Vec3> pts, beside, behind;
    for (const Vec3& p : behind_W_) behind.push_back(p * 1e3);
    for (const Vec3& p : axis_W_) {
      pts.push_back(p * 1e3);
      beside.push_back(Beside(p, +1) * 1e3);
      beside.push_back(Beside(p, -1) * 1e3);
    }
    Probed r;
    std::string log;
    const fs::path labels = image.parent_path() / (image.stem().string() + "-labels" + image.extension().string());
    for (auto [file, points, out] : {std::tuple{image, &pts, &r.axis_hu}, std::tuple{image, &beside, &r.beside_hu},
                                     std::tuple{labels, &pts, &r.axis_label}, std::tuple{labels, &beside, &r.beside_label},
                                     std::tuple{labels, &behind, &r.behind_label}}) {
      const auto s = test::PlastimatchProbe(file, *points, false, &log);
      EXPECT_EQ(s.size(), points->size()) << file << "\n" << log;
      for (const auto& v : s) out->push_back(v.value);
    }
    return r;
  }

  // Every axis point reads `axis_ok`, every point beside it bone.
  // Behind the entry: metal where the wire sticks out of the bone, else not.
  void ExpectBore(const Probed& r, const char* what, double hu_lo, double hu_hi, double label, bool wire_behind) {
    ASSERT_EQ(r.axis_hu.size(), axis_W_.size());
    ASSERT_EQ(r.beside_hu.size(), 2 * axis_W_.size());
    double lo = 1e9, hi = -1e9, beside_min = 1e9;
    for (size_t i = 0; i < axis_W_.size(); ++i) {
      lo = std::min(lo, r.axis_hu[i]);
      hi = std::max(hi, r.axis_hu[i]);
      EXPECT_GE(r.axis_hu[i], hu_lo) << what << " axis point " << i;
      EXPECT_LE(r.axis_hu[i], hu_hi) << what << " axis point " << i;
      EXPECT_NEAR(r.axis_label[i], label, 0.5) << what << " axis point " << i;
    }
    for (size_t i = 0; i < r.beside_hu.size(); ++i) {
      beside_min = std::min(beside_min, r.beside_hu[i]);
      // Cancellous (0.45 g/cc, −550 HU) to cortical (2.42 g/cc, 1420 HU).
      EXPECT_GE(r.beside_hu[i], -560.0) << what << " beside point " << i;
      EXPECT_GE(r.beside_label[i], 1.5) << what << " beside point " << i;
      EXPECT_LE(r.beside_label[i], 3.5) << what << " beside point " << i;
    }
    ASSERT_EQ(r.behind_label.size(), behind_W_.size());
    for (size_t i = 0; i < behind_W_.size(); ++i) {
      if (wire_behind) {
        EXPECT_NEAR(r.behind_label[i], 7.0, 0.5) << what << " behind the entry, point " << i;
      } else {
        EXPECT_LT(r.behind_label[i], 6.5) << what << " behind the entry, point " << i << ": no wire there";
      }
    }
    std::printf("[export-e2e] %s: %zu axis points HU %.1f..%.1f, beside (2 mm along the bone) HU >= %.1f, "
                "%zu points behind the entry %s\n",
                what, axis_W_.size(), lo, hi, beside_min, behind_W_.size(), wire_behind ? "metal" : "not metal");
  }

  fs::path out_;
  Vec3 entry_W_, dir_W_, bone_axis_W_;
  std::vector<Vec3> axis_W_, behind_W_;
};

TEST_F(VolumeExportE2E, ExportCommandWritesTheBoreWithTheWireLeftInItAsMetal) {
  if (!test::HavePlastimatch()) GTEST_SKIP() << test::kPlastimatch << " is missing (apt-get install plastimatch)";
  ASSERT_GE(axis_W_.size(), 8u) << "the plan's axis should cross several mm of bone";
  ASSERT_GE(behind_W_.size(), 2u) << "the grid should reach 2 mm behind the entry";
  auto server = Server({"--clock", "virtual", "--duration", "62.5", "--linger", "30", "--export-dir", out_.string()});
  ASSERT_TRUE(server->WaitForLine("serving DDS", 60s)) << server->output();

  // A missing directory and an unknown extension: refused, naming them.
  auto bad = Command({"export", (dir_ / "missing" / "x.nrrd").string()});
  EXPECT_EQ(bad->Wait(30s), 1) << bad->output();
  EXPECT_NE(bad->output().find("rejected: export directory '" + (dir_ / "missing").string() + "' does not exist"),
            std::string::npos)
      << bad->output();
  auto png = Command({"export", (out_ / "x.png").string()});
  EXPECT_EQ(png->Wait(30s), 1) << png->output();
  EXPECT_NE(png->output().find("x.png"), std::string::npos) << png->output();

  const fs::path file = out_ / "cmd.nrrd";
  auto ok = Command({"export", file.string()});
  ASSERT_EQ(ok->Wait(30s), 0) << ok->output();
  EXPECT_NE(ok->output().find("wrote " + file.string() + " (+ cmd-labels.nrrd, cmd-labels.txt)"), std::string::npos)
      << ok->output();
  ASSERT_TRUE(fs::exists(out_ / "cmd-labels.nrrd"));
  // The discarded wire (1.2 mm) fills the 1.2 mm bore: metal (6900 HU) on the
  // axis, trilinear between voxel centres inside the wire.
  ExpectBore(Probe(file), "wire left in the bone", 6000.0, 6900.5, 7.0, true);
  // A second export (the server copies into the first one's volume now):
  // density as MetaImage, steel 7.9 g/cc on the axis.
  auto mha = Command({"export", "--density", (out_ / "cmd2.mha").string()});
  ASSERT_EQ(mha->Wait(30s), 0) << mha->output();
  std::vector<Vec3> axis_mm;
  for (const Vec3& p : axis_W_) axis_mm.push_back(p * 1e3);
  std::string log;
  const auto rho = test::PlastimatchProbe(out_ / "cmd2.mha", axis_mm, false, &log);
  ASSERT_EQ(rho.size(), axis_mm.size()) << log;
  for (const auto& v : rho) EXPECT_NEAR(v.value, 7.9, 1e-3) << log;

  // SIGTERM: the server still writes the final volume into --export-dir.
  server->Kill(SIGTERM);
  EXPECT_EQ(server->Wait(30s), 0) << server->output();
  std::vector<fs::path> finals;
  for (const auto& e : fs::directory_iterator(out_))
    if (e.path().filename().string().ends_with("-final.nrrd")) finals.push_back(e.path());
  ASSERT_EQ(finals.size(), 1u) << server->output();
  EXPECT_NE(server->output().find("exported the drilled volume: wrote " + finals[0].string()), std::string::npos)
      << server->output();
  ExpectBore(Probe(finals[0]), "on SIGTERM", 6000.0, 6900.5, 7.0, true);
}

TEST_F(VolumeExportE2E, SessionEndWritesTheEmptyBoreAsAir) {
  if (!test::HavePlastimatch()) GTEST_SKIP() << test::kPlastimatch << " is missing (apt-get install plastimatch)";
  ASSERT_GE(axis_W_.size(), 8u);
  ASSERT_GE(behind_W_.size(), 2u);
  auto server = Server({"--clock", "virtual", "--export-dir", out_.string(), "--export-quantity", "hu"});
  ASSERT_EQ(server->Wait(120s), 0) << server->output();
  std::vector<fs::path> finals;
  for (const auto& e : fs::directory_iterator(out_))
    if (e.path().filename().string().ends_with("-final.nrrd")) finals.push_back(e.path());
  ASSERT_EQ(finals.size(), 1u) << server->output();
  // The wire went out with the chuck (#11): air (−1000 HU, label 0).
  ExpectBore(Probe(finals[0]), "end of session", -1000.0, -950.0, 0.0, false);
}

TEST_F(VolumeExportE2E, BadExportDirIsRefusedAtStart) {
  Subprocess server({test::BinPath("kwsim-server"), "--scenario", scenario_, "--no-dds", "--export-dir",
                     (dir_ / "nowhere").string()});
  EXPECT_EQ(server.Wait(30s), 2);
}

}  // namespace
}  // namespace kwsim
