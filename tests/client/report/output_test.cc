// The report's plots, HTML and JSON on a hand-made attempt: a 10 N axial
// force plateau from t = 2 s to 4 s lands in the pixel rows the axis mapping
// says (worked out below by hand), the HTML embeds decodable PNGs and the
// metrics, the JSON carries the same numbers.
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "client/report/html.h"
#include "client/report/json.h"
#include "client/report/plots.h"

namespace kwsim::report {
namespace {

// 0..6 s every 10 ms: Free until 1 s, then Axis locked; axial force 0 until
// 1 s, a ramp to 10 N at 2 s, 10 N until 4 s, back to 0 from 4.5 s.
AttemptReport MakeAttempt(uint32_t attempt_id, double plateau_N) {
  AttemptReport r;
  r.metrics.session_id = 0x1234;
  r.metrics.attempt_id = attempt_id;
  r.metrics.trainee_id = "trainee <b>";
  r.metrics.scenario_name = "plateau";
  r.metrics.entry_measured = true;
  r.metrics.entry_error_m = 2e-3;
  r.metrics.max_axial_force_N = plateau_N;
  r.metrics.risk_structures.push_back({"nerve_x", kwsim_TISSUE_NERVE, 0.5e-3, 3.25});
  for (int k = 0; k <= 600; ++k) {
    const double t = k * 0.01;
    double f = 0.0;
    if (t >= 1.0 && t < 2.0) f = plateau_N * (t - 1.0);
    if (t >= 2.0 && t <= 4.0) f = plateau_N;
    if (t > 4.0 && t < 4.5) f = plateau_N * (4.5 - t) / 0.5;
    Series& s = r.series;
    s.sim_time_s.push_back(t);
    s.axial_force_N.push_back(f);
    s.force_N.push_back(f);
    s.torque_Nm.push_back(1e-3);
    s.feed_rate_mps.push_back(t > 2 ? 5e-4 : 0.0);
    s.thrust_N.push_back(f * 2);
    s.depth_m.push_back(t * 1e-3);
    s.continuous_load.push_back(t / 6);
    s.force_limit_N.push_back(10.0);
    s.state.push_back(t < 1.0 ? kwsim_DRILL_FREE : kwsim_DRILL_AXIS_LOCKED);
  }
  TransitionRecord t1;
  t1.number = 1;
  t1.sim_time_s = 0.995;
  r.transitions.push_back(t1);
  return r;
}

bool Is(const cv::Vec3b& p, const cv::Scalar& c) { return p[0] == c[0] && p[1] == c[1] && p[2] == c[2]; }

TEST(Plots, NiceRangesByHand) {
  const AxisRange a = NiceRange(0.0, 10.5);  // 10.5 / 6 = 1.75 -> step 2 -> [0, 12]
  EXPECT_EQ(a.step, 2.0);
  EXPECT_EQ(a.lo, 0.0);
  EXPECT_EQ(a.hi, 12.0);
  const AxisRange b = NiceRange(-0.013, 0.047);  // 0.06 / 6 = 0.01 -> [-0.02, 0.05]
  EXPECT_NEAR(b.step, 0.01, 1e-15);
  EXPECT_NEAR(b.lo, -0.02, 1e-15);
  EXPECT_NEAR(b.hi, 0.05, 1e-15);
  const AxisRange c = DataRange({0.0, 4.0, 10.0});  // 10 + 5 % = 10.5 -> [0, 12]
  EXPECT_EQ(c.hi, 12.0);
  EXPECT_EQ(c.lo, 0.0);
}

TEST(Plots, TheForcePlateauLandsInThePixelRowsOfTheAxisMapping) {
  const AttemptReport r = MakeAttempt(1, 10.0);
  const cv::Mat img = PlotAxialForce(r, PlotSize{1200, 500});
  ASSERT_EQ(img.cols, 1200);
  ASSERT_EQ(img.rows, 500);
  ASSERT_EQ(img.type(), CV_8UC3);
  // Data area: x 80 .. 1200 - 80 = 1120 (1040 px) for 0..6 s (NiceRange step 1);
  // y 40 .. 500 - 55 = 445 (405 px) for 0..12 N (10 N + 5 % -> step 2).
  // 10 N: row 40 + (12 - 10) / 12 * 405 = 107.5 -> 108; the 2 px line covers 107..109.
  // t = 2.25 .. 3.75 s: columns 80 + t / 6 * 1040 = 470 .. 730.
  int hits = 0, stray = 0;
  for (int col = 470; col <= 730; col += 10) {
    bool found = false;
    for (int row = 106; row <= 110; ++row) found = found || Is(img.at<cv::Vec3b>(row, col), kAxialForceColor);
    hits += found;
    for (int row = 120; row < 445; ++row) stray += Is(img.at<cv::Vec3b>(row, col), kAxialForceColor);
  }
  std::printf("[report] plateau: line colour in rows 106-110 at %d of 27 columns, %d stray pixels below\n", hits, stray);
  EXPECT_EQ(hits, 27);
  EXPECT_EQ(stray, 0);
  // Below the plateau the background is the Axis locked band: t = 2.5 s ->
  // column 80 + 433.3 = 513, 300 is no grid row (grid at 2 N steps: ..., 310, 378).
  EXPECT_TRUE(Is(img.at<cv::Vec3b>(300, 513), StateColor(kwsim_DRILL_AXIS_LOCKED)));
  // Before 1 s the Free band: t = 0.5 -> column 80 + 86.7 = 167.
  EXPECT_TRUE(Is(img.at<cv::Vec3b>(300, 167), StateColor(kwsim_DRILL_FREE)));
}

// Decodes standard base64 (the test's own decoder).
std::vector<uint8_t> Unbase64(const std::string& s) {
  std::vector<uint8_t> out;
  uint32_t acc = 0;
  int bits = 0;
  for (char c : s) {
    int v;
    if (c >= 'A' && c <= 'Z') v = c - 'A';
    else if (c >= 'a' && c <= 'z') v = c - 'a' + 26;
    else if (c >= '0' && c <= '9') v = c - '0' + 52;
    else if (c == '+') v = 62;
    else if (c == '/') v = 63;
    else break;  // '=' padding
    acc = (acc << 6) | static_cast<uint32_t>(v);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out.push_back(static_cast<uint8_t>((acc >> bits) & 0xff));
    }
  }
  return out;
}

TEST(Html, TheMetricsAndDecodableEmbeddedPlotsAreInOneSelfContainedPage) {
  const AttemptReport a1 = MakeAttempt(1, 10.0), a2 = MakeAttempt(2, 6.0);
  std::vector<HtmlAttempt> in = {{&a1, "one.mcap", RenderPlots(a1, {800, 400})},
                                 {&a2, "two.mcap", RenderPlots(a2, {800, 400})}};
  const std::string html = RenderHtml(in, EncodePng(PlotForceOverlay({&a1, &a2}, {"a1", "a2"}, {800, 400})));
  EXPECT_NE(html.find("<td>entry error (mm)</td><td class=\"num\">2.000</td>"), std::string::npos);
  EXPECT_NE(html.find("<td>max axial force (N)</td><td class=\"num\">10.000</td>"), std::string::npos);
  EXPECT_NE(html.find("nerve_x</td><td class=\"num\">0.500"), std::string::npos);
  EXPECT_NE(html.find("trainee &lt;b&gt;"), std::string::npos);  // escaped
  EXPECT_EQ(html.find("trainee <b>"), std::string::npos);
  EXPECT_NE(html.find("id=\"comparison\""), std::string::npos);
  EXPECT_NE(html.find("id=\"overlay\""), std::string::npos);
  EXPECT_EQ(html.find("http://"), std::string::npos);  // nothing fetched from a network
  EXPECT_EQ(html.find("https://"), std::string::npos);
  const std::string tag = "data:image/png;base64,";
  int images = 0;
  for (size_t at = html.find(tag); at != std::string::npos; at = html.find(tag, at + 1)) {
    const size_t start = at + tag.size(), end = html.find('"', start);
    ASSERT_NE(end, std::string::npos);
    const std::vector<uint8_t> png = Unbase64(html.substr(start, end - start));
    const cv::Mat img = cv::imdecode(png, cv::IMREAD_COLOR);
    ASSERT_FALSE(img.empty()) << "image " << images;
    EXPECT_EQ(img.cols, 800);
    EXPECT_EQ(img.rows, 400);
    ++images;
  }
  std::printf("[report] HTML: %d embedded PNGs decoded\n", images);
  EXPECT_EQ(images, 13);  // 6 plots per attempt and the overlay
}

TEST(Json, TheSameNumbersWithUnitsInTheKeys) {
  const AttemptReport a = MakeAttempt(1, 10.0);
  const nlohmann::json j = ReportJson({&a});
  ASSERT_EQ(j["attempts"].size(), 1u);
  const auto& m = j["attempts"][0]["metrics"];
  EXPECT_EQ(m["session_id"], "0x0000000000001234");
  EXPECT_EQ(m["attempt_id"], 1);
  EXPECT_EQ(m["entry_error_m"].get<double>(), 2e-3);
  EXPECT_EQ(m["max_axial_force_N"].get<double>(), 10.0);
  EXPECT_EQ(m["risk_structures"][0]["min_distance_m"].get<double>(), 0.5e-3);
  EXPECT_EQ(m["risk_structures"][0]["touched"], false);
  EXPECT_EQ(j["attempts"][0]["transitions"][0]["number"], 1);
  EXPECT_EQ(j["attempts"][0]["series_points"], 601);
}

}  // namespace
}  // namespace kwsim::report
