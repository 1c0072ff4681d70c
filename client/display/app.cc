#include "client/display/app.h"

#include <signal.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "client/core/session_mirror.h"
#include "client/display/overlay.h"
#include "client/display/renderer.h"
#include "client/gl/window.h"
#include "common/dds/participant.h"

namespace kwsim::display {
namespace {

using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

volatile sig_atomic_t g_stop = 0;
void OnSignal(int) { g_stop = 1; }

double MsBetween(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

// What the mirror thread hands to the render thread.
struct HandOff {
  std::mutex mu;
  bool fresh = false;
  MirrorSnapshot snapshot;
  bool clear_chunks = false;  // drop every chunk before uploading `chunks`
  std::vector<ChunkMesh> chunks;
  std::vector<client::Transition> new_transitions;
};

struct RemeshFigures {
  uint64_t batches = 0;  // Update calls (after VoxelEdits)
  double ms_sum = 0.0, ms_max = 0.0;
  uint64_t bricks_sum = 0, bricks_max = 0;  // changed bricks per batch
  uint64_t remeshed_sum = 0;                // brick meshes rebuilt (per surface)
  uint64_t rebuilds = 0;                    // whole volumes
  double rebuild_ms_sum = 0.0, rebuild_ms_max = 0.0;
};

constexpr size_t kRecentTransitions = 6;

class MirrorThread {
 public:
  MirrorThread(const dds::Participant& participant, SurfaceOptions options, HandOff* out)
      : participant_(participant), options_(options), out_(out), thread_([this] { Run(); }) {}
  ~MirrorThread() { Stop(); }
  void Stop() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }
  bool failed() const { return failed_; }
  // Valid after Stop().
  const RemeshFigures& figures() const { return figures_; }
  const std::string& error() const { return error_; }

 private:
  void Run() {
    try {
      Loop();
    } catch (const std::exception& e) {
      error_ = e.what();
      failed_ = true;
    }
  }

  void Loop() {
    client::SessionMirror mirror(participant_);
    SurfaceStore store(options_);
    bool built = false, seen = false;
    while (!stop_) {
      const client::MirrorChanges ch = mirror.Poll(20ms);
      if (ch.server_up) seen = true;
      bool clear = false;
      if (ch.new_session || ch.new_attempt) {
        built = false;
        clear = true;
      }
      if (!built && mirror.scene() && mirror.volume() && mirror.volume_complete()) {
        const auto t0 = Clock::now();
        store.Rebuild(*mirror.volume());
        const double ms = MsBetween(t0, Clock::now());
        ++figures_.rebuilds;
        figures_.rebuild_ms_sum += ms;
        figures_.rebuild_ms_max = std::max(figures_.rebuild_ms_max, ms);
        built = true;
        clear = true;
      } else if (built && !ch.changed_bricks.empty()) {
        const auto t0 = Clock::now();
        const UpdateStats st = store.Update(*mirror.volume(), ch.changed_bricks);
        const double ms = MsBetween(t0, Clock::now());
        ++figures_.batches;
        figures_.ms_sum += ms;
        figures_.ms_max = std::max(figures_.ms_max, ms);
        figures_.bricks_sum += ch.changed_bricks.size();
        figures_.bricks_max = std::max<uint64_t>(figures_.bricks_max, ch.changed_bricks.size());
        figures_.remeshed_sum += st.bricks_remeshed;
      }
      std::vector<ChunkMesh> chunks = store.TakeDirtyChunks();

      MirrorSnapshot s;
      s.liveness = mirror.liveness();
      s.server_seen = seen;
      s.scene = mirror.scene();
      s.X_WV = mirror.volume() ? mirror.volume()->X_WV() : (s.scene ? s.scene->X_WV : Pose{});
      s.X_W_hand = mirror.X_W_hand();
      s.tool = mirror.latest_tool();
      s.status = mirror.status();
      const auto& all = mirror.transitions();
      s.transitions_total = all.size();
      s.recent_transitions.assign(all.end() - static_cast<ptrdiff_t>(std::min(all.size(), kRecentTransitions)), all.end());
      s.hash_check = mirror.last_hash_check();
      s.newest_edit_seq = mirror.newest_edit_seq();
      s.edits_received = mirror.edits_received();
      s.edits_verified = mirror.edits_verified();
      s.volume_complete = mirror.volume_complete();
      s.bricks_received = mirror.bricks_received();
      s.surfaces_built = built;
      s.last_error = mirror.last_error();

      std::lock_guard<std::mutex> lock(out_->mu);
      if (clear) {
        out_->chunks.clear();
        out_->clear_chunks = true;
      }
      std::move(chunks.begin(), chunks.end(), std::back_inserter(out_->chunks));
      const size_t n = std::min(ch.new_transitions, all.size());
      out_->new_transitions.insert(out_->new_transitions.end(), all.end() - static_cast<ptrdiff_t>(n), all.end());
      out_->snapshot = std::move(s);
      out_->fresh = true;
    }
  }

  const dds::Participant& participant_;
  const SurfaceOptions options_;
  HandOff* const out_;
  std::atomic<bool> stop_{false};
  std::atomic<bool> failed_{false};
  std::string error_;
  RemeshFigures figures_;
  std::thread thread_;  // last: starts once the members above exist
};

PresetFrame PresetFrameOf(const MirrorSnapshot& s) {
  PresetFrame f;
  f.X_W_hand = s.X_W_hand;
  if (!s.scene) return f;
  const Pose X_moved = s.X_W_hand * s.scene->X_W_hand.Inverse();
  f.entry_W = X_moved.Apply(s.scene->plan.entry_m);
  f.target_W = X_moved.Apply(s.scene->plan.target_m);
  f.direction_W = X_moved.q * s.scene->plan.direction;
  return f;
}

// The run is over and our volume is the server's final one.
bool Finished(const MirrorSnapshot& s) {
  if (!s.scene || !s.status) return false;
  const kwsim_ServerStatus& st = *s.status;
  return st.phase == kwsim_SERVO_FINISHED && st.session_id == s.scene->session_id &&
         st.attempt_id == s.scene->attempt_id && s.newest_edit_seq == st.edit_seq && s.hash_check.done &&
         s.hash_check.matched && s.hash_check.edit_seq == st.edit_seq;
}

struct Input {
  double scroll = 0.0;
  int preset_key = -1;  // 0..3 for keys 1..4
};

const CameraPreset kPresetKeys[4] = {CameraPreset::kSurgeon, CameraPreset::kAp, CameraPreset::kLateral,
                                     CameraPreset::kPlanAxis};

// Nearest rank: the smallest value with at least p of the values at or below it.
double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  const double rank = std::ceil(p * static_cast<double>(v.size()));
  const size_t k = static_cast<size_t>(std::clamp(rank - 1.0, 0.0, static_cast<double>(v.size() - 1)));
  std::nth_element(v.begin(), v.begin() + static_cast<ptrdiff_t>(k), v.end());
  return v[k];
}

std::string TrianglesText(const std::array<size_t, kSurfaceCount>& t) {
  std::string s;
  for (int i = 0; i < kSurfaceCount; ++i)
    s += (i ? ", " : "") + std::string(ToString(static_cast<Surface>(i))) + " " + std::to_string(t[static_cast<size_t>(i)]);
  return s;
}

}  // namespace

std::optional<Camera> ExplicitCamera(const DisplayOptions& o) {
  if (!o.eye_W || !o.target_W) return std::nullopt;
  Camera c;
  c.eye_W = *o.eye_W;
  c.target_W = *o.target_W;
  c.fovy_rad = o.fovy_rad;
  if (o.up_W) {
    c.up_W = *o.up_W;
  } else {
    const Vec3 f = (c.target_W - c.eye_W).normalized();
    c.up_W = std::abs(f.z()) > std::cos(5.0 * M_PI / 180.0) ? Vec3::UnitY() : Vec3::UnitZ();
  }
  return c;
}

int RunDisplay(const DisplayOptions& o) {
  signal(SIGINT, OnSignal);
  signal(SIGTERM, OnSignal);
  const std::optional<Camera> explicit_camera = ExplicitCamera(o);
  if (explicit_camera && !explicit_camera->Valid()) {
    std::fprintf(stderr, "kwsim-display: --camera-eye-mm, --camera-target-mm and --camera-up do not define a view\n");
    return 2;
  }
  if (!o.transition_shots_dir.empty()) std::filesystem::create_directories(o.transition_shots_dir);

  std::unique_ptr<dds::Participant> participant;
  try {
    participant = std::make_unique<dds::Participant>(dds::ParticipantOptions{dds::DomainFromEnv(0), o.dds_config, "kwsim-display"});
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kwsim-display: %s\n", e.what());
    return 1;
  }
  std::unique_ptr<gl::Window> window;
  try {
    window = std::make_unique<gl::Window>(gl::WindowOptions{.title = o.title,
                                                            .width_px = o.width_px,
                                                            .height_px = o.height_px,
                                                            .visible = !o.headless,
                                                            .monitor = o.monitor,
                                                            .fullscreen = o.fullscreen});
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kwsim-display: %s\n", e.what());
    return 1;
  }
  const std::string renderer_text = window->RendererDescription();
  std::printf("kwsim-display: waiting for kwsim-server (domain %u, %s, %s, %dx%d)\n", participant->domain_id(),
              ToString(o.stereo.mode), renderer_text.c_str(), o.width_px, o.height_px);
  std::fflush(stdout);

  Input input;
  GLFWwindow* handle = window->handle();
  glfwSetWindowUserPointer(handle, &input);
  // Before the overlay's: ImGui's callbacks chain to these.
  glfwSetScrollCallback(handle, [](GLFWwindow* w, double, double dy) {
    static_cast<Input*>(glfwGetWindowUserPointer(w))->scroll += dy;
  });
  glfwSetKeyCallback(handle, [](GLFWwindow* w, int key, int, int action, int) {
    if (action != GLFW_PRESS) return;
    if (key >= GLFW_KEY_1 && key <= GLFW_KEY_4) static_cast<Input*>(glfwGetWindowUserPointer(w))->preset_key = key - GLFW_KEY_1;
    if (key == GLFW_KEY_ESCAPE) glfwSetWindowShouldClose(w, GLFW_TRUE);
  });

  int exit_code = 0;
  std::vector<double> frame_ms;
  uint64_t frames = 0;
  std::array<size_t, kSurfaceCount> triangles{};
  uint64_t chunks_uploaded = 0;
  RemeshFigures remesh;
  uint64_t gone_events = 0;  // the server seen gone (a lease that lapsed, or a stop)
  uint32_t scene_revision = 0;
  {
    std::unique_ptr<Renderer> renderer;
    std::unique_ptr<Overlay> overlay;
    FileMeshIds file_mesh_ids;
    try {
      renderer = std::make_unique<Renderer>();
      if (!o.hide.overlay) overlay = std::make_unique<Overlay>(handle);
      if (o.file_meshes.driller) file_mesh_ids.driller = renderer->AddMesh(*o.file_meshes.driller);
      if (o.file_meshes.skin) file_mesh_ids.skin = renderer->AddMesh(*o.file_meshes.skin);
      for (const auto& b : o.file_meshes.bones) file_mesh_ids.bones.push_back(renderer->AddMesh(b));
    } catch (const std::exception& e) {
      std::fprintf(stderr, "kwsim-display: %s\n", e.what());
      return 1;
    }
    HandOff handoff;
    MirrorThread mirror(*participant, o.surfaces, &handoff);

    std::unique_ptr<gl::Framebuffer> eye_fb[2], out_fb;
    MirrorSnapshot snap;
    std::optional<Camera> camera = explicit_camera;
    std::string camera_name = explicit_camera ? "explicit" : ToString(o.preset);
    std::vector<client::Transition> pending_shots;
    const auto t_start = Clock::now();
    auto t_status = t_start;
    uint64_t status_frames = 0;
    double status_ms_max = 0.0;
    bool announced_up = false, announced_gone = false, announced_built = false;
    uint64_t announced_session = 0;
    int ready_frames = 0;
    int shot_wait = 0;
    double last_x = 0, last_y = 0;
    glfwGetCursorPos(handle, &last_x, &last_y);
    double last_frame_ms = 0.0;

    while (true) {
      const auto t0 = Clock::now();
      glfwPollEvents();
      if (g_stop || window->ShouldClose()) break;
      if (mirror.failed()) {
        mirror.Stop();
        std::fprintf(stderr, "kwsim-display: mirror thread: %s\n", mirror.error().c_str());
        exit_code = 1;
        break;
      }
      // Take the hand-off; upload its chunks before anything is drawn.
      bool clear = false;
      std::vector<ChunkMesh> chunks;
      {
        std::lock_guard<std::mutex> lock(handoff.mu);
        if (handoff.fresh) snap = handoff.snapshot;
        handoff.fresh = false;
        clear = handoff.clear_chunks;
        handoff.clear_chunks = false;
        chunks.swap(handoff.chunks);
        if (!o.transition_shots_dir.empty())
          pending_shots.insert(pending_shots.end(), handoff.new_transitions.begin(), handoff.new_transitions.end());
        handoff.new_transitions.clear();
      }
      if (clear) renderer->ClearChunks();
      for (const ChunkMesh& c : chunks) renderer->Upload(c);

      if (snap.server_seen && !announced_up) {
        announced_up = true;
        std::printf("kwsim-display: server up\n");
        std::fflush(stdout);
      }
      if (snap.liveness == client::Liveness::kGone && announced_up && !announced_gone) {
        announced_gone = true;
        ++gone_events;
        std::printf("kwsim-display: server gone\n");
        std::fflush(stdout);
      }
      if (snap.liveness == client::Liveness::kAlive) announced_gone = false;
      // A restarted server is a new session: say which one the view now shows.
      if (snap.scene && snap.scene->session_id != announced_session) {
        announced_session = snap.scene->session_id;
        std::printf("kwsim-display: session %s (attempt %u)\n", client::HexHash(announced_session).c_str(),
                    snap.scene->attempt_id);
        std::fflush(stdout);
      }
      if (snap.surfaces_built && !announced_built) {
        announced_built = true;
        std::printf("kwsim-display: surfaces built (%s triangles)\n", TrianglesText(renderer->triangles()).c_str());
        std::fflush(stdout);
      }

      // Camera: the preset once the Scene says where things are; keys and mouse.
      if (!camera && snap.scene) camera = PresetCamera(o.preset, PresetFrameOf(snap), o.fovy_rad);
      if (input.preset_key >= 0 && snap.scene) {
        const CameraPreset p = kPresetKeys[input.preset_key];
        camera = PresetCamera(p, PresetFrameOf(snap), camera ? camera->fovy_rad : o.fovy_rad);
        camera_name = ToString(p);
      }
      input.preset_key = -1;
      double cx = 0, cy = 0;
      glfwGetCursorPos(handle, &cx, &cy);
      const int W = o.headless ? o.width_px : window->framebuffer_width_px();
      const int H = o.headless ? o.height_px : window->framebuffer_height_px();
      if (camera && !o.headless && !(overlay && overlay->wants_mouse())) {
        const double dx = cx - last_x, dy = cy - last_y;
        if (glfwGetMouseButton(handle, GLFW_MOUSE_BUTTON_LEFT) == GLFW_PRESS && (dx != 0 || dy != 0)) {
          Orbit(&*camera, 0.005 * dx, 0.005 * dy);
          camera_name = "orbited";
        } else if ((glfwGetMouseButton(handle, GLFW_MOUSE_BUTTON_RIGHT) == GLFW_PRESS ||
                    glfwGetMouseButton(handle, GLFW_MOUSE_BUTTON_MIDDLE) == GLFW_PRESS) &&
                   (dx != 0 || dy != 0)) {
          Pan(&*camera, dx, dy, std::max(1, H));
          camera_name = "panned";
        }
        if (input.scroll != 0.0) Zoom(&*camera, std::pow(0.9, input.scroll));
      }
      input.scroll = 0.0;
      last_x = cx;
      last_y = cy;

      // No ToolState comes while the servo waits to start: the tool is then absent, not late.
      const bool servo_waiting = snap.status && snap.status->phase == kwsim_SERVO_WAITING;
      const bool ready_basic = snap.scene && snap.volume_complete && snap.surfaces_built && camera &&
                               (o.hide.tool || snap.tool.has_value() || servo_waiting);
      const bool ready = ready_basic && (o.screenshot_when == ShotWhen::kReady || Finished(snap));
      if (W > 0 && H > 0) {
        const std::vector<EyeSpec> eyes = EyesOf(o.stereo, W, H);
        for (size_t i = 0; i < eyes.size(); ++i) {
          if (!eye_fb[i]) eye_fb[i] = std::make_unique<gl::Framebuffer>(eyes[i].width_px, eyes[i].height_px);
          eye_fb[i]->Resize(eyes[i].width_px, eyes[i].height_px);
        }
        if (!out_fb) out_fb = std::make_unique<gl::Framebuffer>(W, H);
        out_fb->Resize(W, H);
        const DrawList list = BuildDrawList(snap, o.hide, file_mesh_ids);
        if (overlay) {
          FrameFigures ff{last_frame_ms, renderer->chunks_uploaded(), ToString(o.stereo.mode), camera_name.c_str()};
          overlay->Build(OverlayLines(snap, ff), eyes[0].width_px, eyes[0].height_px);
        }
        for (size_t i = 0; i < eyes.size(); ++i) {
          eye_fb[i]->Bind();
          if (camera) {
            const double c = o.stereo.convergence_m > 0.0 ? o.stereo.convergence_m : camera->distance_m();
            const EyeView ev = MakeEyeView(*camera, eyes[i].offset_m, c, eyes[i].width_px, eyes[i].height_px);
            renderer->DrawEye(&ev, list, o.hide);
          } else {
            renderer->DrawEye(nullptr, list, o.hide);
          }
          if (overlay) overlay->Render();
        }
        renderer->Compose(o.stereo.mode, o.stereo.interleave_phase, *eye_fb[0], eyes.size() > 1 ? eye_fb[1].get() : nullptr,
                          *out_fb);
        if (!o.headless) {
          glBindFramebuffer(GL_READ_FRAMEBUFFER, out_fb->id());
          glBindFramebuffer(GL_DRAW_FRAMEBUFFER, 0);
          glBlitFramebuffer(0, 0, W, H, 0, 0, W, H, GL_COLOR_BUFFER_BIT, GL_NEAREST);
          glBindFramebuffer(GL_FRAMEBUFFER, 0);
          window->SwapBuffers();
        }
        glFinish();
        last_frame_ms = MsBetween(t0, Clock::now());
        frame_ms.push_back(last_frame_ms);
        ++frames;
        ++status_frames;
        status_ms_max = std::max(status_ms_max, last_frame_ms);

        // Files of this frame's output. Transition shots one frame late (the
        // overlay's auto-sized box fits new lines a frame after they appear),
        // and all that are due before the program ends with its screenshot.
        const bool shot_now = ready && !o.screenshot.empty() && ++ready_frames >= o.frames;
        if (ready_basic && !o.transition_shots_dir.empty() && !pending_shots.empty() && (++shot_wait >= 2 || shot_now)) {
          shot_wait = 0;
          const gl::Image image = gl::ReadPixels(out_fb->id(), W, H);
          for (const client::Transition& t : pending_shots) {
            char name[64];
            std::snprintf(name, sizeof name, "transition-%04llu-n%02d.png", static_cast<unsigned long long>(t.seq), t.number);
            const std::string path = (std::filesystem::path(o.transition_shots_dir) / name).string();
            try {
              gl::WritePng(path, image);
            } catch (const std::exception& e) {
              std::fprintf(stderr, "kwsim-display: %s\n", e.what());
              exit_code = 1;
            }
          }
          pending_shots.clear();
        }
        if (shot_now) {
          try {
            gl::WritePng(o.screenshot, gl::ReadPixels(out_fb->id(), W, H));
            std::printf("kwsim-display: wrote %s (%dx%d, %s, after %d frames)\n", o.screenshot.c_str(), W, H,
                        ToString(o.stereo.mode), ready_frames);
          } catch (const std::exception& e) {
            std::fprintf(stderr, "kwsim-display: %s\n", e.what());
            exit_code = 1;
          }
          std::fflush(stdout);
          break;
        }
      }
      if (exit_code != 0) break;

      const auto now = Clock::now();
      const double elapsed_s = std::chrono::duration<double>(now - t_start).count();
      if (o.verbose && now - t_status >= 1s) {
        const double span_s = std::chrono::duration<double>(now - t_status).count();
        std::fprintf(stderr, "kwsim-display: %.1f frames/s, frame max %.1f ms, chunks uploaded %llu (%zu held), bricks %zu, %s\n",
                     static_cast<double>(status_frames) / span_s, status_ms_max,
                     static_cast<unsigned long long>(renderer->chunks_uploaded()), renderer->chunks_held(),
                     snap.bricks_received, snap.tool ? client::ToString(snap.tool->state) : "no ToolState");
        t_status = now;
        status_frames = 0;
        status_ms_max = 0.0;
      }
      const bool want_shot = !o.screenshot.empty();
      if (!snap.server_seen && elapsed_s > o.wait_s) {
        std::fprintf(stderr, "kwsim-display: no kwsim-server seen within %.1f s (domain %u)\n", o.wait_s,
                     participant->domain_id());
        exit_code = 3;
        break;
      }
      if (o.duration_s > 0.0 && elapsed_s >= o.duration_s) {
        if (want_shot) {
          std::fprintf(stderr, "kwsim-display: the %.1f s run ended before the screenshot was ready\n", o.duration_s);
          exit_code = 4;
        }
        break;
      }
      if (o.exit_when_gone && snap.server_seen && snap.liveness == client::Liveness::kGone) {
        if (want_shot) {
          std::fprintf(stderr, "kwsim-display: the server went away before the screenshot was ready\n");
          exit_code = 4;
        }
        break;
      }
      // A cap, also for windows whose swap does not wait for the display (Xvfb, vsync off).
      if (o.max_fps > 0.0)
        std::this_thread::sleep_until(t0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / o.max_fps)));
    }
    triangles = renderer->triangles();
    scene_revision = snap.scene ? snap.scene->revision : 0;
    chunks_uploaded = renderer->chunks_uploaded();
    mirror.Stop();
    remesh = mirror.figures();
  }

  const double mean = frame_ms.empty() ? 0.0 : [&] {
    double s = 0;
    for (double v : frame_ms) s += v;
    return s / static_cast<double>(frame_ms.size());
  }();
  const double p50 = Percentile(frame_ms, 0.5), p95 = Percentile(frame_ms, 0.95);
  const double max = frame_ms.empty() ? 0.0 : *std::max_element(frame_ms.begin(), frame_ms.end());
  std::printf("kwsim-display: %llu frames, frame mean %.2f ms, p50 %.2f, p95 %.2f, max %.2f; chunks uploaded %llu; "
              "re-mesh %llu batches (mean %.2f ms, max %.2f ms), %llu rebuilds\n",
              static_cast<unsigned long long>(frames), mean, p50, p95, max, static_cast<unsigned long long>(chunks_uploaded),
              static_cast<unsigned long long>(remesh.batches), remesh.batches ? remesh.ms_sum / remesh.batches : 0.0,
              remesh.ms_max, static_cast<unsigned long long>(remesh.rebuilds));
  std::fflush(stdout);
  if (!o.stats_json.empty()) {
    nlohmann::json j;
    j["frames"] = frames;
    j["frame_ms"] = {{"mean", mean}, {"p50", p50}, {"p95", p95}, {"max", max}};
    const double batches = static_cast<double>(remesh.batches);
    j["remesh"] = {{"batches", remesh.batches},
                   {"mean_ms", remesh.batches ? remesh.ms_sum / batches : 0.0},
                   {"max_ms", remesh.ms_max},
                   {"bricks_per_batch_mean", remesh.batches ? static_cast<double>(remesh.bricks_sum) / batches : 0.0},
                   {"bricks_per_batch_max", remesh.bricks_max},
                   {"brick_meshes_per_batch_mean", remesh.batches ? static_cast<double>(remesh.remeshed_sum) / batches : 0.0},
                   {"rebuilds", remesh.rebuilds},
                   {"rebuild_mean_ms", remesh.rebuilds ? remesh.rebuild_ms_sum / static_cast<double>(remesh.rebuilds) : 0.0},
                   {"rebuild_max_ms", remesh.rebuild_ms_max}};
    j["chunks_uploaded"] = chunks_uploaded;
    nlohmann::json t;
    for (int i = 0; i < kSurfaceCount; ++i) t[ToString(static_cast<Surface>(i))] = triangles[static_cast<size_t>(i)];
    j["triangles"] = t;
    j["renderer"] = renderer_text;
    j["stereo"] = ToString(o.stereo.mode);
    j["width"] = o.width_px;
    j["height"] = o.height_px;
    j["exit_code"] = exit_code;
    j["scene_revision"] = scene_revision;
    j["server_gone_events"] = gone_events;
    std::ofstream f(o.stats_json);
    f << j.dump(2) << "\n";
    if (!f) {
      std::fprintf(stderr, "kwsim-display: cannot write --stats-json %s\n", o.stats_json.c_str());
      if (exit_code == 0) exit_code = 1;
    }
  }
  return exit_code;
}

}  // namespace kwsim::display
