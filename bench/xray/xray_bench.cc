// kwsim-bench-xray: DRR cost on the default phantom (issue: kwsim-xray):
// ms per 512 x 512 and 1024 x 1024 AP image on every core (target 512:
// <= 66 ms, i.e. 15 images/s), and per lateral 512 image (the longest rays).
//
// Against plastimatch (issue "X-ray client"; tests/client/xray/
// plastimatch_test.cc shows the two agree): the same phantom exported as
// MetaImage HU (WriteMetaImage kHounsfield) to a temporary directory and
// rendered by `plastimatch drr -A cpu -i exact` in the same 512 x 512 AP
// geometry (the mapping of the test: -n d, --vup -v, -r/-z/-c column
// first). drr_plastimatch_512_ms is plastimatch's own render time: its
// printed "Total time" (drr_render_volume: the projection set-up, the
// OpenMP ray casting on every core, the image write) less its printed
// "I/O time" (the image write), i.e. without reading the volume file and
// its HU → attenuation pass, as drr_512_ms is ours without building the
// volume (it includes our μ table). The median of the same number of runs.
// drr_speedup_vs_plastimatch = plastimatch ms / drr_512_ms (target >= 3).
// drr_plastimatch_512_ncc: that both rendered the same image (its last
// run's against ours under its water-like μ, target >= 0.99), so that the
// time is for the same work. Without /usr/bin/plastimatch all three are
// skipped, with a note on stderr.

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "bench/support/report.h"
#include "client/xray/carm.h"
#include "client/xray/drr.h"
#include "common/volume/phantom.h"
#include "common/volume/volume_io.h"

namespace {

double TimeMs(const kwsim::xray::Projector& pr, const kwsim::volume::Volume& vol, int threads, int runs) {
  std::vector<double> ms;
  for (int r = 0; r < runs; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    const auto img = kwsim::xray::RenderLineIntegrals(pr, vol, {}, kwsim::xray::AttenuationModel{}, threads);
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    if (img.value.empty()) std::fprintf(stderr, "empty image\n");
  }
  return kwsim::bench::Quantile(ms, 0.5);
}

constexpr const char* kPlastimatch = "/usr/bin/plastimatch";

std::string Triple(const kwsim::Vec3& v, double scale) {
  char buf[128];
  std::snprintf(buf, sizeof buf, "%.9g %.9g %.9g", v.x() * scale, v.y() * scale, v.z() * scale);
  return buf;
}

// The number after `key` in plastimatch's output ("Total time: 1.23 secs").
std::optional<double> After(const std::string& text, const std::string& key) {
  const size_t at = text.rfind(key);
  if (at == std::string::npos) return std::nullopt;
  char* end = nullptr;
  const double v = std::strtod(text.c_str() + at + key.size(), &end);
  if (end == text.c_str() + at + key.size()) return std::nullopt;
  return v;
}

struct PlastimatchRun {
  double ms = 0.0;           // median render time
  std::vector<float> image;  // the last run's line integrals, in nepers, our pixel order
};

// plastimatch drr of `mha` in geometry `g` (see the top comment), `runs`
// times, or empty with the reason on stderr.
std::optional<PlastimatchRun> RunPlastimatch(const std::filesystem::path& mha, const kwsim::xray::CArmGeometry& g,
                                             const kwsim::xray::Projector& pr, const std::filesystem::path& dir,
                                             int runs) {
  char cmd[2048];
  std::snprintf(cmd, sizeof cmd,
                "%s drr -A cpu -i exact -P preprocess -t raw -r '%d %d' -z '%.9g %.9g' -c '%.9g %.9g' --sad %.9g "
                "--sid %.9g -n '%s' --vup '%s' -o '%s' -O '%s' '%s' 2>&1",
                kPlastimatch, g.columns, g.rows, g.detector_width_m * 1e3, g.detector_height_m * 1e3,
                0.5 * g.columns - 0.5, 0.5 * g.rows - 0.5, g.source_isocentre_m * 1e3, g.source_detector_m * 1e3,
                Triple(pr.d_W, 1.0).c_str(), Triple(-pr.v_W, 1.0).c_str(), Triple(g.isocentre_W, 1e3).c_str(),
                (dir / "drr").c_str(), mha.c_str());
  std::vector<double> ms;
  for (int r = 0; r < runs; ++r) {
    FILE* pipe = popen(cmd, "r");
    if (pipe == nullptr) {
      std::fprintf(stderr, "kwsim-bench-xray: cannot run %s\n", kPlastimatch);
      return std::nullopt;
    }
    std::string out;
    char buf[4096];
    size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, pipe)) > 0) out.append(buf, n);
    const int status = pclose(pipe);
    const auto total_s = After(out, "Total time:"), io_s = After(out, "I/O time:");
    if (status != 0 || !total_s || !io_s) {
      std::fprintf(stderr, "kwsim-bench-xray: plastimatch drr failed (status %d), output:\n%s\n", status, out.c_str());
      return std::nullopt;
    }
    ms.push_back((*total_s - *io_s) * 1e3);
  }
  PlastimatchRun run;
  run.ms = kwsim::bench::Quantile(ms, 0.5);
  // float32 columns fastest, row 0 at the top, ∫μ dl / 10 (its drr.cxx).
  run.image.assign(static_cast<size_t>(g.columns) * static_cast<size_t>(g.rows), 0.0f);
  std::ifstream in(dir / "drr0000.raw", std::ios::binary);
  in.read(reinterpret_cast<char*>(run.image.data()), static_cast<std::streamsize>(run.image.size() * sizeof(float)));
  if (in.gcount() != static_cast<std::streamsize>(run.image.size() * sizeof(float))) {
    std::fprintf(stderr, "kwsim-bench-xray: plastimatch wrote no %s\n", (dir / "drr0000.raw").c_str());
    return std::nullopt;
  }
  for (float& v : run.image) v *= 10.0f;
  return run;
}

// Normalised cross-correlation of two images of one size.
double Ncc(const std::vector<float>& a, const std::vector<float>& b) {
  double ma = 0, mb = 0;
  for (size_t k = 0; k < a.size(); ++k) ma += a[k], mb += b[k];
  ma /= static_cast<double>(a.size());
  mb /= static_cast<double>(b.size());
  double sab = 0, saa = 0, sbb = 0;
  for (size_t k = 0; k < a.size(); ++k) {
    sab += (a[k] - ma) * (b[k] - mb);
    saa += (a[k] - ma) * (a[k] - ma);
    sbb += (b[k] - mb) * (b[k] - mb);
  }
  return saa > 0 && sbb > 0 ? sab / std::sqrt(saa * sbb) : 0.0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"kwsim-bench-xray: DRR cost on the default phantom"};
  bool quick = false;
  app.add_flag("--quick", quick, "one run per figure");
  CLI11_PARSE(app, argc, argv);
  using namespace kwsim;
  const volume::Volume vol = volume::BuildHandPhantom(volume::PhantomParams{});
  const int threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const int runs = quick ? 1 : 3;
  xray::CArmGeometry g;
  g.isocentre_W = vol.ToWorld(0.5 * vol.extent_m());
  bench::Report("xray", "drr_threads", threads, "count");
  const double drr_512_ms = TimeMs(xray::MakeProjector(g, vol.X_WV()), vol, threads, runs);
  bench::Report("xray", "drr_512_ms", drr_512_ms, "ms", "<=66");
  if (!vol.X_WV().q.isApprox(Quat::Identity())) {
    // plastimatch's ray tracer ignores a volume's direction cosines.
    std::fprintf(stderr, "kwsim-bench-xray: the phantom is rotated in world: plastimatch figures skipped\n");
  } else if (!std::filesystem::exists(kPlastimatch)) {
    std::fprintf(stderr,
                 "kwsim-bench-xray: %s is missing: drr_plastimatch_512_ms and drr_speedup_vs_plastimatch "
                 "skipped (deploy/kwsim.sh setup installs plastimatch)\n",
                 kPlastimatch);
  } else {
    char tmpl[] = "/tmp/kwsim-bench-xray-XXXXXX";
    if (mkdtemp(tmpl) == nullptr) {
      std::fprintf(stderr, "kwsim-bench-xray: no temporary directory: plastimatch figures skipped\n");
    } else {
      const std::filesystem::path dir(tmpl);
      const std::filesystem::path mha = dir / "phantom.mha";
      volume::WriteMetaImage(vol, mha, volume::VolumeFileEncoding::kHounsfield);
      const xray::Projector pr = xray::MakeProjector(g, vol.X_WV());
      const auto pm = RunPlastimatch(mha, g, pr, dir, runs);
      std::filesystem::remove_all(dir);
      if (pm) {
        bench::Report("xray", "drr_plastimatch_512_ms", pm->ms, "ms");
        bench::Report("xray", "drr_speedup_vs_plastimatch", pm->ms / drr_512_ms, "x", ">=3");
        // The same work: plastimatch's image against ours (its μ is 0.22 cm²/g
        // for every tissue, so the model here is that one; see the test).
        xray::AttenuationModel water_like;
        water_like.soft_tissue_cm2_per_g = water_like.bone_cm2_per_g = 0.22;
        const auto ours = xray::RenderLineIntegrals(pr, vol, {}, water_like, threads);
        bench::Report("xray", "drr_plastimatch_512_ncc", Ncc(ours.value, pm->image), "ncc", ">=0.99");
      }
    }
  }
  g.columns = g.rows = 1024;
  bench::Report("xray", "drr_1024_ms", TimeMs(xray::MakeProjector(g, vol.X_WV()), vol, threads, runs), "ms");
  g.columns = g.rows = 512;
  g.angles = xray::ParsePose("lateral");
  bench::Report("xray", "drr_512_lateral_ms", TimeMs(xray::MakeProjector(g, vol.X_WV()), vol, threads, runs), "ms",
                "<=66");
  return 0;
}
