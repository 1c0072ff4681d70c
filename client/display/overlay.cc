#include "client/display/overlay.h"

#include <imgui.h>
#include <imgui_impl_glfw.h>
#include <imgui_impl_opengl3.h>

#include <cmath>
#include <cstdarg>
#include <cstdio>

namespace kwsim::display {
namespace {

std::string Fmt(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
std::string Fmt(const char* fmt, ...) {
  char buf[256];
  va_list ap;
  va_start(ap, fmt);
  std::vsnprintf(buf, sizeof buf, fmt, ap);
  va_end(ap);
  return buf;
}

double Norm(const kwsim_Vec3& v) { return std::sqrt(v.x * v.x + v.y * v.y + v.z * v.z); }

const char* LivenessText(client::Liveness l) {
  switch (l) {
    case client::Liveness::kWaiting: return "waiting";
    case client::Liveness::kAlive: return "alive";
    case client::Liveness::kGone: return "gone";
  }
  return "?";
}

}  // namespace

std::vector<std::string> OverlayLines(const MirrorSnapshot& s, const FrameFigures& f) {
  std::vector<std::string> out;
  std::string server = Fmt("server %s", LivenessText(s.liveness));
  if (s.scene) server += Fmt(", session %016llx attempt %u", static_cast<unsigned long long>(s.scene->session_id),
                             s.scene->attempt_id);
  out.push_back(server);
  if (!s.scene) {
    out.push_back("waiting for the Scene");
    return out;
  }
  if (!s.volume_complete) {
    out.push_back(Fmt("volume: %zu of %u bricks", s.bricks_received, s.scene->stored_bricks));
  } else if (s.hash_check.done) {
    out.push_back(Fmt("volume hash %s at edit %llu (%llu of %llu edits verified)",
                      s.hash_check.matched ? "ok" : "MISMATCH", static_cast<unsigned long long>(s.hash_check.edit_seq),
                      static_cast<unsigned long long>(s.edits_verified),
                      static_cast<unsigned long long>(s.edits_received)));
  } else {
    out.push_back(Fmt("volume complete, hash not checked yet (edit %llu)",
                      static_cast<unsigned long long>(s.newest_edit_seq)));
  }
  if (s.tool) {
    const kwsim_ToolState& t = *s.tool;
    out.push_back(Fmt("state: %s", client::ToString(t.state)));
    out.push_back(Fmt("|F| %.2f N (limit %.1f N)   |T| %.3f N*m (limit %.2f N*m)", Norm(t.force_N), t.force_limit_N,
                      Norm(t.torque_Nm), s.scene->device_max_torque_Nm));
    out.push_back(Fmt("depth %.2f mm   %.0f rpm   thrust %.2f N", t.depth_m * 1e3, t.drill_rpm, t.thrust_N));
  } else {
    out.push_back("no ToolState yet");
  }
  out.push_back(Fmt("transitions: %llu", static_cast<unsigned long long>(s.transitions_total)));
  for (const client::Transition& tr : s.recent_transitions)
    out.push_back(Fmt("  #%d %s -> %s  t %.3f s", tr.number, client::ToString(tr.from), client::ToString(tr.to),
                      tr.sim_time_s));
  out.push_back(Fmt("%s, camera %s, frame %.1f ms, chunks uploaded %llu", f.stereo, f.camera, f.frame_ms,
                    static_cast<unsigned long long>(f.chunks_uploaded)));
  if (!s.last_error.empty()) out.push_back("mirror: " + s.last_error);
  return out;
}

Overlay::Overlay(GLFWwindow* window) {
  IMGUI_CHECKVERSION();
  ImGui::CreateContext();
  ImGuiIO& io = ImGui::GetIO();
  io.IniFilename = nullptr;  // nothing written next to the program
  ImGui::StyleColorsDark();
  ImGui_ImplGlfw_InitForOpenGL(window, true);
  ImGui_ImplOpenGL3_Init("#version 330");
}

Overlay::~Overlay() {
  ImGui_ImplOpenGL3_Shutdown();
  ImGui_ImplGlfw_Shutdown();
  ImGui::DestroyContext();
}

void Overlay::Build(const std::vector<std::string>& lines, int width_px, int height_px) {
  ImGui_ImplOpenGL3_NewFrame();
  ImGui_ImplGlfw_NewFrame();
  ImGuiIO& io = ImGui::GetIO();
  // The eye image's size, not the window's (side-by-side halves, offscreen).
  io.DisplaySize = ImVec2(static_cast<float>(width_px), static_cast<float>(height_px));
  io.DisplayFramebufferScale = ImVec2(1.0f, 1.0f);
  ImGui::NewFrame();
  ImGui::SetNextWindowPos(ImVec2(8, 8));
  ImGui::SetNextWindowBgAlpha(0.55f);
  ImGui::Begin("kwsim-display", nullptr,
               ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_AlwaysAutoResize | ImGuiWindowFlags_NoInputs |
                   ImGuiWindowFlags_NoNav | ImGuiWindowFlags_NoFocusOnAppearing | ImGuiWindowFlags_NoSavedSettings);
  for (const std::string& l : lines) ImGui::TextUnformatted(l.c_str());
  ImGui::End();
  ImGui::Render();
}

void Overlay::Render() { ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData()); }

bool Overlay::wants_mouse() const { return ImGui::GetIO().WantCaptureMouse; }

}  // namespace kwsim::display
