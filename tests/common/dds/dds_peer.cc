// kwsim-test-dds-peer: the other process in the DDS tests. Real Cyclone DDS,
// domain from $KWSIM_DOMAIN, config from $KWSIM_DDS_CONFIG.
//   echo S              every topic type: read kwsim/X, write it back on kwsim/X/echo, for S seconds
//   late S N            join late, wait for Scene and N VolumeChunk keys, print what arrived
//   count-reliable N S  count FsmTransition samples until N arrived or S seconds passed
//   tool-sub S          count ToolState samples for S seconds, print latency figures
// Prints "ready" once its entities exist, results as key=value lines.
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <set>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include "common/dds/endpoint.h"
#include "tests/common/dds/topic_samples.h"

using namespace kwsim::dds;
using Clock = std::chrono::steady_clock;

namespace {

uint64_t NowNs() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<uint64_t>(ts.tv_sec) * 1000000000ull + static_cast<uint64_t>(ts.tv_nsec);
}

template <typename T>
struct Echo {
  Echo(const Participant& p)
      : in(p), out(p, TopicTraits<T>::kProfile, (std::string(TopicTraits<T>::kName) + "/echo").c_str()) {}
  size_t Pump() {
    return in.TakeEach([&](const T& s, const SampleInfo&) { out.Write(s); });
  }
  Reader<T> in;
  Writer<T> out;
};

int RunEcho(const Participant& p, double seconds) {
  std::tuple<Echo<kwsim_ToolState>, Echo<kwsim_FsmTransition>, Echo<kwsim_Scene>, Echo<kwsim_VolumeChunk>,
             Echo<kwsim_VoxelEdit>, Echo<kwsim_Command>, Echo<kwsim_CommandReply>, Echo<kwsim_DeviceInput>,
             Echo<kwsim_DeviceWrench>, Echo<kwsim_HandPose>, Echo<kwsim_XrayRequest>, Echo<kwsim_XrayImage>,
             Echo<kwsim_ServerStatus>, Echo<kwsim_Assessment>>
      echoes{p, p, p, p, p, p, p, p, p, p, p, p, p, p};
  std::printf("ready\n");
  std::fflush(stdout);
  size_t total = 0;
  const auto end = Clock::now() + std::chrono::duration<double>(seconds);
  while (Clock::now() < end) {
    std::apply([&](auto&... e) { ((total += e.Pump()), ...); }, echoes);
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  std::printf("echoed=%zu\n", total);
  return 0;
}

int RunLate(const Participant& p, double seconds, size_t want_chunks) {
  Reader<kwsim_Scene> scene(p);
  Reader<kwsim_VolumeChunk> chunks(p);
  std::printf("ready\n");
  std::fflush(stdout);
  std::string scene_text;
  std::set<uint32_t> keys;
  uint64_t sum = 0;
  const auto end = Clock::now() + std::chrono::duration<double>(seconds);
  while (Clock::now() < end && (scene_text.empty() || keys.size() < want_chunks)) {
    scene.TakeEach([&](const kwsim_Scene& s, const SampleInfo&) { scene_text = kwsim::test::Describe(s); });
    chunks.TakeEach([&](const kwsim_VolumeChunk& c, const SampleInfo&) {
      if (keys.insert(c.brick_id).second) sum += c.brick_hash;
    });
    chunks.Wait(std::chrono::milliseconds(20));
  }
  std::printf("scene=%s\n", scene_text.c_str());
  std::printf("chunks=%zu hashsum=%llu\n", keys.size(), static_cast<unsigned long long>(sum));
  return 0;
}

int RunCountReliable(const Participant& p, size_t want, double seconds) {
  Reader<kwsim_FsmTransition> reader(p);
  std::printf("ready\n");
  std::fflush(stdout);
  std::vector<uint64_t> seqs;
  seqs.reserve(want);
  bool in_order = true;
  const auto end = Clock::now() + std::chrono::duration<double>(seconds);
  while (Clock::now() < end && seqs.size() < want) {
    reader.WaitTakeEach(
        [&](const kwsim_FsmTransition& s, const SampleInfo&) {
          if (!seqs.empty() && s.seq != seqs.back() + 1) in_order = false;
          seqs.push_back(s.seq);
        },
        std::chrono::milliseconds(50));
  }
  std::printf("received=%zu in_order=%d\n", seqs.size(), in_order ? 1 : 0);
  return 0;
}

int RunToolSub(const Participant& p, double seconds) {
  Reader<kwsim_ToolState> reader(p);
  std::printf("ready\n");
  std::fflush(stdout);
  std::vector<double> lat_us;
  lat_us.reserve(static_cast<size_t>(seconds * 2000) + 16);
  uint64_t first = 0, last = 0;
  size_t count = 0;
  const auto end = Clock::now() + std::chrono::duration<double>(seconds);
  while (Clock::now() < end) {
    reader.WaitTakeEach(
        [&](const kwsim_ToolState& s, const SampleInfo&) {
          lat_us.push_back((NowNs() - s.stamp_ns) * 1e-3);
          if (count == 0) first = s.seq;
          last = s.seq;
          ++count;
        },
        std::chrono::milliseconds(20));
  }
  std::sort(lat_us.begin(), lat_us.end());
  auto pct = [&](double q) { return lat_us.empty() ? 0.0 : lat_us[std::min(lat_us.size() - 1, size_t(q * lat_us.size()))]; };
  std::printf("count=%zu first=%llu last=%llu p50_us=%.1f p99_us=%.1f\n", count, static_cast<unsigned long long>(first),
              static_cast<unsigned long long>(last), pct(0.5), pct(0.99));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    if (argc < 3) {
      std::fprintf(stderr, "usage: %s echo|late|count-reliable|tool-sub ARGS\n", argv[0]);
      return 2;
    }
    const std::string mode = argv[1];
    Participant p({DomainFromEnv(0), "", "dds-peer"});
    if (mode == "echo") return RunEcho(p, std::atof(argv[2]));
    if (mode == "late" && argc >= 4) return RunLate(p, std::atof(argv[2]), std::strtoul(argv[3], nullptr, 10));
    if (mode == "count-reliable" && argc >= 4) return RunCountReliable(p, std::strtoul(argv[2], nullptr, 10), std::atof(argv[3]));
    if (mode == "tool-sub") return RunToolSub(p, std::atof(argv[2]));
    std::fprintf(stderr, "unknown mode %s\n", mode.c_str());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kwsim-test-dds-peer: %s\n", e.what());
    return 1;
  }
}
