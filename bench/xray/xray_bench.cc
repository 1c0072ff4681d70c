// kwsim-bench-xray: DRR cost on the default phantom (issue: kwsim-xray):
// ms per 512 x 512 and 1024 x 1024 AP image on every core (target 512:
// <= 66 ms, i.e. 15 images/s), and per lateral 512 image (the longest rays).
#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <thread>
#include <vector>

#include "bench/support/report.h"
#include "client/xray/carm.h"
#include "client/xray/drr.h"
#include "common/volume/phantom.h"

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
  bench::Report("xray", "drr_512_ms", TimeMs(xray::MakeProjector(g, vol.X_WV()), vol, threads, runs), "ms", "<=66");
  g.columns = g.rows = 1024;
  bench::Report("xray", "drr_1024_ms", TimeMs(xray::MakeProjector(g, vol.X_WV()), vol, threads, runs), "ms");
  g.columns = g.rows = 512;
  g.angles = xray::ParsePose("lateral");
  bench::Report("xray", "drr_512_lateral_ms", TimeMs(xray::MakeProjector(g, vol.X_WV()), vol, threads, runs), "ms",
                "<=66");
  return 0;
}
