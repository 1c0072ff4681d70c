// The set-up both server end-to-end suites share: an isolated DDS domain, a
// scratch folder, and the default scenario on 0.5 mm voxels (the same physics,
// faster to build) written there as a file for kwsim-server. Test-only.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <memory>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "server/sim/scenario.h"
#include "tests/support/subprocess.h"

namespace kwsim::test {

class ServerFixture : public ::testing::Test {
 protected:
  void SetUp() override {
    domain_ = IsolatedDomain();
    dir_ = std::filesystem::temp_directory_path() / ("kwsim-server-test-" + std::to_string(getpid()));
    std::filesystem::create_directories(dir_);
    auto j = nlohmann::json::parse(sim::DefaultScenarioJson());
    j["volume"]["phantom"]["voxel_size_mm"] = 0.5;
    scenario_ = (dir_ / "coarse.json").string();
    std::ofstream(scenario_) << j.dump(2);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  // kwsim-server on the fixture's scenario with `args`, once it says ready.
  std::unique_ptr<Subprocess> Server(std::vector<std::string> args) {
    args.insert(args.begin(), {BinPath("kwsim-server"), "--scenario", scenario_});
    auto p = std::make_unique<Subprocess>(args);
    EXPECT_TRUE(p->WaitForLine("kwsim-server: ready", std::chrono::seconds(60))) << p->output();
    return p;
  }

  unsigned domain_ = 0;
  std::filesystem::path dir_;
  std::string scenario_;
};

}  // namespace kwsim::test
