// Volume IO: the HU map at hand-picked values, MetaImage and NRRD reading
// (types, geometry, detached data, resampling), our MetaImage round trip,
// and an error naming file, line/field and value for each malformed file.
#include "common/volume/volume_io.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <string>
#include <vector>

namespace kwsim::volume {
namespace {

namespace fs = std::filesystem;
constexpr double kMm = 1e-3;

class VolumeIo : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("kwsim_volume_io_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path Write(const std::string& name, const std::string& bytes) {
    const fs::path p = dir_ / name;
    std::ofstream(p, std::ios::binary) << bytes;
    return p;
  }
  // The error's message must name every given piece.
  void ExpectError(const fs::path& file, const std::vector<std::string>& pieces) {
    std::string msg = "<no exception>";
    try {
      ReadVolumeFile(file);
    } catch (const std::runtime_error& e) {
      msg = e.what();
    }
    EXPECT_NE(msg.find(file.string()), std::string::npos) << msg;
    for (const auto& p : pieces) EXPECT_NE(msg.find(p), std::string::npos) << "message: " << msg << "\nmissing: " << p;
  }

  fs::path dir_;
};

// Little-endian bytes of values of type T.
template <class T>
std::string Bytes(const std::vector<T>& v) {
  std::string s(v.size() * sizeof(T), '\0');
  std::memcpy(s.data(), v.data(), s.size());  // x86/ARM hosts are little-endian
  return s;
}

// 4×3×2 HU values covering every label.
const std::vector<int16_t> kHu = {-1000, -500, -201, -200, 0,    100,  199,  200,  450,  699,  700,  1419,
                                  1420,  2000, 2999, 3000, 3100, -300, 50,   300,  800,  1000, 1500, -150};

std::string MhdHeader(const std::string& extra_top, const std::string& type, const std::string& data_file,
                      const std::string& dims = "4 3 2", const std::string& spacing = "0.5 0.5 0.5") {
  return "ObjectType = Image\nNDims = 3\n" + extra_top + "DimSize = " + dims + "\nElementSpacing = " + spacing +
         "\nOffset = 10 20 30\nElementType = " + type + "\nElementDataFile = " + data_file + "\n";
}

TEST(HuMap, HandPickedValues) {
  const HuMapping m;
  EXPECT_DOUBLE_EQ(HuToDensity_gcc(-1000), 0.0);
  EXPECT_DOUBLE_EQ(HuToDensity_gcc(-2000), 0.0);  // clamped
  EXPECT_DOUBLE_EQ(HuToDensity_gcc(0), 1.0);
  EXPECT_DOUBLE_EQ(HuToDensity_gcc(1419.5), 2.4195);  // the paper's cortex
  EXPECT_DOUBLE_EQ(HuToDensity_gcc(5000), 4.095);     // clamped
  EXPECT_EQ(HuToTissue(-201, m), Tissue::kAir);
  EXPECT_EQ(HuToTissue(-200, m), Tissue::kSoftTissue);
  EXPECT_EQ(HuToTissue(-100, m), Tissue::kSoftTissue);  // fat
  EXPECT_EQ(HuToTissue(199.9, m), Tissue::kSoftTissue);
  EXPECT_EQ(HuToTissue(200, m), Tissue::kCancellous);
  EXPECT_EQ(HuToTissue(699, m), Tissue::kCancellous);
  EXPECT_EQ(HuToTissue(700, m), Tissue::kCortical);
  EXPECT_EQ(HuToTissue(2999, m), Tissue::kCortical);
  EXPECT_EQ(HuToTissue(3000, m), Tissue::kMetal);
  EXPECT_EQ(HuToTissue(std::nan(""), m), Tissue::kAir);
  // Air is stored as 0 even when its HU gives a density (−500 → 0.5).
  EXPECT_EQ(HuToVoxel(-500, m), 0);
  EXPECT_EQ(HuToVoxel(450, m), PackVoxel(Tissue::kCancellous, 1450));
  EXPECT_EQ(VoxelToHu(PackVoxel(Tissue::kCancellous, 1450)), 450);
  EXPECT_EQ(VoxelToHu(0), -1000);
  HuMapping bad;
  bad.cortical_from_hu = 100;  // below cancellous_from_hu
  EXPECT_THROW(bad.ValidateOrThrow(), std::invalid_argument);
}

TEST_F(VolumeIo, MetaImageShortWithDetachedRaw) {
  Write("ct.raw", Bytes(kHu));
  const fs::path hdr = Write("ct.mhd", MhdHeader("BinaryData = True\nBinaryDataByteOrderMSB = False\n", "MET_SHORT", "ct.raw"));
  const Volume v = ReadVolumeFile(hdr);
  EXPECT_EQ(v.dims_vox(), Eigen::Vector3i(4, 3, 2));
  EXPECT_DOUBLE_EQ(v.voxel_size_m(), 0.5e-3);
  // Offset is the first voxel's centre: V's corner is half a voxel before.
  EXPECT_TRUE(v.X_WV().p_m.isApprox(Vec3(9.75, 19.75, 29.75) * kMm, 1e-12));
  const HuMapping m;
  for (int i = 0; i < 24; ++i) {
    const Eigen::Vector3i ijk(i % 4, (i / 4) % 3, i / 12);
    EXPECT_EQ(v.Get(ijk), HuToVoxel(kHu[static_cast<size_t>(i)], m, DensityCalibration{})) << "voxel " << i << " HU " << kHu[static_cast<size_t>(i)];
  }
  // Spot checks by hand with the default (DRR) map, HU > 0: 0.0005886·HU + 1.03:
  // HU 1419 → cortical 1.8652 g/cc; HU 450 → cancellous 1.2949.
  EXPECT_EQ(v.Get({3, 2, 0}), PackVoxel(Tissue::kCortical, 1865));
  EXPECT_EQ(v.Get({0, 2, 0}), PackVoxel(Tissue::kCancellous, 1295));
  // World query at the first voxel's centre (10, 20, 30) mm: air (−1000 HU).
  EXPECT_EQ(v.LabelAt(Vec3(10, 20, 30) * kMm), Tissue::kAir);
  EXPECT_EQ(v.LabelAt(Vec3(10.5, 21, 30) * kMm), Tissue::kCancellous);  // voxel (1, 2, 0): HU 699
}

TEST_F(VolumeIo, MetaImageLocalFloatUcharUshortAndRescale) {
  std::vector<float> f(kHu.begin(), kHu.end());
  const fs::path a = Write("f.mha", MhdHeader("", "MET_FLOAT", "LOCAL") + Bytes(f));
  EXPECT_EQ(ReadVolumeFile(a).ContentHash(), [&] {
    Write("s.raw", Bytes(kHu));
    return ReadVolumeFile(Write("s.mhd", MhdHeader("", "MET_SHORT", "s.raw"))).ContentHash();
  }());
  // Unsigned CT with a 1024 offset.
  std::vector<uint16_t> u;
  for (int16_t h : kHu) u.push_back(static_cast<uint16_t>(std::max(0, h + 1024)));
  const fs::path b = Write("u.mha", MhdHeader("", "MET_USHORT", "LOCAL") + Bytes(u));
  VolumeReadOptions o;
  o.hu.rescale_intercept = -1024;
  const Volume vu = ReadVolumeFile(b, o);
  EXPECT_EQ(vu.Get({3, 2, 0}), PackVoxel(Tissue::kCortical, 1865));
  // uchar: values 0..255 as HU.
  const std::vector<uint8_t> c = {0, 250, 255, 10, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0};
  const Volume vc = ReadVolumeFile(Write("c.mha", MhdHeader("", "MET_UCHAR", "LOCAL") + Bytes(c)));
  // 250 HU → 0.0005886·250 + 1.03 = 1.17715; 10 HU → 1.035886.
  EXPECT_EQ(vc.Get({1, 0, 0}), PackVoxel(Tissue::kCancellous, 1177));
  EXPECT_EQ(vc.Get({3, 0, 0}), PackVoxel(Tissue::kSoftTissue, 1036));
}

TEST_F(VolumeIo, NrrdAttachedAndDetachedWithDirections) {
  const std::string common = "type: short\ndimension: 3\nsizes: 4 3 2\nencoding: raw\nendian: little\n";
  const Volume a = ReadVolumeFile(Write("a.nrrd", "NRRD0004\n# comment\n" + common +
                                                       "spacings: 0.5 0.5 0.5\nkey:=value\n\n" + Bytes(kHu)));
  EXPECT_EQ(a.Get({3, 2, 0}), PackVoxel(Tissue::kCortical, 1865));
  // Detached, 90° about z: index x runs along world +y, index y along −x.
  Write("d.raw", std::string(7, 'x') + Bytes(kHu));
  const Volume d = ReadVolumeFile(Write("d.nhdr", "NRRD0005\n" + common +
                                                       "space: left-posterior-superior\nspace directions: (0,0.5,0) "
                                                       "(-0.5,0,0) (0,0,0.5)\nspace origin: (1,2,3)\nspace units: \"mm\" "
                                                       "\"mm\" \"mm\"\nbyte skip: 7\ndata file: d.raw\n"));
  EXPECT_EQ(d.ContentHash(), a.ContentHash());
  const Mat3 R = d.X_WV().q.toRotationMatrix();
  EXPECT_TRUE(R.col(0).isApprox(Vec3::UnitY(), 1e-12));
  EXPECT_TRUE(R.col(1).isApprox(-Vec3::UnitX(), 1e-12));
  // Corner = origin − R·(0.25, 0.25, 0.25) mm = (1 + 0.25, 2 − 0.25, 3 − 0.25).
  EXPECT_TRUE(d.X_WV().p_m.isApprox(Vec3(1.25, 1.75, 2.75) * kMm, 1e-12));
  // Voxel (3, 2, 0) (HU 1419) has its centre at origin + 3·0.5·y − 2·0.5·x.
  EXPECT_EQ(d.LabelAt(Vec3(1 - 1.0, 2 + 1.5, 3) * kMm), Tissue::kCortical);
  // byte skip −1: the data ends the file.
  Write("e.raw", std::string(5, 'y') + Bytes(kHu));
  const Volume e = ReadVolumeFile(Write("e.nhdr", "NRRD0004\n" + common + "byte skip: -1\ndata file: e.raw\n"));
  EXPECT_EQ(e.Get({3, 2, 0}), PackVoxel(Tissue::kCortical, 1865));
}

TEST_F(VolumeIo, AnisotropicNeedsAVoxelSizeAndIsResampled) {
  // 2×2×2 mm cells along z at 0.5 mm in-plane; a constant 450 HU block.
  const std::vector<int16_t> hu(4 * 3 * 2, 450);
  Write("an.raw", Bytes(hu));
  const fs::path p = Write("an.mhd", MhdHeader("", "MET_SHORT", "an.raw", "4 3 2", "0.5 0.5 2"));
  ExpectError(p, {"ElementSpacing", "0.5 0.5 2", "anisotropic", "voxel_size_m"});
  VolumeReadOptions o;
  o.voxel_size_m = 0.5e-3;
  const Volume v = ReadVolumeFile(p, o);
  // Extent 2 × 1.5 × 4 mm → 4 × 3 × 8 voxels, all cancellous 1.29487 g/cc (DRR map).
  EXPECT_EQ(v.dims_vox(), Eigen::Vector3i(4, 3, 8));
  for (int z = 0; z < 8; ++z) EXPECT_EQ(v.Get({1, 1, z}), PackVoxel(Tissue::kCancellous, 1295));
}

TEST_F(VolumeIo, NativeRoundTripKeepsLabelsAndPose) {
  std::mt19937 rng(9);
  const Pose X{Vec3(0.01, -0.02, 0.3), Quat(Eigen::AngleAxisd(1.1, Vec3(1, -2, 0.5).normalized()))};
  Volume v({13, 9, 11}, 0.3e-3, X);
  for (int z = 0; z < 11; ++z)
    for (int y = 0; y < 9; ++y)
      for (int x = 0; x < 13; ++x)
        v.Set({x, y, z}, MakeVoxel(static_cast<Tissue>(rng() % kTissueCount), (rng() % 4096) * 1e-3));
  for (const char* name : {"n.mha", "n.mhd"}) {
    const fs::path p = dir_ / name;
    WriteMetaImage(v, p);
    const Volume r = ReadVolumeFile(p);
    EXPECT_EQ(r.ContentHash(), v.ContentHash()) << name;
    EXPECT_NEAR(r.voxel_size_m(), v.voxel_size_m(), 1e-15);
    EXPECT_TRUE(r.X_WV().p_m.isApprox(X.p_m, 1e-12)) << name;
    EXPECT_NEAR(r.X_WV().q.angularDistance(X.q), 0.0, 1e-9) << name;
  }
  EXPECT_TRUE(fs::exists(dir_ / "n.raw"));
  // Hounsfield export: densities survive with the linear calibration (the
  // inverse of VoxelToHu), labels are re-derived from HU.
  const fs::path hu = dir_ / "hu.mha";
  WriteMetaImage(v, hu, VolumeFileEncoding::kHounsfield);
  VolumeReadOptions linear;
  linear.calibration.kind = DensityCalibration::Kind::kLinear;
  const Volume r = ReadVolumeFile(hu, linear);
  const HuMapping m;
  for (int z = 0; z < 11; ++z)
    for (int y = 0; y < 9; ++y)
      for (int x = 0; x < 13; ++x) {
        const Voxel a = v.Get({x, y, z});
        ASSERT_EQ(r.Get({x, y, z}), HuToVoxel(VoxelToHu(a), m));
      }
  EXPECT_THROW(WriteMetaImage(v, dir_ / "x.nii"), std::invalid_argument);
  EXPECT_THROW(WriteMetaImage(v, dir_ / "missing_dir" / "x.mha"), std::runtime_error);
}

TEST_F(VolumeIo, MalformedMetaImageFilesAreNamed) {
  Write("ok.raw", Bytes(kHu));
  auto mhd = [&](const std::string& name, const std::string& text) { return Write(name, text); };
  ExpectError(mhd("nodims.mhd", "NDims = 3\nElementType = MET_SHORT\nElementDataFile = ok.raw\n"), {"DimSize", "missing"});
  ExpectError(mhd("ndims.mhd", "NDims = 2\nDimSize = 4 3\nElementType = MET_SHORT\nElementDataFile = ok.raw\n"),
              {":1", "NDims", "'2'"});
  ExpectError(mhd("zero.mhd", MhdHeader("", "MET_SHORT", "ok.raw", "4 0 2")), {":3", "DimSize", "'4 0 2'"});
  ExpectError(mhd("two.mhd", MhdHeader("", "MET_SHORT", "ok.raw", "4 3")), {"DimSize", "'4 3'"});
  ExpectError(mhd("word.mhd", MhdHeader("", "MET_SHORT", "ok.raw", "4 3 2x")), {"DimSize", "'4 3 2x'"});
  ExpectError(mhd("type.mhd", MhdHeader("", "MET_LONG", "ok.raw")), {":6", "ElementType", "'MET_LONG'", "unsupported"});
  ExpectError(mhd("nan.mhd", MhdHeader("", "MET_SHORT", "ok.raw", "4 3 2", "0.5 nan 0.5")),
              {":4", "ElementSpacing", "'0.5 nan 0.5'", "finite"});
  ExpectError(mhd("inf.mhd", MhdHeader("", "MET_SHORT", "ok.raw", "4 3 2", "inf 0.5 0.5")), {"ElementSpacing", "'inf"});
  ExpectError(mhd("neg.mhd", MhdHeader("", "MET_SHORT", "ok.raw", "4 3 2", "0.5 -0.5 0.5")), {"ElementSpacing", "-0.5"});
  // One element short, one too many.
  Write("short.raw", Bytes(kHu).substr(0, 46));
  ExpectError(mhd("size.mhd", MhdHeader("", "MET_SHORT", "short.raw")),
              {"ElementDataFile", "short.raw", "size mismatch", "expected 48", "found 46"});
  ExpectError(mhd("long.mha", MhdHeader("", "MET_SHORT", "LOCAL") + Bytes(kHu) + "zz"), {"LOCAL", "expected 48", "found 50"});
  ExpectError(mhd("nofile.mhd", MhdHeader("", "MET_SHORT", "absent.raw")), {"ElementDataFile", "absent.raw", "cannot open"});
  ExpectError(mhd("comp.mhd", MhdHeader("CompressedData = True\n", "MET_SHORT", "ok.raw")), {":3", "CompressedData", "'True'"});
  ExpectError(mhd("msb.mhd", MhdHeader("BinaryDataByteOrderMSB = True\n", "MET_SHORT", "ok.raw")),
              {"BinaryDataByteOrderMSB", "'True'", "big-endian"});
  ExpectError(mhd("noeq.mhd", "NDims = 3\nDimSize = 4 3 2\nElementType MET_SHORT\nElementDataFile = ok.raw\n"),
              {":3", "'ElementType MET_SHORT'", "Key = Value"});
  ExpectError(mhd("nodata.mhd", "NDims = 3\nDimSize = 4 3 2\nElementType = MET_SHORT\n"), {"ElementDataFile", "missing"});
  ExpectError(mhd("shear.mhd", MhdHeader("TransformMatrix = 1 0 0 0.5 1 0 0 0 1\n", "MET_SHORT", "ok.raw")),
              {":3", "TransformMatrix", "orthonormal"});
  // A mirrored (left-handed) grid loads with index x reversed: same world
  // positions. Voxel (i, j, k)'s centre is (10 − 0.5i, 20 + 0.5j, 30 + 0.5k).
  const Volume mirror = ReadVolumeFile(mhd("mirror.mhd", MhdHeader("TransformMatrix = -1 0 0 0 1 0 0 0 1\n", "MET_SHORT", "ok.raw")));
  EXPECT_EQ(mirror.LabelAt(Vec3(10, 21, 30) * kMm), Tissue::kCancellous);  // (0, 2, 0): 450 HU
  EXPECT_EQ(mirror.LabelAt(Vec3(8.5, 21, 30) * kMm), Tissue::kCortical);   // (3, 2, 0): 1419 HU
  EXPECT_EQ(mirror.LabelAt(Vec3(8.5, 20, 30) * kMm), Tissue::kSoftTissue); // (3, 0, 0): −200 HU
  EXPECT_GT(mirror.X_WV().q.toRotationMatrix().determinant(), 0.0);
  ExpectError(mhd("list.mhd", MhdHeader("", "MET_SHORT", "slice%03d.raw 1 2 1")), {"ElementDataFile", "slice%03d"});
  ExpectError(mhd("chan.mhd", MhdHeader("ElementNumberOfChannels = 3\n", "MET_SHORT", "ok.raw")),
              {"ElementNumberOfChannels", "'3'"});
  // A native-tagged file with an impossible voxel.
  std::vector<uint16_t> bad(24, 0);
  bad[5] = 0xA001;
  ExpectError(mhd("native.mha", MhdHeader("KwsimVoxelEncoding = Label4Density12\n", "MET_USHORT", "LOCAL") + Bytes(bad)),
              {"voxel (1, 1, 0)", std::to_string(0xA001)});
  ExpectError(Write("x.vtk", "nothing"), {"unknown volume file extension", ".vtk"});
}

TEST_F(VolumeIo, MalformedNrrdFilesAreNamed) {
  const std::string data = Bytes(kHu);
  auto nrrd = [&](const std::string& name, const std::string& fields, bool with_data = true) {
    return Write(name, "NRRD0004\n" + fields + "\n" + (with_data ? data : std::string()));
  };
  const std::string base = "dimension: 3\nsizes: 4 3 2\nencoding: raw\nendian: little\n";
  ExpectError(Write("magic.nrrd", "NRRX0004\n"), {":1", "magic", "NRRX0004"});
  ExpectError(nrrd("notype.nrrd", base), {"type", "missing"});
  ExpectError(nrrd("type.nrrd", "type: double\n" + base), {":2", "type", "'double'", "unsupported"});
  ExpectError(nrrd("dim.nrrd", "type: short\ndimension: 2\nsizes: 4 3\nencoding: raw\nendian: little\n"),
              {":3", "dimension", "'2'"});
  ExpectError(nrrd("sizes.nrrd", "type: short\ndimension: 3\nsizes: 4 3 -2\nencoding: raw\nendian: little\n"),
              {":4", "sizes", "'4 3 -2'"});
  ExpectError(nrrd("gzip.nrrd", "type: short\ndimension: 3\nsizes: 4 3 2\nencoding: gzip\nendian: little\n"),
              {":5", "encoding", "'gzip'"});
  ExpectError(nrrd("big.nrrd", "type: short\ndimension: 3\nsizes: 4 3 2\nencoding: raw\nendian: big\n"),
              {":6", "endian", "'big'"});
  ExpectError(nrrd("noendian.nrrd", "type: short\ndimension: 3\nsizes: 4 3 2\nencoding: raw\n"), {"endian", "missing"});
  ExpectError(nrrd("spacing.nrrd", "type: short\n" + base + "spacings: 1 0 1\n"), {":7", "spacings", "'1 0 1'"});
  ExpectError(nrrd("spnan.nrrd", "type: short\n" + base + "spacings: 1 NaN 1\n"), {"spacings", "NaN"});
  ExpectError(nrrd("dirs.nrrd", "type: short\n" + base + "space directions: (1,0,0) (0,1,0)\n"),
              {":7", "space directions", "3 vectors"});
  ExpectError(nrrd("dirnan.nrrd", "type: short\n" + base + "space directions: (1,0,0) (0,nan,0) (0,0,1)\n"),
              {"space directions", "nan"});
  ExpectError(nrrd("units.nrrd", "type: short\n" + base + "space units: \"cm\" \"cm\" \"cm\"\n"), {"space units", "cm"});
  ExpectError(nrrd("size.nrrd", "type: short\n" + base + "\n", false), {"data", "size mismatch", "expected 48"});
  ExpectError(Write("noblank.nrrd", "NRRD0004\ntype: short\n" + base), {"data file", "blank line"});
  ExpectError(nrrd("nofile.nhdr", "type: short\n" + base + "data file: gone.raw\n", false), {"data file", "gone.raw", "cannot open"});
  ExpectError(nrrd("colon.nrrd", "type: short\n" + base + "sizes 4 3 2\n"), {":7", "'sizes 4 3 2'", "field: value"});
}

}  // namespace
}  // namespace kwsim::volume
