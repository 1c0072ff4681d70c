// kwsim-display, the 3D view of the session (issue: kwsim-display; DESIGN
// section 7): the bones, the translucent skin, the risk structures, the
// driller and its wire, the wires left in the bone and the plan, in mono or
// stereo (camera.h, stereo.h), from DDS alone through the client library.
//
// Threads:
// - the mirror thread runs SessionMirror::Poll and SurfaceStore's re-meshing
//   (Rebuild when a new attempt's volume is complete, Update with each
//   poll's changed bricks) and hands the rebuilt chunks plus a snapshot of
//   the session (Scene, ToolState, transitions, status, hash check) over
//   under a mutex;
// - the main thread owns the window and GL: at the start of each frame it
//   takes the hand-off, uploads the chunks into VBOs (so a re-meshed chunk
//   is on screen in the next frame), renders each eye into its own
//   framebuffer, composes the output and shows or saves it.
//
// Headless (--headless: a hidden window, offscreen rendering) with
// --screenshot PATH --frames N: once ready — the Scene, the complete volume,
// its surfaces built and uploaded, a ToolState unless the tool is hidden or
// the servo waits to start (ServerStatus phase WAITING: none will come),
// and with --screenshot-when finished also the run over (ServerStatus phase
// FINISHED) with our volume hash checked equal to the server's at its last
// edit — it renders N frames and writes the final composed output (W × H,
// PNG), then exits 0. --transition-shots DIR writes
// transition-<seq>-n<number>.png for each FsmTransition received (once ready).
//
// Exit codes: 0 done (or stopped by a signal, the window closed, the
// duration over, the server gone with --exit-when-gone); 1 a runtime failure
// (no window or GL context, a file not written); 2 a bad option (main.cc);
// 3 no server seen within --wait-s; 4 the run ended before a requested
// screenshot could be taken.
//
// Thread: RunDisplay on the main thread. Not real-time.
#pragma once

#include <optional>
#include <string>

#include "client/display/camera.h"
#include "client/display/scene.h"
#include "client/display/stereo.h"
#include "client/display/surface_store.h"

namespace kwsim::display {

enum class ShotWhen { kReady, kFinished };

struct DisplayOptions {
  // Window.
  std::string title = "kwsim-display";
  int width_px = 1280, height_px = 720;
  int monitor = -1;
  bool fullscreen = false;
  bool headless = false;
  double max_fps = 60.0;  // headless or without vsync; 0: no limit
  // Camera: a preset, or an explicit one in world (eye and target given).
  CameraPreset preset = CameraPreset::kSurgeon;
  std::optional<Vec3> eye_W, target_W;
  std::optional<Vec3> up_W;  // explicit camera: default +z_W, +y_W when the view is within 5° of z
  double fovy_rad = 35.0 * M_PI / 180.0;
  StereoOptions stereo;
  HideFlags hide;
  SurfaceOptions surfaces;
  // Runs.
  std::string screenshot;
  int frames = 3;
  ShotWhen screenshot_when = ShotWhen::kReady;
  std::string transition_shots_dir;
  double duration_s = 0.0;  // 0: until closed
  bool exit_when_gone = false;
  std::string dds_config;
  double wait_s = 30.0;
  bool verbose = false;
  std::string stats_json;
  // --meshes: meshes from files (scene.h FileMeshes), loaded before the window opens.
  FileMeshes file_meshes;
};

// The explicit camera of `o` (eye and target given), with its up resolved.
std::optional<Camera> ExplicitCamera(const DisplayOptions& o);

int RunDisplay(const DisplayOptions& o);

}  // namespace kwsim::display
