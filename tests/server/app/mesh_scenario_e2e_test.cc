// kwsim-server runs a scenario whose driller and skin come from mesh files
// (issue 13 item 2), on real Cyclone DDS (loopback), virtual clock: the
// summary shows the files' colliders in use and the procedure starting as
// usual (the wire touches the bone, #1); a missing mesh file stops the
// server at start with the scenario key and the file named.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "server/sim/scenario.h"
#include "tests/common/mesh/mesh_files.h"
#include "tests/server/app/server_fixture.h"
#include "tests/support/subprocess.h"

namespace kwsim {
namespace {

using namespace std::chrono_literals;
using mesh::testing::WriteText;

class MeshScenarioE2E : public test::ServerFixture {
 protected:
  // driller.stl: box x, y ∈ [−6, 6], z ∈ [−70, 0] mm (capsule radius 6·√2 mm,
  // length 70 mm); skin.obj: a 20 mm cube 500 mm off the hand, clear of the
  // procedure (so the scripted run goes on as the default one does).
  std::string WriteMeshScenario() {
    const float dlo[3] = {-6, -6, -70}, dhi[3] = {6, 6, 0};
    WriteText((dir_ / "driller.stl").string(), mesh::testing::BinaryStl(mesh::testing::BoxTris(dlo, dhi)));
    const float slo[3] = {-10, -10, 0}, shi[3] = {10, 10, 20};
    WriteText((dir_ / "skin.obj").string(), mesh::testing::BoxObj(slo, shi));
    auto j = nlohmann::json::parse(sim::DefaultScenarioJson());
    j["volume"]["phantom"]["voxel_size_mm"] = 0.5;
    j["meshes"] = {{"driller", {{"file", "driller.stl"}}},
                   {"skin", {{"file", "skin.obj"}, {"units", "mm"}, {"pose", {{"position_mm", {500, 0, 0}}}}}}};
    return WriteText((dir_ / "meshes.json").string(), j.dump(2));
  }
};

TEST_F(MeshScenarioE2E, ServerRunsAScenarioWithMeshFiles) {
  scenario_ = WriteMeshScenario();
  const std::string summary = (dir_ / "summary.json").string();
  auto server = Server({"--clock", "virtual", "--duration", "4", "--summary-json", summary});
  ASSERT_EQ(server->Wait(120s), 0) << server->output();
  std::ifstream in(summary);
  ASSERT_TRUE(in.good());
  const auto j = nlohmann::json::parse(in);
  const auto& m = j["contact_meshes"];
  std::printf("[e2e] contact meshes: %s\n", m.dump().c_str());
  EXPECT_TRUE(m["skin_from_file"].get<bool>());
  EXPECT_EQ(m["skin_triangles"].get<int>(), 12);
  EXPECT_TRUE(m["driller_from_file"].get<bool>());
  EXPECT_NEAR(m["driller_radius_mm"].get<double>(), 6.0 * std::sqrt(2.0), 1e-6);
  EXPECT_NEAR(m["driller_length_mm"].get<double>(), 70.0, 1e-6);
  EXPECT_FALSE(m["bones_from_file"].get<bool>());
  EXPECT_GT(m["pristine_bone_triangles"].get<int>(), 1000);  // from the volume
  EXPECT_NEAR(j["sim_time_s"].get<double>(), 4.0, 0.01);
  ASSERT_GE(j["transitions"].size(), 1u);
  EXPECT_EQ(j["transitions"][0]["number"].get<int>(), 1);
}

TEST_F(MeshScenarioE2E, MissingMeshFileStopsTheServerNamingIt) {
  scenario_ = WriteMeshScenario();
  std::filesystem::remove(dir_ / "skin.obj");
  // stderr into the captured stdout, to read the message.
  test::Subprocess server({"/bin/sh", "-c",
                           test::BinPath("kwsim-server") + " --scenario " + scenario_ + " --clock virtual --no-dds 2>&1"});
  EXPECT_EQ(server.Wait(60s), 2) << server.output();
  EXPECT_NE(server.output().find("/meshes/skin: mesh file '" + (dir_ / "skin.obj").string() + "': no such file"),
            std::string::npos)
      << server.output();
}

}  // namespace
}  // namespace kwsim
