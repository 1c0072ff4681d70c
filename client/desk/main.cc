// kwsim-desk-device: the haptic device for users without a haptic arm. It
// stands in for the device of `kwsim-server --device remote`: keyboard,
// mouse, a gamepad or a script command velocities; a 1 kHz publisher thread
// integrates them into the control point's pose and sends DeviceInput; the
// DeviceWrench the server sends back is shown as the force and torque a real
// device would render (two orthogonal views, gauges against the limits),
// with the FSM state and the depth from ToolState.
//
// Exit codes: 0 done (quit, --duration, window closed, server gone with
// --exit-when-gone), 1 a script wait timed out, 2 a bad option or script,
// 3 no window or no DDS.
#include <signal.h>
#include <sys/resource.h>

#include <CLI/CLI.hpp>
#include <imgui.h>
#include <imgui_impl_glfw.h>
#include <imgui_impl_opengl3.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "client/core/session_mirror.h"  // state, health and cause names
#include "client/desk/controls.h"
#include "client/desk/glfw_input.h"
#include "client/desk/publisher.h"
#include "client/desk/script.h"
#include "client/desk/server_link.h"
#include "client/desk/ui.h"
#include "client/gl/window.h"
#include "common/dds/endpoint.h"
#include "common/rt/thread_priority.h"

namespace {

using namespace kwsim;
using Clock = std::chrono::steady_clock;

volatile sig_atomic_t g_stop = 0;
void OnSignal(int) { g_stop = 1; }

Vec3 FromIdl(const kwsim_Vec3& v) { return {v.x, v.y, v.z}; }

const char* TissueName(kwsim_TissueLabel t) {
  static const char* kNames[] = {"air", "soft", "cancellous", "cortical", "tendon", "nerve", "vessel", "metal"};
  const int i = static_cast<int>(t);
  return i >= 0 && i < 8 ? kNames[i] : "?";
}

double Seconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

// What the wrench stream showed (DeviceWrench, taken on the main thread).
struct WrenchFigures {
  uint64_t samples = 0;
  kwsim_DeviceWrench last{};
  double max_force_N = 0.0, max_torque_Nm = 0.0;
  // input_seq progression on the server's clock: the rate the server saw.
  uint64_t first_input_seq = 0, last_input_seq = 0;
  uint64_t first_stamp_ns = 0, last_stamp_ns = 0;
  // Device stamp to the server's publication of the wrench that used it
  // (stamp_ns - input_stamp_ns: CLOCK_MONOTONIC, one machine), a bounded sample.
  std::vector<double> latency_ms;
};

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(p * static_cast<double>(v.size() - 1) + 0.5));
  std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
  return v[k];
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"kwsim-desk-device: a keyboard / gamepad / script haptic device for kwsim-server --device remote"};
  std::string device_id = "desk", dds_config, script_path, screenshot;
  bool headless = false, exit_when_gone = false;
  int width = 1280, height = 720, nice = rt::kClientNice, monitor = -1;
  double duration_s = 0.0, rate_hz = 1000.0, home_mm = 5.0, park_mm = 30.0, fps = 0.0, spinup_s = 0.5;
  double mouse_rad_per_px = 0.004;
  desk::Speeds speeds;
  desk::MotionLimits limits;
  app.add_option("--device-id", device_id, "DeviceInput key (default 'desk'; the server takes any, one device per server)");
  app.add_flag("--headless", headless, "hidden window, no keyboard, mouse or gamepad (for --script runs)");
  app.add_option("--width", width, "window width, pixels (default 1280)")->check(CLI::Range(320, 8192));
  app.add_option("--height", height, "window height, pixels (default 720)")->check(CLI::Range(240, 8192));
  app.add_option("--monitor", monitor, "monitor index for the window (default: the window manager's choice)");
  app.add_option("--dds-config", dds_config, "Cyclone DDS XML config (default: KWSIM_DDS_CONFIG, else loopback)");
  app.add_option("--duration", duration_s, "seconds to run (0: until closed or the script quits)")->check(CLI::Range(0.0, 1e7));
  app.add_flag("--exit-when-gone", exit_when_gone, "exit when the server is gone (after it was seen)");
  app.add_option("--script", script_path, "JSON timeline of operator inputs (see client/desk/script.h)");
  app.add_option("--screenshot", screenshot, "write the window as a PNG here at exit");
  app.add_option("--speed-mps", speeds.translate_mps, "translation speed, m/s (default 0.02)")->check(CLI::Range(1e-4, 0.1));
  app.add_option("--advance-mps", speeds.advance_mps, "advance/retract speed along the wire, m/s (default 0.005)")
      ->check(CLI::Range(1e-5, 0.1));
  app.add_option("--rate-radps", speeds.rate_radps, "rotation speed, rad/s (default 0.5)")->check(CLI::Range(1e-3, 2.0));
  app.add_option("--drill-rpm", speeds.drill_rpm, "spindle speed of the trigger, rpm (default 1500: the default scenario's)")
      ->check(CLI::Range(10.0, 30000.0));
  app.add_option("--spinup-s", spinup_s, "spindle ramp from 0 to --drill-rpm and back, s (default 0.5)")
      ->check(CLI::Range(0.0, 10.0));
  app.add_option("--fast", speeds.fast_factor, "speed factor with Shift (default 4)")->check(CLI::Range(1.0, 20.0));
  app.add_option("--fine", speeds.fine_factor, "speed factor with Ctrl (default 0.25)")->check(CLI::Range(0.01, 1.0));
  app.add_option("--home-mm", home_mm, "Home: the wire tip this far before the plan's entry, mm (default 5)")
      ->check(CLI::Range(0.0, 200.0));
  app.add_option("--park-mm", park_mm, "start: the wire tip this far before the entry, mm (default 30)")
      ->check(CLI::Range(0.0, 500.0));
  app.add_option("--rate-hz", rate_hz, "DeviceInput rate, Hz (default 1000; the server calls a device stale after 5 ms)")
      ->check(CLI::Range(1.0, 4000.0));
  app.add_option("--fps", fps, "frames drawn per second (default: the display's with a window, 10 headless)")
      ->check(CLI::Range(0.0, 240.0));
  app.add_option("--nice", nice, "nice value of the window and GL threads (default 10); DDS and the publisher keep theirs")
      ->check(CLI::Range(0, 19));
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);  // prints the message naming the option (or the help)
    return code == 0 ? 0 : 2;
  }
  if (device_id.empty() || device_id.size() > 31) {
    std::fprintf(stderr, "kwsim-desk-device: --device-id '%s': 1 to 31 bytes (DeviceInput.device_id is a string<32>)\n",
                 device_id.c_str());
    return 2;
  }
  if (fps <= 0) fps = headless ? 10.0 : 0.0;  // 0 with a window: every vsync
  limits.rpm_per_s = spinup_s > 0 ? speeds.drill_rpm / spinup_s : 1e9;
  const double speed_scale = speeds.fast_factor;
  limits.max_speed_mps = std::max(limits.max_speed_mps, std::max(speeds.translate_mps, speeds.advance_mps) * speed_scale);
  limits.max_speed_mps = std::min(limits.max_speed_mps, 0.5);  // far below the watchdog's 2 m/s

  std::optional<desk::ScriptRunner> script;
  if (!script_path.empty()) {
    try {
      script.emplace(desk::LoadScript(script_path));
    } catch (const desk::ScriptError& e) {
      std::fprintf(stderr, "kwsim-desk-device: --script %s\n", e.what());
      return 2;
    }
  }
  signal(SIGINT, OnSignal);
  signal(SIGTERM, OnSignal);

  std::unique_ptr<gl::Window> window;
  std::unique_ptr<dds::Participant> participant;
  std::unique_ptr<desk::ServerLink> link;
  std::unique_ptr<desk::DeskPublisher> publisher;
  try {
    participant = std::make_unique<dds::Participant>(
        dds::ParticipantOptions{dds::DomainFromEnv(0), dds_config, "kwsim-desk-device"});
    link = std::make_unique<desk::ServerLink>(*participant);
    desk::PublisherOptions po;
    po.device_id = device_id;
    po.rate_hz = rate_hz;
    po.limits = limits;
    publisher = std::make_unique<desk::DeskPublisher>(*participant, po);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kwsim-desk-device: DDS: %s\n", e.what());
    return 3;
  }
  publisher->Start();
  // The publisher's dds_write shares locks with Cyclone's own threads (the
  // event thread's acknowledgements, the receive threads): one of them
  // preempted by a busy CPU while holding one held a SCHED_FIFO publisher up
  // for 15 ms. They run just below the publisher where that is allowed,
  // else keep the nice value the process started with. Then the main thread
  // yields to the servo, and the GL threads Mesa starts from it inherit that.
  const std::string dds_sched = desk::RaiseThreadsExcept({rt::CurrentThreadId(), publisher->thread_id()}, 60);
  if (setpriority(PRIO_PROCESS, static_cast<id_t>(rt::CurrentThreadId()), nice) != 0)
    std::fprintf(stderr, "kwsim-desk-device: --nice %d: %s\n", nice, std::strerror(errno));
  try {
    window = std::make_unique<gl::Window>(gl::WindowOptions{.title = "kwsim desk device (" + device_id + ")",
                                                            .width_px = width,
                                                            .height_px = height,
                                                            .visible = !headless,
                                                            .monitor = monitor,
                                                            .vsync = !headless});
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kwsim-desk-device: window: %s\n", e.what());
    return 3;
  }
  IMGUI_CHECKVERSION();
  ImGui::CreateContext();
  ImGui::GetIO().IniFilename = nullptr;
  ImGui::StyleColorsDark();
  ImGui_ImplGlfw_InitForOpenGL(window->handle(), !headless);
  ImGui_ImplOpenGL3_Init("#version 330");
  const desk::Layout layout = desk::ComputeLayout(window->framebuffer_width_px(), window->framebuffer_height_px());
  std::printf("kwsim-desk-device: '%s' on domain %u (%s), DeviceInput at %.0f Hz, publisher %s, DDS threads %s; %s\n",
              device_id.c_str(), participant->domain_id(), participant->config_path().c_str(), rate_hz,
              publisher->scheduling().c_str(), dds_sched.c_str(), window->RendererDescription().c_str());
  std::printf("kwsim-desk-device: layout %dx%d: top view %.0f,%.0f %.0fx%.0f, front view %.0f,%.0f %.0fx%.0f, ring %.1f px\n",
              window->framebuffer_width_px(), window->framebuffer_height_px(), layout.top.x, layout.top.y, layout.top.w,
              layout.top.h, layout.front.x, layout.front.y, layout.front.w, layout.front.h, layout.ring_px);
  std::fflush(stdout);

  std::optional<desk::GlfwInput> input;
  if (!headless) input.emplace(window->handle());
  const auto t0 = Clock::now();
  const auto end = duration_s > 0 ? t0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(duration_s))
                                  : Clock::time_point::max();
  desk::OperatorCommand cmd;
  desk::ActionSet script_held;
  uint32_t home_presses = 0;
  bool armed = false, seen = false;
  double free_length_m = 0.0;
  WrenchFigures wf;
  wf.latency_ms.reserve(1 << 16);
  desk::UiModel ui;
  ui.device_id = device_id;
  ui.scheduling = "publisher " + publisher->scheduling();
  auto last_frame = Clock::now() - std::chrono::hours(1);
  auto last_iter = Clock::now();
  auto rate_t = Clock::now();
  uint64_t rate_n = 0;
  Eigen::Vector2d drag = Eigen::Vector2d::Zero();
  int code = 0;
  size_t script_step = ~size_t{0};

  auto draw = [&](int w, int h) {
    ImGui_ImplOpenGL3_NewFrame();
    ImGui_ImplGlfw_NewFrame();
    ImGui::NewFrame();
    const Eigen::Vector2d d = desk::DrawUi(ui, w, h);
    ImGui::Render();
    glViewport(0, 0, w, h);
    glClearColor(0.1f, 0.1f, 0.11f, 1.0f);
    glClear(GL_COLOR_BUFFER_BIT);
    ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());
    return d;
  };
  std::unique_ptr<gl::Framebuffer> offscreen;
  if (headless) offscreen = std::make_unique<gl::Framebuffer>(window->framebuffer_width_px(), window->framebuffer_height_px());

  while (!g_stop && Clock::now() < end) {
    glfwPollEvents();
    if (window->ShouldClose()) break;
    const desk::LinkChanges ch = link->Poll(std::chrono::milliseconds(2));
    const auto now = Clock::now();
    const double dt_s = Seconds(last_iter, now);
    last_iter = now;
    for (const kwsim_DeviceWrench& w : ch.wrenches) {
      ++wf.samples;
      wf.last = w;
      wf.max_force_N = std::max(wf.max_force_N, FromIdl(w.force_N).norm());
      wf.max_torque_Nm = std::max(wf.max_torque_Nm, FromIdl(w.torque_Nm).norm());
      if (w.input_seq > 0) {
        if (wf.first_input_seq == 0) {
          wf.first_input_seq = w.input_seq;
          wf.first_stamp_ns = w.stamp_ns;
        }
        wf.last_input_seq = w.input_seq;
        wf.last_stamp_ns = w.stamp_ns;
        if (wf.latency_ms.size() < wf.latency_ms.capacity())
          wf.latency_ms.push_back(static_cast<double>(static_cast<int64_t>(w.stamp_ns - w.input_stamp_ns)) * 1e-6);
      }
    }
    if (ch.server_up) {
      seen = true;
      std::printf("kwsim-desk-device: server up\n");
    }
    for (const kwsim_FsmTransition& t : ch.transitions)
      std::printf("kwsim-desk-device: #%d %s -> %s (depth %.2f mm)\n", static_cast<int>(t.number),
                  client::ToString(t.from_state), client::ToString(t.to_state), t.depth_m * 1e3);
    if (ch.server_gone) {
      std::printf("kwsim-desk-device: server gone\n");
      if (exit_when_gone && seen) break;
    }
    const desk::PublisherStatus ps = publisher->status();
    const auto& scene = link->plan();
    const auto& tool = link->tool();

    // The planned approach, where the hand is now; the wire's free length.
    if (tool) free_length_m = tool->wire_id > 0 ? tool->wire_free_length_m : 0.0;
    if (scene && tool) {
      const Vec3 entry = link->ToCurrentWorld(scene->entry_m);
      const Vec3 dir = link->DirectionNow(scene->direction).normalized();
      cmd.home_X_W_cp = desk::ApproachPose(entry, dir, home_mm * 1e-3, free_length_m);
      if (!armed) {
        armed = true;
        cmd.place_X_W_cp = desk::ApproachPose(entry, dir, park_mm * 1e-3, free_length_m);
        ++cmd.place_request;
        std::printf("kwsim-desk-device: scene '%s': plan entry (%.1f, %.1f, %.1f) mm along (%.3f, %.3f, %.3f); wire free "
                    "length %.1f mm; publishing from %.0f mm before the entry\n",
                    scene->scenario_name.c_str(), entry.x() * 1e3, entry.y() * 1e3, entry.z() * 1e3, dir.x(), dir.y(),
                    dir.z(), free_length_m * 1e3, park_mm);
      }
    }

    // Operator input: the keys, the gamepad and the script share one path.
    desk::PolledInput in;
    if (input) {
      in = input->Poll(dt_s, drag.x(), drag.y(), mouse_rad_per_px);
      if (in.quit) break;
      if (in.home_pressed) ++home_presses;
    }
    if (script) {
      desk::ScriptWorld w;
      w.now_s = Seconds(t0, now);
      w.scene = armed && ps.published > 0;
      w.trusted = tool && tool->device_health == kwsim_DEVICE_OK;
      w.home_done = home_presses > 0 && ps.motion.home_seen == home_presses && !ps.motion.homing;
      w.state = tool ? client::ToString(tool->state) : "";
      const auto outcome = script->Update(w, &script_held, &home_presses);
      if (script->step() != script_step) {
        script_step = script->step();
        std::printf("kwsim-desk-device: [%7.3f s] %s (state %s)\n", w.now_s, script->Describe().c_str(),
                    w.state.empty() ? "-" : w.state.c_str());
      }
      if (outcome == desk::ScriptRunner::Outcome::kQuit) break;
      if (outcome == desk::ScriptRunner::Outcome::kFailed) {
        std::fprintf(stderr, "kwsim-desk-device: %s\n", script->failure().c_str());
        code = 1;
        break;
      }
    }
    const uint32_t home_request = home_presses;
    const desk::OperatorCommand motion =
        desk::MakeCommand(in.held | script_held, in.analog, speeds, ps.motion.X_W_cp, free_length_m);
    cmd.v_W_mps = motion.v_W_mps;
    cmd.advance_mps = motion.advance_mps;
    cmd.w_W_radps = motion.w_W_radps;
    cmd.pivot_offset_m = motion.pivot_offset_m;
    cmd.drill_rpm = motion.drill_rpm;
    cmd.drill_button = motion.drill_button;
    cmd.lever = motion.lever;
    cmd.home_request = home_request;
    publisher->SetCommand(cmd);

    // The window.
    if (Seconds(rate_t, now) >= 1.0) {
      ui.rate_hz = static_cast<double>(ps.published - rate_n) / Seconds(rate_t, now);
      rate_n = ps.published;
      rate_t = now;
    }
    const bool frame_due = fps <= 0 || Seconds(last_frame, now) >= 1.0 / fps;
    if (frame_due) {
      last_frame = now;
      ui.server_up = link->alive();
      if (scene) {
        ui.peak_force_N = scene->max_force_N;
        ui.peak_torque_Nm = scene->max_torque_Nm;
      }
      if (tool) {
        ui.state = client::ToString(tool->state);
        ui.depth_m = tool->depth_m;
        ui.health = client::ToString(tool->device_health);
        ui.tissue = TissueName(tool->tip_tissue);
        ui.force_limit_N = tool->force_limit_N;
        ui.thrust_N = tool->thrust_N;
        ui.feed_mps = tool->feed_rate_mps;
      }
      ui.force_N = FromIdl(wf.last.force_N);
      ui.torque_Nm = FromIdl(wf.last.torque_Nm);
      ui.max_force_N = wf.max_force_N;
      ui.latency_ms = wf.latency_ms.empty() ? 0.0 : wf.latency_ms.back();
      ui.tool_axis = ps.motion.X_W_cp.q * Vec3::UnitZ();
      ui.tool_placed = ps.motion.placed;
      ui.rpm = ps.motion.rpm;
      ui.drill_button = ps.motion.drill_button;
      ui.lever = ps.motion.lever;
      ui.homing = ps.motion.homing;
      ui.seq = ps.published;
      ui.max_gap_ms = static_cast<double>(ps.max_gap_ns) * 1e-6;
      ui.gaps_over_5ms = ps.gaps_over_5ms;
      ui.gamepad = in.gamepad;
      ui.script = script ? script->Describe() : "";
      ui.note = !seen ? "waiting for kwsim-server (--device remote)" : !armed ? "waiting for the Scene and ToolState" : "";
      const int w = window->framebuffer_width_px(), h = window->framebuffer_height_px();
      if (offscreen) {
        offscreen->Bind();
        draw(w, h);
        glBindFramebuffer(GL_FRAMEBUFFER, 0);
      } else {
        glBindFramebuffer(GL_FRAMEBUFFER, 0);
        drag = draw(w, h);
        window->SwapBuffers();
      }
    }
    if (headless && !frame_due) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    std::fflush(stdout);
  }

  // Let go of everything, so the last samples show a device at rest.
  cmd.v_W_mps = cmd.w_W_radps = Vec3::Zero();
  cmd.advance_mps = 0;
  cmd.drill_button = cmd.lever = false;
  cmd.drill_rpm = 0;
  publisher->SetCommand(cmd);
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  publisher->Stop();
  const desk::PublisherStatus ps = publisher->status();
  const double run_s = Seconds(t0, Clock::now());

  if (!screenshot.empty()) {
    try {
      const int w = window->framebuffer_width_px(), h = window->framebuffer_height_px();
      gl::Framebuffer fb(w, h);
      fb.Bind();
      draw(w, h);
      gl::WritePng(screenshot, gl::ReadPixels(fb.id(), w, h));
      glBindFramebuffer(GL_FRAMEBUFFER, 0);
      std::printf("kwsim-desk-device: screenshot %s (%dx%d)\n", screenshot.c_str(), w, h);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "kwsim-desk-device: --screenshot %s: %s\n", screenshot.c_str(), e.what());
      if (code == 0) code = 3;
    }
  }
  const double span_s = ps.published > 1 ? static_cast<double>(ps.last_stamp_ns - ps.first_stamp_ns) * 1e-9 : 0.0;
  std::printf("kwsim-desk-device: published %llu samples in %.2f s (%.1f Hz over %.2f s of publishing), max gap %.2f ms, "
              "gaps > 2 ms: %llu, > 5 ms: %llu, late wake-ups %llu, write errors %llu; worst wake-up %.2f ms late, "
              "worst dds_write %.2f ms, longest gap ended %.2f s after the first sample\n",
              static_cast<unsigned long long>(ps.published), run_s,
              span_s > 0 ? static_cast<double>(ps.published - 1) / span_s : 0.0, span_s,
              static_cast<double>(ps.max_gap_ns) * 1e-6, static_cast<unsigned long long>(ps.gaps_over_2ms),
              static_cast<unsigned long long>(ps.gaps_over_5ms), static_cast<unsigned long long>(ps.late_wakeups),
              static_cast<unsigned long long>(ps.write_errors), static_cast<double>(ps.max_late_ns) * 1e-6,
              static_cast<double>(ps.max_write_ns) * 1e-6,
              static_cast<double>(ps.worst_gap_at_ns - static_cast<int64_t>(ps.first_stamp_ns)) * 1e-9);
  const double server_span_s = static_cast<double>(wf.last_stamp_ns - wf.first_stamp_ns) * 1e-9;
  std::printf("kwsim-desk-device: wrench %llu samples, max |F| %.3f N, max |T| %.4f N*m; the server read %.1f samples/s; "
              "device stamp to wrench p50 %.2f ms, p99 %.2f ms\n",
              static_cast<unsigned long long>(wf.samples), wf.max_force_N, wf.max_torque_Nm,
              server_span_s > 0 ? static_cast<double>(wf.last_input_seq - wf.first_input_seq) / server_span_s : 0.0,
              Percentile(wf.latency_ms, 0.5), Percentile(wf.latency_ms, 0.99));
  std::fflush(stdout);
  publisher.reset();
  link.reset();
  participant.reset();
  ImGui_ImplOpenGL3_Shutdown();
  ImGui_ImplGlfw_Shutdown();
  ImGui::DestroyContext();
  window.reset();
  return code;
}
