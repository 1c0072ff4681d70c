// kwsim-xray: X-ray images from the voxel model. Today the batch mode
// (no server): a volume file or the embedded phantom, a C-arm pose, a PNG.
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
#include "client/xray/look.h"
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
  app.add_option("-o,--output", output, "the image: a .png file, or a .dcm file (DICOM, modality RF)")->required();
  CLI11_PARSE(app, argc, argv);
  rt::ReniceProcess(nice);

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
