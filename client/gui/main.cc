// kwsim-gui: the trainee's touch screen beside the 3D display (paper section
// 2.1, Fig. 2): session control, wires, X-ray shots and the fluoroscopy
// pedal with the latest image, run-time parameters, the live FSM, forces and
// the server's health, and a log of every command with the server's reply.
// Dear ImGui on GLFW + OpenGL 3.3, fed only by DDS through the client
// library. --headless draws into an offscreen framebuffer (tests, Xvfb);
// --script drives it with real touches through ImGui's hit-testing and
// --state-json writes what it shows.
//
// Exit codes: 0 done, 1 a script step failed, 2 bad options or a malformed
// script, 3 no window / GL / DDS.
#include <signal.h>

#include <CLI/CLI.hpp>
#include <imgui.h>
#include <imgui_impl_glfw.h>
#include <imgui_impl_opengl3.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "client/core/command_client.h"
#include "client/core/session_mirror.h"
#include "client/gl/window.h"
#include "client/gui/model.h"
#include "client/gui/script.h"
#include "client/gui/session_view.h"
#include "client/gui/state_json.h"
#include "client/gui/view.h"
#include "client/gui/xray_texture.h"
#include "common/dds/endpoint.h"
#include "common/dds/participant.h"
#include "common/dds/topics.h"
#include "common/rt/thread_priority.h"

namespace {

using namespace kwsim;
using Clock = std::chrono::steady_clock;

volatile sig_atomic_t g_stop = 0;
void OnSignal(int) { g_stop = 1; }

struct Options {
  bool headless = false;
  int width_px = 1280, height_px = 800;
  int monitor = -1;
  bool fullscreen = false;
  std::string dds_config;
  double duration_s = 0.0;
  bool exit_when_gone = false;
  std::string screenshot;
  int frames = 0;
  std::string script;
  std::string state_json;
  std::string client_id;
  std::string font;
  float font_px = 20.0f;
  int nice = rt::kClientNice;
};

// A TTF for touch-sized text: --font, else DejaVu Sans, else ImGui's own
// bitmap font scaled up.
void LoadFonts(const Options& o, ImFont** small) {
  ImGuiIO& io = ImGui::GetIO();
  static const ImWchar kRanges[] = {0x0020, 0x00FF, 0x2026, 0x2026, 0x2190, 0x2193, 0};  // Latin-1, …, arrows
  std::vector<std::string> candidates;
  if (!o.font.empty()) candidates.push_back(o.font);
  candidates.push_back("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf");
  for (const std::string& path : candidates) {
    if (!std::filesystem::exists(path)) continue;
    if (io.Fonts->AddFontFromFileTTF(path.c_str(), o.font_px, nullptr, kRanges)) {
      *small = io.Fonts->AddFontFromFileTTF(path.c_str(), std::max(12.0f, 0.75f * o.font_px), nullptr, kRanges);
      return;
    }
  }
  ImFontConfig cfg;
  cfg.SizePixels = o.font_px;
  io.Fonts->AddFontDefault(&cfg);
  ImFontConfig small_cfg;
  small_cfg.SizePixels = std::max(13.0f, 0.75f * o.font_px);
  *small = io.Fonts->AddFontDefault(&small_cfg);
}

class Gui {
 public:
  Gui(const Options& o, std::optional<gui::Script> script)
      : o_(o),
        participant_(dds::ParticipantOptions{dds::DomainFromEnv(0), o.dds_config, "kwsim-gui"}),
        mirror_(participant_),
        commands_(participant_, o.client_id),
        images_(participant_),
        window_({.title = "kwsim-gui", .width_px = o.width_px, .height_px = o.height_px, .visible = !o.headless,
                 .monitor = o.monitor, .fullscreen = o.fullscreen, .vsync = true}),
        t0_(Clock::now()) {
    if (script) runner_.emplace(std::move(*script));
    model_.InitParams();
    IMGUI_CHECKVERSION();
    ImGui::CreateContext();
    ImGuiIO& io = ImGui::GetIO();
    io.IniFilename = nullptr;  // a fixed layout: nothing to remember
    LoadFonts(o, &res_.small_font);
    gui::ApplyTouchStyle(o.font_px);
    ImGui_ImplGlfw_InitForOpenGL(window_.handle(), true);
    ImGui_ImplOpenGL3_Init("#version 330");
    if (o.headless) fb_ = std::make_unique<gl::Framebuffer>(window_.framebuffer_width_px(), window_.framebuffer_height_px());
    std::printf("kwsim-gui: %dx%d%s as '%s' (%s; domain %u)\n", window_.framebuffer_width_px(),
                window_.framebuffer_height_px(), o.headless ? " headless" : "", commands_.client_id().c_str(),
                window_.RendererDescription().c_str(), participant_.domain_id());
    std::fflush(stdout);
  }

  ~Gui() {
    ImGui_ImplOpenGL3_Shutdown();
    ImGui_ImplGlfw_Shutdown();
    ImGui::DestroyContext();
  }

  int Run() {
    const double frame_s = o_.headless ? 1.0 / 30.0 : 1.0 / 60.0;
    auto next = Clock::now();
    bool seen = false;
    bool quit = false;
    while (!quit && !g_stop && !window_.ShouldClose()) {
      const double now = Now();
      if (o_.duration_s > 0 && now >= o_.duration_s) break;
      ++model_.frame;
      Receive(now);
      if (model_.facts.liveness == gui::Facts::Liveness::kAlive && !seen) {
        seen = true;
        std::printf("kwsim-gui: server up\n");
        std::fflush(stdout);
      }
      if (o_.exit_when_gone && seen && model_.facts.liveness == gui::Facts::Liveness::kGone) {
        std::printf("kwsim-gui: the server is gone\n");
        break;
      }
      gui::MouseInjection inj;
      if (runner_) inj = runner_->BeforeFrame(model_, now);
      ImGui_ImplOpenGL3_NewFrame();
      ImGui_ImplGlfw_NewFrame();
      ImGuiIO& io = ImGui::GetIO();
      if (inj.active) {
        // The script's touch replaces the pointer for this frame.
        io.MousePos = ImVec2(inj.x, inj.y);
        io.MouseDown[0] = inj.down;
      } else if (o_.headless) {
        io.MousePos = ImVec2(-FLT_MAX, -FLT_MAX);
        io.MouseDown[0] = false;
      }
      ImGui::NewFrame();
      res_.texture = texture_.id();
      res_.texture_w = texture_.width();
      res_.texture_h = texture_.height();
      std::vector<gui::Action> actions = gui::DrawGui(model_, res_);
      ImGui::Render();
      Draw();
      for (const gui::Action& a : actions) Post(a, now);
      // The pedal's clock is when it sends (drawing takes a while on Mesa).
      const double send_s = Now();
      for (const gui::Action& a : gui::PedalActions(model_, send_s)) Post(a, send_s);
      if (runner_) {
        const gui::ScriptRunner::Effects fx = runner_->AfterFrame(model_, now);
        if (!fx.screenshot.empty()) Screenshot(fx.screenshot);
        if (fx.step_done) {
          std::printf("kwsim-gui: %s\n", fx.message.c_str());
          std::fflush(stdout);
          if (fx.message.find("FAILED") != std::string::npos) std::fprintf(stderr, "kwsim-gui: %s\n", fx.message.c_str());
          WriteState();
        }
        quit = fx.quit;
      }
      if (o_.frames > 0 && static_cast<int>(model_.frame) >= o_.frames) {
        if (!o_.screenshot.empty()) Screenshot(o_.screenshot);
        screenshot_done_ = true;
        quit = true;
      }
      if (!o_.headless) window_.SwapBuffers();
      // ~30 Hz headless, up to 60 Hz shown (vsync), never spinning.
      next += std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(frame_s));
      if (next < Clock::now()) next = Clock::now();
      if (o_.headless) {
        std::this_thread::sleep_until(next);
        glfwPollEvents();
      } else {
        glfwWaitEventsTimeout(std::max(0.0, std::chrono::duration<double>(next - Clock::now()).count()));
      }
    }
    return Finish();
  }

 private:
  double Now() const { return std::chrono::duration<double>(Clock::now() - t0_).count(); }

  void Receive(double now) {
    const client::MirrorChanges ch = mirror_.Poll(std::chrono::milliseconds(0));
    // The newest display image of this take is shown: a late joiner gets
    // the last few of every key at once, in no particular order.
    std::optional<std::vector<uint8_t>> png;
    uint32_t newest_seq = 0;
    images_.TakeEach([&](const kwsim_XrayImage& im, const dds::SampleInfo&) {
      if (!gui::ShowsImage(im)) return;
      ++model_.image.images_received;
      if (png && im.image_seq < newest_seq) return;
      newest_seq = im.image_seq;
      gui::TakeImageInfo(im, &model_);
      png.emplace(im.png._buffer, im.png._buffer + im.png._length);
    });
    if (png) {
      std::string error;
      if (!texture_.UploadPng(*png, &error)) std::fprintf(stderr, "kwsim-gui: %s\n", error.c_str());
    }
    for (const uint64_t id : model_.log.PendingIds())
      if (auto r = commands_.TakeReply(id)) model_.log.Replied(id, r->accepted, r->reason, now);
    model_.log.Expire(now);
    gui::SyncControlResults(&model_);
    gui::UpdateFromSession(mirror_, ch, commands_.ServerMatched(), commands_.MatchedCommandReaders(), now, &model_);
  }

  void Post(const gui::Action& a, double now) {
    // Post never waits for the reply: it is taken in a later frame.
    const uint64_t id = commands_.Post(a.command);
    model_.log.Sent(id, a.command.kind, a.summary, a.control, now, id ? "" : "no server matched kwsim/Command", a.quiet);
    auto it = model_.controls.find(a.control);
    if (it != model_.controls.end()) {
      it->second.last_command = id;
      it->second.last_result = id ? "pending" : "not sent";
    }
    if (!a.quiet) {
      std::printf("kwsim-gui: sent %s (command %llu)\n", a.summary.c_str(), static_cast<unsigned long long>(id));
      std::fflush(stdout);
    }
  }

  void Draw() {
    const int w = window_.framebuffer_width_px(), h = window_.framebuffer_height_px();
    if (fb_) {
      fb_->Resize(w, h);
      fb_->Bind();
    } else {
      glBindFramebuffer(GL_FRAMEBUFFER, 0);
      glViewport(0, 0, w, h);
    }
    glClearColor(0.06f, 0.07f, 0.08f, 1.0f);
    glClear(GL_COLOR_BUFFER_BIT);
    ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());
  }

  void Screenshot(const std::string& path) {
    const int w = window_.framebuffer_width_px(), h = window_.framebuffer_height_px();
    try {
      gl::WritePng(path, gl::ReadPixels(fb_ ? fb_->id() : 0, w, h));
      std::printf("kwsim-gui: screenshot %s (%dx%d)\n", path.c_str(), w, h);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "kwsim-gui: --screenshot: %s\n", e.what());
      write_failed_ = true;
    }
    std::fflush(stdout);
  }

  void WriteState() {
    if (o_.state_json.empty()) return;
    try {
      gui::WriteJsonAtomically(o_.state_json, gui::StateJson(model_, runner_ ? &*runner_ : nullptr));
    } catch (const std::exception& e) {
      std::fprintf(stderr, "kwsim-gui: %s\n", e.what());
      write_failed_ = true;
    }
  }

  int Finish() {
    const double now = Now();
    // A pedal still down is let go (the X-ray client would time it out in 1 s).
    if (model_.pedal.pressed()) {
      gui::Action a;
      a.control = "xray.pedal";
      a.summary = "FLUORO_PEDAL released (exit)";
      a.command = client::CommandClient::FluoroPedal(false);
      gui::SetXrayView(model_, &a.command);
      Post(a, now);
      std::this_thread::sleep_for(std::chrono::milliseconds(100));  // let it leave before the writer goes
    }
    if (!o_.screenshot.empty() && !screenshot_done_) Screenshot(o_.screenshot);
    WriteState();
    size_t accepted = 0, rejected = 0, timed_out = 0;
    for (const gui::LogEntry& e : model_.log.entries()) {
      accepted += e.state == gui::CommandState::kAccepted;
      rejected += e.state == gui::CommandState::kRejected;
      timed_out += e.state == gui::CommandState::kTimedOut;
    }
    std::printf("kwsim-gui: %llu frames, %zu commands (%zu accepted, %zu rejected, %zu timed out)",
                static_cast<unsigned long long>(model_.frame), model_.log.entries().size(), accepted, rejected, timed_out);
    if (runner_)
      std::printf("; script: %zu of %zu steps run, %zu failed", runner_->next_step(), runner_->script().steps.size(),
                  runner_->failures());
    std::printf("\n");
    std::fflush(stdout);
    if (runner_ && runner_->failures() > 0) return 1;
    return write_failed_ ? 3 : 0;
  }

  Options o_;
  dds::Participant participant_;
  client::SessionMirror mirror_;
  client::CommandClient commands_;
  dds::Reader<kwsim_XrayImage> images_;
  gl::Window window_;
  std::unique_ptr<gl::Framebuffer> fb_;
  gui::GreyTexture texture_;
  gui::ViewResources res_;
  gui::GuiModel model_;
  std::optional<gui::ScriptRunner> runner_;
  Clock::time_point t0_;
  bool screenshot_done_ = false;
  bool write_failed_ = false;
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"kwsim-gui: the trainee's touch screen (session, wires, X-ray, parameters, FSM, forces, health)"};
  Options o;
  app.add_flag("--headless", o.headless, "a hidden window drawing into an offscreen framebuffer (tests, Xvfb)");
  app.add_option("--width", o.width_px, "window width in pixels (default 1280)")->check(CLI::Range(320, 7680));
  app.add_option("--height", o.height_px, "window height in pixels (default 800)")->check(CLI::Range(240, 4320));
  app.add_option("--monitor", o.monitor, "monitor index (see glfwGetMonitors; default: the window manager's choice)")
      ->check(CLI::Range(0, 16));
  app.add_flag("--fullscreen", o.fullscreen, "full screen on --monitor (the primary one by default)");
  app.add_option("--dds-config", o.dds_config, "Cyclone DDS XML config (default: KWSIM_DDS_CONFIG, else loopback)");
  app.add_option("--duration", o.duration_s, "seconds to run (0: until closed)")->check(CLI::Range(0.0, 1e7));
  app.add_flag("--exit-when-gone", o.exit_when_gone, "exit when the server is gone (after it was seen)");
  app.add_option("--screenshot", o.screenshot, "write a PNG of the screen at exit (or after --frames)");
  app.add_option("--frames", o.frames, "draw this many frames, then write --screenshot and exit")->check(CLI::Range(1, 100000000));
  app.add_option("--script", o.script, "scripted touches, a JSON list of steps (see client/gui/script.h)");
  app.add_option("--state-json", o.state_json, "write the GUI's widget state here after each script step and at exit");
  app.add_option("--client-id", o.client_id, "Command.client_id (default kwsim-gui-<host>-<pid>)");
  app.add_option("--font", o.font, "a TTF font (default DejaVu Sans, else ImGui's own)");
  app.add_option("--font-px", o.font_px, "font size in pixels (default 20)")->check(CLI::Range(10.0, 64.0));
  app.add_option("--nice", o.nice, "scheduling nice value, 0-19 (default 10: yield to a servo on this PC)")->check(CLI::Range(0, 19));
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return 2;
  }
  if (o.client_id.size() > 64) {
    std::fprintf(stderr, "kwsim-gui: --client-id '%s': at most 64 characters\n", o.client_id.c_str());
    return 2;
  }
  std::optional<gui::Script> script;
  if (!o.script.empty()) {
    try {
      script = gui::LoadScript(o.script);
    } catch (const gui::ScriptError& e) {
      std::fprintf(stderr, "kwsim-gui: --script %s\n", e.what());
      return 2;
    }
  }
  if (o.monitor >= 0) {
    try {
      const std::vector<std::string> monitors = gl::ListMonitors();
      if (o.monitor >= static_cast<int>(monitors.size())) {
        std::fprintf(stderr, "kwsim-gui: --monitor %d: GLFW sees %zu monitor(s)%s\n", o.monitor, monitors.size(),
                     monitors.empty() ? "" : ":");
        for (const std::string& line : monitors) std::fprintf(stderr, "  %s\n", line.c_str());
        return 2;
      }
    } catch (const std::exception& e) {
      std::fprintf(stderr, "kwsim-gui: %s\n", e.what());
      return 3;
    }
  }
  // Before the participant: DDS's threads inherit it.
  if (const rt::ReniceResult rn = rt::ReniceProcess(o.nice); rn.failed > 0)
    std::fprintf(stderr, "kwsim-gui: --nice %d: %s\n", o.nice, rn.error.c_str());
  signal(SIGINT, OnSignal);
  signal(SIGTERM, OnSignal);
  std::unique_ptr<Gui> gui;
  try {
    gui = std::make_unique<Gui>(o, std::move(script));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kwsim-gui: %s\n", e.what());
    return 3;
  }
  try {
    return gui->Run();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kwsim-gui: %s\n", e.what());
    return 3;
  }
}
