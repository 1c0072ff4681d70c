// CT import time: a 512 x 512 x 400 DICOM series (16-bit CT, 0.5 mm
// isotropic, a 60 mm sphere of 1200 HU in −1000 HU air) made once with
// `plastimatch synth --output-dicom` into a directory (argument 1, default
// /tmp/kwsim-ct-bench/dcm; generated when missing, ~1 min), then read with
// ReadVolumeFile: GDCM header pass over every file, sort and spacing checks,
// pixel decode, HU → density (DRR map) and labels, bricking into a Volume.
// The page cache is warm after the first of the runs (the median is
// reported): this is the reader's cost, not the disk's.
// Target: import_512x512x400_ms <= 10000 (ASSUMPTION: a CT should load in
// well under the time a user waits for the session to start).
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "bench/support/report.h"
#include "common/volume/volume_io.h"

int main(int argc, char** argv) {
  namespace fs = std::filesystem;
  using namespace kwsim;
  const fs::path dir = argc > 1 ? fs::path(argv[1]) : fs::path("/tmp/kwsim-ct-bench/dcm");
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    const std::string cmd = "plastimatch synth --pattern sphere --center \"0 0 0\" --radius 60 --origin \"-127.75 -127.75 "
                            "-99.75\" --spacing \"0.5 0.5 0.5\" --dim \"512 512 400\" --background -1000 --foreground 1200 "
                            "--output-type short --filenames-without-uids --output-dicom " + dir.string() + " >/dev/null 2>&1";
    if (std::system(cmd.c_str()) != 0) {
      std::fprintf(stderr, "kwsim-bench-ct-import: plastimatch synth failed (is plastimatch installed?)\n");
      return 1;
    }
  }
  std::vector<double> ms;
  Eigen::Vector3i dims = Eigen::Vector3i::Zero();
  int64_t stored = 0;
  for (int run = 0; run < 3; ++run) {
    const auto t0 = std::chrono::steady_clock::now();
    const volume::Volume v = volume::ReadVolumeFile(dir);
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    dims = v.dims_vox();
    stored = v.stored_brick_count();
  }
  if (dims != Eigen::Vector3i(512, 512, 400)) {
    std::fprintf(stderr, "kwsim-bench-ct-import: read %d x %d x %d, expected 512 x 512 x 400\n", dims.x(), dims.y(), dims.z());
    return 1;
  }
  bench::Report("ct_import", "import_512x512x400_ms", bench::Quantile(ms, 0.5), "ms", "<=10000");
  bench::Report("ct_import", "import_first_run_ms", ms.front(), "ms");
  bench::Report("ct_import", "stored_bricks", static_cast<double>(stored), "count");
  return 0;
}
