#include "client/report/html.h"

#include <cmath>
#include <cstdio>
#include <functional>

#include "client/report/json.h"

namespace kwsim::report {
namespace {

constexpr double kRadToDeg = 57.29577951308232;

std::string F(const char* fmt, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, fmt, v);
  return buf;
}
std::string U(uint64_t v) { return std::to_string(v); }

struct Row {
  const char* label;
  std::function<std::string(const Metrics&)> value;
};

const std::vector<Row>& MetricRows() {
  static const std::vector<Row> rows = {
      {"trainee", [](const Metrics& m) { return m.trainee_id.empty() ? std::string("-") : HtmlEscape(m.trainee_id); }},
      {"scenario", [](const Metrics& m) { return HtmlEscape(m.scenario_name); }},
      {"complete", [](const Metrics& m) { return std::string(m.complete ? "yes" : "no"); }},
      {"replayed", [](const Metrics& m) { return std::string(m.replayed ? "yes" : "no"); }},
      {"duration (s)", [](const Metrics& m) { return F("%.3f", m.duration_s); }},
      {"time Free (s)", [](const Metrics& m) { return F("%.3f", m.time_in_state_s[0]); }},
      {"time Point locked (s)", [](const Metrics& m) { return F("%.3f", m.time_in_state_s[1]); }},
      {"time Axis locked (s)", [](const Metrics& m) { return F("%.3f", m.time_in_state_s[2]); }},
      {"time Fully locked (s)", [](const Metrics& m) { return F("%.3f", m.time_in_state_s[3]); }},
      {"time Shift wire (s)", [](const Metrics& m) { return F("%.3f", m.time_in_state_s[4]); }},
      {"time Align wire (s)", [](const Metrics& m) { return F("%.3f", m.time_in_state_s[5]); }},
      {"transitions", [](const Metrics& m) { return U(m.transitions); }},
      {"entries (#1)", [](const Metrics& m) { return U(m.entries); }},
      {"slips (#12)", [](const Metrics& m) { return U(m.slips); }},
      {"wires placed (#5)", [](const Metrics& m) { return U(m.wires_placed); }},
      {"X-ray shots", [](const Metrics& m) { return U(m.xray_shots); }},
      {"fluoroscopy frames", [](const Metrics& m) { return U(m.fluoro_frames); }},
      {"exposure time (s)", [](const Metrics& m) { return F("%.3f", m.exposure_time_s); }},
      {"entry error (mm)",
       [](const Metrics& m) { return m.entry_measured ? F("%.3f", m.entry_error_m * 1e3) : std::string("no entry"); }},
      {"angle error (deg)",
       [](const Metrics& m) { return m.entry_measured ? F("%.3f", m.angle_error_rad * kRadToDeg) : std::string("-"); }},
      {"far-cortex overshoot (mm)", [](const Metrics& m) { return F("%.3f", m.far_cortex_overshoot_m * 1e3); }},
      {"max |F| (N)", [](const Metrics& m) { return F("%.3f", m.max_force_N); }},
      {"max |T| (N m)", [](const Metrics& m) { return F("%.4f", m.max_torque_Nm); }},
      {"max axial force (N)", [](const Metrics& m) { return F("%.3f", m.max_axial_force_N); }},
      {"max continuous load", [](const Metrics& m) { return F("%.3f", m.max_continuous_load); }},
      {"bone removed (mm^3)", [](const Metrics& m) { return F("%.3f", m.bone_removed_m3 * 1e9); }},
      {"risk structures within margin", [](const Metrics& m) {
         std::string s = std::to_string(m.risk_structures.size()) + " (margin " + F("%.2f", m.risk_margin_m * 1e3) +
                         " mm)";
         return s;
       }},
  };
  return rows;
}

const char* kCss =
    "body{font-family:sans-serif;margin:24px;color:#222;max-width:1280px}"
    "h1{font-size:1.5em}h2{font-size:1.25em;border-bottom:1px solid #ccc;padding-top:12px}"
    "table{border-collapse:collapse;margin:8px 0}td,th{border:1px solid #ccc;padding:3px 8px;text-align:left}"
    "th{background:#f0f0f0}td.num{text-align:right;font-variant-numeric:tabular-nums}"
    "img{display:block;max-width:100%;margin:8px 0;border:1px solid #ddd}.touched{color:#b00;font-weight:bold}"
    ".meta{color:#555}";

}  // namespace

std::string Base64(const std::vector<uint8_t>& bytes) {
  static const char* kAlphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const uint32_t v = (uint32_t{bytes[i]} << 16) | (uint32_t{bytes[i + 1]} << 8) | bytes[i + 2];
    for (int k = 3; k >= 0; --k) out.push_back(kAlphabet[(v >> (6 * k)) & 63]);
  }
  if (i + 1 == bytes.size()) {
    const uint32_t v = uint32_t{bytes[i]} << 16;
    out.push_back(kAlphabet[(v >> 18) & 63]);
    out.push_back(kAlphabet[(v >> 12) & 63]);
    out += "==";
  } else if (i + 2 == bytes.size()) {
    const uint32_t v = (uint32_t{bytes[i]} << 16) | (uint32_t{bytes[i + 1]} << 8);
    out.push_back(kAlphabet[(v >> 18) & 63]);
    out.push_back(kAlphabet[(v >> 12) & 63]);
    out.push_back(kAlphabet[(v >> 6) & 63]);
    out += "=";
  }
  return out;
}

std::string HtmlEscape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&#39;"; break;
      default: out.push_back(c);
    }
  }
  return out;
}

std::string AttemptLabel(const Metrics& m) { return HexId(m.session_id) + "-" + std::to_string(m.attempt_id); }

std::string RenderHtml(const std::vector<HtmlAttempt>& attempts, const std::vector<uint8_t>& overlay_png) {
  std::string h;
  h += "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>kwsim report</title><style>";
  h += kCss;
  h += "</style></head><body>\n<h1>kwsim K-wire drilling report</h1>\n";
  h += "<p class=\"meta\">" + std::to_string(attempts.size()) +
       " attempt(s). Metric definitions: docs/metrics.md. Times are simulation time.</p>\n";

  if (attempts.size() > 1) {
    h += "<h2>Comparison</h2>\n<table id=\"comparison\"><tr><th>metric</th>";
    for (const auto& a : attempts) h += "<th>" + HtmlEscape(AttemptLabel(a.report->metrics)) + "</th>";
    h += "</tr>\n";
    for (const auto& row : MetricRows()) {
      h += std::string("<tr><td>") + row.label + "</td>";
      for (const auto& a : attempts) h += "<td class=\"num\">" + row.value(a.report->metrics) + "</td>";
      h += "</tr>\n";
    }
    h += "</table>\n";
    if (!overlay_png.empty())
      h += "<img id=\"overlay\" alt=\"axial force overlay\" src=\"data:image/png;base64," + Base64(overlay_png) +
           "\">\n";
  }

  for (const auto& a : attempts) {
    const Metrics& m = a.report->metrics;
    const std::string label = AttemptLabel(m);
    h += "<h2 id=\"attempt-" + HtmlEscape(label) + "\">Session " + HexId(m.session_id) + ", attempt " +
         std::to_string(m.attempt_id) + "</h2>\n";
    h += "<table class=\"header\"><tr><th>scenario</th><td>" + HtmlEscape(m.scenario_name) +
         "</td></tr><tr><th>trainee</th><td>" + HtmlEscape(m.trainee_id) + "</td></tr><tr><th>session id</th><td>" +
         HexId(m.session_id) + "</td></tr><tr><th>attempt id</th><td>" + std::to_string(m.attempt_id) +
         "</td></tr><tr><th>replayed</th><td>" + (m.replayed ? "yes" : "no") + "</td></tr><tr><th>source</th><td>" +
         HtmlEscape(a.source) + "</td></tr></table>\n";
    h += "<h3>Metrics</h3>\n<table class=\"metrics\">";
    for (const auto& row : MetricRows())
      h += std::string("<tr><td>") + row.label + "</td><td class=\"num\">" + row.value(m) + "</td></tr>";
    h += "</table>\n";
    if (!m.risk_structures.empty()) {
      h += "<h3>Risk structures within " + F("%.2f", m.risk_margin_m * 1e3) +
           " mm</h3>\n<table class=\"risk\"><tr><th>structure</th><th>min distance (mm)</th><th>at (s)</th></tr>";
      for (const auto& r : m.risk_structures)
        h += "<tr><td>" + HtmlEscape(r.name) + "</td><td class=\"num" +
             std::string(r.min_distance_m <= 0.0 ? " touched" : "") + "\">" + F("%.3f", r.min_distance_m * 1e3) +
             (r.min_distance_m <= 0.0 ? " (touched)" : "") + "</td><td class=\"num\">" + F("%.3f", r.at_sim_time_s) +
             "</td></tr>";
      h += "</table>\n";
    }
    h += "<h3>Plots</h3>\n";
    for (const auto& p : a.plots)
      h += "<img class=\"plot\" id=\"" + HtmlEscape(label + "-" + p.name) + "\" alt=\"" + HtmlEscape(p.title) +
           "\" src=\"data:image/png;base64," + Base64(p.png) + "\">\n";
    h += "<h3>Transitions</h3>\n<table class=\"transitions\"><tr><th>#</th><th>from</th><th>to</th><th>time "
         "(s)</th><th>depth (mm)</th></tr>";
    for (const auto& t : a.report->transitions)
      h += "<tr><td>" + std::to_string(t.number) + "</td><td>" + StateName(t.from_state) + "</td><td>" +
           StateName(t.to_state) + "</td><td class=\"num\">" + F("%.3f", t.sim_time_s) + "</td><td class=\"num\">" +
           F("%.3f", t.depth_m * 1e3) + "</td></tr>";
    h += "</table>\n";
  }
  h += "</body></html>\n";
  return h;
}

}  // namespace kwsim::report
