// kwsim-display --meshes (issue 13 item 2), without GL: the "meshes" block
// of a scenario file loads with units, axes and pose applied, and
// BuildDrawList places the skin and bones at the hand's pose now and the
// driller mesh at ToolState.driller_pose in place of the procedural
// driller. Bad documents and files are named.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "client/display/scene.h"
#include "tests/common/mesh/mesh_files.h"

namespace kwsim::display {
namespace {

using mesh::testing::TempDir;
using mesh::testing::WriteText;

bool Near(const Pose& a, const Pose& b) {
  return (a.p_m - b.p_m).norm() < 1e-9 && a.q.angularDistance(b.q) < 1e-9;
}

// bone.stl: the box [0, 10]³ mm; skin.obj: the same box in cm, y up;
// driller.ply: one triangle at z = −50 mm in the driller frame.
std::string WriteFiles(const TempDir& dir) {
  const float lo[3] = {0, 0, 0}, hi[3] = {10, 10, 10};
  WriteText(dir.File("bone.stl"), mesh::testing::AsciiStl(mesh::testing::BoxTris(lo, hi)));
  const float clo[3] = {0, 0, 0}, chi[3] = {1, 1, 1};
  WriteText(dir.File("skin.obj"), mesh::testing::BoxObj(clo, chi));
  WriteText(dir.File("driller.ply"),
            "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
            "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 -50\n10 0 -50\n0 10 -50\n3 0 1 2\n");
  nlohmann::json j = {{"name", "anything the server reads"},
                      {"meshes",
                       {{"bones", {{{"file", "bone.stl"}, {"pose", {{"position_mm", {100, 0, 0}}}}}}},
                        {"skin", {{"file", "skin.obj"}, {"units", "cm"}, {"axes", "y_up"}}},
                        {"driller", {{"file", "driller.ply"}}}}}};
  return WriteText(dir.File("scenario.json"), j.dump());
}

TEST(FileMeshes, LoadWithUnitsAxesAndPose) {
  TempDir dir("display");
  const FileMeshes m = LoadFileMeshes(WriteFiles(dir));
  ASSERT_EQ(m.bones.size(), 1u);
  ASSERT_TRUE(m.skin && m.driller);
  // The bone box moved 100 mm along x of the hand frame: x ∈ [100, 110] mm.
  Vec3 lo, hi;
  mesh::Bounds(m.bones[0], &lo, &hi);
  EXPECT_NEAR((lo - Vec3(0.100, 0, 0)).norm(), 0.0, 1e-9);
  EXPECT_NEAR((hi - Vec3(0.110, 0.010, 0.010)).norm(), 0.0, 1e-9);
  // The skin: [0, 1]³ cm with y up → ours (x, −z, y): y ∈ [−10, 0] mm.
  mesh::Bounds(*m.skin, &lo, &hi);
  EXPECT_NEAR((lo - Vec3(0, -0.010, 0)).norm(), 0.0, 1e-9);
  EXPECT_NEAR((hi - Vec3(0.010, 0, 0.010)).norm(), 0.0, 1e-9);
  EXPECT_EQ(m.skin->triangle_count(), 12u);
  EXPECT_EQ(m.driller->triangle_count(), 1u);
}

TEST(FileMeshes, DrawListPlacesThemAndReplacesTheProceduralDriller) {
  MirrorSnapshot s;
  s.scene = client::SceneInfo{};
  s.X_W_hand = Pose{Vec3(0.01, 0.02, 0.03), Quat(Eigen::AngleAxisd(0.3, Vec3::UnitZ()))};
  kwsim_ToolState tool{};
  tool.driller_pose.position_m = {0.1, 0.2, 0.3};
  tool.driller_pose.orientation = {1, 0, 0, 0};
  s.tool = tool;
  const Pose X_W_driller{Vec3(0.1, 0.2, 0.3), Quat::Identity()};
  FileMeshIds ids;
  ids.driller = 0;
  ids.skin = 1;
  ids.bones = {2, 3};

  const DrawList d = BuildDrawList(s, HideFlags{}, ids);
  ASSERT_EQ(d.meshes.size(), 4u);
  int bones = 0, skin = 0, driller = 0;
  for (const MeshPlacement& m : d.meshes) {
    if (m.id >= 2) {
      ++bones;
      EXPECT_TRUE(Near(m.X_W, s.X_W_hand));
      EXPECT_EQ(m.alpha, 1.0f);
    } else if (m.id == 1) {
      ++skin;
      EXPECT_TRUE(Near(m.X_W, s.X_W_hand));
      EXPECT_EQ(m.alpha, kPalette.skin_alpha);
    } else {
      ++driller;
      EXPECT_TRUE(Near(m.X_W, X_W_driller));
    }
  }
  EXPECT_EQ(bones, 2);
  EXPECT_EQ(skin, 1);
  EXPECT_EQ(driller, 1);
  EXPECT_TRUE(d.boxes.empty());  // no procedural driller (its grip is the only box)

  // Without file meshes the procedural driller is back; hiding skin and tool drops theirs.
  EXPECT_EQ(BuildDrawList(s, HideFlags{}).boxes.size(), 1u);
  HideFlags hide;
  hide.skin = hide.tool = true;
  const DrawList h = BuildDrawList(s, hide, ids);
  EXPECT_EQ(h.meshes.size(), 2u);
  for (const MeshPlacement& m : h.meshes) EXPECT_GE(m.id, 2);
}

TEST(FileMeshes, BadDocumentsAndFilesAreNamed) {
  TempDir dir("display-bad");
  auto expect = [&](const std::string& text, const std::string& fragment) {
    const std::string path = WriteText(dir.File("doc.json"), text);
    try {
      LoadFileMeshes(path);
      ADD_FAILURE() << "loaded " << text;
    } catch (const std::exception& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  expect(R"({"name": "x"})", "/meshes");
  expect(R"({"meshes": {}})", "names no mesh");
  expect(R"({"meshes": {"skin": {"file": "none.stl"}}})", "mesh file '" + dir.File("none.stl") + "': no such file");
  expect(R"({"meshes": {"skin": {"file": "a.stl", "units": "yards"}}})", "/meshes/skin/units");
}

}  // namespace
}  // namespace kwsim::display
