// kwsim-server on a scenario that names a CT (issue 13 item 1): a DICOM
// series made by plastimatch (a 20 × 8 × 6 mm block of 1200 HU in air,
// 0.5 mm voxels) with one bone named by a region. The server runs the
// default scripted procedure on it over real Cyclone DDS (loopback); the
// latched Scene carries the CT's grid and the named bone (in the hand
// frame = the CT's LPS frame), and the wire enters the block.
#include <gtest/gtest.h>

#include <chrono>
#include <csignal>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>

#include "common/dds/endpoint.h"
#include "server/sim/scenario.h"
#include "tests/server/app/server_fixture.h"
#include "tests/support/subprocess.h"

namespace kwsim {
namespace {

using namespace std::chrono_literals;

class CtScenarioE2E : public test::ServerFixture {};

TEST_F(CtScenarioE2E, SceneCarriesTheCtAndItsNamedBoneAndTheWireEntersIt) {
  if (!std::filesystem::exists("/usr/bin/plastimatch")) GTEST_SKIP() << "plastimatch not installed (Debian package plastimatch)";
  const auto dcm = dir_ / "ct_dcm";
  std::filesystem::remove_all(dcm);
  const std::string synth =
      "/usr/bin/plastimatch synth --pattern rect --rect-size \"-10 10 -4 4 -3 3\" --origin \"-15.75 -9.75 -7.75\" "
      "--spacing \"0.5 0.5 0.5\" --dim \"64 40 32\" --background -1000 --foreground 1200 --output-type short "
      "--output-dicom " + dcm.string() + " >/dev/null 2>&1";
  ASSERT_EQ(std::system(synth.c_str()), 0);
  auto j = nlohmann::json::parse(sim::DefaultScenarioJson());
  j.erase("volume");
  j["name"] = "ct-block";
  j["ct"] = {{"file", "ct_dcm"},
             {"bones", {{{"name", "block"}, {"region_mm", {{"min", {-20, -10, -10}}, {"max", {20, 10, 10}}}}}}}};
  // Entry on the block's superior face (z = +3 mm), straight down.
  j["plan"] = {{"bone", "block"}, {"entry_mm", {0, 0, 3}}, {"direction", {0, 0, -1}}, {"length_mm", 4}};
  scenario_ = (dir_ / "ct.json").string();
  std::ofstream(scenario_) << j.dump(2);
  const std::string summary = (dir_ / "summary.json").string();
  auto server = Server({"--clock", "virtual", "--summary-json", summary, "--linger", "20"});
  // "run done; serving DDS for 20 s more": the procedure is over.
  ASSERT_TRUE(server->WaitForLine("serving DDS", 60s)) << server->output();

  dds::Participant p({domain_, "", "ct-scene-reader"});
  dds::Reader<kwsim_Scene> scene_r(p);
  std::optional<nlohmann::json> got;
  const auto end = std::chrono::steady_clock::now() + 20s;
  while (!got && std::chrono::steady_clock::now() < end) {
    scene_r.TakeEach([&](const kwsim_Scene& s, const dds::SampleInfo&) {
      nlohmann::json g;
      g["name"] = std::string(s.scenario_name);
      g["dims"] = {s.volume.dims[0], s.volume.dims[1], s.volume.dims[2]};
      g["voxel_size_m"] = s.volume.voxel_size_m;
      g["plan_bone"] = std::string(s.plan.bone);
      for (uint32_t i = 0; i < s.bones._length; ++i) {
        const auto& b = s.bones._buffer[i];
        g["bones"].push_back({{"name", std::string(b.name)},
                              {"base", {b.base_m.x, b.base_m.y, b.base_m.z}},
                              {"head", {b.head_m.x, b.head_m.y, b.head_m.z}},
                              {"r", b.shaft_radius_m},
                              {"cortex", b.cortex_thickness_m}});
      }
      got = g;
    });
    std::this_thread::sleep_for(20ms);
  }
  server->Kill(SIGTERM);
  server->Wait(30s);
  ASSERT_TRUE(got.has_value()) << "no Scene\n" << server->output();
  const auto& g = *got;
  EXPECT_EQ(g["name"], "ct-block");
  EXPECT_EQ(g["dims"], nlohmann::json({64, 40, 32}));
  EXPECT_NEAR(g["voxel_size_m"].get<double>(), 0.5e-3, 1e-12);
  EXPECT_EQ(g["plan_bone"], "block");
  ASSERT_EQ(g["bones"].size(), 1u) << g.dump();
  const auto& b = g["bones"][0];
  EXPECT_EQ(b["name"], "block");
  // By hand: block voxel centres x ∈ [−9.75, 9.75], y ∈ [−3.75, 3.75], z ∈
  // [−2.75, 2.75] mm; the axis is x; RMS distance² from it = mean y² + mean z²
  // = 5.3125 + 2.9792 mm² → r = √(2 · 8.2917) = 4.072 mm; all cortical → cortex = r.
  const double base_x = b["base"][0].get<double>(), head_x = b["head"][0].get<double>();
  EXPECT_NEAR(base_x, -9.75e-3, 0.05e-3) << b.dump();
  EXPECT_NEAR(head_x, 9.75e-3, 0.05e-3) << b.dump();
  for (int k = 1; k < 3; ++k) {
    EXPECT_NEAR(b["base"][k].get<double>(), 0.0, 0.05e-3) << b.dump();
    EXPECT_NEAR(b["head"][k].get<double>(), 0.0, 0.05e-3) << b.dump();
  }
  EXPECT_NEAR(b["r"].get<double>(), 4.072e-3, 0.01e-3);
  EXPECT_NEAR(b["cortex"].get<double>(), b["r"].get<double>(), 1e-9);
  std::printf("[ct-e2e] bone block: base x %.3f mm, head x %.3f mm, r %.3f mm\n", base_x * 1e3, head_x * 1e3,
              b["r"].get<double>() * 1e3);

  // The scripted procedure drilled into the CT's block.
  std::ifstream in(summary);
  ASSERT_TRUE(in.good()) << server->output();
  const auto s = nlohmann::json::parse(in);
  bool entered = false;
  for (const auto& e : s["events"]) entered = entered || e["event"] == "bone_entered";
  EXPECT_TRUE(entered) << s.dump(1).substr(0, 3000);
}

}  // namespace
}  // namespace kwsim
