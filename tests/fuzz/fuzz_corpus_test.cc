// The committed fuzz corpus through every fuzz entry point (fuzz/fuzz_targets.h)
// in the normal build: no crash, no sanitizer report (under build-asan), no
// broken invariant (those abort), and each seed's outcome as its name says:
// "ok-*" accepted, "bad-*" refused with the documented error, each within 2 s
// and the process under the fuzz runs' 512 MB.
#include <gtest/gtest.h>
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <ostream>
#include <string>
#include <vector>

#include "fuzz/fuzz_targets.h"

namespace kwsim::fuzz {
namespace {

namespace fs = std::filesystem;

struct Target {
  const char* name;
  Outcome (*fn)(std::span<const uint8_t>);
};

// gtest names a failing case by its parameter.
void PrintTo(const Target& t, std::ostream* os) { *os << t.name; }

double PeakRss_MB() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_maxrss) / 1024.0;  // ru_maxrss is in KiB on Linux
}

std::vector<uint8_t> ReadBytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::vector<uint8_t>(std::istreambuf_iterator<char>(in), {});
}

class FuzzCorpus : public ::testing::TestWithParam<Target> {};

TEST_P(FuzzCorpus, EverySeedBehavesAsNamed) {
  const Target t = GetParam();
  const fs::path dir = fs::path(KWSIM_SOURCE_DIR) / "fuzz" / "corpus" / t.name;
  ASSERT_TRUE(fs::is_directory(dir)) << dir;
  std::vector<fs::path> seeds;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_regular_file()) seeds.push_back(e.path());
  std::sort(seeds.begin(), seeds.end());
  int ok = 0, bad = 0;
  for (const fs::path& p : seeds) {
    const std::vector<uint8_t> bytes = ReadBytes(p);
    const auto start = std::chrono::steady_clock::now();
    const Outcome o = t.fn(bytes);
    // Seeds are small: seconds on one means unbounded work (as /dev/zero for a data file was).
    const double elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    EXPECT_LT(elapsed_s, 2.0) << p;
    // The fuzz runs' memory bound (deploy/kwsim.sh fuzz: -rss_limit_mb=512): a seed that makes
    // the process touch more (a 61-byte MCAP chunk once zero-filled a 600 MB buffer) fails here too.
    EXPECT_LT(PeakRss_MB(), 512.0) << p;
    const std::string name = p.filename().string();
    if (name.starts_with("ok-")) {
      ++ok;
      EXPECT_EQ(o, Outcome::kAccepted) << p << " should be accepted";
    } else if (name.starts_with("bad-")) {
      ++bad;
      EXPECT_EQ(o, Outcome::kRejected) << p << " should be refused";
    }
  }
  std::printf("%s: %zu seeds, %d ok-, %d bad-\n", t.name, seeds.size(), ok, bad);
  // The corpus must keep valid and invalid examples of each format.
  EXPECT_GE(ok, 1);
  EXPECT_GE(bad, 1);
  EXPECT_GE(seeds.size(), 5u);
}

INSTANTIATE_TEST_SUITE_P(Targets, FuzzCorpus,
                         ::testing::Values(Target{"scenario", FuzzScenario}, Target{"volume", FuzzVolume},
                                           Target{"validate", FuzzValidate}, Target{"mcap", FuzzMcap},
                                           Target{"chunk", FuzzChunk}),
                         [](const ::testing::TestParamInfo<Target>& i) { return std::string(i.param.name); });

}  // namespace
}  // namespace kwsim::fuzz
