// kwsim-xray: X-ray images from the voxel model.
// - Batch mode (-o, no server): a volume file or the embedded phantom, a
//   C-arm pose, a PNG or DICOM file.
// - Live mode (--live): a C-arm on the server's session over DDS: shots,
//   pulsed fluoroscopy and image requests, published as XrayImage.
#include <signal.h>

#include <CLI/CLI.hpp>
#include <opencv2/imgcodecs.hpp>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "client/xray/carm.h"
#include "client/xray/dicom.h"
#include "client/xray/drr.h"
#include "client/xray/live.h"
#include "client/xray/look.h"
#include "common/dds/participant.h"
#include "common/rt/thread_priority.h"
#include "common/volume/phantom.h"
#include "common/volume/volume_io.h"

namespace {

bool ParseMm3(const std::string& text, kwsim::Vec3* out) {
  double x, y, z;
  char tail;
  if (std::sscanf(text.c_str(), "%lf,%lf,%lf%c", &x, &y, &z, &tail) != 3) return false;
  *out = kwsim::Vec3(x, y, z) * 1e-3;
  return out->allFinite();
}

volatile sig_atomic_t g_stop = 0;
void OnSignal(int) { g_stop = 1; }

}  // namespace

int main(int argc, char** argv) {
  using namespace kwsim;
  CLI::App app{"kwsim-xray: digitally reconstructed radiographs of the voxel model (batch mode)"};
  std::string volume_arg = "default", pose_arg = "ap", output, isocentre_arg;
  int size = 512, threads = 0, nice = rt::kClientNice;
  double sdd_mm = 1000.0, sid_mm = 750.0, detector_mm = 200.0;
  xray::LookOptions look;
  app.add_option("--volume", volume_arg, "volume file (.mha/.mhd/.nrrd) or 'default' (the embedded phantom)");
  app.add_option("--pose", pose_arg, "ap | pa | lateral | oblique | LAO/RAO/CRAN/CAUD<deg>,... e.g. LAO30,CRAN10");
  app.add_option("--size", size, "detector pixels a side (default 512)")->check(CLI::Range(16, 4096));
  app.add_option("--sdd-mm", sdd_mm, "source-detector distance, mm (default 1000)");
  app.add_option("--sid-mm", sid_mm, "source-isocentre distance, mm (default 750)");
  app.add_option("--detector-mm", detector_mm, "detector width and height, mm (default 200)");
  app.add_option("--isocentre-mm", isocentre_arg, "isocentre x,y,z in world, mm (default: the volume's centre)");
  app.add_flag("--invert", look.invert, "bone dark, as many C-arm monitors show it");
  app.add_option("--noise", look.noise, "quantum noise, sigma of the intensity at I0 (e.g. 0.01)")->check(CLI::Range(0.0, 1.0));
  app.add_option("--blur-px", look.focal_blur_px, "focal-spot blur, Gaussian sigma in pixels")->check(CLI::Range(0.0, 20.0));
  app.add_option("--vignetting", look.vignetting, "intensity lost at the corners (0-0.9)")->check(CLI::Range(0.0, 0.9));
  app.add_option("--threads", threads, "worker threads (default: every core)")->check(CLI::Range(0, 64));
  app.add_option("--nice", nice, "scheduling nice value, 0-19 (default 10: yield to a servo on this PC)")
      ->check(CLI::Range(0, 19));
  app.add_option("-o,--output", output, "batch mode: the image, a .png file or a .dcm file (DICOM, modality RF)");
  bool live = false, exit_when_gone = false;
  double duration_s = 0.0, shot_exposure_ms = 50.0, pulse_ms = 10.0, fluoro_rate_hz = 15.0;
  std::string source_id = "xray-1", save_dir, dds_config;
  app.add_flag("--live", live, "live mode: a C-arm on the server's session over DDS (XRAY_SHOT, FLUORO_PEDAL, XrayRequest)");
  app.add_option("--source-id", source_id, "live: this client's XrayImage key (default xray-1)");
  app.add_option("--fluoro-rate", fluoro_rate_hz, "live: pulsed fluoroscopy images per second (default 15)")
      ->check(CLI::Range(0.5, 60.0));
  app.add_option("--shot-exposure-ms", shot_exposure_ms, "live: exposure counted per shot, ms (default 50)")
      ->check(CLI::Range(0.0, 10000.0));
  app.add_option("--pulse-ms", pulse_ms, "live: exposure counted per fluoroscopy pulse, ms (default 10)")
      ->check(CLI::Range(0.0, 1000.0));
  app.add_option("--save-dir", save_dir, "live: write every shot here as <label>.png and <label>.dcm");
  app.add_option("--duration", duration_s, "live: seconds to run (0: until Ctrl-C)")->check(CLI::Range(0.0, 1e7));
  app.add_flag("--exit-when-gone", exit_when_gone, "live: exit when the server is gone (after it was seen)");
  app.add_option("--dds-config", dds_config, "live: Cyclone DDS XML config (default: KWSIM_DDS_CONFIG, else loopback)");
  CLI11_PARSE(app, argc, argv);
  rt::ReniceProcess(nice);
  if (live == !output.empty()) {
    std::fprintf(stderr, "kwsim-xray: give either -o FILE (batch mode) or --live\n");
    return 2;
  }
  if (live) {
    xray::LiveOptions lo;
    lo.source_id = source_id;
    lo.geometry.source_detector_m = sdd_mm * 1e-3;
    lo.geometry.source_isocentre_m = sid_mm * 1e-3;
    lo.geometry.detector_width_m = lo.geometry.detector_height_m = detector_mm * 1e-3;
    lo.geometry.columns = lo.geometry.rows = size;
    if (!isocentre_arg.empty()) {
      Vec3 iso;
      if (!ParseMm3(isocentre_arg, &iso)) {
        std::fprintf(stderr, "kwsim-xray: --isocentre-mm '%s': expected x,y,z in mm\n", isocentre_arg.c_str());
        return 2;
      }
      lo.isocentre_W = iso;
    }
    lo.look = look;
    lo.exposure = {shot_exposure_ms * 1e-3, pulse_ms * 1e-3};
    lo.fluoro_rate_hz = fluoro_rate_hz;
    lo.threads = threads;
    lo.save_dir = save_dir;
    signal(SIGINT, OnSignal);
    signal(SIGTERM, OnSignal);
    try {
      dds::Participant participant({dds::DomainFromEnv(0), dds_config, "kwsim-xray"});
      xray::LiveXray x(participant, lo);
      std::printf("kwsim-xray: live as '%s' (%dx%d, SDD %.0f mm, SID %.0f mm, fluoroscopy %.1f /s)\n", source_id.c_str(),
                  size, size, sdd_mm, sid_mm, fluoro_rate_hz);
      std::fflush(stdout);
      const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(duration_s);
      bool seen = false, up = false;
      uint64_t images = 0;
      while (!g_stop && (duration_s <= 0 || std::chrono::steady_clock::now() < end)) {
        x.Step(std::chrono::milliseconds(50));
        const auto live_now = x.mirror().liveness();
        // Each change is told, as the other clients do: an operator (or a
        // test) sees the server go and come back.
        if (live_now == client::Liveness::kAlive && !up) {
          seen = up = true;
          std::printf("kwsim-xray: server up\n");
          std::fflush(stdout);
        } else if (live_now == client::Liveness::kGone && up) {
          up = false;
          std::printf("kwsim-xray: server gone\n");
          std::fflush(stdout);
        }
        if (exit_when_gone && seen && live_now == client::Liveness::kGone) break;
        if (x.figures().images != images) {
          images = x.figures().images;
          const auto& c = x.counters();
          std::printf("kwsim-xray: image %llu (shots %u, fluoroscopy frames %u, %.1f s, exposure %.2f s)\n",
                      static_cast<unsigned long long>(images), c.shots, c.fluoro_frames, c.fluoro_time_s,
                      c.exposure_time_s);
          std::fflush(stdout);
        }
      }
      const auto& f = x.figures();
      std::printf("kwsim-xray: %llu images (%llu shots, %llu fluoroscopy frames, %llu requests, %llu rejected; "
                  "%llu shots and frames traced in full, the others only where the volume changed), "
                  "render mean %.1f ms, max %.1f ms\n",
                  static_cast<unsigned long long>(f.images), static_cast<unsigned long long>(f.shots),
                  static_cast<unsigned long long>(f.fluoro_frames), static_cast<unsigned long long>(f.requests),
                  static_cast<unsigned long long>(f.rejected), static_cast<unsigned long long>(f.full_renders), f.images ? f.render_ms_sum / static_cast<double>(f.images) : 0.0,
                  f.render_ms_max);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "kwsim-xray: %s\n", e.what());
      return 3;
    }
    return 0;
  }

  const std::filesystem::path out_path(output);
  const bool dicom = out_path.extension() == ".dcm";
  if (out_path.extension() != ".png" && !dicom) {
    std::fprintf(stderr, "kwsim-xray: -o %s: the output must be a .png or .dcm file\n", output.c_str());
    return 2;
  }
  xray::CArmGeometry g;
  try {
    g.angles = xray::ParsePose(pose_arg);
    g.source_detector_m = sdd_mm * 1e-3;
    g.source_isocentre_m = sid_mm * 1e-3;
    g.detector_width_m = g.detector_height_m = detector_mm * 1e-3;
    g.columns = g.rows = size;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kwsim-xray: --pose: %s\n", e.what());
    return 2;
  }
  std::optional<volume::Volume> vol;
  try {
    vol.emplace(volume_arg == "default" ? volume::BuildHandPhantom(volume::PhantomParams{})
                                        : volume::ReadVolumeFile(volume_arg));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kwsim-xray: --volume %s: %s\n", volume_arg.c_str(), e.what());
    return 2;
  }
  g.isocentre_W = vol->ToWorld(0.5 * vol->extent_m());
  if (!isocentre_arg.empty() && !ParseMm3(isocentre_arg, &g.isocentre_W)) {
    std::fprintf(stderr, "kwsim-xray: --isocentre-mm '%s': expected x,y,z in mm\n", isocentre_arg.c_str());
    return 2;
  }
  xray::Projector pr;
  try {
    // The volume's frame stands in for the hand frame (the phantom's is H).
    pr = xray::MakeProjector(g, vol->X_WV());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kwsim-xray: %s\n", e.what());
    return 2;
  }
  const int n = threads > 0 ? threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const auto t0 = std::chrono::steady_clock::now();
  const xray::LineIntegralImage img = xray::RenderLineIntegrals(pr, *vol, {}, xray::AttenuationModel{}, n);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  const cv::Mat picture = xray::Fluoroscopy8(img, look);
  if (dicom) {
    try {
      xray::XrayDicomInfo info;
      info.geometry = g;
      info.series_description = "kwsim-xray " + xray::FormatPose(g.angles);
      xray::WriteXrayDicom(out_path, picture, info);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "kwsim-xray: -o %s: %s\n", output.c_str(), e.what());
      return 3;
    }
  } else if (!cv::imwrite(output, picture)) {
    std::fprintf(stderr, "kwsim-xray: -o %s: could not write the file\n", output.c_str());
    return 3;
  }
  std::printf("kwsim-xray: %s %dx%d (%s, SDD %.0f mm, SID %.0f mm, detector %.0f mm) in %.0f ms on %d threads -> %s\n",
              volume_arg.c_str(), size, size, xray::FormatPose(g.angles).c_str(), sdd_mm, sid_mm, detector_mm, ms, n,
              output.c_str());
  return 0;
}
