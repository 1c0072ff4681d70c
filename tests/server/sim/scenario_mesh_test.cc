// Scenario "meshes" (issue 13 item 2): files for the driller, the skin and
// the bones parse with their units, axes and pose; MakeSimModel reads them
// and the server's contact world uses them — the driller stops on a skin
// box from an OBJ file where the box is in the world (hand-computed), and
// the driller capsule is sized to the driller's STL. Bad files are named
// with the scenario key.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "server/sim/scenario.h"
#include "server/sim/sim.h"
#include "tests/common/mesh/mesh_files.h"

namespace kwsim::sim {
namespace {

using mesh::testing::TempDir;
using mesh::testing::WriteText;

// The files, in three units and two axis conventions:
//  driller.stl (mm, z up): the box x, y ∈ [−6, 6], z ∈ [−70, 0] mm in the
//    chuck frame → capsule radius 6·√2 = 8.4853 mm, length 70 mm.
//  skin.obj (cm, y up): the box x ∈ [−1, 1], y ∈ [0, 2], z ∈ [−1, 1] cm →
//    ours (x, −z, y): x, y ∈ [−10, 10], z ∈ [0, 20] mm; posed at
//    (500, 0, 0) mm in the hand frame H.
//  bone.ply (m, identity as a matrix): a tetrahedron (0.3, 0, 0) (0.31, 0, 0)
//    (0.3, 0.01, 0) (0.3, 0, 0.01) m in H.
// The hand at (10, 20, 30) mm turned 90° about z: p_W = (10, 20, 30) mm +
// (−y, x, z)_H. The skin box's centre (500, 0, 10) mm of H is at world
// (10, 520, 40) mm, its top face at z = 50 mm; the tetrahedron spans world
// x ∈ [0, 10], y ∈ [320, 330], z ∈ [30, 40] mm.
struct Files {
  TempDir dir{"scenario"};
  std::string scenario;
  explicit Files(bool with_bones = true) {
    const float dlo[3] = {-6, -6, -70}, dhi[3] = {6, 6, 0};
    WriteText(dir.File("driller.stl"), mesh::testing::BinaryStl(mesh::testing::BoxTris(dlo, dhi)));
    const float slo[3] = {-1, 0, -1}, shi[3] = {1, 2, 1};
    WriteText(dir.File("skin.obj"), mesh::testing::BoxObj(slo, shi));
    WriteText(dir.File("bone.ply"),
              "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
              "element face 4\nproperty list uchar int vertex_indices\nend_header\n"
              "0.3 0 0\n0.31 0 0\n0.3 0.01 0\n0.3 0 0.01\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n");
    auto j = nlohmann::json::parse(DefaultScenarioJson());
    j["volume"]["phantom"]["voxel_size_mm"] = 0.5;
    j["hand_pose"] = {{"position_mm", {10, 20, 30}}, {"rpy_deg", {0, 0, 90}}};
    // A volume cropped to one bone: its frame V is offset from H, so the
    // meshes must be carried from H into V.
    j["volume"]["phantom"]["region_bone"] = "metacarpal_5";
    j["meshes"] = {{"driller", {{"file", "driller.stl"}, {"units", "mm"}, {"axes", "z_up"}}},
                   {"skin", {{"file", "skin.obj"}, {"units", "cm"}, {"axes", "y_up"},
                             {"pose", {{"position_mm", {500, 0, 0}}}}}}};
    if (with_bones)
      j["meshes"]["bones"] = {{{"file", "bone.ply"}, {"units", "m"}, {"axes", {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}}}};
    scenario = WriteText(dir.File("meshes.json"), j.dump(2));
  }
};

TEST(ScenarioMeshes, ParseWithUnitsAxesAndPose) {
  Files f;
  const Scenario s = LoadScenarioFile(f.scenario);
  ASSERT_TRUE(s.meshes.driller && s.meshes.skin);
  ASSERT_EQ(s.meshes.bones.size(), 1u);
  EXPECT_EQ(s.meshes.skin->file, f.dir.File("skin.obj"));  // relative to the scenario file
  EXPECT_DOUBLE_EQ(s.meshes.skin->metres_per_unit, 0.01);
  EXPECT_DOUBLE_EQ(s.meshes.bones[0].metres_per_unit, 1.0);
  EXPECT_DOUBLE_EQ(s.meshes.driller->metres_per_unit, 1e-3);
  EXPECT_NEAR((s.meshes.skin->R_axes * Vec3(0, 1, 0) - Vec3(0, 0, 1)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((s.meshes.skin->X_parent_mesh.p_m - Vec3(0.5, 0, 0)).norm(), 0.0, 1e-12);
  EXPECT_TRUE(s.meshes.bones[0].R_axes.isIdentity());
}

void ExpectParseError(nlohmann::json meshes, const std::string& fragment) {
  auto j = nlohmann::json::parse(DefaultScenarioJson());
  j["meshes"] = std::move(meshes);
  try {
    ParseScenario(j.dump(), "bad.json");
    ADD_FAILURE() << "parsed; expected " << fragment;
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

TEST(ScenarioMeshes, BadKeysAreNamed) {
  ExpectParseError({{"skin", {{"file", "a.stl"}, {"unit", "mm"}}}}, "/meshes/skin/unit");
  ExpectParseError({{"skin", {{"file", "a.stl"}, {"units", "feet"}}}}, "/meshes/skin/units");
  ExpectParseError({{"driller", {{"file", "a.stl"}, {"axes", "x,y,-z"}}}}, "/meshes/driller/axes");
  ExpectParseError({{"bones", {{{"file", "a.stl"}, {"axes", {{1, 0, 0}, {0, 1, 0}}}}}}}, "/meshes/bones/0/axes");
  ExpectParseError({{"bones", {{{"file", ""}}}}}, "/meshes/bones/0/file");
  ExpectParseError({{"hand", {{"file", "a.stl"}}}}, "/meshes/hand");
}

TEST(ScenarioMeshes, MissingFileIsNamedWithItsKeyWhenTheModelIsBuilt) {
  Files f;
  std::filesystem::remove(f.dir.File("skin.obj"));
  try {
    MakeSimModel(LoadScenarioFile(f.scenario));
    ADD_FAILURE() << "built a model without skin.obj";
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("/meshes/skin: mesh file '" + f.dir.File("skin.obj") + "': no such file"), std::string::npos)
        << msg;
  }
}

TEST(ScenarioMeshes, ModelUsesTheFilesAndTheDrillerStopsOnTheSkinBox) {
  Files f;
  const auto model = MakeSimModel(LoadScenarioFile(f.scenario));
  // The driller capsule encloses driller.stl.
  EXPECT_NEAR(model->contact.driller_radius_m, 6e-3 * std::sqrt(2.0), 1e-9);
  EXPECT_NEAR(model->contact.driller_length_m, 70e-3, 1e-9);
  // The bone collider's base is bone.ply (4 triangles) at its world place.
  ASSERT_EQ(model->bone_meshes.size(), 1u);
  ASSERT_EQ(model->bone_meshes[0].indices.size(), 12u);
  const Pose X_WV = model->pristine.X_WV();
  Vec3 lo = Vec3::Constant(1e9), hi = -lo;
  for (const Vec3& v : model->bone_meshes[0].vertices_m) {
    lo = lo.cwiseMin(X_WV.Apply(v));
    hi = hi.cwiseMax(X_WV.Apply(v));
  }
  EXPECT_NEAR((lo - Vec3(0.0, 0.32, 0.03)).norm(), 0.0, 1e-7) << lo.transpose();
  EXPECT_NEAR((hi - Vec3(0.01, 0.33, 0.04)).norm(), 0.0, 1e-7) << hi.transpose();
  // The skin: 12 triangles of skin.obj.
  EXPECT_EQ(model->skin_mesh.indices.size(), 36u);

  ASSERT_GT(model->X_HV.p_m.norm(), 1e-3);  // V is not H
  SimState state(*model);
  ASSERT_TRUE(state.contact);
  EXPECT_EQ(state.contact->mesh_info(state.contact_skin_mesh).input_triangles, 12u);
  EXPECT_TRUE(state.contact->mesh_info(state.contact_skin_mesh).closed);
  // Wire straight down through the skin box's top at world (10, 520) mm: the
  // wire passes (the skin stops only the driller), the driller's nose (at
  // the chuck) stops on the top face z = 50 mm.
  contact::ContactWorld& w = *state.contact;
  const Quat down(Eigen::AngleAxisd(M_PI, Vec3::UnitX()));
  auto at = [&](double z_m) { return Pose{Vec3(0.010, 0.520, z_m), down}; };
  auto drive = [&](double z0, double z1) {
    contact::ContactOutput o;
    for (int k = 1; k <= 50; ++k) o = w.Step(at(z0 + (z1 - z0) * k / 50.0), Twist{}, 1e-3);
    for (int k = 0; k < 100; ++k) o = w.Step(at(z1), Twist{}, 1e-3);
    return o;
  };
  w.Reset(at(0.060));
  const auto short_of = drive(0.060, 0.0501);
  EXPECT_FALSE(short_of.in_contact);
  EXPECT_EQ(short_of.coupling_wrench.force_N, Vec3::Zero());
  const auto pressed = drive(0.0501, 0.049);
  ASSERT_TRUE(pressed.in_contact);
  EXPECT_NEAR((pressed.p_W_contact_m - Vec3(0.010, 0.520, 0.050)).norm(), 0.0, 0.05e-3)
      << pressed.p_W_contact_m.transpose() * 1e3 << " mm";
  EXPECT_GT(pressed.n_W_contact.z(), 0.999);
  // Pressed 1 mm: K δ = 2000 N/m × 1 mm = 2 N up (friction aside: straight down, none).
  EXPECT_NEAR(pressed.coupling_wrench.force_N.z(), 2.0, 0.02);
}

TEST(ScenarioMeshes, DrillerReachingPastTheChuckIsRefused) {
  Files f(false);
  const float lo[3] = {-6, -6, -70}, hi[3] = {6, 6, 5};  // 5 mm past the chuck
  WriteText(f.dir.File("driller.stl"), mesh::testing::AsciiStl(mesh::testing::BoxTris(lo, hi)));
  try {
    MakeSimModel(LoadScenarioFile(f.scenario));
    ADD_FAILURE() << "accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("/meshes/driller: mesh file"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("reaches 5.0"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace kwsim::sim
