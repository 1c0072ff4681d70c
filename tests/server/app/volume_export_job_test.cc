// The server's export helpers: which wires are burnt in (hand-computed
// cylinders from placed-wire records), how a Command's path resolves, and
// the reply text's bound.
#include "server/app/volume_export_job.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <fstream>

namespace kwsim::server {
namespace {

namespace fs = std::filesystem;

struct Rig {
  Rig() { scenario.wires = {{1, 1.2e-3, 0.100, 2e-3}, {2, 1.6e-3, 0.120, 2.5e-3}}; }
  sim::Scenario scenario;
};

// Hand pose: 90° about z, then 10 mm along x. H's x axis maps to W's y.
const Pose kX_W_hand{Vec3(10e-3, 0, 0), Quat(Eigen::AngleAxisd(M_PI / 2, Vec3::UnitZ()))};

TEST(WiresInBone, DiscardedWiresAreWholeAndTheMountedOneEndsAtTheChuck) {
  Rig rig;
  std::array<sim::PlacedWire, sim::kMaxPlacedWires> wires{};
  // [0]: wire 1 left in the bone, entry H (0, 0, 5) mm, axis H +x, tip 8 mm deep.
  wires[0] = {1, 1, Vec3(0, 0, 5e-3), Vec3::UnitX(), 8e-3, 8e-3, true};
  // [1]: the active bore, wire 2 mounted, tip 3 mm deep along H −z.
  wires[1] = {2, 2, Vec3(1e-3, 2e-3, 0), -Vec3::UnitZ(), 3e-3, 4e-3, true};
  // [2]: a bore whose wire was pulled out (#11: catalogue id 0).
  wires[2] = {0, 3, Vec3(0, 9e-3, 0), Vec3::UnitY(), 1e-3, 5e-3, true};
  // [3]: a mere touch (not in use).
  wires[3] = {1, 4, Vec3::Zero(), Vec3::UnitX(), 0, 0, false};
  const auto out = WiresInBone(rig.scenario, wires, 1, 2, 0.050, kX_W_hand);
  ASSERT_EQ(out.size(), 2u);
  // [0] by hand: tip H (8, 0, 5) mm → W (10 − 0, 8, 5) mm; rear 100 mm back
  // along H −x = W −y: (10, −92, 5) mm.
  EXPECT_LT((out[0].tip_W - Vec3(10e-3, 8e-3, 5e-3)).norm(), 1e-12);
  EXPECT_LT((out[0].rear_W - Vec3(10e-3, -92e-3, 5e-3)).norm(), 1e-12);
  EXPECT_DOUBLE_EQ(out[0].radius_m, 0.6e-3);
  // [1]: tip H (1, 2, −3) mm → W (10 − 2, 1, −3) mm; the chuck 50 mm back
  // along the axis (H −z = W −z), so the rear is at W z = −3 + 50 mm.
  EXPECT_LT((out[1].tip_W - Vec3(8e-3, 1e-3, -3e-3)).norm(), 1e-12);
  EXPECT_LT((out[1].rear_W - Vec3(8e-3, 1e-3, 47e-3)).norm(), 1e-12);
  EXPECT_DOUBLE_EQ(out[1].radius_m, 0.8e-3);
  // No active bore: the mounted wire is not in the bone, [1] counts as left.
  const auto free = WiresInBone(rig.scenario, wires, -1, 2, 0.050, kX_W_hand);
  EXPECT_EQ(free.size(), 2u);
}

class ExportPath : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("kwsim-export-path-" + std::to_string(getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(ExportPath, FilesDirectoriesAndTheExportDirResolveAndBadOnesAreNamed) {
  fs::path out;
  EXPECT_FALSE(ResolveExportPath((dir_ / "a.nhdr").string(), "", "stem", &out));
  EXPECT_EQ(out, dir_ / "a.nhdr");
  EXPECT_FALSE(ResolveExportPath(dir_.string(), "", "stem", &out));
  EXPECT_EQ(out, dir_ / "stem.nrrd");
  EXPECT_FALSE(ResolveExportPath("", dir_.string(), "stem", &out));
  EXPECT_EQ(out, dir_ / "stem.nrrd");

  auto err = ResolveExportPath("", "", "stem", &out);
  ASSERT_TRUE(err);
  EXPECT_NE(err->find("--export-dir"), std::string::npos) << *err;
  err = ResolveExportPath((dir_ / "nope" / "a.nrrd").string(), "", "stem", &out);
  ASSERT_TRUE(err);
  EXPECT_NE(err->find((dir_ / "nope").string() + "' does not exist"), std::string::npos) << *err;
  err = ResolveExportPath((dir_ / "a.vtk").string(), "", "stem", &out);
  ASSERT_TRUE(err);
  EXPECT_NE(err->find("a.vtk"), std::string::npos) << *err;
  std::ofstream(dir_ / "file") << "x";
  err = ResolveExportPath((dir_ / "file" / "a.nrrd").string(), "", "stem", &out);
  ASSERT_TRUE(err);
  EXPECT_NE(err->find("is not a directory"), std::string::npos) << *err;
  err = ResolveExportPath("", (dir_ / "gone").string(), "stem", &out);
  ASSERT_TRUE(err);
  EXPECT_NE(err->find("gone"), std::string::npos) << *err;
}

TEST(DescribeExport, NamesTheFilesAndFitsTheReply) {
  volume::ExportResult r;
  for (const char* f : {"/d/x.nhdr", "/d/x.raw.gz", "/d/x-labels.nhdr", "/d/x-labels.raw.gz", "/d/x-labels.txt"})
    r.files.emplace_back(f);
  r.metal_voxels = 12;
  EXPECT_EQ(DescribeExport(r),
            "wrote /d/x.nhdr (+ x.raw.gz, x-labels.nhdr, x-labels.raw.gz, x-labels.txt); 12 wire voxels");
  std::string longp(1, '/');
  longp.append(300, 'a');
  longp.append("/x.nrrd");
  r.files.clear();
  r.files.emplace_back(longp);
  r.files.emplace_back("/b/x-labels.nrrd");
  const std::string s = DescribeExport(r);
  EXPECT_LE(s.size(), 255u);
  EXPECT_TRUE(s.ends_with("/x.nrrd")) << s;
}

TEST(ExportOptionsForValue, BitsSelectQuantityAndCompression) {
  EXPECT_EQ(ExportOptionsForValue(0).quantity, volume::ExportQuantity::kHounsfield);
  EXPECT_TRUE(ExportOptionsForValue(0).compress);
  EXPECT_EQ(ExportOptionsForValue(1).quantity, volume::ExportQuantity::kDensity);
  EXPECT_FALSE(ExportOptionsForValue(2).compress);
  EXPECT_EQ(ExportOptionsForValue(3).quantity, volume::ExportQuantity::kDensity);
  EXPECT_FALSE(ExportOptionsForValue(3).compress);
}

}  // namespace
}  // namespace kwsim::server
