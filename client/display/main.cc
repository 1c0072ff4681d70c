// kwsim-display: the 3D view of the live session, mono or stereo (app.h).
#include <CLI/CLI.hpp>

#include <cstdio>
#include <stdexcept>
#include <string>

#include "client/display/app.h"
#include "client/gl/window.h"
#include "common/rt/thread_priority.h"

int main(int argc, char** argv) {
  using namespace kwsim;
  using namespace kwsim::display;
  CLI::App app{"kwsim-display: bones, skin, risk structures, driller, wires and the plan in 3D, mono or stereo"};
  DisplayOptions o;
  std::string camera = "surgeon", eye_mm, target_mm, up, stereo = "mono", hide, when = "ready";
  double fov_deg = 35.0, separation_mm = 63.0, convergence_mm = 0.0;
  int phase = 0, nice = rt::kClientNice;
  bool list_monitors = false;
  app.add_option("--camera", camera, "surgeon | ap | lateral | plan-axis (keys 1-4 switch at run time)");
  app.add_option("--camera-eye-mm", eye_mm, "explicit camera: eye x,y,z in world, mm (with --camera-target-mm)");
  app.add_option("--camera-target-mm", target_mm, "explicit camera: target x,y,z in world, mm");
  app.add_option("--camera-up", up, "explicit camera: up vector x,y,z (default +z, or +y when looking along z)");
  app.add_option("--fov-deg", fov_deg, "vertical field of view, degrees (default 35)")->check(CLI::Range(5.0, 120.0));
  app.add_option("--stereo", stereo, "mono | left | right | side-by-side | top-bottom | anaglyph | columns | rows");
  app.add_option("--eye-separation-mm", separation_mm, "stereo: eye separation, mm (default 63)")->check(CLI::Range(0.0, 500.0));
  app.add_option("--convergence-mm", convergence_mm, "stereo: zero-parallax distance, mm (default: camera to target)")
      ->check(CLI::Range(0.0, 100000.0));
  app.add_option("--interleave-phase", phase, "columns/rows: 0 or 1 (which eye the first column/row shows)")
      ->check(CLI::Range(0, 1));
  app.add_flag("--swap-eyes", o.stereo.swap_eyes, "stereo: exchange the eyes");
  app.add_option("--hide", hide, "comma list of skin, risk, tool, wires, plan, overlay");
  app.add_option("--monitor", o.monitor, "monitor index (see --list-monitors)")->check(CLI::Range(-1, 63));
  app.add_flag("--list-monitors", list_monitors, "print the monitors GLFW sees and exit");
  app.add_flag("--fullscreen", o.fullscreen, "fullscreen on --monitor (the primary one by default)");
  app.add_option("--width", o.width_px, "window / output width, pixels (default 1280)")->check(CLI::Range(16, 16384));
  app.add_option("--height", o.height_px, "window / output height, pixels (default 720)")->check(CLI::Range(16, 16384));
  app.add_option("--title", o.title, "window title");
  app.add_flag("--headless", o.headless, "hidden window, offscreen rendering (screenshots, benchmarks)");
  app.add_option("--max-fps", o.max_fps, "frame rate cap when not synchronised to a display (default 60, 0: none)")
      ->check(CLI::Range(0.0, 1000.0));
  app.add_option("--screenshot", o.screenshot, "write the composed output here as PNG once ready, then exit");
  app.add_option("--frames", o.frames, "--screenshot: frames rendered once ready before the shot (default 3)")
      ->check(CLI::Range(1, 100000));
  app.add_option("--screenshot-when", when, "ready (default) | finished (the server's run is over, volume verified)");
  app.add_option("--transition-shots", o.transition_shots_dir, "write one PNG per FsmTransition received into this folder");
  app.add_option("--duration", o.duration_s, "seconds to run (0: until closed)")->check(CLI::Range(0.0, 1e7));
  app.add_flag("--exit-when-gone", o.exit_when_gone, "exit when the server is gone (after it was seen)");
  app.add_option("--wait-s", o.wait_s, "exit 3 when no server is seen within this time (default 30 s)")
      ->check(CLI::Range(0.1, 1e6));
  app.add_option("--dds-config", o.dds_config, "Cyclone DDS XML config (default: KWSIM_DDS_CONFIG, else loopback)");
  app.add_flag("--verbose", o.verbose, "a status line per second on stderr (frame time, chunks uploaded)");
  app.add_option("--stats-json", o.stats_json, "write frame and re-mesh figures here at exit");
  std::string meshes;
  app.add_option("--meshes", meshes,
                 "draw the skin, bones and driller of this scenario file's \"meshes\" block (STL/OBJ/PLY files)");
  app.add_option("--nice", nice, "scheduling nice value, 0-19 (default 10: yield to a servo on this PC)")->check(CLI::Range(0, 19));
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);  // prints the help, or the error naming the option
    return rc == 0 ? 0 : 2;
  }

  try {
    o.preset = ParseCameraPreset(camera);
    if (eye_mm.empty() != target_mm.empty())
      throw std::invalid_argument("--camera-eye-mm and --camera-target-mm go together");
    if (!eye_mm.empty()) {
      o.eye_W = ParseVec3(eye_mm, "--camera-eye-mm") * 1e-3;
      o.target_W = ParseVec3(target_mm, "--camera-target-mm") * 1e-3;
    }
    if (!up.empty()) {
      if (eye_mm.empty()) throw std::invalid_argument("--camera-up needs --camera-eye-mm and --camera-target-mm");
      o.up_W = ParseVec3(up, "--camera-up");
    }
    o.fovy_rad = fov_deg * M_PI / 180.0;
    o.stereo.mode = ParseStereoMode(stereo);
    o.stereo.eye_separation_m = separation_mm * 1e-3;
    o.stereo.convergence_m = convergence_mm * 1e-3;
    o.stereo.interleave_phase = phase;
    o.stereo.ValidateOrThrow();
    o.hide = ParseHide(hide);
    if (when == "ready") o.screenshot_when = ShotWhen::kReady;
    else if (when == "finished") o.screenshot_when = ShotWhen::kFinished;
    else throw std::invalid_argument("--screenshot-when '" + when + "': expected ready or finished");
    if (const auto c = ExplicitCamera(o); c && !c->Valid())
      throw std::invalid_argument("--camera-eye-mm " + eye_mm + " / --camera-target-mm " + target_mm +
                                  ": eye and target coincide or the up vector lies along the view");
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "kwsim-display: %s\n", e.what());
    return 2;
  }
  if (!meshes.empty()) {
    try {
      o.file_meshes = LoadFileMeshes(meshes);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "kwsim-display: --meshes %s: %s\n", meshes.c_str(), e.what());
      return 2;
    }
  }
  if (list_monitors) {
    try {
      for (const std::string& m : gl::ListMonitors()) std::printf("%s\n", m.c_str());
    } catch (const std::exception& e) {
      std::fprintf(stderr, "kwsim-display: %s\n", e.what());
      return 1;
    }
    return 0;
  }
  rt::ReniceProcess(nice);
  return RunDisplay(o);
}
