// kwsim-calibrate end to end: the real binary run as a subprocess on CSV
// files written here — the Eq 12 density fit on synthetic rows of a known
// density, the paper's Table 3, --write into a new and an existing scenario
// (re-read with the scenario parser), and every malformed-input error.
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "server/physics/feed_model.h"
#include "server/sim/scenario.h"
#include "tests/support/subprocess.h"

namespace kwsim {
namespace {

namespace fs = std::filesystem;
using nlohmann::ordered_json;

struct RunResult {
  int rc = 0;
  std::string output;  // stdout and stderr together
};

// Runs the real kwsim-calibrate with its stderr folded into the captured stdout.
RunResult RunCalibrate(const std::vector<std::string>& args) {
  std::vector<std::string> argv = {"/bin/sh", "-c", "exec \"$0\" \"$@\" 2>&1", test::BinPath("kwsim-calibrate")};
  argv.insert(argv.end(), args.begin(), args.end());
  test::Subprocess p(argv);
  RunResult r;
  r.rc = p.Wait(std::chrono::seconds(20));
  r.output = p.output();
  return r;
}

// The --json line of a run (the last line that starts with '{').
ordered_json JsonOf(const RunResult& r) {
  std::istringstream in(r.output);
  std::string line, last;
  while (std::getline(in, line))
    if (!line.empty() && line.front() == '{') last = line;
  return ordered_json::parse(last);
}

std::string ReadAll(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

class CalibrateTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("kwsim-calibrate-" + std::to_string(getpid()) + "-" + info->test_suite_name() + "-" + info->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string Write(const std::string& name, const std::string& text) {
    const fs::path p = dir_ / name;
    std::ofstream(p, std::ios::binary) << text;
    return p.string();
  }

  fs::path dir_;
};
class CalibrateFit : public CalibrateTest {};
class CalibrateCsv : public CalibrateTest {};
class CalibrateWrite : public CalibrateTest {};
class CalibrateCli : public CalibrateTest {};

constexpr const char* kHeader = "rpm,thrust_N,cortical_thickness_mm,time_s\n";

std::string PaperTable() { return (std::filesystem::path(KWSIM_SOURCE_DIR) / "deploy/calibration/paper-table3.csv").string(); }

// ---------------------------------------------------------------- the fit

// Eq 12 resolved to f, by hand, for ρ = 2 g/cc, F = 20 N, N = 1500 rpm:
//   f = (F · N^0.3327 / (C_T · ρ^1.1841))^(1/0.5189)
//   1500^0.3327 = e^(0.3327 · 7.313220) = e^2.433108 = 11.39425
//   2^1.1841    = e^(1.1841 · 0.693147) = e^0.820756 = 2.272216
//   f = (20 · 11.39425 / (134.6097 · 2.272216))^(1/0.5189) = 0.745057^1.927154
//     = e^(−0.294294 · 1.927154) = e^(−0.567150) = 0.567139 mm/s,
// so 3 mm of cortex take 3 / 0.567139 = 5.289706 s.
constexpr double kHandFeed_mmps = 0.5671392;
constexpr double kHandTime_s = 5.289706;

TEST_F(CalibrateFit, HandComputedRowGivesItsDensity) {
  EXPECT_NEAR(physics::FeedRate_mps(20, 1500, 2.0) * 1e3, kHandFeed_mmps, 1e-6);
  const std::string csv = Write("one.csv", std::string(kHeader) + "1500,20,3,5.289706\n");
  const RunResult r = RunCalibrate({csv, "--json"});
  ASSERT_EQ(r.rc, 0) << r.output;
  const ordered_json j = JsonOf(r);
  // One row: ρ̂ is that row's ρ; t was rounded to 1e-6 s (2e-7 relative), which moves ρ by
  // (C_f/C_ρ)·2e-7 ≈ 1e-7.
  EXPECT_NEAR(j["density_gcc"].get<double>(), 2.0, 1e-6);
  EXPECT_NEAR(j["rms_log_feed"].get<double>(), 0.0, 1e-12);
  ASSERT_EQ(j["rows"].size(), 1u);
  EXPECT_EQ(j["rows"][0]["line"].get<int>(), 2);
  EXPECT_NEAR(j["rows"][0]["feed_measured_mmps"].get<double>(), 3.0 / kHandTime_s, 1e-9);
  EXPECT_NEAR(j["rows"][0]["feed_predicted_mmps"].get<double>(), kHandFeed_mmps, 1e-6);
  EXPECT_TRUE(j["written"].is_null());
}

TEST_F(CalibrateFit, RecoversKnownDensityFromSyntheticRows) {
  // Rows drilled by Eq 12 itself at ρ = 1.85 g/cc over speeds, thrusts and
  // thicknesses: the fit must give 1.85 back with zero residuals, whatever
  // the mix. Times carry 17 digits, so nothing is lost in the file.
  const double rho = 1.85;
  std::string text = std::string("# synthetic, rho = 1.85 g/cc\n") + kHeader;
  int rows = 0;
  for (double rpm : {900.0, 1200.0, 1500.0, 1800.0}) {
    for (double thrust : {8.0, 15.0, 30.0}) {
      const double x_mm = 1.5 + 0.25 * rows;
      const double t_s = x_mm * 1e-3 / physics::FeedRate_mps(thrust, rpm, rho);
      char line[128];
      std::snprintf(line, sizeof line, "%.0f,%.17g,%.17g,%.17g\n", rpm, thrust, x_mm, t_s);
      text += line;
      ++rows;
    }
  }
  const std::string csv = Write("synthetic.csv", text);
  const RunResult r = RunCalibrate({csv, "--json"});
  ASSERT_EQ(r.rc, 0) << r.output;
  const ordered_json j = JsonOf(r);
  EXPECT_EQ(j["row_count"].get<int>(), rows);
  EXPECT_NEAR(j["density_gcc"].get<double>(), rho, 1e-9);
  EXPECT_LT(j["rms_log_feed"].get<double>(), 1e-9);
  for (const auto& row : j["rows"]) {
    EXPECT_NEAR(row["feed_predicted_mmps"].get<double>(), row["feed_measured_mmps"].get<double>(), 1e-9);
  }
  // The 3rd data row is on line 5 (comment, header, two rows before it).
  EXPECT_EQ(j["rows"][2]["line"].get<int>(), 5);

  // The table form prints the same fit.
  const RunResult t = RunCalibrate({csv});
  ASSERT_EQ(t.rc, 0) << t.output;
  EXPECT_NE(t.output.find("1.8500 g/cc"), std::string::npos) << t.output;
  EXPECT_NE(t.output.find("12 rows"), std::string::npos) << t.output;
  EXPECT_NE(t.output.find("feed_meas_mmps"), std::string::npos) << t.output;
}

TEST_F(CalibrateFit, DensityFollowsThrustAsEq12Says) {
  // Same feeds, doubled thrust: ρ ∝ F^(1/C_ρ), so ρ grows by
  // 2^(1/1.1841) = e^(0.693147 / 1.1841) = e^0.585379 = 1.795671.
  const std::string a = Write("a.csv", std::string(kHeader) + "1500,20,3,5.289706\n");
  const std::string b = Write("b.csv", std::string(kHeader) + "1500,40,3,5.289706\n");
  const RunResult ra = RunCalibrate({a, "--json"});
  const RunResult rb = RunCalibrate({b, "--json"});
  ASSERT_EQ(ra.rc, 0) << ra.output;
  ASSERT_EQ(rb.rc, 0) << rb.output;
  EXPECT_NEAR(JsonOf(rb)["density_gcc"].get<double>() / JsonOf(ra)["density_gcc"].get<double>(), 1.795671, 1e-6);
}

TEST_F(CalibrateFit, PaperTable3GivesThePaperDensity) {
  // 20 medians of Table 3 at the assumed constant 17.77 N: the paper reports
  // 2.4195 g/cc; 17.77 N (vs the exact 17.7736 N) gives 2.4191. The RMS
  // log-feed residual 0.3329 does not depend on the thrust (the physics tests
  // derive it at 20 N). Row 1 (1800 rpm, 2.34 mm in 4.38 s) is measured at
  // 0.53425 mm/s, faster than Eq 12 predicts: ln(f_pred/f_meas) = −0.4853.
  const RunResult r = RunCalibrate({PaperTable(), "--json"});
  ASSERT_EQ(r.rc, 0) << r.output;
  const ordered_json j = JsonOf(r);
  EXPECT_EQ(j["row_count"].get<int>(), 20);
  EXPECT_NEAR(j["density_gcc"].get<double>(), 2.4195, 1e-3);
  EXPECT_NEAR(j["density_gcc"].get<double>(), 2.41908, 1e-4);
  EXPECT_NEAR(j["rms_log_feed"].get<double>(), 0.33291, 1e-4);
  const auto& first = j["rows"][0];
  EXPECT_EQ(first["rpm"].get<double>(), 1800.0);
  EXPECT_NEAR(first["feed_measured_mmps"].get<double>(), 2.34 / 4.38, 1e-9);
  EXPECT_NEAR(first["residual_log_feed"].get<double>(), -0.48530, 1e-4);
  const auto& last = j["rows"][19];
  EXPECT_EQ(last["rpm"].get<double>(), 900.0);
  EXPECT_NEAR(last["time_s"].get<double>(), 35.99, 1e-12);

  const RunResult t = RunCalibrate({PaperTable()});
  ASSERT_EQ(t.rc, 0) << t.output;
  EXPECT_NE(t.output.find("2.4191 g/cc"), std::string::npos) << t.output;
}

TEST_F(CalibrateCsv, AcceptsBomCommentsBlankLinesCrlfAndSpaces) {
  const std::string csv = Write("loose.csv",
                                "\xEF\xBB\xBF# leading comment, after a UTF-8 byte-order mark\r\n"
                                "\r\n"
                                "  rpm , thrust_N , cortical_thickness_mm , time_s   # the header\r\n"
                                "   \t\r\n"
                                "1500, 20 ,3, 5.289706  # b1\r\n"
                                "# between rows\n"
                                "+1500,20,3.0,5.289706e0\n");
  const RunResult r = RunCalibrate({csv, "--json"});
  ASSERT_EQ(r.rc, 0) << r.output;
  const ordered_json j = JsonOf(r);
  ASSERT_EQ(j["row_count"].get<int>(), 2);
  EXPECT_EQ(j["rows"][0]["line"].get<int>(), 5);
  EXPECT_EQ(j["rows"][1]["line"].get<int>(), 7);
  EXPECT_NEAR(j["density_gcc"].get<double>(), 2.0, 1e-6);
}

// ---------------------------------------------------------------- --write

TEST_F(CalibrateWrite, CreatesAConfig) {
  const std::string cfg = (dir_ / "new.json").string();
  const RunResult r = RunCalibrate({PaperTable(), "--write", cfg, "--json"});
  ASSERT_EQ(r.rc, 0) << r.output;
  const ordered_json fit = JsonOf(r);
  EXPECT_EQ(fit["written"].get<std::string>(), cfg);
  const ordered_json doc = ordered_json::parse(ReadAll(cfg));
  // Exactly the one field, at full precision.
  const ordered_json expected = {{"volume", {{"phantom", {{"cortical_density_gcc", fit["density_gcc"]}}}}}};
  EXPECT_EQ(doc.dump(), expected.dump());
  EXPECT_EQ(doc["volume"]["phantom"]["cortical_density_gcc"].get<double>(), fit["density_gcc"].get<double>());
  // The temporary it wrote first was renamed over the target: nothing else is left.
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir_)) files += e.path().filename() != "new.json";
  EXPECT_EQ(files, 0);
}

TEST_F(CalibrateWrite, UpdatesAScenarioKeepingEverythingElse) {
  // The embedded default scenario as a file: after --write the scenario parser
  // reads the fitted density, and the document minus that field is unchanged,
  // key order included.
  const std::string before = sim::DefaultScenarioJson();
  const std::string cfg = Write("scenario.json", before);
  fs::permissions(cfg, fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read);
  const RunResult r = RunCalibrate({PaperTable(), "--write", cfg});
  ASSERT_EQ(r.rc, 0) << r.output;
  EXPECT_NE(r.output.find("wrote /volume/phantom/cortical_density_gcc = 2.4191 g/cc"), std::string::npos) << r.output;

  const std::string after = ReadAll(cfg);
  const sim::Scenario s0 = sim::ParseScenario(before, "before");
  const sim::Scenario s1 = sim::ParseScenario(after, cfg);
  EXPECT_NEAR(s1.phantom.cortical_density_gcc, 2.41908, 1e-4);
  EXPECT_NE(s1.phantom.cortical_density_gcc, s0.phantom.cortical_density_gcc);
  EXPECT_EQ(s1.phantom.voxel_size_m, s0.phantom.voxel_size_m);
  EXPECT_EQ(s1.name, s0.name);
  EXPECT_EQ(s1.timeline.keyframes.size(), s0.timeline.keyframes.size());

  ordered_json a = ordered_json::parse(before), b = ordered_json::parse(after);
  a["volume"]["phantom"].erase("cortical_density_gcc");
  b["volume"]["phantom"].erase("cortical_density_gcc");
  EXPECT_EQ(a.dump(), b.dump());  // dump keeps the order, so this compares it too
  // Replaced by rename, but with the file's mode kept.
  EXPECT_EQ(fs::status(cfg).permissions() & fs::perms::all,
            fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read);

  // A second run with other data replaces the value in place.
  const std::string csv = Write("one.csv", std::string(kHeader) + "1500,20,3,5.289706\n");
  ASSERT_EQ(RunCalibrate({csv, "--write", cfg}).rc, 0);
  EXPECT_NEAR(sim::ParseScenario(ReadAll(cfg), cfg).phantom.cortical_density_gcc, 2.0, 1e-6);
}

TEST_F(CalibrateWrite, RejectsBadConfigAndLeavesItAlone) {
  struct Case {
    const char* text;
    std::string message;  // after "<file>"
  };
  const std::vector<Case> cases = {
      {"{\n  \"name\": ,\n}\n", ":2:11: invalid JSON"},
      {"[1, 2]\n", ": /: expected a JSON object, got [1,2]"},
      {"{\"volume\": [1]}\n", ": /volume: expected a JSON object, got [1]"},
      {"{\"volume\": {\"phantom\": 3}}\n", ": /volume/phantom: expected a JSON object, got 3"},
  };
  for (const Case& c : cases) {
    const std::string cfg = Write("bad.json", c.text);
    const RunResult r = RunCalibrate({PaperTable(), "--write", cfg});
    EXPECT_EQ(r.rc, 2) << c.text << r.output;
    EXPECT_NE(r.output.find(cfg + c.message), std::string::npos) << "expected: " << cfg + c.message << "\n" << r.output;
    EXPECT_EQ(ReadAll(cfg), c.text);
  }
}

TEST_F(CalibrateWrite, RefusesADensityTheScenarioWouldReject) {
  // At ρ = 5 g/cc (scenarios accept 0.3–4): f = 0.0700831 mm/s at 20 N,
  // 1500 rpm, so 3 mm take 42.806 s.
  const std::string csv = Write("dense.csv", std::string(kHeader) + "1500,20,3,42.80631\n");
  const std::string cfg = (dir_ / "dense.json").string();
  const RunResult r = RunCalibrate({csv, "--write", cfg});
  EXPECT_EQ(r.rc, 2) << r.output;
  EXPECT_NE(r.output.find("5.0000 g/cc"), std::string::npos) << r.output;  // the fit is still printed
  EXPECT_NE(r.output.find("outside the range a scenario accepts"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(cfg));
}

// ---------------------------------------------------------------- malformed CSV

struct BadCsv {
  const char* what;
  std::string text;
  std::string message;  // after "<file>"
};

TEST_F(CalibrateCsv, EveryMalformedLineIsNamedWithExitCode2) {
  const std::string h = kHeader;
  const std::vector<BadCsv> cases = {
      {"non-numeric", h + "1500,20,3,8\n1500,abc,3,8\n", ":3: column 2 (thrust_N): not a number, got \"abc\""},
      {"trailing text", h + "1500,20,3.0mm,8\n", ":2: column 3 (cortical_thickness_mm): not a number, got \"3.0mm\""},
      {"empty field", h + "1500,,3,8\n", ":2: column 2 (thrust_N): empty field, got \"\""},
      {"inf", h + "1500,20,inf,8\n", ":2: column 3 (cortical_thickness_mm): not a finite number, got \"inf\""},
      {"nan", h + "nan,20,3,8\n", ":2: column 1 (rpm): not a finite number, got \"nan\""},
      {"overflow", h + "1500,20,3,1e999\n", ":2: column 4 (time_s): not a finite number (out of range), got \"1e999\""},
      {"zero", h + "1500,20,3,0\n", ":2: column 4 (time_s): must be positive, got \"0\""},
      {"negative", h + "# c\n\n-900,20,3,8\n", ":4: column 1 (rpm): must be positive, got \"-900\""},
      {"too few columns", h + "1500,20,3\n",
       ":2: expected 4 columns (rpm,thrust_N,cortical_thickness_mm,time_s), got 3: \"1500,20,3\""},
      {"too many columns", h + "1500,20,3,8,9\n", ":2: expected 4 columns (rpm,thrust_N,cortical_thickness_mm,time_s), "
                                                  "got 5: \"1500,20,3,8,9\""},
      {"no header", "1500,20,3,8\n",
       ":1: expected the header \"rpm,thrust_N,cortical_thickness_mm,time_s\"; column 1 should be \"rpm\", "
       "got \"1500\""},
      {"misnamed header", "# c\nrpm,thrust,cortical_thickness_mm,time_s\n1500,20,3,8\n",
       ":2: expected the header \"rpm,thrust_N,cortical_thickness_mm,time_s\"; column 2 should be \"thrust_N\", "
       "got \"thrust\""},
      {"short header", "rpm,thrust_N\n1500,20\n",
       ":1: expected the header \"rpm,thrust_N,cortical_thickness_mm,time_s\" (4 columns), got 2 columns: "
       "\"rpm,thrust_N\""},
      {"empty file", "", ": missing the header \"rpm,thrust_N,cortical_thickness_mm,time_s\" (no content)"},
      {"only comments", "# nothing\n\n", ": missing the header"},
      {"header only", h, ": no data rows after the header"},
  };
  for (const BadCsv& c : cases) {
    const std::string csv = Write("bad.csv", c.text);
    const RunResult r = RunCalibrate({csv, "--json"});
    EXPECT_EQ(r.rc, 2) << c.what << "\n" << r.output;
    EXPECT_NE(r.output.find("kwsim-calibrate: " + csv + c.message), std::string::npos)
        << c.what << ": expected " << csv + c.message << "\ngot: " << r.output;
    EXPECT_EQ(r.output.find("density_gcc"), std::string::npos) << c.what << ": no fit on bad input";
  }
}

TEST_F(CalibrateCsv, MalformedInputNeverWrites) {
  const std::string csv = Write("bad.csv", std::string(kHeader) + "1500,20,x,8\n");
  const std::string cfg = Write("cfg.json", "{\"name\": \"keep\"}\n");
  const RunResult r = RunCalibrate({csv, "--write", cfg});
  EXPECT_EQ(r.rc, 2) << r.output;
  EXPECT_EQ(ReadAll(cfg), "{\"name\": \"keep\"}\n");
}

TEST_F(CalibrateCsv, UnreadableFileExitCode2) {
  const std::string missing = (dir_ / "missing.csv").string();
  const RunResult r = RunCalibrate({missing});
  EXPECT_EQ(r.rc, 2) << r.output;
  EXPECT_NE(r.output.find(missing + ": cannot open the CSV"), std::string::npos) << r.output;
}

TEST_F(CalibrateCli, NeedsTheCsvArgument) {
  const RunResult r = RunCalibrate({});
  EXPECT_NE(r.rc, 0) << r.output;
  EXPECT_NE(r.output.find("CSV"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace kwsim
