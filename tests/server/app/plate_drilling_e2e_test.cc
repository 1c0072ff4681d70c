// Plate drilling through kwsim-server with scenario and volume files, as a
// user would run it: a cortical test plate (behind a thin starter plate and
// an air gap, so the thrust is steady when the wire reaches it) at the
// default 0.25 mm voxels, drilled straight and at 30° to its normal. The
// time from entering to leaving the test plate (the server's bone_entered /
// bone_exited events) is the path length over Eq 12's feed for the thrust
// the device renders: within 5 % when the push is one the device can
// render; with a push beyond the desktop device's peak, the time is that of
// the peak force, not shorter (paper section 2.5: the thrust is the force
// received from the device). The voxel model removes a voxel once the wire
// covers its centre, so a layer drills h/2 thinner than it is: at 3 mm and
// 0.25 mm voxels the time reads 4 % short of x / f, inside the 5 %.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>

#include "common/volume/volume_io.h"
#include "server/physics/feed_model.h"
#include "tests/server/app/server_fixture.h"

namespace kwsim {
namespace {

using namespace std::chrono_literals;

constexpr double kH = 0.25e-3;         // the default voxel size
constexpr double kStarter_m = 0.5e-3;  // starter plate, then an air gap
constexpr double kGap_m = 0.5e-3;
constexpr double kPlate_m = 3.0e-3;    // the test plate
constexpr double kRho_gcc = 2.4195;    // the paper's cortical density
constexpr double kRpm = 1500.0;

// Layers normal to z, top of the starter at z = 0, drilled toward -z.
volume::Volume MakeLayers() {
  const double width = 16e-3, below = kStarter_m + kGap_m + kPlate_m + 3e-3, above = 3e-3;
  const Eigen::Vector3i dims(static_cast<int>(std::lround(width / kH)), static_cast<int>(std::lround(width / kH)),
                             static_cast<int>(std::lround((above + below) / kH)));
  volume::Volume v(dims, kH, Pose{Vec3(-width / 2, -width / 2, -below), Quat::Identity()});
  const auto bone = volume::MakeVoxel(volume::Tissue::kCortical, kRho_gcc);
  const double plate_top = -(kStarter_m + kGap_m);
  for (int k = 0; k < dims.z(); ++k) {
    const double z = -below + (k + 0.5) * kH;
    const bool starter = z < 0.0 && z > -kStarter_m;
    const bool plate = z < plate_top && z > plate_top - kPlate_m;
    if (!starter && !plate) continue;
    for (int j = 0; j < dims.y(); ++j)
      for (int i = 0; i < dims.x(); ++i) v.Set({i, j, k}, bone);
  }
  return v;
}

struct PlateRun {
  double entered_s = -1, exited_s = -1;
  double peak_force_N = 0;
};

class PlateDrillingE2E : public test::ServerFixture {
 protected:
  // Drills with `push_N` at the handle, the wire at `tilt_deg` from the
  // plate's normal, on the device `profile`.
  PlateRun Drill(double push_N, double tilt_deg, const std::string& profile) {
    const auto volume_path = dir_ / "layers.mha";
    if (!std::filesystem::exists(volume_path)) volume::WriteMetaImage(MakeLayers(), volume_path);
    const double t = tilt_deg * M_PI / 180.0;
    // The hand aims the device's wire tip, which runs ahead of the drilled
    // tip by the fixture spring's compression (push / K_T^max).
    const double path_to_mid_mm = ((kStarter_m + kGap_m + 0.5 * kPlate_m) / std::cos(t) + push_N / 2000.0) * 1e3;
    nlohmann::json j = nlohmann::json::parse(sim::DefaultScenarioJson());
    j["name"] = "plate";
    j["volume"] = {{"file", "layers.mha"}};  // relative to the scenario file
    j["plan"] = {{"bone", "metacarpal_5"},
                 {"entry_mm", {0, 0, 0}},
                 {"direction", {std::sin(t), 0, -std::cos(t)}},
                 {"length_mm", 5}};
    // A frictionless, undamped handle: the hand's push is the force the
    // device renders once the wire is held (the figure Eq 12 is checked for).
    // (And 60 s at the peak from cold: this test is about Eq 12, the
    // continuous limit has its own.)
    j["device"] = {{"profile", profile}, {"friction_N", 0}, {"damping_N_s_per_m", 0}, {"peak_time_s", 60}};
    j["start_tip_mm"] = {0, 0, -3};
    j["duration_s"] = 60;
    j["timeline"] = nlohmann::json::array({
        {{"t_s", 0.0}, {"target", {{"frame", "plan"}, {"position_mm", {0, 0, -3}}}}, {"drill_rpm", kRpm}},
        {{"t_s", 1.0}, {"target", {{"frame", "plan"}, {"position_mm", {0, 0, -0.3}}}}},
        {{"t_s", 2.0}, {"target", {{"frame", "plan"}, {"position_mm", {0, 0, 0.2}}}}},
        // Then a loose hand (40 N/m, aimed at the middle: ±0.06 N over the
        // plate) that pushes with push_N.
        {{"t_s", 2.5}, {"grip", 0.05}, {"push_N", push_N},
         {"target", {{"frame", "plan"}, {"position_mm", {0, 0, path_to_mid_mm}}}}},
    });
    scenario_ = (dir_ / "plate.json").string();
    std::ofstream(scenario_) << j.dump(2);
    const std::string summary = (dir_ / "summary.json").string();
    auto server = Server({"--clock", "virtual", "--summary-json", summary});
    EXPECT_EQ(server->Wait(120s), 0) << server->output();
    std::ifstream in(summary);
    const auto s = nlohmann::json::parse(in);
    PlateRun r;
    r.peak_force_N = s["peak_force_N"].get<double>();
    const double plate_depth_mm = (kStarter_m + kGap_m) / std::cos(t) * 1e3;
    for (const auto& e : s["events"]) {
      const double d = e["depth_mm"].get<double>();
      if (e["event"] == "bone_entered" && r.entered_s < 0 && d > plate_depth_mm - 0.2)
        r.entered_s = e["time_s"].get<double>();
      if (e["event"] == "bone_exited" && r.entered_s >= 0 && r.exited_s < 0) r.exited_s = e["time_s"].get<double>();
    }
    return r;
  }

  // Eq 12 time for the test plate along a wire at tilt_deg, at this thrust.
  static double ExpectedSeconds(double thrust_N, double tilt_deg) {
    const double path_m = kPlate_m / std::cos(tilt_deg * M_PI / 180.0);
    return path_m / physics::FeedRate_mps(thrust_N, kRpm, kRho_gcc);
  }
};

TEST_F(PlateDrillingE2E, TimeIsThePathOverEq12sFeedStraightAndOblique) {
  const double scale = 2.0;  // the default scenario's thrust scale
  struct Case {
    double push_N, tilt_deg;
  };
  for (const Case c : {Case{5.0, 0.0}, Case{8.0, 0.0}, Case{6.0, 30.0}}) {
    const PlateRun r = Drill(c.push_N, c.tilt_deg, "virtuose-6d");
    ASSERT_GT(r.entered_s, 0) << "never reached the test plate";
    ASSERT_GT(r.exited_s, r.entered_s) << "never got through";
    const double measured = r.exited_s - r.entered_s, expected = ExpectedSeconds(scale * c.push_N, c.tilt_deg);
    std::printf("[plate-e2e] push %.1f N at %.0f deg, 0.25 mm voxels, kwsim-server: %.3f s, path / Eq 12 feed %.3f s, "
                "ratio %.4f\n",
                c.push_N, c.tilt_deg, measured, expected, measured / expected);
    EXPECT_NEAR(measured / expected, 1.0, 0.05);
  }
}

TEST_F(PlateDrillingE2E, PushingBeyondTheDevicesPeakDrillsNoFasterThanThePeak) {
  // 15 N at the handle on the desktop device (10 N peak).
  const PlateRun r = Drill(15.0, 0.0, "virtuose-6d-desktop");
  ASSERT_GT(r.exited_s, r.entered_s);
  const double measured = r.exited_s - r.entered_s;
  const double at_peak = ExpectedSeconds(2.0 * 10.0, 0.0), at_push = ExpectedSeconds(2.0 * 15.0, 0.0);
  std::printf("[plate-e2e] push 15 N on the 10 N desktop device: %.3f s; at the peak's thrust %.3f s (ratio %.4f), "
              "at the push's %.3f s; peak |F| rendered %.2f N\n",
              measured, at_peak, measured / at_peak, at_push, r.peak_force_N);
  EXPECT_NEAR(measured / at_peak, 1.0, 0.05);
  EXPECT_GT(measured, 1.2 * at_push);
  EXPECT_LE(r.peak_force_N, 10.0 + 1e-9);
}

}  // namespace
}  // namespace kwsim
