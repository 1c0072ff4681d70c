// `plastimatch probe` (Debian 1.9.4, /usr/bin/plastimatch; ITK's NRRD and
// MetaImage readers) as an independent reader of exported volumes: values at
// voxel indices or world points (mm), and the world position plastimatch
// gives each. Test-only.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "common/math/spatial.h"
#include "tests/support/subprocess.h"

namespace kwsim::test {

inline constexpr const char* kPlastimatch = "/usr/bin/plastimatch";

inline bool HavePlastimatch() { return std::filesystem::exists(kPlastimatch); }

struct ProbeSample {
  Vec3 index = Vec3::Zero();     // continuous voxel index
  Vec3 world_mm = Vec3::Zero();  // plastimatch's world position
  double value = 0.0;
};

// One probe run; `points` are "i j k" (by_index) or "x y z" mm. Returns one
// sample per point, empty (and *log set) when plastimatch failed.
inline std::vector<ProbeSample> PlastimatchProbe(const std::filesystem::path& file, const std::vector<Vec3>& points,
                                                 bool by_index, std::string* log = nullptr) {
  std::string list;
  char buf[128];
  for (const Vec3& p : points) {
    std::snprintf(buf, sizeof buf, "%s%.9f %.9f %.9f", list.empty() ? "" : ";", p.x(), p.y(), p.z());
    list += buf;
  }
  ::setenv("OMP_NUM_THREADS", "1", 1);  // probe needs no thread pool (CI has 2 cores)
  Subprocess p({kPlastimatch, "probe", by_index ? "-i" : "-l", list, file.string()});
  const int rc = p.Wait(std::chrono::seconds(60));
  if (log) *log = p.output();
  std::vector<ProbeSample> out;
  if (rc != 0) return out;
  // "   0:    1.00,    2.00,    3.00;    9.84,   24.47,   36.00; 320.999998"
  std::istringstream lines(p.output());
  std::string line;
  while (std::getline(lines, line)) {
    ProbeSample s;
    if (std::sscanf(line.c_str(), " %*d: %lf, %lf, %lf; %lf, %lf, %lf; %lf", &s.index.x(), &s.index.y(), &s.index.z(),
                    &s.world_mm.x(), &s.world_mm.y(), &s.world_mm.z(), &s.value) == 7) {
      out.push_back(s);
    }
  }
  if (out.size() != points.size()) out.clear();
  return out;
}

}  // namespace kwsim::test
