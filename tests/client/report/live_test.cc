// kwsim-report --live against a real kwsim-server (virtual clock, the default
// scenario on 0.5 mm voxels): it publishes an Assessment whose transitions
// are the ones the server published (counted here on our own reader), at most
// 2 Hz per attempt, a complete one once the server finished, and on SIGINT
// writes the report files.
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "common/dds/endpoint.h"
#include "tests/server/app/server_fixture.h"
#include "tests/support/subprocess.h"

namespace kwsim {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;
using test::Subprocess;

class ReportLive : public test::ServerFixture {};

struct Received {
  double at_s;  // source timestamp: when kwsim-report wrote it
  uint64_t session_id;
  uint32_t attempt_id;
  bool complete;
  uint32_t transitions;
  uint32_t counts[13];
  uint32_t entries, wires_placed;
  double duration_s, max_axial_force_N, far_cortex_overshoot_m, bone_removed_m3;
};

TEST_F(ReportLive, AnAssessmentArrivesWithTheServersTransitionsAndTheReportFilesAreWritten) {
  dds::Participant participant(dds::ParticipantOptions{domain_, "", "test_report_live"});
  dds::Reader<kwsim_Assessment> assessments(participant);
  dds::Reader<kwsim_FsmTransition> transitions(participant);

  const std::filesystem::path out = dir_ / "report";
  auto report = std::make_unique<Subprocess>(std::vector<std::string>{
      test::BinPath("kwsim-report"), "--live", "--out", out.string(), "--json", (dir_ / "report.json").string(),
      "--duration", "120", "--width", "900", "--height", "400"});
  ASSERT_TRUE(report->WaitForLine("waiting for kwsim-server", 20s)) << report->output();
  // The servo waits 3 s so that the report has matched the server's writers.
  auto server = Server({"--clock", "virtual", "--start-after", "3", "--linger", "60"});

  std::vector<Received> got;
  uint32_t server_transitions = 0;
  const auto deadline = Clock::now() + 90s;
  bool done = false;
  while (!done && Clock::now() < deadline) {
    transitions.WaitTakeEach([&](const kwsim_FsmTransition&, const dds::SampleInfo&) { ++server_transitions; }, 10ms);
    assessments.TakeEach([&](const kwsim_Assessment& a, const dds::SampleInfo& info) {
      Received r{static_cast<double>(info.source_timestamp_ns) * 1e-9,      a.session_id,     a.attempt_id,   a.complete,     a.transitions, {},
                 a.entries,    a.wires_placed,   a.duration_s,   a.max_axial_force_N, a.far_cortex_overshoot_m,
                 a.bone_removed_m3};
      for (int k = 0; k < 13; ++k) r.counts[k] = a.transition_counts[k];
      got.push_back(r);
    });
    // Complete once the server's ServerStatus says SERVO_FINISHED (lingering).
    done = !got.empty() && got.back().complete && server_transitions > 0 &&
           got.back().transitions == server_transitions;
  }
  ASSERT_FALSE(got.empty()) << report->output();
  for (const auto& r : got)
    std::printf("[report-live]   at %.3f s: attempt %u complete %d transitions %u duration %.3f s\n", r.at_s,
                r.attempt_id, r.complete, r.transitions, r.duration_s);
  const Received& last = got.back();
  std::printf("[report-live] %zu Assessment samples; last: complete %d, %u transitions (server published %u), "
              "duration %.3f s, max axial %.3f N, overshoot %.3f mm, bone removed %.3f mm^3\n",
              got.size(), last.complete, last.transitions, server_transitions, last.duration_s, last.max_axial_force_N,
              last.far_cortex_overshoot_m * 1e3, last.bone_removed_m3 * 1e9);
  ASSERT_TRUE(last.complete) << report->output();
  // The default scenario's procedure: #1 to #11 once each.
  EXPECT_EQ(server_transitions, 11u);
  EXPECT_EQ(last.transitions, server_transitions);
  for (int k = 1; k <= 11; ++k) EXPECT_EQ(last.counts[k], 1u) << "#" << k;
  EXPECT_EQ(last.counts[12], 0u);
  EXPECT_EQ(last.entries, 1u);
  EXPECT_EQ(last.wires_placed, 1u);
  EXPECT_GT(last.duration_s, 50.0);  // of the 100 s run (virtual clock: ToolStates are dropped, not all seen)
  EXPECT_LE(last.duration_s, 100.0);
  EXPECT_GT(last.max_axial_force_N, 0.5);
  EXPECT_LE(last.max_axial_force_N, 10.0);  // the device's peak
  // Through the far cortex (the server's summary says about 4.7 mm), but under
  // the virtual clock the ToolStates of that stretch may all be lost (best
  // effort at ~100x real time): only bounded here; the scripted tests check it.
  EXPECT_GE(last.far_cortex_overshoot_m, 0.0);
  EXPECT_LE(last.far_cortex_overshoot_m, 0.0135);  // never more than the 13.3 mm drilled
  EXPECT_GT(last.bone_removed_m3, 0.0);
  // At most 2 Hz per attempt: samples that are not the first complete one
  // are written at least 0.5 s apart (taken here on arrival: 20 ms allowed
  // for delivery jitter, which under ASan reached 0.2 ms below 0.5 s).
  double slowest_gap_s = 1e9;
  for (size_t k = 1; k < got.size(); ++k) {
    if (got[k].complete && !got[k - 1].complete) continue;
    slowest_gap_s = std::min(slowest_gap_s, got[k].at_s - got[k - 1].at_s);
  }
  if (got.size() > 2) {
    std::printf("[report-live] shortest gap between Assessment samples %.3f s\n", slowest_gap_s);
    EXPECT_GE(slowest_gap_s, 0.48);
  }

  report->Kill(SIGINT);
  EXPECT_EQ(report->Wait(30s), 0) << report->output();
  EXPECT_NE(report->output().find("report.html (1 attempts)"), std::string::npos) << report->output();
  EXPECT_TRUE(std::filesystem::is_regular_file(out / "report.html"));
  char label[64];
  std::snprintf(label, sizeof label, "0x%016llx-%u", static_cast<unsigned long long>(last.session_id), last.attempt_id);
  for (const char* plot : {"force", "timeline", "wrench", "feed", "depth", "load"}) {
    const auto png = out / (std::string(label) + "-" + plot + ".png");
    EXPECT_TRUE(std::filesystem::is_regular_file(png)) << png;
    EXPECT_GT(std::filesystem::file_size(png), 1000u) << png;
  }
  std::ifstream jf(dir_ / "report.json");
  const auto j = nlohmann::json::parse(jf, nullptr, false);
  ASSERT_FALSE(j.is_discarded());
  ASSERT_EQ(j["attempts"].size(), 1u);
  EXPECT_EQ(j["attempts"][0]["metrics"]["transitions"], server_transitions);
  EXPECT_EQ(j["attempts"][0]["transitions"].size(), server_transitions);
  EXPECT_EQ(j["attempts"][0]["metrics"]["complete"], true);

  server->Kill(SIGTERM);
  EXPECT_EQ(server->Wait(30s), 0);
}

TEST_F(ReportLive, BadOptionsAndMissingInputExitWithCodeTwo) {
  Subprocess none({test::BinPath("kwsim-report"), "--out", (dir_ / "x").string()});
  EXPECT_EQ(none.Wait(10s), 2);
  Subprocess bad({test::BinPath("kwsim-report"), "--live", "--out", (dir_ / "x").string(), "--width", "5"});
  EXPECT_EQ(bad.Wait(10s), 2);
  Subprocess missing({test::BinPath("kwsim-report"), (dir_ / "missing.mcap").string(), "--out", (dir_ / "x").string()});
  EXPECT_EQ(missing.Wait(10s), 2);
}

TEST_F(ReportLive, AMalformedDdsConfigExitsWithCodeThree) {
  const auto cfg = dir_ / "bad.xml";
  std::ofstream(cfg) << "<CycloneDDS><Domain><General><Nonsense/></General></Domain>";
  Subprocess p({test::BinPath("kwsim-report"), "--live", "--out", (dir_ / "x").string(), "--duration", "1",
                "--dds-config", cfg.string()});
  EXPECT_EQ(p.Wait(20s), 3);
}

}  // namespace
}  // namespace kwsim
