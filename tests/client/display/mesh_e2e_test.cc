// kwsim-display --meshes against the real kwsim-server, under Xvfb: a bone
// mesh from an STL file is drawn where its box projects through the camera
// definition (the hand frame placed by the Scene), the background just
// beside it; without --meshes the same pixel is background.
#include <chrono>

#include "tests/client/display/display_e2e.h"
#include "tests/common/mesh/mesh_files.h"

namespace kwsim {
namespace {

using test::At;
using test::Rgb8;

constexpr int kW = 320, kH = 240;

// Lit ivory (kPalette.bone = 1, 1, 0.94), as tests/client/display/mono_test.cc reads it.
bool BoneColoured(const Rgb8& c) {
  return std::abs(c.r - c.g) <= 3 && c.b <= c.r + 3 && c.b >= 0.85 * c.r - 3 && c.r >= 60;
}

class DisplayMeshes : public test::DisplayE2E {};

TEST_F(DisplayMeshes, BoneMeshFromAnStlFileIsDrawnWhereItIs) {
  // A 40 mm cube, x, y ∈ [−20, 20], z ∈ [280, 320] mm of the hand frame:
  // 300 mm above the back of the hand, clear of everything else.
  const float lo[3] = {-20, -20, 280}, hi[3] = {20, 20, 320};
  mesh::testing::WriteText((dir_ / "cube.stl").string(), mesh::testing::BinaryStl(mesh::testing::BoxTris(lo, hi)));
  const nlohmann::json doc = {{"meshes", {{"bones", {{{"file", "cube.stl"}}}}}}};
  const std::string meshes = mesh::testing::WriteText((dir_ / "meshes.json").string(), doc.dump());
  StartServer(1.0);
  ASSERT_FALSE(HasFatalFailure());
  const client::SceneInfo scene = WaitForScene();
  const Pose& X_WH = scene.X_W_hand;
  // Looking along +y of H at the cube's −y face from 580 mm.
  test::TestCamera cam;
  cam.target = X_WH.Apply(Vec3(0, 0, 0.300));
  cam.eye = X_WH.Apply(Vec3(0, -0.600, 0.300));
  cam.up = X_WH.q * Vec3::UnitZ();
  auto with = [&](std::vector<std::string> more) {
    auto a = cam.Args();
    a.insert(a.end(), {"--width", std::to_string(kW), "--height", std::to_string(kH), "--hide",
                       "skin,risk,tool,wires,plan,overlay"});
    a.insert(a.end(), more.begin(), more.end());
    return a;
  };
  const auto images = Take({{"meshes.png", with({"--meshes", meshes})}, {"plain.png", with({})}});
  ASSERT_FALSE(HasFailure());
  const cv::Mat &with_mesh = images[0], &plain = images[1];
  // The face's centre, a point 5 mm inside its edge, and 10 mm beside it.
  const Eigen::Vector2d centre = cam.Pixel(X_WH.Apply(Vec3(0, -0.020, 0.300)), kW, kH);
  const Eigen::Vector2d inside = cam.Pixel(X_WH.Apply(Vec3(0.015, -0.020, 0.315)), kW, kH);
  const Eigen::Vector2d beside = cam.Pixel(X_WH.Apply(Vec3(0.030, -0.020, 0.300)), kW, kH);
  std::printf("[display-meshes] cube face centre at (%.1f, %.1f) px, 10 mm beside at (%.1f, %.1f) px\n", centre.x(),
              centre.y(), beside.x(), beside.y());
  for (const auto& p : {centre, inside}) {
    const Rgb8 c = At(with_mesh, int(p.x()), int(p.y()));
    std::printf("[display-meshes] pixel (%.0f, %.0f): %d %d %d\n", p.x(), p.y(), c.r, c.g, c.b);
    EXPECT_TRUE(BoneColoured(c)) << "(" << p.transpose() << "): " << c.r << "," << c.g << "," << c.b;
    // Facing the headlight (its normal along the view): lit well above the
    // 38 of the ambient term (a face normal off by 90°, as zero STL normals
    // once gave, read about 80).
    EXPECT_GE(c.r, 150);
    EXPECT_TRUE(test::IsBackground(At(plain, int(p.x()), int(p.y()))));
  }
  EXPECT_TRUE(test::IsBackground(At(with_mesh, int(beside.x()), int(beside.y()))));
}

TEST(DisplayMeshesCli, ABadMeshFileExits2NamingIt) {
  test::IsolatedDomain();
  const std::string dir = std::filesystem::temp_directory_path() / ("kwsim-display-meshes-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  mesh::testing::WriteText(dir + "/empty.stl", "");
  mesh::testing::WriteText(dir + "/m.json", R"({"meshes": {"skin": {"file": "empty.stl"}}})");
  test::Subprocess p({"/bin/sh", "-c", test::BinPath("kwsim-display") + " --meshes " + dir + "/m.json 2>&1"});
  EXPECT_EQ(p.Wait(std::chrono::seconds(10)), 2);
  EXPECT_NE(p.output().find("mesh file '" + dir + "/empty.stl': empty file"), std::string::npos) << p.output();
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace kwsim
