// The volume writer against hand-computed headers and voxels, and against an
// independent reader: plastimatch (ITK's NRRD and MetaImage readers) probes
// the exported files at voxel indices and world points. The volume is small
// (7 × 6 × 5 voxels of 0.5 mm, not a whole brick) with an oblique pose, so
// every header field and every voxel can be checked by hand.
//
// Pose: R = Rx(45°)·Rz(30°), t = (12, −34, 56) mm. By hand, R's columns
// (the directions of the index axes i, j, k in world):
//   i: (cos30, sin30·√½, sin30·√½)   = (0.866025403784, 0.353553390593, 0.353553390593)
//   j: (−sin30, cos30·√½, cos30·√½)  = (−0.5, 0.612372435696, 0.612372435696)
//   k: (0, −√½, √½)                  = (0, −0.707106781187, 0.707106781187)
// The file's origin is voxel (0,0,0)'s centre: t + R·(0.25, 0.25, 0.25) mm
//   = (12.091506350946, −33.935295238724, 56.418258151869) mm,
// and voxel (i,j,k)'s centre is origin + 0.5 mm·(i·col_i + j·col_j + k·col_k).
#include "common/volume/volume_export.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>

#include "common/volume/volume_io.h"
#include "tests/common/volume/plastimatch_probe.h"

namespace kwsim::volume {
namespace {

namespace fs = std::filesystem;

constexpr double kH_mm = 0.5;
const Vec3 kColI(0.866025403784, 0.353553390593, 0.353553390593);
const Vec3 kColJ(-0.5, 0.612372435696, 0.612372435696);
const Vec3 kColK(0.0, -0.707106781187, 0.707106781187);
const Vec3 kOrigin_mm(12.091506350946, -33.935295238724, 56.418258151869);

Vec3 CentreWorld_mm(int i, int j, int k) { return kOrigin_mm + kH_mm * (i * kColI + j * kColJ + k * kColK); }
// A point given in voxel units of V (corner origin) → world mm, by hand.
Vec3 VoxelUnitsToWorld_mm(const Vec3& p_vox) {
  return kOrigin_mm + kH_mm * ((p_vox.x() - 0.5) * kColI + (p_vox.y() - 0.5) * kColJ + (p_vox.z() - 0.5) * kColK);
}

struct Known {
  Eigen::Vector3i ijk;
  Tissue tissue;
  double density_gcc;
  int hu;  // (ρ − 1)·1000, by hand
};
const Known kKnown[] = {
    {{1, 1, 1}, Tissue::kCortical, 2.000, 1000},
    {{5, 4, 3}, Tissue::kCancellous, 0.450, -550},
    {{3, 2, 2}, Tissue::kSoftTissue, 1.050, 50},
    {{2, 3, 1}, Tissue::kTendon, 1.120, 120},
};
// The wire: V from (2.0, 3.5, 3.5) to (4.2, 3.5, 3.5) voxels, radius 0.2
// voxels: only the centres (2.5, 3.5, 3.5) and (3.5, 3.5, 3.5) lie inside,
// voxels (2,3,3) and (3,3,3). Steel 7.9 g/cc → 6900 HU.
const Eigen::Vector3i kMetal[] = {{2, 3, 3}, {3, 3, 3}};
constexpr int kVoxels = 7 * 6 * 5;
constexpr int kMetalHu = 6900;

Volume MakeVolume() {
  const Quat q(Eigen::AngleAxisd(M_PI / 4, Vec3::UnitX()) * Eigen::AngleAxisd(M_PI / 6, Vec3::UnitZ()));
  Volume v({7, 6, 5}, kH_mm * 1e-3, Pose{Vec3(12e-3, -34e-3, 56e-3), q});
  for (const Known& k : kKnown) v.Set(k.ijk, MakeVoxel(k.tissue, k.density_gcc));
  return v;
}

ExportOptions WithWire(ExportOptions o = {}) {
  o.wires.push_back({VoxelUnitsToWorld_mm({2.0, 3.5, 3.5}) * 1e-3, VoxelUnitsToWorld_mm({4.2, 3.5, 3.5}) * 1e-3,
                     0.2 * kH_mm * 1e-3});
  return o;
}

int LinearIndex(const Eigen::Vector3i& ijk) { return ijk.x() + 7 * (ijk.y() + 6 * ijk.z()); }

std::string ReadAll(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// NRRD header "field: value" and "key:=value" lines (up to the blank line).
std::map<std::string, std::string> NrrdFields(const std::string& text, size_t* data_at = nullptr) {
  std::map<std::string, std::string> f;
  size_t pos = 0;
  while (pos < text.size()) {
    const size_t eol = text.find('\n', pos);
    const std::string line = text.substr(pos, eol == std::string::npos ? std::string::npos : eol - pos);
    pos = eol == std::string::npos ? text.size() : eol + 1;
    if (line.empty()) break;
    if (line[0] == '#') continue;
    if (const size_t kv = line.find(":="); kv != std::string::npos) {
      f[line.substr(0, kv)] = line.substr(kv + 2);
    } else if (const size_t c = line.find(": "); c != std::string::npos) {
      f[line.substr(0, c)] = line.substr(c + 2);
    } else {
      f[line] = "";
    }
  }
  if (data_at) *data_at = pos;
  return f;
}

// "(a,b,c) (d,e,f) (g,h,i)" → vectors.
std::vector<Vec3> NrrdVectors(const std::string& s) {
  std::vector<Vec3> out;
  size_t pos = 0;
  while ((pos = s.find('(', pos)) != std::string::npos) {
    Vec3 v;
    EXPECT_EQ(std::sscanf(s.c_str() + pos, "(%lf,%lf,%lf)", &v.x(), &v.y(), &v.z()), 3) << s;
    out.push_back(v);
    ++pos;
  }
  return out;
}

class VolumeExport : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("kwsim-export-test-" + std::to_string(getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(VolumeExport, NrrdHeaderAndVoxelsMatchTheHandComputedOnes) {
  ExportOptions o = WithWire();
  o.compress = false;
  const ExportResult r = ExportVolume(MakeVolume(), dir_ / "v.nrrd", o);
  ASSERT_EQ(r.files.size(), 3u);
  EXPECT_EQ(r.files[0], dir_ / "v.nrrd");
  EXPECT_EQ(r.files[1], dir_ / "v-labels.nrrd");
  EXPECT_EQ(r.files[2], dir_ / "v-labels.txt");
  EXPECT_EQ(r.metal_voxels, 2);

  const std::string text = ReadAll(dir_ / "v.nrrd");
  ASSERT_EQ(text.rfind("NRRD0004\n", 0), 0u);
  size_t data_at = 0;
  auto f = NrrdFields(text, &data_at);
  EXPECT_EQ(f["type"], "short");
  EXPECT_EQ(f["dimension"], "3");
  EXPECT_EQ(f["space"], "left-posterior-superior");
  EXPECT_EQ(f["sizes"], "7 6 5");
  EXPECT_EQ(f["kinds"], "domain domain domain");
  EXPECT_EQ(f["endian"], "little");
  EXPECT_EQ(f["encoding"], "raw");
  EXPECT_EQ(f["space units"], "\"mm\" \"mm\" \"mm\"");
  EXPECT_EQ(f["kwsim_quantity"], "HU");
  const auto dirs = NrrdVectors(f["space directions"]);
  ASSERT_EQ(dirs.size(), 3u);
  const Vec3 cols[3] = {kColI, kColJ, kColK};
  for (int c = 0; c < 3; ++c) EXPECT_LT((dirs[static_cast<size_t>(c)] - kH_mm * cols[c]).norm(), 1e-9) << c;
  const auto origin = NrrdVectors(f["space origin"]);
  ASSERT_EQ(origin.size(), 1u);
  EXPECT_LT((origin[0] - kOrigin_mm).norm(), 1e-9);
  std::printf("[export] origin (%.6f, %.6f, %.6f) mm, i direction (%.6f, %.6f, %.6f) mm\n", origin[0].x(), origin[0].y(),
              origin[0].z(), dirs[0].x(), dirs[0].y(), dirs[0].z());

  // 210 shorts, little-endian, x fastest.
  ASSERT_EQ(text.size() - data_at, kVoxels * 2u);
  auto hu_at = [&](int idx) {
    int16_t v;
    std::memcpy(&v, text.data() + data_at + 2 * idx, 2);
    return static_cast<int>(v);
  };
  std::map<int, int> expected;
  for (int i = 0; i < kVoxels; ++i) expected[i] = -1000;
  for (const Known& k : kKnown) expected[LinearIndex(k.ijk)] = k.hu;
  for (const auto& m : kMetal) expected[LinearIndex(m)] = kMetalHu;
  for (int i = 0; i < kVoxels; ++i) EXPECT_EQ(hu_at(i), expected[i]) << "voxel " << i;

  // The labels: uchar, Tissue ordinals, each named.
  const std::string lt = ReadAll(dir_ / "v-labels.nrrd");
  auto lf = NrrdFields(lt, &data_at);
  EXPECT_EQ(lf["type"], "uchar");
  EXPECT_EQ(lf["sizes"], "7 6 5");
  EXPECT_EQ(lf["space origin"], f["space origin"]);
  EXPECT_EQ(lf["space directions"], f["space directions"]);
  EXPECT_EQ(lf["kwsim_label_0"], "air");
  EXPECT_EQ(lf["kwsim_label_2"], "cancellous");
  EXPECT_EQ(lf["kwsim_label_3"], "cortical");
  EXPECT_EQ(lf["kwsim_label_7"], "metal");
  ASSERT_EQ(lt.size() - data_at, static_cast<size_t>(kVoxels));
  for (const Known& k : kKnown)
    EXPECT_EQ(static_cast<int>(lt[data_at + static_cast<size_t>(LinearIndex(k.ijk))]), static_cast<int>(k.tissue));
  for (const auto& m : kMetal) EXPECT_EQ(static_cast<int>(lt[data_at + static_cast<size_t>(LinearIndex(m))]), 7);
  EXPECT_EQ(static_cast<int>(lt[data_at + kVoxels - 1]), 0);
  EXPECT_EQ(static_cast<int>(lt[data_at]), 0);

  const std::string legend = ReadAll(dir_ / "v-labels.txt");
  EXPECT_NE(legend.find("\n3 cortical 241 241 230 255\n"), std::string::npos) << legend;
  EXPECT_NE(legend.find("\n7 metal "), std::string::npos) << legend;
  EXPECT_NE(legend.find("\n0 air 0 0 0 0\n"), std::string::npos) << legend;
  for (const auto& e : fs::directory_iterator(dir_)) EXPECT_NE(e.path().extension(), ".part") << e.path();
}

TEST_F(VolumeExport, PlastimatchPlacesEveryVoxelWhereTheHandComputationDoes) {
  if (!test::HavePlastimatch()) GTEST_SKIP() << test::kPlastimatch << " is missing (apt-get install plastimatch)";
  ExportOptions o = WithWire();
  ExportVolume(MakeVolume(), dir_ / "v.nrrd", o);  // gzip
  std::vector<Vec3> idx;
  std::vector<Vec3> world;
  std::vector<int> hu;
  for (const Known& k : kKnown) {
    idx.push_back(k.ijk.cast<double>());
    world.push_back(CentreWorld_mm(k.ijk.x(), k.ijk.y(), k.ijk.z()));
    hu.push_back(k.hu);
  }
  for (const auto& m : kMetal) {
    idx.push_back(m.cast<double>());
    world.push_back(CentreWorld_mm(m.x(), m.y(), m.z()));
    hu.push_back(kMetalHu);
  }
  idx.push_back({4, 1, 3});  // air
  world.push_back(CentreWorld_mm(4, 1, 3));
  hu.push_back(-1000);
  std::string log;
  const auto by_index = test::PlastimatchProbe(dir_ / "v.nrrd", idx, true, &log);
  ASSERT_EQ(by_index.size(), idx.size()) << log;
  double worst_mm = 0.0;
  for (size_t n = 0; n < idx.size(); ++n) {
    // plastimatch prints positions to 0.01 mm.
    worst_mm = std::max(worst_mm, (by_index[n].world_mm - world[n]).norm());
    EXPECT_LT((by_index[n].world_mm - world[n]).norm(), 0.01) << n << "\n" << log;
    EXPECT_EQ(by_index[n].value, hu[n]) << n << "\n" << log;
  }
  std::printf("[export] plastimatch vs hand-computed voxel centres: worst %.4f mm over %zu voxels\n", worst_mm, idx.size());
  // At the world points (voxel centres), the same values.
  const auto by_world = test::PlastimatchProbe(dir_ / "v.nrrd", world, false, &log);
  ASSERT_EQ(by_world.size(), world.size()) << log;
  for (size_t n = 0; n < world.size(); ++n) {
    EXPECT_LT((by_world[n].index - idx[n]).norm(), 1e-3) << n << "\n" << log;
    EXPECT_NEAR(by_world[n].value, hu[n], 0.05) << n << "\n" << log;
  }
}

// Every format and encoding, HU and density, read back by plastimatch at the
// hand-computed world points; the label volume beside each.
TEST_F(VolumeExport, EveryFormatReadsBackInPlastimatchAtTheWorldPoints) {
  if (!test::HavePlastimatch()) GTEST_SKIP() << test::kPlastimatch << " is missing (apt-get install plastimatch)";
  struct Case {
    const char* name;
    bool compress;
    ExportQuantity q;
    std::vector<const char*> files;  // expected, besides the legend
  };
  const Case cases[] = {
      {"a.nrrd", true, ExportQuantity::kDensity, {"a.nrrd", "a-labels.nrrd"}},
      {"b.nhdr", true, ExportQuantity::kHounsfield, {"b.nhdr", "b.raw.gz", "b-labels.nhdr", "b-labels.raw.gz"}},
      {"c.nhdr", false, ExportQuantity::kDensity, {"c.nhdr", "c.raw", "c-labels.nhdr", "c-labels.raw"}},
      {"d.mha", true, ExportQuantity::kHounsfield, {"d.mha", "d-labels.mha"}},
      {"e.mha", false, ExportQuantity::kDensity, {"e.mha", "e-labels.mha"}},
      {"f.mhd", true, ExportQuantity::kHounsfield, {"f.mhd", "f.zraw", "f-labels.mhd", "f-labels.zraw"}},
      {"g.mhd", false, ExportQuantity::kHounsfield, {"g.mhd", "g.raw", "g-labels.mhd", "g-labels.raw"}},
  };
  std::vector<Vec3> world;
  std::vector<double> hu, rho, label;
  for (const Known& k : kKnown) {
    world.push_back(CentreWorld_mm(k.ijk.x(), k.ijk.y(), k.ijk.z()));
    hu.push_back(k.hu);
    rho.push_back(k.density_gcc);
    label.push_back(static_cast<double>(k.tissue));
  }
  world.push_back(CentreWorld_mm(3, 3, 3));
  hu.push_back(kMetalHu);
  rho.push_back(7.9);
  label.push_back(7);
  world.push_back(CentreWorld_mm(4, 1, 3));
  hu.push_back(-1000);
  rho.push_back(0.0);
  label.push_back(0);
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    ExportOptions o = WithWire();
    o.compress = c.compress;
    o.quantity = c.q;
    const ExportResult r = ExportVolume(MakeVolume(), dir_ / c.name, o);
    ASSERT_EQ(r.files.size(), c.files.size() + 1);
    for (size_t n = 0; n < c.files.size(); ++n) {
      EXPECT_EQ(r.files[n], dir_ / c.files[n]);
      EXPECT_TRUE(fs::exists(dir_ / c.files[n]));
    }
    std::string log;
    const auto values = test::PlastimatchProbe(dir_ / c.name, world, false, &log);
    ASSERT_EQ(values.size(), world.size()) << log;
    const auto& expect = c.q == ExportQuantity::kHounsfield ? hu : rho;
    // Probed at the centres given to 1e-9 mm: interpolation errors of ~1e-5.
    const double tol = c.q == ExportQuantity::kHounsfield ? 0.05 : 1e-4;
    for (size_t n = 0; n < world.size(); ++n) EXPECT_NEAR(values[n].value, expect[n], tol) << n << "\n" << log;
    const auto labels = test::PlastimatchProbe(dir_ / c.files[c.files.size() == 2 ? 1 : 2], world, false, &log);
    ASSERT_EQ(labels.size(), world.size()) << log;
    for (size_t n = 0; n < world.size(); ++n) EXPECT_NEAR(labels[n].value, label[n], 1e-4) << n << "\n" << log;
  }
}

// Our own reader as a second check: the gzip NRRD re-imports with the same
// pose, and (with the linear calibration, the one the default HU export
// inverts, and our label volume for the labels) the same labels and
// densities at the known voxels.
TEST_F(VolumeExport, OwnReaderReimportsAtTheSamePlace) {
  const Volume v = MakeVolume();
  ExportVolume(v, dir_ / "r.nrrd");
  VolumeReadOptions ro;
  ro.calibration.kind = DensityCalibration::Kind::kLinear;
  ro.labels.file = dir_ / "r-labels.nrrd";
  for (int t = 0; t < kTissueCount; ++t) ro.labels.tissue_of[t] = static_cast<Tissue>(t);
  const Volume back = ReadNrrd(dir_ / "r.nrrd", ro);
  EXPECT_EQ(back.dims_vox(), v.dims_vox());
  EXPECT_NEAR(back.voxel_size_m(), v.voxel_size_m(), 1e-12);
  EXPECT_LT((back.X_WV().p_m - v.X_WV().p_m).norm(), 1e-9);
  EXPECT_LT(back.X_WV().q.angularDistance(v.X_WV().q), 1e-9);
  for (const Known& k : kKnown) {
    const Vec3 p_W = CentreWorld_mm(k.ijk.x(), k.ijk.y(), k.ijk.z()) * 1e-3;
    EXPECT_EQ(back.LabelAt(p_W), k.tissue);
    EXPECT_NEAR(DensityOf_gcc(back.Get(k.ijk)), k.density_gcc, 1e-9);
  }
}

TEST_F(VolumeExport, CustomCalibrationSetsTheHuOfEveryNonAirVoxel) {
  ExportOptions o = WithWire();
  o.compress = false;
  o.labels = false;
  // e.g. the inverse of ρ = 0.001·HU + 1.03: HU = (ρ − 1.03)·1000.
  o.hu_of_density = [](double rho) { return (rho - 1.03) * 1000.0; };
  const ExportResult r = ExportVolume(MakeVolume(), dir_ / "c.nrrd", o);
  EXPECT_EQ(r.files.size(), 1u);
  const std::string text = ReadAll(dir_ / "c.nrrd");
  size_t at = 0;
  NrrdFields(text, &at);
  auto hu_at = [&](const Eigen::Vector3i& ijk) {
    int16_t v;
    std::memcpy(&v, text.data() + at + 2 * LinearIndex(ijk), 2);
    return static_cast<int>(v);
  };
  EXPECT_EQ(hu_at({1, 1, 1}), 970);     // 2.000 g/cc
  EXPECT_EQ(hu_at({5, 4, 3}), -580);    // 0.450
  EXPECT_EQ(hu_at({3, 3, 3}), 6870);    // steel 7.9
  EXPECT_EQ(hu_at({4, 0, 0}), -1000);   // air stays −1000
}

TEST_F(VolumeExport, BadPathsAndOptionsThrowNamingThem) {
  const Volume v = MakeVolume();
  try {
    ExportVolume(v, dir_ / "missing" / "v.nrrd");
    FAIL() << "no throw";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find((dir_ / "missing").string()), std::string::npos) << e.what();
  }
  try {
    ExportVolume(v, dir_ / "v.png");
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(".png"), std::string::npos) << e.what();
  }
  ExportOptions o;
  o.wires.push_back({Vec3::Zero(), Vec3::UnitX(), -1.0});
  try {
    ExportVolume(v, dir_ / "v.nrrd", o);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("radius_m"), std::string::npos) << e.what();
  }
  // Nothing written, not even a part file.
  EXPECT_TRUE(fs::is_empty(dir_));
}

}  // namespace
}  // namespace kwsim::volume
