// kwsim-gui's panels in Dear ImGui (see view.h).
#include "client/gui/view.h"

#include <imgui.h>
#include <imgui_internal.h>
#include <imgui_stdlib.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>

#include "client/core/command_client.h"
#include "client/gui/fsm_diagram.h"

namespace kwsim::gui {
namespace {

using client::CommandClient;

constexpr float kDesignW = 1280.0f, kDesignH = 800.0f;  // the layout's reference screen
constexpr float kTouchH = 56.0f;                         // buttons (>= 48 px)

const ImVec4 kHeader(0.55f, 0.80f, 1.00f, 1.0f);
const ImVec4 kGreen(0.35f, 0.85f, 0.45f, 1.0f);
const ImVec4 kRed(1.00f, 0.38f, 0.35f, 1.0f);
const ImVec4 kOrange(1.00f, 0.70f, 0.25f, 1.0f);
const ImVec4 kGrey(0.65f, 0.65f, 0.68f, 1.0f);
const ImVec4 kHighlight(0.10f, 0.45f, 0.70f, 1.0f);
const ImVec4 kHighlightHover(0.15f, 0.55f, 0.82f, 1.0f);
const ImVec4 kPedalOn(0.80f, 0.15f, 0.12f, 1.0f);

std::string Fmt(const char* f, auto... args) {
  char buf[256];
  std::snprintf(buf, sizeof buf, f, args...);
  return buf;
}

// A panel at its place on the 1280 x 800 layout, scaled to the display.
bool BeginPanel(const char* id, float x, float y, float w, float h) {
  const ImVec2 d = ImGui::GetIO().DisplaySize;
  const float sx = d.x / kDesignW, sy = d.y / kDesignH;
  ImGui::SetNextWindowPos(ImVec2(std::floor(x * sx), std::floor(y * sy)));
  ImGui::SetNextWindowSize(ImVec2(std::floor((x + w) * sx) - std::floor(x * sx), std::floor((y + h) * sy) - std::floor(y * sy)));
  return ImGui::Begin(id, nullptr,
                      ImGuiWindowFlags_NoTitleBar | ImGuiWindowFlags_NoResize | ImGuiWindowFlags_NoMove |
                          ImGuiWindowFlags_NoCollapse | ImGuiWindowFlags_NoSavedSettings |
                          ImGuiWindowFlags_NoBringToFrontOnFocus);
}

void Header(const char* text) {
  ImGui::TextColored(kHeader, "%s", text);
}

// The last item as a control: its rectangle, and visible when its centre
// is inside the panel's clip rectangle (where a touch reaches it).
Control& RecordItem(GuiModel& m, const std::string& name, const std::string& label, const Enable& e, bool highlighted) {
  const ImVec2 a = ImGui::GetItemRectMin(), b = ImGui::GetItemRectMax();
  const Rect r{a.x, a.y, b.x - a.x, b.y - a.y};
  const ImRect clip = ImGui::GetCurrentWindowRead()->ClipRect;
  const bool visible = ImGui::IsItemVisible() && clip.Contains(ImVec2(r.cx(), r.cy()));
  return m.Record(name, label, e, r, visible, highlighted);
}

bool TouchButton(GuiModel& m, const std::string& name, const std::string& label, ImVec2 size, bool highlighted = false) {
  const Enable e = RuleFor(name, m);
  ImGui::BeginDisabled(!e.enabled);
  if (highlighted) {
    ImGui::PushStyleColor(ImGuiCol_Button, kHighlight);
    ImGui::PushStyleColor(ImGuiCol_ButtonHovered, kHighlightHover);
  }
    // "###": the id is the name alone, so a label may change while held.
  const bool pressed = ImGui::Button((label + "###" + name).c_str(), size);
  if (highlighted) ImGui::PopStyleColor(2);
  ImGui::EndDisabled();
  Control& c = RecordItem(m, name, label, e, highlighted);
  if (pressed) ++c.fired;
  return pressed;
}

// A slider sent on release (and a script's set_value, as a touch let go at it).
bool TouchSlider(GuiModel& m, const std::string& name, const std::string& label, double* v, double lo, double hi,
                 const std::string& format, float width) {
  const Enable e = RuleFor(name, m);
  ImGui::BeginDisabled(!e.enabled);
  ImGui::SetNextItemWidth(width);
  ImGui::SliderScalar(("##" + name).c_str(), ImGuiDataType_Double, v, &lo, &hi, format.c_str(),
                      ImGuiSliderFlags_AlwaysClamp);
  bool released = ImGui::IsItemDeactivatedAfterEdit();
  ImGui::EndDisabled();
  Control& c = RecordItem(m, name, label, e, false);
  if (auto it = m.pending_values.find(name); it != m.pending_values.end()) {
    if (e.enabled && c.visible) {
      *v = std::clamp(it->second, lo, hi);
      released = true;
    }
    m.pending_values.erase(it);
  }
  if (released) ++c.fired;
  return released;
}

void TouchText(GuiModel& m, const std::string& name, const char* hint, std::string* text, float width) {
  const Enable e = RuleFor(name, m);
  ImGui::BeginDisabled(!e.enabled);
  ImGui::SetNextItemWidth(width);
  ImGui::InputTextWithHint(("##" + name).c_str(), hint, text);
  ImGui::EndDisabled();
  RecordItem(m, name, hint, e, false);
}

Action MakeAction(const std::string& control, std::string summary, kwsim_Command c) {
  Action a;
  a.control = control;
  a.summary = std::move(summary);
  a.command = c;
  return a;
}

// ---- panels -------------------------------------------------------------

void SessionPanel(GuiModel& m, std::vector<Action>* out) {
  if (BeginPanel("Session", 0, 0, 420, 222)) {
    Header("Session");
    const float w = ImGui::GetContentRegionAvail().x, gap = ImGui::GetStyle().ItemSpacing.x;
    TouchText(m, "session.trainee_id", "trainee id", &m.trainee_id, w - 130 - gap);
    ImGui::SameLine();
    if (TouchButton(m, "session.start", "Start", ImVec2(130, kTouchH)))
      out->push_back(MakeAction("session.start", "START_SESSION \"" + m.trainee_id + "\"", CommandClient::StartSession(m.trainee_id)));
    if (TouchButton(m, "session.reset", "Reset", ImVec2(100, kTouchH)))
      out->push_back(MakeAction("session.reset", "RESET", CommandClient::Reset()));
    ImGui::SameLine();
    TouchText(m, "session.scenario_path", "scenario path or default", &m.scenario_path, w - 100 - 110 - 2 * gap);
    ImGui::SameLine();
    if (TouchButton(m, "session.load", "Load", ImVec2(110, kTouchH)))
      out->push_back(MakeAction("session.load", "LOAD_SCENARIO " + m.scenario_path, CommandClient::LoadScenario(m.scenario_path)));
    const ImVec4 phase_colour = m.facts.liveness == Facts::Liveness::kGone ? kRed
                                : m.facts.phase == kwsim_SERVO_RUNNING     ? kGreen
                                                                           : kOrange;
    ImGui::TextColored(phase_colour, "Server: %s", m.facts.liveness == Facts::Liveness::kGone ? "gone" : m.phase_text.c_str());
    if (!m.server_trainee_id.empty()) {
      ImGui::SameLine();
      ImGui::Text("· trainee %s", m.server_trainee_id.c_str());
    }
    ImGui::TextColored(kGrey, "session %08llx… · attempt %u · %s", static_cast<unsigned long long>(m.session_id >> 32),
                       m.attempt_id, m.scenario_name.c_str());
  }
  ImGui::End();
}

void WiresPanel(GuiModel& m, const ViewResources& r, std::vector<Action>* out) {
  if (BeginPanel("Wires", 0, 222, 420, 168)) {
    Header("Wires");
    const float gap = ImGui::GetStyle().ItemSpacing.x;
    const int per_row = 4;
    const float bw = (ImGui::GetContentRegionAvail().x - (per_row - 1) * gap) / per_row;
    int i = 0;
    if (r.small_font) ImGui::PushFont(r.small_font);
    for (const WireButton& w : m.catalogue) {
      if (i++ % per_row != 0) ImGui::SameLine();
      const std::string name = "wire.select." + std::to_string(w.wire_id);
      const std::string label = Fmt("#%d  Ø%.1f\n%.0f mm", w.wire_id, w.diameter_m * 1e3, w.length_m * 1e3);
      if (TouchButton(m, name, label, ImVec2(bw, kTouchH), w.wire_id == m.mounted_wire_id))
        out->push_back(MakeAction(name, "SELECT_WIRE " + std::to_string(w.wire_id),
                                  CommandClient::SelectWire(static_cast<uint16_t>(w.wire_id))));
    }
    if (r.small_font) ImGui::PopFont();
    if (m.catalogue.empty()) ImGui::TextColored(kGrey, "no catalogue yet (waiting for the Scene)");
    if (TouchButton(m, "wire.align", "Align wire (#6)", ImVec2(200, kTouchH)))
      out->push_back(MakeAction("wire.align", "ALIGN_WIRE last discarded", CommandClient::AlignWire(0)));
    ImGui::SameLine();
    ImGui::BeginGroup();
    if (m.mounted_wire_id) ImGui::Text("mounted: #%d", m.mounted_wire_id);
    else ImGui::Text("mounted: none");
    ImGui::TextColored(kGrey, "in the bone: %d", m.discarded_wires);
    ImGui::EndGroup();
  }
  ImGui::End();
}

void XrayPanel(GuiModel& m, std::vector<Action>* out) {
  if (BeginPanel("X-ray", 0, 390, 420, 222)) {
    Header("X-ray (C-arm)");
    const float gap = ImGui::GetStyle().ItemSpacing.x;
    const float bw = (ImGui::GetContentRegionAvail().x - 3 * gap) / 4;
    const std::pair<XrayPreset, const char*> presets[] = {
        {XrayPreset::kAp, "AP"}, {XrayPreset::kLateral, "Lateral"}, {XrayPreset::kOblique, "Oblique"}, {XrayPreset::kCustom, "Custom"}};
    for (size_t i = 0; i < 4; ++i) {
      if (i) ImGui::SameLine();
      const std::string name = std::string("xray.preset.") + ToString(presets[i].first);
      if (TouchButton(m, name, presets[i].second, ImVec2(bw, kTouchH), m.preset == presets[i].first)) m.preset = presets[i].first;
    }
    const float sw = (ImGui::GetContentRegionAvail().x - gap) / 2;
    // Signed angles, as in the Command: LAO +, RAO -; CRAN +, CAUD -.
    TouchSlider(m, "xray.custom.primary_deg", "LAO+/RAO-", &m.custom_primary_deg, -180.0, 180.0, "LAO+/RAO- %+.0f°", sw);
    ImGui::SameLine();
    TouchSlider(m, "xray.custom.secondary_deg", "CRAN+/CAUD-", &m.custom_secondary_deg, -90.0, 90.0, "CRAN+/CAUD- %+.0f°", sw);
    if (TouchButton(m, "xray.shot", "Shot", ImVec2(150, kTouchH))) {
      kwsim_Command c = CommandClient::XrayShot(kwsim_XRAY_AP);
      SetXrayView(m, &c);
      out->push_back(MakeAction("xray.shot", "XRAY_SHOT " + XrayViewSummary(m), c));
    }
    ImGui::SameLine();
    // Press and hold: the pedal is down while the touch stays on it.
    const bool on = m.pedal.pressed();
    if (on) {
      ImGui::PushStyleColor(ImGuiCol_Button, kPedalOn);
      ImGui::PushStyleColor(ImGuiCol_ButtonHovered, kPedalOn);
      ImGui::PushStyleColor(ImGuiCol_ButtonActive, kPedalOn);
    }
    const Enable e = RuleFor("xray.pedal", m);
    ImGui::BeginDisabled(!e.enabled);
    ImGui::Button(on ? "FLUORO ON###xray.pedal" : "Fluoro pedal (hold)###xray.pedal", ImVec2(ImGui::GetContentRegionAvail().x, kTouchH));
    const bool active = ImGui::IsItemActive() && e.enabled;
    ImGui::EndDisabled();
    if (on) ImGui::PopStyleColor(3);
    Control& c = RecordItem(m, "xray.pedal", "Fluoro pedal (hold)", e, on);
    c.active = active;
    if (active && !on) ++c.fired;
  }
  ImGui::End();
}

void ImagePanel(GuiModel& m, const ViewResources& r) {
  if (BeginPanel("Image", 420, 0, 420, 294)) {
    Header("X-ray image");
    const float side = std::min(ImGui::GetContentRegionAvail().y, 250.0f);
    m.image_rect = {};
    if (r.texture && r.texture_w > 0 && r.texture_h > 0) {
      const float s = side / static_cast<float>(std::max(r.texture_w, r.texture_h));
      ImGui::Image(reinterpret_cast<ImTextureID>(static_cast<intptr_t>(r.texture)), ImVec2(r.texture_w * s, r.texture_h * s));
      const ImVec2 a = ImGui::GetItemRectMin(), b = ImGui::GetItemRectMax();
      m.image_rect = {a.x, a.y, b.x - a.x, b.y - a.y};
    } else {
      ImGui::Dummy(ImVec2(side, side));
      const ImVec2 a = ImGui::GetItemRectMin();
      ImGui::GetWindowDrawList()->AddRect(a, ImVec2(a.x + side, a.y + side), ImGui::GetColorU32(kGrey));
      ImGui::GetWindowDrawList()->AddText(ImVec2(a.x + 12, a.y + side / 2 - 10), ImGui::GetColorU32(kGrey), "no image yet");
    }
    ImGui::SameLine();
    ImGui::BeginGroup();
    const XrayImageInfo& i = m.image;
    if (i.present) {
      const char* mode = i.mode == kwsim_XRAY_MODE_FLUORO ? "fluoro" : i.mode == kwsim_XRAY_MODE_SHOT ? "shot" : "request";
      ImGui::Text("%s #%u", mode, i.image_seq);
      const double p = i.primary_angle_rad * 180.0 / M_PI, q = i.secondary_angle_rad * 180.0 / M_PI;
      ImGui::Text("%s %.0f°", p >= 0 ? "LAO" : "RAO", std::abs(p));
      ImGui::Text("%s %.0f°", q >= 0 ? "CRAN" : "CAUD", std::abs(q));
      ImGui::Text("shots %u", i.shots_total);
      ImGui::Text("fluoro %u fr", i.fluoro_frames_total);
      ImGui::Text("  %.1f s held", i.fluoro_time_s);
      ImGui::Text("exposure %.2f s", i.exposure_time_s);
      ImGui::TextColored(kGrey, "%s", i.source_id.c_str());
    } else {
      ImGui::TextColored(kGrey, "no X-ray client\nimage yet");
    }
    ImGui::EndGroup();
  }
  ImGui::End();
}

std::string SliderFormat(const ParamSlider& p) {
  const double span = p.max - p.min;
  const char* digits = span >= 100 ? "%.0f" : span >= 1 ? "%.2f" : "%.4f";
  return std::string(p.known ? "" : "(?) ") + p.name + " " + digits + (p.unit.empty() ? "" : " " + p.unit);
}

void ParamsPanel(GuiModel& m, std::vector<Action>* out) {
  if (BeginPanel("Parameters", 420, 294, 420, 506)) {
    Header("Parameters");
    ImGui::TextColored(kGrey, "%s: peak %.1f N, %.2f N·m, thrust ×%.2f", m.device_name.empty() ? "device" : m.device_name.c_str(),
                       m.device_max_force_N, m.device_max_torque_Nm, m.thrust_scale);
    const float w = ImGui::GetContentRegionAvail().x;
    for (ParamSlider& p : m.params) {
      const std::string name = "param." + p.name;
      if (TouchSlider(m, name, p.name, &p.value, p.min, p.max, SliderFormat(p), w)) {
        p.known = true;
        out->push_back(MakeAction(name, "SET_PARAMETER " + p.name + " " + Fmt("%g", p.value), CommandClient::SetParameter(p.name, p.value)));
      }
      if (ImGui::IsItemHovered() && !p.what.empty()) ImGui::SetTooltip("%s", p.what.c_str());
    }
  }
  ImGui::End();
}

void FsmPanel(GuiModel& m, const ViewResources& r) {
  if (BeginPanel("FSM", 840, 0, 440, 400)) {
    Header("Drilling state");
    ImDrawList* dl = ImGui::GetWindowDrawList();
    ImFont* font = r.small_font ? r.small_font : ImGui::GetFont();
    const float fs = font->FontSize;
    const ImVec2 lbl = font->CalcTextSizeA(fs, 1e9f, 0, "#12");
    const ImVec2 o = ImGui::GetCursorScreenPos();
    const float w = ImGui::GetContentRegionAvail().x, h = std::floor(215.0f * ImGui::GetIO().DisplaySize.y / kDesignH);
    const FsmLayout L = LayoutFsm({o.x, o.y, w, h}, lbl.x + 8, lbl.y + 2);
    // The newest transition of this attempt is drawn bright.
    int last_number = 0;
    if (!m.transitions.empty() && m.transitions.back().attempt_id == m.attempt_id) last_number = m.transitions.back().number;
    const ImU32 arrow_col = ImGui::GetColorU32(ImVec4(0.55f, 0.57f, 0.62f, 1.0f));
    const ImU32 last_col = ImGui::GetColorU32(ImVec4(1.0f, 0.85f, 0.25f, 1.0f));
    for (const FsmArrow& a : L.arrows) {
      const ImU32 col = a.number == last_number ? last_col : arrow_col;
      const ImVec2 p0(a.start.x, a.start.y), p1(a.end.x, a.end.y);
      const float dx = p1.x - p0.x, dy = p1.y - p0.y, len = std::max(1.0f, std::hypot(dx, dy));
      const ImVec2 u(dx / len, dy / len), n(-u.y, u.x);
      const float head = 9.0f;
      dl->AddLine(p0, ImVec2(p1.x - u.x * head, p1.y - u.y * head), col, a.number == last_number ? 3.0f : 1.6f);
      dl->AddTriangleFilled(p1, ImVec2(p1.x - u.x * head + n.x * 5, p1.y - u.y * head + n.y * 5),
                            ImVec2(p1.x - u.x * head - n.x * 5, p1.y - u.y * head - n.y * 5), col);
    }
    for (const FsmArrow& a : L.arrows) {
      const ImU32 col = a.number == last_number ? last_col : arrow_col;
      const Rect& b = a.label;
      dl->AddRectFilled(ImVec2(b.x, b.y), ImVec2(b.x + b.w, b.y + b.h), ImGui::GetColorU32(ImVec4(0.08f, 0.09f, 0.11f, 1.0f)), 3.0f);
      const std::string t = Fmt("#%d", a.number);
      const ImVec2 ts = font->CalcTextSizeA(fs, 1e9f, 0, t.c_str());
      dl->AddText(font, fs, ImVec2(b.cx() - ts.x / 2, b.cy() - ts.y / 2), col, t.c_str());
    }
    m.fsm_nodes.clear();
    for (int s = 0; s < 6; ++s) {
      const Rect& b = L.nodes[s];
      const bool lit = m.has_state && m.state == s;
      const ImU32 fill = ImGui::GetColorU32(lit ? ImVec4(0.16f, 0.62f, 0.28f, 1.0f) : ImVec4(0.20f, 0.22f, 0.26f, 1.0f));
      dl->AddRectFilled(ImVec2(b.x, b.y), ImVec2(b.x + b.w, b.y + b.h), fill, 6.0f);
      dl->AddRect(ImVec2(b.x, b.y), ImVec2(b.x + b.w, b.y + b.h),
                  ImGui::GetColorU32(lit ? ImVec4(0.6f, 1.0f, 0.6f, 1.0f) : ImVec4(0.45f, 0.47f, 0.52f, 1.0f)), 6.0f, 0,
                  lit ? 3.0f : 1.0f);
      // Two lines ("Point" / "locked") fit the box.
      std::string name = StateName(static_cast<kwsim_DrillState>(s));
      const size_t sp = name.find(' ');
      if (sp != std::string::npos) name[sp] = '\n';
      const ImVec2 ts = font->CalcTextSizeA(fs, 1e9f, 0, name.c_str());
      dl->AddText(font, fs, ImVec2(b.cx() - ts.x / 2, b.cy() - ts.y / 2), IM_COL32_WHITE, name.c_str());
      m.fsm_nodes[s] = b;
    }
    ImGui::Dummy(ImVec2(w, h));
    ImGui::Text("now: %s", m.has_state ? StateName(m.state) : "unknown");
    if (ImGui::BeginChild("fsm.transitions", ImVec2(0, 0), false)) {
      for (auto it = m.transitions.rbegin(); it != m.transitions.rend(); ++it)
        ImGui::TextColored(it->attempt_id == m.attempt_id ? ImVec4(1, 1, 1, 1) : kGrey, "#%-2d %s → %s  %.2f s%s", it->number,
                           StateName(it->from), StateName(it->to), it->sim_time_s, it->cause == kwsim_CAUSE_COMMAND ? " (cmd)" : "");
      if (m.transitions.empty()) ImGui::TextColored(kGrey, "no transition yet");
    }
    ImGui::EndChild();
  }
  ImGui::End();
}

void Bar(double value, double limit, const std::string& text) {
  const float f = limit > 0 ? static_cast<float>(std::clamp(value / limit, 0.0, 1.0)) : 0.0f;
  const ImVec4 col = f > 0.9f ? kRed : f > 0.7f ? kOrange : ImVec4(0.25f, 0.60f, 0.90f, 1.0f);
  ImGui::PushStyleColor(ImGuiCol_PlotHistogram, col);
  ImGui::ProgressBar(f, ImVec2(-1, 28), text.c_str());
  ImGui::PopStyleColor();
}

void GaugesPanel(GuiModel& m) {
  if (BeginPanel("Gauges", 840, 400, 440, 200)) {
    Header("Forces");
    Bar(m.force_N, m.force_limit_N, Fmt("|F| %.2f N of %.1f N", m.force_N, m.force_limit_N));
    Bar(m.torque_Nm, m.device_max_torque_Nm, Fmt("|T| %.3f N·m of %.2f N·m", m.torque_Nm, m.device_max_torque_Nm));
    Bar(m.continuous_load, 1.0, Fmt("continuous load %.0f %%", m.continuous_load * 100.0));
    ImGui::Text("thrust %.2f N   depth %.2f mm", m.thrust_N, m.depth_m * 1e3);
    ImGui::Text("drill %.0f rpm   t %.1f s", m.drill_rpm, m.sim_time_s);
  }
  ImGui::End();
}

void HealthPanel(GuiModel& m) {
  if (BeginPanel("Health", 840, 600, 440, 200)) {
    Header("Server health");
    const bool gone = m.facts.liveness == Facts::Liveness::kGone;
    ImGui::TextColored(gone ? kRed : m.facts.liveness == Facts::Liveness::kAlive ? kGreen : kOrange, "%s", m.liveness_text.c_str());
    ImGui::Text("loop %.0f Hz%s  overruns %llu", m.loop_rate_hz, m.facts.has_status && !m.realtime_clock ? " (virtual clock)" : "",
                static_cast<unsigned long long>(m.overruns));
    ImGui::Text("period error p99 %.0f µs, max %.0f µs", m.period_error_p99_us, m.period_error_max_us);
    ImGui::Text("device %s: %s (%llu faults)", m.device_name.c_str(), client::ToString(m.device_health),
                static_cast<unsigned long long>(m.device_faults));
    const bool derated = m.device_max_force_N > 0 && m.force_limit_N < m.device_max_force_N - 1e-6;
    ImGui::TextColored(derated ? kOrange : ImVec4(1, 1, 1, 1), "force limit %.1f of %.1f N peak, load %.0f %%%s", m.force_limit_N,
                       m.device_max_force_N, m.continuous_load * 100.0, derated ? " (derated)" : "");
  }
  ImGui::End();
}

ImVec4 StateColour(CommandState s) {
  switch (s) {
    case CommandState::kAccepted: return kGreen;
    case CommandState::kRejected: return kRed;
    case CommandState::kTimedOut: return kOrange;
    case CommandState::kNotSent: return kRed;
    case CommandState::kPending: return ImVec4(1, 1, 1, 1);
  }
  return ImVec4(1, 1, 1, 1);
}

void LogPanel(GuiModel& m) {
  if (BeginPanel("Log", 0, 612, 420, 188)) {
    ImGui::PushStyleColor(ImGuiCol_Text, StateColour(m.log.status_state()));
    ImGui::TextWrapped("%s", m.log.status_line().c_str());
    ImGui::PopStyleColor();
    const ImVec2 a = ImGui::GetItemRectMin(), b = ImGui::GetItemRectMax();
    m.status_rect = {a.x, a.y, b.x - a.x, b.y - a.y};
    ImGui::Separator();
    if (ImGui::BeginChild("log.entries", ImVec2(0, 0), false)) {
      for (const std::string& f : m.script_failures) ImGui::TextColored(kRed, "script: %s", f.c_str());
      const auto& entries = m.log.entries();
      for (auto it = entries.rbegin(); it != entries.rend(); ++it)
        ImGui::TextColored(StateColour(it->state), "%llu %s", static_cast<unsigned long long>(it->command_id), Describe(*it).c_str());
    }
    ImGui::EndChild();
  }
  ImGui::End();
}

}  // namespace

void ApplyTouchStyle(float font_px) {
  ImGui::StyleColorsDark();
  ImGuiStyle& st = ImGui::GetStyle();
  // Frame height = font + 2 * padding: 48 px for a 20 px font.
  const float pad_y = std::max(6.0f, 0.5f * (48.0f - font_px));
  st.FramePadding = ImVec2(12.0f, pad_y);
  st.ItemSpacing = ImVec2(10.0f, 6.0f);
  st.ItemInnerSpacing = ImVec2(8.0f, 6.0f);
  st.WindowPadding = ImVec2(8.0f, 8.0f);
  st.GrabMinSize = 36.0f;
  st.ScrollbarSize = 22.0f;
  st.FrameRounding = 6.0f;
  st.GrabRounding = 6.0f;
  st.WindowRounding = 0.0f;
  st.WindowBorderSize = 1.0f;
}

std::vector<Action> DrawGui(GuiModel& m, const ViewResources& r) {
  std::vector<Action> out;
  SessionPanel(m, &out);
  WiresPanel(m, r, &out);
  XrayPanel(m, &out);
  ImagePanel(m, r);
  ParamsPanel(m, &out);
  FsmPanel(m, r);
  GaugesPanel(m);
  HealthPanel(m);
  LogPanel(m);
  return out;
}

}  // namespace kwsim::gui
