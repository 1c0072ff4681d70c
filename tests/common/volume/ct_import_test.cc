// CT import (issue 13): volumes written by other tools — plastimatch synth
// (NRRD, MetaImage, DICOM series; an oblique, off-centre sphere) and
// python3-nibabel (NIfTI with an oblique RAS affine and scl_slope/scl_inter)
// — load with the right dimensions, spacing, origin, orientation and values
// at known points; the calibrations at hand-computed values; label volume,
// named bones and crop; and malformed or huge-claiming headers in every
// format give an error naming the file and field. Expected values come from
// the generators' arguments, worked out by hand here, never from our reader.
// The tools run at test time into a temporary directory; a missing tool
// skips its cases with a message saying which.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "common/volume/volume_io.h"

namespace kwsim::volume {
namespace {

namespace fs = std::filesystem;
constexpr double kMm = 1e-3;
constexpr const char* kPlastimatch = "/usr/bin/plastimatch";
constexpr const char* kPython = "/usr/bin/python3";  // Debian's, with python3-nibabel

bool Sh(const std::string& cmd) { return std::system((cmd + " >/dev/null 2>&1").c_str()) == 0; }
bool HavePlastimatch() { return fs::exists(kPlastimatch); }
bool HaveNibabel() { return fs::exists(kPython) && Sh(std::string(kPython) + " -c 'import nibabel, numpy'"); }

std::string ReadBytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}
void WriteBytes(const fs::path& p, const std::string& b) { std::ofstream(p, std::ios::binary | std::ios::trunc) << b; }

class CtImport : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("kwsim_ct_import_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // The error's message must name every given piece.
  template <class F>
  void ExpectError(F&& read, const std::vector<std::string>& pieces) {
    std::string msg = "<no exception>";
    try {
      read();
    } catch (const std::runtime_error& e) {
      msg = e.what();
    }
    for (const auto& p : pieces) EXPECT_NE(msg.find(p), std::string::npos) << "message: " << msg << "\nmissing: " << p;
  }

  fs::path dir_;
};

// ---- Calibration ------------------------------------------------------------

TEST(CtCalibration, HandComputedValues) {
  // ρ = max(min(0.001029·HU + 1.03, 0.0005886·HU + 1.03), 0).
  EXPECT_NEAR(HuToDensityDrr_gcc(0), 1.03, 1e-12);
  EXPECT_NEAR(HuToDensityDrr_gcc(-1000), 1.03 - 1.029, 1e-12);  // 0.001
  EXPECT_NEAR(HuToDensityDrr_gcc(-500), 1.03 - 0.5145, 1e-12);   // steeper branch below 0
  EXPECT_NEAR(HuToDensityDrr_gcc(1000), 1.03 + 0.5886, 1e-12);   // shallower branch above 0
  EXPECT_NEAR(HuToDensityDrr_gcc(1200), 1.03 + 0.70632, 1e-12);
  EXPECT_EQ(HuToDensityDrr_gcc(-3000), 0.0);
  EXPECT_EQ(HuToDensityDrr_gcc(10000), 4.095);  // 6.916 clamped
  DensityCalibration lin;
  lin.kind = DensityCalibration::Kind::kLinear;
  EXPECT_NEAR(lin.Density_gcc(450), 1.45, 1e-12);
  DensityCalibration tab;
  tab.kind = DensityCalibration::Kind::kTable;
  tab.table = {{-1000, 0.0}, {0, 1.0}, {1000, 1.8}};
  tab.ValidateOrThrow();
  EXPECT_NEAR(tab.Density_gcc(-2000), 0.0, 1e-12);  // held at the ends
  EXPECT_NEAR(tab.Density_gcc(-250), 0.75, 1e-12);
  EXPECT_NEAR(tab.Density_gcc(500), 1.4, 1e-12);
  EXPECT_NEAR(tab.Density_gcc(5000), 1.8, 1e-12);
  tab.table = {{0, 1.0}, {0, 1.1}};
  EXPECT_THROW(tab.ValidateOrThrow(), std::invalid_argument);
  EXPECT_EQ(HuToVoxel(1200, HuMapping{}, DensityCalibration{}), PackVoxel(Tissue::kCortical, 1736));
}

// ---- plastimatch synth: NRRD, MetaImage, DICOM -------------------------------

// An oblique grid: index x along (0.8, 0.6, 0), y along (−0.48, 0.64, 0.6),
// z along their cross product (0.36, −0.48, 0.8) (each unit, orthogonal);
// plastimatch's --direction-cosines is that matrix row by row.
const Vec3 kAx(0.8, 0.6, 0.0), kAy(-0.48, 0.64, 0.6), kAz(0.36, -0.48, 0.8);
const char* kDirs = "0.8 -0.48 0.36 0.6 0.64 -0.48 0 0.6 0.8";
const Vec3 kOrigin_mm(-10, -20, -5), kCentre_mm(-2.5, -10, 15);
constexpr double kRadius_mm = 6.0;

std::string SynthArgs(const std::string& spacing, const std::string& dims) {
  return std::string(kPlastimatch) + " synth --pattern sphere --center \"-2.5 -10 15\" --radius 6 --origin \"-10 -20 -5\"" +
         " --spacing \"" + spacing + "\" --dim \"" + dims + "\" --direction-cosines \"" + kDirs +
         "\" --background -1000 --foreground 1200 --output-type short";
}

bool SameVoxels(const Volume& a, const Volume& b) {
  if (a.dims_vox() != b.dims_vox()) return false;
  const Eigen::Vector3i n = a.dims_vox();
  for (int z = 0; z < n.z(); ++z)
    for (int y = 0; y < n.y(); ++y)
      for (int x = 0; x < n.x(); ++x)
        if (a.Get({x, y, z}) != b.Get({x, y, z})) return false;
  return true;
}

// Checks geometry and the sphere's values at hand-picked world points.
void ExpectSphere(const Volume& v, const Eigen::Vector3i& dims, double voxel_mm, const std::string& what) {
  SCOPED_TRACE(what);
  EXPECT_EQ(v.dims_vox(), dims);
  EXPECT_NEAR(v.voxel_size_m(), voxel_mm * kMm, 1e-7 * kMm);
  const Mat3 R = v.X_WV().q.toRotationMatrix();
  EXPECT_LT((R.col(0) - kAx).norm(), 1e-5) << R;
  EXPECT_LT((R.col(1) - kAy).norm(), 1e-5) << R;
  EXPECT_LT((R.col(2) - kAz).norm(), 1e-5) << R;
  // The corner is half a voxel before the first voxel's centre (the origin),
  // for the file's own spacing; resampling keeps that corner.
  EXPECT_EQ(v.LabelAt(kCentre_mm * kMm), Tissue::kCortical);
  // 1200 HU by the default DRR map: min(0.001029·1200, 0.0005886·1200) + 1.03 = 1.73632.
  EXPECT_NEAR(v.DensityAt_gcc(kCentre_mm * kMm), 1.736, 0.0011);
  for (const Vec3& a : {kAx, kAy, kAz, Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(0, 0, 1)}) {
    EXPECT_EQ(v.LabelAt((kCentre_mm + a * (kRadius_mm - 2.0)) * kMm), Tissue::kCortical) << a.transpose();
    EXPECT_EQ(v.LabelAt((kCentre_mm - a * (kRadius_mm - 2.0)) * kMm), Tissue::kCortical) << a.transpose();
    EXPECT_EQ(v.LabelAt((kCentre_mm + a * (kRadius_mm + 2.0)) * kMm), Tissue::kAir) << a.transpose();
    EXPECT_EQ(v.LabelAt((kCentre_mm - a * (kRadius_mm + 2.0)) * kMm), Tissue::kAir) << a.transpose();
  }
}

TEST_F(CtImport, PlastimatchNrrdMetaImageAndDicomAgree) {
  if (!HavePlastimatch()) GTEST_SKIP() << "plastimatch not installed (Debian package plastimatch)";
  const std::string args = SynthArgs("1 1 1", "24 30 28");
  ASSERT_TRUE(Sh(args + " --output " + (dir_ / "s.nrrd").string()));
  ASSERT_TRUE(Sh(args + " --output " + (dir_ / "s.mha").string()));
  ASSERT_TRUE(Sh(args + " --output-dicom " + (dir_ / "dcm").string()));
  const Volume nrrd = ReadVolumeFile(dir_ / "s.nrrd");  // gzip-encoded by plastimatch
  const Volume mha = ReadVolumeFile(dir_ / "s.mha");
  const Volume dcm = ReadVolumeFile(dir_ / "dcm");  // a directory: the CT series (its RTDOSE file skipped)
  for (const auto* v : {&nrrd, &mha, &dcm}) {
    ExpectSphere(*v, {24, 30, 28}, 1.0, v == &nrrd ? "nrrd" : v == &mha ? "mha" : "dicom");
    // First voxel centre = plastimatch's --origin.
    EXPECT_LT((v->ToWorld(Vec3::Constant(0.5e-3)) - kOrigin_mm * kMm).norm(), 1e-8);
    // Voxel (3, 4, 5) sits at origin + 3·ax + 4·ay + 5·az (1 mm spacing).
    const Vec3 p = kOrigin_mm + 3 * kAx + 4 * kAy + 5 * kAz;
    EXPECT_LT((v->ToWorld(v->VoxelCentre_V({3, 4, 5})) - p * kMm).norm(), 1e-8);
  }
  // Same voxels (plastimatch's NRRD stores its directions as float32, so its
  // voxel size differs from the others' in the 8th digit: not a hash match).
  EXPECT_TRUE(SameVoxels(nrrd, mha));
  EXPECT_TRUE(SameVoxels(dcm, mha));
  std::printf("[ct] plastimatch sphere: nrrd/mha/dicom equal, %d bone voxels of %d\n",
              static_cast<int>(nrrd.CountInCapsule(kCentre_mm * kMm, kCentre_mm * kMm, 20 * kMm, kBoneMask)), 24 * 30 * 28);
  // A sphere of radius 6 mm at 1 mm voxels: 4/3·π·216 ≈ 905 voxel centres inside (±10 %).
  EXPECT_NEAR(static_cast<double>(nrrd.CountInCapsule(kCentre_mm * kMm, kCentre_mm * kMm, 20 * kMm, kBoneMask)), 905, 90);
}

TEST_F(CtImport, AnisotropicDicomIsResampledAndSpacingComesFromPositions) {
  if (!HavePlastimatch()) GTEST_SKIP() << "plastimatch not installed (Debian package plastimatch)";
  ASSERT_TRUE(Sh(SynthArgs("1 1 2", "24 30 14") + " --output-dicom " + (dir_ / "dcm").string()));
  VolumeReadOptions o;
  ExpectError([&] { ReadVolumeFile(dir_ / "dcm", o); }, {"anisotropic", "1 1 2"});
  o.voxel_size_m = 1e-3;
  const Volume v = ReadVolumeFile(dir_ / "dcm", o);
  ExpectSphere(v, {24, 30, 28}, 1.0, "dicom 1x1x2 resampled to 1 mm");
  // The physical box keeps its corner: first centre − ½·(1, 1, 2) mm along the axes.
  const Vec3 corner = kOrigin_mm - 0.5 * kAx - 0.5 * kAy - 1.0 * kAz;
  EXPECT_LT((v.X_WV().p_m - corner * kMm).norm(), 1e-8);
}

TEST_F(CtImport, NiftiFromPlastimatchMatchesItsNrrd) {
  if (!HavePlastimatch()) GTEST_SKIP() << "plastimatch not installed (Debian package plastimatch)";
  const std::string args = SynthArgs("1 1 1", "24 30 28");
  ASSERT_TRUE(Sh(args + " --output " + (dir_ / "s.nrrd").string()));
  // ITK's NIfTI writer (RAS on disk) inside plastimatch: the same object.
  ASSERT_TRUE(Sh(std::string(kPlastimatch) + " convert --input " + (dir_ / "s.nrrd").string() + " --output-img " +
                  (dir_ / "s.nii.gz").string()));
  const Volume a = ReadVolumeFile(dir_ / "s.nrrd");
  const Volume b = ReadVolumeFile(dir_ / "s.nii.gz");
  ExpectSphere(b, {24, 30, 28}, 1.0, "nifti via plastimatch convert");
  EXPECT_TRUE(SameVoxels(a, b));
  EXPECT_LT((a.X_WV().p_m - b.X_WV().p_m).norm(), 1e-7);
  EXPECT_LT(a.X_WV().q.angularDistance(b.X_WV().q), 1e-5);
}

// nibabel: an int16 NIfTI-1 (and -2) with an oblique RAS affine, 0.8 mm
// voxels, an off-centre sphere of 1500 HU stored as (HU + 1000) / 2 with
// scl_slope 2, scl_inter −1000.
const char* kNibabelScript = R"PY(
import sys, gzip, numpy as np, nibabel as nib
out, version = sys.argv[1], sys.argv[2]
c, s = np.cos(np.radians(25)), np.sin(np.radians(25))
R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.array([[1, 0, 0], [0, 0.6, -0.8], [0, 0.8, 0.6]])
A = np.eye(4); A[:3, :3] = R * 0.8; A[:3, 3] = [30.0, -12.0, 7.0]
n = (20, 22, 18)
ijk = np.stack(np.meshgrid(*[np.arange(k) for k in n], indexing='ij'), -1).reshape(-1, 3)
xyz = ijk @ A[:3, :3].T + A[:3, 3]
inside = np.linalg.norm(xyz - np.array([36.0, -9.0, 17.0]), axis=1) <= 4.0
hu = np.where(inside, 1500.0, -1000.0).reshape(n)
raw = ((hu + 1000.0) / 2.0).astype(np.int16)
pair = out.endswith('.hdr')
H = nib.Nifti2Header if version == '2' else (nib.nifti1.Nifti1PairHeader if pair else nib.Nifti1Header)
h = H()
h.set_data_shape(n); h.set_data_dtype(np.int16); h.set_xyzt_units('mm')
h.set_sform(A, code=1); h.set_qform(A, code=1)
# nibabel's image writer would pick its own scaling: write header and data ourselves.
h['scl_slope'] = 2.0; h['scl_inter'] = -1000.0
block = h.binaryblock
data = raw.tobytes(order='F')
op = gzip.open if out.endswith('.gz') else open
if pair:
    h.set_data_offset(0)
    open(out, 'wb').write(h.binaryblock)
    open(out[:-4] + '.img', 'wb').write(data)
else:
    off = len(block) + 4
    h.set_data_offset(off)
    with op(out, 'wb') as f:
        f.write(h.binaryblock + b'\0' * 4 + data)
)PY";

TEST_F(CtImport, NibabelNiftiObliqueRasBecomesLps) {
  if (!HaveNibabel()) GTEST_SKIP() << "/usr/bin/python3 with nibabel not installed (Debian package python3-nibabel)";
  WriteBytes(dir_ / "w.py", kNibabelScript);
  for (const std::string name : {"n1.nii", "n1.nii.gz", "n2.nii", "pair.hdr"}) {
    SCOPED_TRACE(name);
    const std::string version = name == "n2.nii" ? "2" : "1";
    ASSERT_TRUE(Sh(std::string(kPython) + " " + (dir_ / "w.py").string() + " " + (dir_ / name).string() + " " + version));
    const Volume v = ReadVolumeFile(dir_ / name);
    EXPECT_EQ(v.dims_vox(), Eigen::Vector3i(20, 22, 18));
    EXPECT_NEAR(v.voxel_size_m(), 0.8e-3, 1e-9);
    // By hand: R = Rz(25°)·Rx(53.13°); LPS = diag(−1, −1, 1)·RAS.
    const double c = std::cos(25 * M_PI / 180), s = std::sin(25 * M_PI / 180);
    const Mat3 Rz = (Mat3() << c, -s, 0, s, c, 0, 0, 0, 1).finished();
    const Mat3 Rx = (Mat3() << 1, 0, 0, 0, 0.6, -0.8, 0, 0.8, 0.6).finished();
    const Mat3 lps = Vec3(-1, -1, 1).asDiagonal() * Rz * Rx;  // det +1: no mirroring
    EXPECT_LT((v.X_WV().q.toRotationMatrix() - lps).cwiseAbs().maxCoeff(), 1e-6);
    // First voxel centre: RAS (30, −12, 7) → LPS (−30, 12, 7).
    EXPECT_LT((v.ToWorld(Vec3::Constant(0.4e-3)) - Vec3(-30, 12, 7) * kMm).norm(), 1e-6);
    // The sphere: RAS (36, −9, 17) → LPS (−36, 9, 17), radius 4 mm.
    const Vec3 centre(-36, 9, 17);
    EXPECT_EQ(v.LabelAt(centre * kMm), Tissue::kCortical);
    // 1500 HU = 2·1250 − 1000; DRR map: 0.0005886·1500 + 1.03 = 1.9129.
    EXPECT_EQ(v.Get(((v.ToVolume(centre * kMm)) / 0.8e-3).array().floor().cast<int>().matrix()),
              PackVoxel(Tissue::kCortical, 1913));
    for (const Vec3& a : {Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(0, 0, 1)}) {
      EXPECT_EQ(v.LabelAt((centre + 2.5 * a) * kMm), Tissue::kCortical);
      EXPECT_EQ(v.LabelAt((centre - 5.5 * a) * kMm), Tissue::kAir);
    }
  }
}

TEST_F(CtImport, MalformedNiftiHeadersAreNamed) {
  if (!HaveNibabel()) GTEST_SKIP() << "/usr/bin/python3 with nibabel not installed (Debian package python3-nibabel)";
  WriteBytes(dir_ / "w.py", kNibabelScript);
  ASSERT_TRUE(Sh(std::string(kPython) + " " + (dir_ / "w.py").string() + " " + (dir_ / "ok.nii").string() + " 1"));
  ASSERT_TRUE(Sh(std::string(kPython) + " " + (dir_ / "w.py").string() + " " + (dir_ / "ok2.nii").string() + " 2"));
  const std::string ok = ReadBytes(dir_ / "ok.nii"), ok2 = ReadBytes(dir_ / "ok2.nii");
  auto patch = [&](const std::string& base, const std::string& name, size_t off, const std::string& bytes) {
    std::string b = base;
    b.replace(off, bytes.size(), bytes);
    WriteBytes(dir_ / name, b);
    return dir_ / name;
  };
  auto le16 = [](int v) { return std::string{static_cast<char>(v & 0xff), static_cast<char>((v >> 8) & 0xff)}; };
  auto le64 = [](int64_t v) {
    std::string s(8, '\0');
    for (int i = 0; i < 8; ++i) s[static_cast<size_t>(i)] = static_cast<char>((v >> (8 * i)) & 0xff);
    return s;
  };
  // NIfTI-1 dim[1] (offset 42) = 30000.
  const fs::path big = patch(ok, "big.nii", 42, le16(30000));
  ExpectError([&] { ReadVolumeFile(big); }, {big.string(), "dim[1..3]", "30000", "[1, 16384]"});
  // NIfTI-2 dim[1..3] (offsets 24, 32, 40) = 10^5 each: 10^15 voxels.
  fs::path huge = patch(ok2, "huge.nii", 24, le64(100000) + le64(100000) + le64(100000));
  ExpectError([&] { ReadVolumeFile(huge); }, {huge.string(), "dim[1..3]", "100000"});
  huge = patch(ok2, "huge2.nii", 24, le64(16000) + le64(16000) + le64(16000));
  ExpectError([&] { ReadVolumeFile(huge); }, {huge.string(), "dim[1..3]", "2^30"});
  patch(ok, "t4.nii", 40, le16(4));  // dim[0] = 4
  const fs::path t4 = patch(ReadBytes(dir_ / "t4.nii"), "t4.nii", 48, le16(3));  // dim[4] = 3
  ExpectError([&] { ReadVolumeFile(t4); }, {t4.string(), "dim", "dim[4] must be 1"});
  const fs::path trunc = dir_ / "trunc.nii";
  WriteBytes(trunc, ok.substr(0, ok.size() / 2));
  ExpectError([&] { ReadVolumeFile(trunc); }, {trunc.string(), "vox_offset", "truncated"});
  const fs::path head = dir_ / "head.nii";
  WriteBytes(head, ok.substr(0, 100));
  ExpectError([&] { ReadVolumeFile(head); }, {head.string(), "header", "truncated"});
  const fs::path magic = patch(ok, "magic.nii", 0, std::string(4, 'x'));
  ExpectError([&] { ReadVolumeFile(magic); }, {magic.string(), "sizeof_hdr"});
  const fs::path type = patch(ok, "type.nii", 70, le16(128));  // RGB24
  ExpectError([&] { ReadVolumeFile(type); }, {type.string(), "datatype", "128"});
  // A truncated .nii.gz: only libnifti's read can find it short.
  ASSERT_TRUE(Sh(std::string(kPython) + " " + (dir_ / "w.py").string() + " " + (dir_ / "z.nii.gz").string() + " 1"));
  const std::string gz = ReadBytes(dir_ / "z.nii.gz");
  WriteBytes(dir_ / "zt.nii.gz", gz.substr(0, gz.size() / 2));
  ExpectError([&] { ReadVolumeFile(dir_ / "zt.nii.gz"); }, {(dir_ / "zt.nii.gz").string(), "truncated"});
}

// Explicit-VR little-endian element (g,e) of VR US: its 2-byte value's offset.
size_t FindUs(const std::string& b, uint16_t g, uint16_t e) {
  const std::string tag{static_cast<char>(g & 0xff), static_cast<char>(g >> 8), static_cast<char>(e & 0xff),
                        static_cast<char>(e >> 8), 'U', 'S', 2, 0};
  const size_t at = b.find(tag);
  return at == std::string::npos ? at : at + tag.size();
}

TEST_F(CtImport, MalformedDicomSeriesAreNamed) {
  if (!HavePlastimatch()) GTEST_SKIP() << "plastimatch not installed (Debian package plastimatch)";
  const fs::path d = dir_ / "dcm";
  ASSERT_TRUE(Sh(SynthArgs("1 1 1", "24 30 12") + " --filenames-without-uids --output-dicom " + d.string()));
  std::vector<fs::path> slices;
  for (const auto& e : fs::directory_iterator(d))
    if (e.path().filename().string().rfind("image", 0) == 0) slices.push_back(e.path());
  std::sort(slices.begin(), slices.end());
  ASSERT_EQ(slices.size(), 12u);
  // A list of files works like the directory.
  EXPECT_EQ(ReadDicomSeries(slices).dims_vox(), Eigen::Vector3i(24, 30, 12));
  // Missing slice: the gap is named by the slices around it.
  std::vector<fs::path> gap = slices;
  gap.erase(gap.begin() + 5);
  ExpectError([&] { ReadDicomSeries(gap); },
              {"ImagePositionPatient", slices[4].filename().string(), slices[6].filename().string(), "uneven slice spacing"});
  // Rows claimed huge (65535): more pixels than the file holds, refused before reading them.
  std::string b = ReadBytes(slices[3]);
  const size_t rows = FindUs(b, 0x0028, 0x0010);
  ASSERT_NE(rows, std::string::npos);
  b[rows] = static_cast<char>(0xff);
  b[rows + 1] = static_cast<char>(0xff);
  const fs::path huge = dir_ / "huge.dcm";
  WriteBytes(huge, b);
  ExpectError([&] { ReadDicomSeries({huge}); }, {huge.string(), "Rows x Columns", "65535", "claims"});
  // Truncated pixel data.
  const std::string whole = ReadBytes(slices[3]);
  const fs::path cut = dir_ / "cut.dcm";
  WriteBytes(cut, whole.substr(0, whole.size() - 500));
  ExpectError([&] { ReadDicomSeries({cut}); }, {cut.string()});
  // Two series in one directory: refused naming both, one picked by UID.
  ASSERT_TRUE(Sh(SynthArgs("1 1 1", "24 30 12") + " --output-dicom " + (dir_ / "dcm2").string()));
  for (const auto& e : fs::directory_iterator(dir_ / "dcm2"))
    fs::copy_file(e.path(), d / ("b_" + e.path().filename().string()));
  std::string msg;
  try {
    ReadVolumeFile(d);
  } catch (const std::runtime_error& e) {
    msg = e.what();
  }
  EXPECT_NE(msg.find("SeriesInstanceUID"), std::string::npos) << msg;
  EXPECT_NE(msg.find("series mixed"), std::string::npos) << msg;
  const size_t q1 = msg.find("= '"), q2 = msg.find("' and '");
  ASSERT_NE(q1, std::string::npos);
  ASSERT_NE(q2, std::string::npos) << msg;
  const std::string uid1 = msg.substr(q1 + 3, q2 - q1 - 3);
  VolumeReadOptions o;
  o.dicom_series_uid = uid1;
  EXPECT_EQ(ReadVolumeFile(d, o).dims_vox(), Eigen::Vector3i(24, 30, 12));
  ExpectError([&] { ReadVolumeFile(dir_ / "empty_dir_missing.dcm"); }, {"empty_dir_missing.dcm"});
}

TEST_F(CtImport, MalformedGzipNrrdIsNamed) {
  if (!HavePlastimatch()) GTEST_SKIP() << "plastimatch not installed (Debian package plastimatch)";
  ASSERT_TRUE(Sh(SynthArgs("1 1 1", "24 30 28") + " --output " + (dir_ / "s.nrrd").string()));
  const std::string b = ReadBytes(dir_ / "s.nrrd");
  WriteBytes(dir_ / "t.nrrd", b.substr(0, b.size() - 200));
  ExpectError([&] { ReadVolumeFile(dir_ / "t.nrrd"); }, {(dir_ / "t.nrrd").string(), "truncated"});
  std::string hdr = b;
  const size_t at = hdr.find("sizes: 24 30 28");
  ASSERT_NE(at, std::string::npos);
  hdr.replace(at, 15, "sizes: 24 30 99");
  WriteBytes(dir_ / "more.nrrd", hdr);  // claims more than the stream holds
  ExpectError([&] { ReadVolumeFile(dir_ / "more.nrrd"); }, {"more.nrrd", "expected", "inflated", "truncated"});
  // A header claiming 2^30 voxels (2 GiB of short) over a 10 kB stream: refused
  // as truncated after inflating what is there (the buffer grows with the
  // inflated data, not with the claim).
  hdr = b;
  hdr.replace(at, 15, "sizes: 16384 16384 4");
  WriteBytes(dir_ / "claim.nrrd", hdr);
  ExpectError([&] { ReadVolumeFile(dir_ / "claim.nrrd"); }, {"claim.nrrd", "expected 2147483648", "truncated"});
  hdr = b;
  hdr.replace(at, 15, "sizes: 24 30 10");
  WriteBytes(dir_ / "less.nrrd", hdr);  // the stream holds more than claimed
  ExpectError([&] { ReadVolumeFile(dir_ / "less.nrrd"); }, {"less.nrrd", "expected 14400", "found more"});
}

// ---- Label volume, named bones, crop -----------------------------------------

// A MetaImage of HU values, 0.5 mm voxels, axis-aligned, origin (0, 0, 0).
void WriteHuMha(const fs::path& p, const Eigen::Vector3i& n, const std::function<int16_t(int, int, int)>& hu,
                const std::string& type = "MET_SHORT") {
  std::string body;
  for (int z = 0; z < n.z(); ++z)
    for (int y = 0; y < n.y(); ++y)
      for (int x = 0; x < n.x(); ++x) {
        const int16_t v = hu(x, y, z);
        body.push_back(static_cast<char>(v & 0xff));
        body.push_back(static_cast<char>((v >> 8) & 0xff));
      }
  std::ofstream(p, std::ios::binary) << "ObjectType = Image\nNDims = 3\nDimSize = " << n.x() << " " << n.y() << " " << n.z()
                                     << "\nElementSpacing = 0.5 0.5 0.5\nOffset = 0 0 0\nElementType = " << type
                                     << "\nElementDataFile = LOCAL\n"
                                     << body;
}

TEST_F(CtImport, LabelVolumeBonesAndCrop) {
  // A tube along x from 2 to 18 mm, outer radius 3 mm, a 1 mm cortex
  // (1500 HU) around a 300 HU core, centred on y = z = 5 mm; a second
  // blob elsewhere. Grid 40 × 20 × 20 at 0.5 mm.
  const Eigen::Vector3i n(40, 20, 20);
  auto centre = [](int i) { return (i + 0.0) * 0.5; };  // origin is the first centre
  auto r_of = [&](int y, int z) { return std::hypot(centre(y) - 5.0, centre(z) - 5.0); };
  auto in_tube = [&](int x, int y, int z) { return centre(x) >= 2.0 && centre(x) <= 18.0 && r_of(y, z) <= 3.0; };
  WriteHuMha(dir_ / "ct.mha", n, [&](int x, int y, int z) -> int16_t {
    if (in_tube(x, y, z)) return r_of(y, z) > 2.0 ? 1500 : 300;
    if (x >= 36 && y >= 16 && z >= 16) return 1000;  // the blob
    return -1000;
  });
  // Labels: 7 in the tube, 3 in the blob, 0 elsewhere (stored as short).
  WriteHuMha(dir_ / "labels.mha", n, [&](int x, int y, int z) -> int16_t {
    if (in_tube(x, y, z)) return 7;
    if (x >= 36 && y >= 16 && z >= 16) return 3;
    return 0;
  });
  VolumeReadOptions o;
  o.labels.file = dir_ / "labels.mha";
  o.labels.tissue_of = {{3, Tissue::kMetal}};  // 7 unmapped: thresholds
  BoneSpec by_label{"tube", 7, std::nullopt};
  BoneSpec by_region{"tube_box", std::nullopt, Eigen::AlignedBox3d(Vec3(0, 0, 0), Vec3(19, 10, 10))};
  o.bones = {by_label, by_region};
  const ImportedCt ct = ImportCt(dir_ / "ct.mha", "", o);
  EXPECT_EQ(LabelOf(ct.volume.Get({38, 18, 18})), Tissue::kMetal);  // from the label volume
  EXPECT_EQ(LabelOf(ct.volume.Get({20, 10, 10})), Tissue::kCancellous);  // 300 HU by thresholds
  ASSERT_EQ(ct.bones.size(), 2u);
  for (const CtBone& b : ct.bones) {
    SCOPED_TRACE(b.name);
    // Axis along +x: base near x = 2 mm, head near 18 mm (voxel centres), y = z = 5 mm.
    EXPECT_LT((b.base_m - Vec3(2, 5, 5) * kMm).norm(), 0.3 * kMm) << b.base_m.transpose();
    EXPECT_LT((b.head_m - Vec3(18, 5, 5) * kMm).norm(), 0.3 * kMm) << b.head_m.transpose();
    // Solid radius 3 mm: √2 × RMS radius; voxelisation costs a few %.
    EXPECT_NEAR(b.shaft_radius_m, 3.0 * kMm, 0.25 * kMm);
    // Cortex 1 mm: r·(1 − √(1 − f)) with f = 1 − (2/3)² = 5/9 → 1 mm for r = 3.
    EXPECT_NEAR(b.cortex_thickness_m, 1.0 * kMm, 0.25 * kMm);
    std::printf("[ct] bone %s: base %.2f %.2f %.2f head %.2f %.2f %.2f mm, r %.3f mm, cortex %.3f mm, %lld voxels\n",
                b.name.c_str(), b.base_m.x() / kMm, b.base_m.y() / kMm, b.base_m.z() / kMm, b.head_m.x() / kMm,
                b.head_m.y() / kMm, b.head_m.z() / kMm, b.shaft_radius_m / kMm, b.cortex_thickness_m / kMm,
                static_cast<long long>(b.voxels));
  }
  // A bone with no voxels is named.
  VolumeReadOptions none = o;
  none.bones = {BoneSpec{"ghost", 9, std::nullopt}};
  ExpectError([&] { ImportCt(dir_ / "ct.mha", "", none); }, {"ghost", "label value 9"});

  // A label volume on another grid (1 mm voxels, first centre (0.25, 0.25,
  // 0.25) mm): label 3 from its voxel x = 18 (centre 18.25 mm) on. Nearest
  // neighbour: CT voxel x (centre 0.5x mm) takes label voxel round(0.5x − 0.25),
  // so CT x = 35 (17.5 mm → 17) keeps its threshold label, x = 36 (18 mm → 18) is metal.
  {
    std::string body;
    for (int z = 0; z < 10; ++z)
      for (int y = 0; y < 10; ++y)
        for (int x = 0; x < 20; ++x) body.push_back(x >= 18 ? 3 : 0);
    std::ofstream(dir_ / "coarse_labels.mha", std::ios::binary)
        << "ObjectType = Image\nNDims = 3\nDimSize = 20 10 10\nElementSpacing = 1 1 1\nOffset = 0.25 0.25 0.25\n"
           "ElementType = MET_UCHAR\nElementDataFile = LOCAL\n"
        << body;
    VolumeReadOptions nn;
    nn.labels.file = dir_ / "coarse_labels.mha";
    nn.labels.tissue_of = {{3, Tissue::kMetal}};
    const Volume a = ReadVolumeFile(dir_ / "ct.mha", nn);
    EXPECT_EQ(LabelOf(a.Get({35, 0, 0})), Tissue::kAir);
    EXPECT_EQ(LabelOf(a.Get({36, 0, 0})), Tissue::kMetal);
    EXPECT_EQ(LabelOf(a.Get({36, 10, 10})), Tissue::kMetal);  // label wins over HU (the tube's end)
    // Resampled to 1 mm (corner kept at −0.25 mm): output centres X + 0.25 mm,
    // label voxel round(X) = X; HU trilinear between CT centres.
    nn.voxel_size_m = 1e-3;
    const Volume b = ReadVolumeFile(dir_ / "ct.mha", nn);
    EXPECT_EQ(b.dims_vox(), Eigen::Vector3i(20, 10, 10));
    EXPECT_EQ(LabelOf(b.Get({17, 0, 0})), Tissue::kAir);
    EXPECT_EQ(LabelOf(b.Get({18, 0, 0})), Tissue::kMetal);
    // Centre (10.25, 5.25, 5.25) mm: inside the core, r = 0.35 mm: all eight neighbours 300 HU.
    EXPECT_EQ(b.Get({10, 5, 5}), PackVoxel(Tissue::kCancellous, 1207));  // 0.0005886·300 + 1.03 = 1.20658
  }

  // Crop by world box [4, 9.9] × [1, 9] × [2.3, 8] mm: voxel i spans
  // [0.5i − 0.25, 0.5i + 0.25]; kept x 8..20, y 2..18, z 5..16 (inclusive:
  // voxel 4 ends at 2.25 mm, below the box).
  VolumeReadOptions c;
  c.crop.kind = CropBox::Kind::kWorld;
  c.crop.min_mm = Vec3(4, 1, 2.3);
  c.crop.max_mm = Vec3(9.9, 9, 8);
  const Volume w = ReadVolumeFile(dir_ / "ct.mha", c);
  EXPECT_EQ(w.dims_vox(), Eigen::Vector3i(13, 17, 12));
  EXPECT_LT((w.X_WV().p_m - Vec3(8 * 0.5 - 0.25, 2 * 0.5 - 0.25, 5 * 0.5 - 0.25) * kMm).norm(), 1e-12);
  EXPECT_EQ(w.LabelAt(Vec3(5, 5, 5) * kMm), Tissue::kCancellous);
  c.crop.kind = CropBox::Kind::kIndex;
  c.crop.lo = Eigen::Vector3i(8, 2, 5);
  c.crop.hi = Eigen::Vector3i(21, 19, 17);
  EXPECT_EQ(ReadVolumeFile(dir_ / "ct.mha", c).ContentHash(), w.ContentHash());
  c.crop.hi = Eigen::Vector3i(41, 19, 17);
  ExpectError([&] { ReadVolumeFile(dir_ / "ct.mha", c); }, {"ct.mha", "crop index box", "41"});
  c.crop.kind = CropBox::Kind::kWorld;
  c.crop.min_mm = Vec3(100, 100, 100);
  c.crop.max_mm = Vec3(101, 101, 101);
  ExpectError([&] { ReadVolumeFile(dir_ / "ct.mha", c); }, {"ct.mha", "crop box", "misses"});
  // Linear calibration: 1500 HU → 2.5 g/cc in the cortex (thresholds: cortical).
  VolumeReadOptions lin;
  lin.calibration.kind = DensityCalibration::Kind::kLinear;
  EXPECT_EQ(ReadVolumeFile(dir_ / "ct.mha", lin).Get({20, 10, 5}), PackVoxel(Tissue::kCortical, 2500));
  EXPECT_EQ(ReadVolumeFile(dir_ / "ct.mha").Get({20, 10, 5}), PackVoxel(Tissue::kCortical, 1913));
}

}  // namespace
}  // namespace kwsim::volume
