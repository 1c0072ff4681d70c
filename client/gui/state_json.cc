// The state JSON of kwsim-gui (see state_json.h).
#include "client/gui/state_json.h"

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include "client/core/session_mirror.h"

namespace kwsim::gui {
namespace {

using nlohmann::json;

json RectJson(const Rect& r) { return json::array({r.x, r.y, r.w, r.h}); }

const char* ModeName(kwsim_XrayMode m) {
  switch (m) {
    case kwsim_XRAY_MODE_SHOT: return "shot";
    case kwsim_XRAY_MODE_FLUORO: return "fluoro";
    case kwsim_XRAY_MODE_REQUEST: return "request";
  }
  return "?";
}

const char* ViewName(kwsim_XrayView v) {
  switch (v) {
    case kwsim_XRAY_AP: return "ap";
    case kwsim_XRAY_LATERAL: return "lateral";
    case kwsim_XRAY_OBLIQUE: return "oblique";
    case kwsim_XRAY_CUSTOM: return "custom";
  }
  return "?";
}

const char* LivenessName(Facts::Liveness l) {
  switch (l) {
    case Facts::Liveness::kWaiting: return "waiting";
    case Facts::Liveness::kAlive: return "alive";
    case Facts::Liveness::kGone: return "gone";
  }
  return "?";
}

}  // namespace

json StateJson(const GuiModel& m, const ScriptRunner* script) {
  json controls = json::object();
  for (const auto& [name, c] : m.controls) {
    const bool drawn = m.Drawn(name) != nullptr;
    controls[name] = {{"label", c.label},
                      {"enabled", c.enabled},
                      {"why_disabled", c.why_disabled},
                      {"visible", drawn && c.visible},
                      {"rect", RectJson(c.rect)},
                      {"highlighted", c.highlighted},
                      {"fired", c.fired},
                      {"last_command", c.last_command},
                      {"last_result", c.last_result}};
  }
  json commands = json::array();
  for (const LogEntry& e : m.log.entries())
    commands.push_back({{"command_id", e.command_id},
                        {"kind", KindName(e.kind)},
                        {"summary", e.summary},
                        {"control", e.control},
                        {"status", ToString(e.state)},
                        {"reason", e.reason},
                        {"late", e.late},
                        {"sent_s", e.sent_s},
                        {"replied_s", e.replied_s},
                        {"line", Describe(e)}});
  json transitions = json::array();
  for (const TransitionRow& t : m.transitions)
    transitions.push_back({{"seq", t.seq},
                           {"attempt_id", t.attempt_id},
                           {"number", t.number},
                           {"from", StateName(t.from)},
                           {"to", StateName(t.to)},
                           {"cause", client::ToString(t.cause)},
                           {"sim_time_s", t.sim_time_s}});
  json nodes = json::array();
  for (const auto& [state, r] : m.fsm_nodes) {
    const auto s = static_cast<kwsim_DrillState>(state);
    nodes.push_back({{"state", StateName(s)}, {"rect", RectJson(r)}, {"lit", m.has_state && m.state == s}});
  }
  json params = json::array();
  for (const ParamSlider& p : m.params)
    params.push_back({{"name", p.name}, {"unit", p.unit}, {"min", p.min}, {"max", p.max}, {"value", p.value}, {"known", p.known}});
  json catalogue = json::array();
  for (const WireButton& w : m.catalogue)
    catalogue.push_back({{"wire_id", w.wire_id}, {"diameter_m", w.diameter_m}, {"length_m", w.length_m}});
  const XrayImageInfo& im = m.image;
  json image = nullptr;
  if (im.present)
    image = {{"source_id", im.source_id},
             {"mode", ModeName(im.mode)},
             {"image_seq", im.image_seq},
             {"request_id", im.request_id},
             {"requester_id", im.requester_id},
             {"view", ViewName(im.view)},
             {"primary_angle_rad", im.primary_angle_rad},
             {"secondary_angle_rad", im.secondary_angle_rad},
             {"width", im.width},
             {"height", im.height},
             {"shots_total", im.shots_total},
             {"fluoro_frames_total", im.fluoro_frames_total},
             {"fluoro_time_s", im.fluoro_time_s},
             {"exposure_time_s", im.exposure_time_s},
             {"rect", RectJson(m.image_rect)}};
  json failures = m.script_failures;
  json j = {
      {"frame", m.frame},
      {"time_s", m.now_s},
      {"server",
       {{"liveness", LivenessName(m.facts.liveness)},
        {"liveness_text", m.liveness_text},
        {"commands_matched", m.facts.commands_matched},
        {"phase", m.facts.has_status ? PhaseKey(m.facts.phase) : ""},
        {"phase_text", m.phase_text},
        {"trainee_id", m.server_trainee_id},
        {"session_id", client::HexHash(m.session_id)},
        {"attempt_id", m.attempt_id},
        {"scenario", m.scenario_name}}},
      {"controls", controls},
      {"status_line", {{"text", m.log.status_line()}, {"status", ToString(m.log.status_state())}, {"rect", RectJson(m.status_rect)}}},
      {"commands", commands},
      {"fsm",
       {{"lit", m.has_state ? StateName(m.state) : ""}, {"nodes", nodes}, {"transitions", transitions}}},
      {"wires",
       {{"catalogue", catalogue}, {"mounted_wire_id", m.mounted_wire_id}, {"discarded", m.discarded_wires}}},
      {"xray",
       {{"preset", ToString(m.preset)},
        {"custom_primary_deg", m.custom_primary_deg},
        {"custom_secondary_deg", m.custom_secondary_deg},
        {"pedal_pressed", m.pedal.pressed()},
        {"images_received", im.images_received},
        {"image", image}}},
      {"parameters", params},
      {"device",
       {{"name", m.device_name},
        {"max_force_N", m.device_max_force_N},
        {"max_torque_Nm", m.device_max_torque_Nm},
        {"thrust_scale", m.thrust_scale}}},
      {"gauges",
       {{"valid", m.has_tool},
        {"force_N", m.force_N},
        {"torque_Nm", m.torque_Nm},
        {"force_limit_N", m.force_limit_N},
        {"continuous_load", m.continuous_load},
        {"thrust_N", m.thrust_N},
        {"depth_m", m.depth_m},
        {"drill_rpm", m.drill_rpm},
        {"sim_time_s", m.sim_time_s}}},
      {"health",
       {{"loop_rate_hz", m.loop_rate_hz},
        {"period_error_p99_us", m.period_error_p99_us},
        {"period_error_max_us", m.period_error_max_us},
        {"overruns", m.overruns},
        {"device_health", client::ToString(m.device_health)},
        {"device_faults", m.device_faults},
        {"status_age_s", m.status_age_s}}},
      {"script_failures", failures},
  };
  if (script) {
    j["script"] = {{"path", script->script().path},
                   {"steps", script->script().steps.size()},
                   {"next_step", script->next_step()},
                   {"failures", script->failures()},
                   {"finished", script->finished()}};
  }
  return j;
}

void WriteJsonAtomically(const std::string& path, const json& j) {
  const std::string tmp = path + ".tmp." + std::to_string(getpid());
  {
    std::ofstream out(tmp, std::ios::trunc);
    if (!out) throw std::runtime_error("--state-json " + path + ": cannot write " + tmp);
    out << j.dump(2) << '\n';
    if (!out.flush()) throw std::runtime_error("--state-json " + path + ": writing " + tmp + " failed");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) throw std::runtime_error("--state-json " + path + ": cannot rename " + tmp + ": " + ec.message());
}

}  // namespace kwsim::gui
