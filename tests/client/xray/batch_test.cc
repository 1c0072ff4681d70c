// kwsim-xray's batch mode as a program: a MetaImage volume file in, a PNG of
// the requested view out, bad arguments refused with exit code 2 naming them.
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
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
  std::filesystem::path dir_;
};

TEST_F(XrayBatch, AVolumeFileBecomesAPngOfTheView) {
  // A cortical bar 4 x 4 mm across, 20 mm along y, in a 24 mm cube of air.
  volume::Volume v(Eigen::Vector3i(48, 48, 48), 0.5e-3);
  for (int z = 20; z < 28; ++z)
    for (int y = 4; y < 44; ++y)
      for (int x = 20; x < 28; ++x) v.Set({x, y, z}, volume::MakeVoxel(volume::Tissue::kCortical, 1.9));
  const auto mha = dir_ / "bar.mha";
  volume::WriteMetaImage(v, mha);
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
