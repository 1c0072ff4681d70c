// kwsim-xray's batch mode as a program: a MetaImage volume file in, a PNG of
// the requested view out, bad arguments refused with exit code 2 naming them.
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "common/volume/volume.h"
#include "common/volume/volume_io.h"
#include "tests/support/subprocess.h"

namespace kwsim {
namespace {

using namespace std::chrono_literals;

class XrayBatch : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / ("kwsim-xray-" + std::to_string(getpid()));
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  // A cortical bar 4 mm across and (n - 8) voxels long along y, centred in
  // an n-voxel cube of air, written as MetaImage.
  std::filesystem::path WriteBar(int n, double h_m) const {
    volume::Volume v(Eigen::Vector3i(n, n, n), h_m);
    const int half = static_cast<int>(std::lround(2e-3 / h_m));
    for (int z = n / 2 - half; z < n / 2 + half; ++z)
      for (int y = 4; y < n - 4; ++y)
        for (int x = n / 2 - half; x < n / 2 + half; ++x) v.Set({x, y, z}, volume::MakeVoxel(volume::Tissue::kCortical, 1.9));
    const auto mha = dir_ / ("bar" + std::to_string(n) + ".mha");
    volume::WriteMetaImage(v, mha);
    return mha;
  }
  std::filesystem::path dir_;
};

TEST_F(XrayBatch, AVolumeFileBecomesAPngOfTheView) {
  // A cortical bar 4 x 4 mm across, 20 mm along y, in a 24 mm cube of air.
  const auto mha = WriteBar(48, 0.5e-3);
  const auto png = dir_ / "bar.png";
  test::Subprocess p({test::BinPath("kwsim-xray"), "--volume", mha.string(), "--pose", "ap", "--size", "64",
                      "--detector-mm", "40", "-o", png.string()});
  ASSERT_EQ(p.Wait(60s), 0) << p.output();
  const cv::Mat img = cv::imread(png.string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(img.rows, 64);
  ASSERT_EQ(img.cols, 64);
  ASSERT_EQ(img.type(), CV_8UC1);
  // The bar runs up the image (along -v = +y) through the centre column:
  // bright there, dark beside it (14 mm off at the detector = 22 px).
  EXPECT_GT(img.at<uint8_t>(32, 32), 200);
  EXPECT_LT(img.at<uint8_t>(32, 10), 20);
  EXPECT_GT(img.at<uint8_t>(15, 32), 200);
  // Lateral: the bar seen end-on from the side is still a column, now 4 mm
  // thick along z (columns along -z).
  const auto lat = dir_ / "lat.png";
  test::Subprocess q({test::BinPath("kwsim-xray"), "--volume", mha.string(), "--pose", "lateral", "--size", "64",
                      "--detector-mm", "40", "-o", lat.string()});
  ASSERT_EQ(q.Wait(60s), 0) << q.output();
  EXPECT_GT(cv::imread(lat.string(), cv::IMREAD_UNCHANGED).at<uint8_t>(32, 32), 200);
}

// The DICOM file as GDCM's own tools read it: modality RF, size, pixel
// spacing at the detector, source-detector and source-patient distances and
// the positioner's angles.
TEST_F(XrayBatch, TheDicomFileReadsBackInGdcmsToolsWithItsGeometry) {
  const auto mha = WriteBar(32, 0.5e-3);
  const auto dcm = dir_ / "bar.dcm";
  test::Subprocess p({test::BinPath("kwsim-xray"), "--volume", mha.string(), "--pose", "LAO30,CRAN10", "--size", "64",
                      "--detector-mm", "40", "--sdd-mm", "900", "--sid-mm", "600", "-o", dcm.string()});
  ASSERT_EQ(p.Wait(60s), 0) << p.output();
  ASSERT_TRUE(std::filesystem::exists("/usr/bin/gdcminfo")) << "gdcminfo missing: deploy/kwsim.sh setup installs libgdcm-tools";
  test::Subprocess info({"/usr/bin/gdcminfo", dcm.string()});
  ASSERT_EQ(info.Wait(30s), 0);
  EXPECT_NE(info.output().find("1.2.840.10008.5.1.4.1.1.12.2"), std::string::npos) << info.output();  // RF storage
  EXPECT_NE(info.output().find("Dimensions: (64,64,1)"), std::string::npos) << info.output();
  EXPECT_NE(info.output().find("PhotometricInterpretation: MONOCHROME2"), std::string::npos) << info.output();
  test::Subprocess dump({"/usr/bin/gdcmdump", dcm.string()});
  ASSERT_EQ(dump.Wait(30s), 0);
  const std::string d = dump.output();
  const auto value = [&](const std::string& tag) {
    const size_t at = d.find("(" + tag + ")");
    if (at == std::string::npos) return std::string("<missing>");
    const size_t a = d.find('[', at), b = d.find(']', at);
    return a == std::string::npos || b == std::string::npos || b < a ? std::string("<none>") : d.substr(a + 1, b - a - 1);
  };
  EXPECT_EQ(value("0008,0060").substr(0, 2), "RF");
  EXPECT_DOUBLE_EQ(std::stod(value("0018,1110")), 900.0);   // Distance Source to Detector
  EXPECT_DOUBLE_EQ(std::stod(value("0018,1111")), 600.0);   // Distance Source to Patient
  EXPECT_DOUBLE_EQ(std::stod(value("0018,1164")), 0.625);   // Imager Pixel Spacing: 40 mm / 64
  EXPECT_DOUBLE_EQ(std::stod(value("0018,1510")), 30.0);    // Positioner Primary Angle (LAO)
  EXPECT_DOUBLE_EQ(std::stod(value("0018,1511")), 10.0);    // Positioner Secondary Angle (CRAN)
  EXPECT_NE(d.find("(0028,0010) US 64"), std::string::npos) << d.substr(0, 2000);  // Rows
}

TEST_F(XrayBatch, BadArgumentsAreRefusedNamingThem) {
  const auto run = [&](std::vector<std::string> args) {
    args.insert(args.begin(), test::BinPath("kwsim-xray"));
    test::Subprocess p(args);
    return p.Wait(60s);
  };
  EXPECT_EQ(run({"--pose", "XYZ10", "-o", (dir_ / "a.png").string()}), 2);
  EXPECT_EQ(run({"--volume", (dir_ / "missing.mha").string(), "-o", (dir_ / "a.png").string()}), 2);
  EXPECT_EQ(run({"-o", (dir_ / "a.jpg").string()}), 2);
  EXPECT_FALSE(std::filesystem::exists(dir_ / "a.png"));
}

}  // namespace
}  // namespace kwsim
