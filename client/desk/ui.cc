// ImGui drawing of the desk device's window (ui.h).
#include "client/desk/ui.h"

#include <imgui.h>

#include <algorithm>
#include <cstdio>

#include "client/desk/controls.h"

namespace kwsim::desk {
namespace {

// Colours the tests may look for in a screenshot: force red, torque cyan.
constexpr ImU32 kForceColour = IM_COL32(255, 60, 60, 255);
constexpr ImU32 kTorqueColour = IM_COL32(60, 220, 255, 255);
constexpr ImU32 kToolColour = IM_COL32(150, 150, 150, 255);
constexpr ImU32 kRingColour = IM_COL32(90, 90, 90, 255);

ImVec2 V(const Eigen::Vector2d& p) { return ImVec2(static_cast<float>(p.x()), static_cast<float>(p.y())); }

void Arrow(ImDrawList* dl, const Eigen::Vector2d& from, const Eigen::Vector2d& to, ImU32 colour, float thickness) {
  const Eigen::Vector2d d = to - from;
  const double n = d.norm();
  if (n < 1.0) return;
  const Eigen::Vector2d u = d / n, side(-u.y(), u.x());
  const double head = std::min(14.0, 0.35 * n);
  dl->AddLine(V(from), V(to - u * head * 0.8), colour, thickness);
  dl->AddTriangleFilled(V(to), V(to - u * head + side * head * 0.45), V(to - u * head - side * head * 0.45), colour);
}

void DrawView(ImDrawList* dl, const ViewAxes& axes, const Rect& r, double ring, const UiModel& m) {
  const ImVec2 a(static_cast<float>(r.x), static_cast<float>(r.y));
  const ImVec2 b(static_cast<float>(r.x + r.w), static_cast<float>(r.y + r.h));
  dl->AddRectFilled(a, b, IM_COL32(24, 26, 30, 255));
  dl->AddRect(a, b, IM_COL32(70, 70, 70, 255));
  const Eigen::Vector2d c = r.center();
  dl->AddCircle(V(c), static_cast<float>(ring), kRingColour, 64, 1.0f);
  dl->AddLine(V(c - Eigen::Vector2d(ring, 0)), V(c + Eigen::Vector2d(ring, 0)), kRingColour);
  dl->AddLine(V(c - Eigen::Vector2d(0, ring)), V(c + Eigen::Vector2d(0, ring)), kRingColour);
  // The wire from its tip (the centre) back toward the chuck: where the tool points.
  if (m.tool_placed) dl->AddLine(V(c), V(ArrowTip(axes, r, ring, -m.tool_axis, 1.0 / 0.8)), kToolColour, 3.0f);
  Arrow(dl, c, ArrowTip(axes, r, ring, m.torque_Nm, m.peak_torque_Nm), kTorqueColour, 3.0f);
  Arrow(dl, c, ArrowTip(axes, r, ring, m.force_N, m.peak_force_N), kForceColour, 4.0f);
  dl->AddText(ImVec2(a.x + 6, a.y + 4), IM_COL32(220, 220, 220, 255), axes.name);
  dl->AddText(ImVec2(a.x + 6, b.y - 20), IM_COL32(160, 160, 160, 255), "ring: device peak");
}

void Gauge(const char* label, double value, double limit_now, double peak, const char* unit) {
  char text[96];
  std::snprintf(text, sizeof text, "%s %.2f %s / peak %.2f %s (limit now %.2f)", label, value, unit, peak, unit, limit_now);
  const float frac = peak > 0 ? static_cast<float>(std::clamp(value / peak, 0.0, 1.0)) : 0.0f;
  ImGui::PushStyleColor(ImGuiCol_PlotHistogram, value > limit_now + 1e-9 ? IM_COL32(230, 80, 40, 255)
                                                                         : IM_COL32(90, 170, 90, 255));
  ImGui::ProgressBar(frac, ImVec2(-1, 0), text);
  ImGui::PopStyleColor();
}

}  // namespace

Eigen::Vector2d DrawUi(const UiModel& m, int width_px, int height_px) {
  const Layout l = ComputeLayout(width_px, height_px);
  ImGui::SetNextWindowPos(ImVec2(0, 0));
  ImGui::SetNextWindowSize(ImVec2(static_cast<float>(width_px), static_cast<float>(height_px)));
  ImGui::Begin("desk", nullptr,
               ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_NoMove | ImGuiWindowFlags_NoSavedSettings |
                   ImGuiWindowFlags_NoBringToFrontOnFocus | ImGuiWindowFlags_NoScrollWithMouse);
  ImDrawList* dl = ImGui::GetWindowDrawList();
  DrawView(dl, kTopView, l.top, l.ring_px, m);
  DrawView(dl, kFrontView, l.front, l.ring_px, m);

  // The views take the mouse: a left drag there turns the tool.
  Eigen::Vector2d drag = Eigen::Vector2d::Zero();
  ImGui::SetCursorScreenPos(ImVec2(static_cast<float>(l.top.x), static_cast<float>(l.top.y)));
  ImGui::InvisibleButton("views", ImVec2(static_cast<float>(l.front.x + l.front.w - l.top.x), static_cast<float>(l.top.h)));
  if (ImGui::IsItemActive()) drag = {ImGui::GetIO().MouseDelta.x, ImGui::GetIO().MouseDelta.y};

  ImGui::SetCursorScreenPos(ImVec2(static_cast<float>(l.gauges.x), static_cast<float>(l.gauges.y)));
  ImGui::BeginChild("gauges", ImVec2(static_cast<float>(l.gauges.w), static_cast<float>(l.gauges.h)));
  Gauge("|F|", m.force_N.norm(), m.force_limit_N, m.peak_force_N, "N");
  Gauge("|T|", m.torque_Nm.norm(), m.peak_torque_Nm, m.peak_torque_Nm, "N*m");
  ImGui::Text("max |F| %.2f N   thrust %.1f N   feed %.2f mm/s   sample to wrench %.1f ms", m.max_force_N, m.thrust_N,
              m.feed_mps * 1e3, m.latency_ms);
  ImGui::EndChild();

  ImGui::SetCursorScreenPos(ImVec2(static_cast<float>(l.panel.x + 8), 8));
  ImGui::BeginChild("panel", ImVec2(static_cast<float>(l.panel.w - 16), static_cast<float>(l.panel.h - 16)));
  ImGui::TextColored(ImVec4(1, 0.85f, 0.3f, 1), "%s", m.state.c_str());
  ImGui::Text("depth %.2f mm  tissue %s", m.depth_m * 1e3, m.tissue.c_str());
  ImGui::Text("server %s, device %s", m.server_up ? "up" : "not seen", m.health.c_str());
  if (!m.note.empty()) ImGui::TextColored(ImVec4(1, 0.5f, 0.4f, 1), "%s", m.note.c_str());
  ImGui::Separator();
  ImGui::Text("'%s' seq %llu, %.0f Hz", m.device_id.c_str(), m.seq, m.rate_hz);
  ImGui::Text("max gap %.2f ms, gaps > 5 ms: %llu", m.max_gap_ms, m.gaps_over_5ms);
  ImGui::TextWrapped("%s", m.scheduling.c_str());
  ImGui::Text("drill %s %5.0f rpm   lever %s%s", m.drill_button ? "ON " : "off", m.rpm, m.lever ? "DOWN" : "up",
              m.homing ? "   homing" : "");
  if (!m.gamepad.empty()) ImGui::Text("gamepad: %s", m.gamepad.c_str());
  if (!m.script.empty()) ImGui::Text("script %s", m.script.c_str());
  ImGui::Separator();
  for (const auto& line : KeyMapLines()) ImGui::TextUnformatted(line.c_str());
  ImGui::EndChild();
  ImGui::End();
  return drag;
}

}  // namespace kwsim::desk
