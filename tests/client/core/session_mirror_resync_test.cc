// The session mirror's repair for a reliable reader left short of bricks
// (MirrorOptions::volume_stall_resync): when bricks are missing and no chunk
// came for the wait, the chunk reader is made anew, the wait doubles each
// try, a brick delivered again changes nothing, and a complete volume stops
// the tries. Against a scripted server in this process (real Cyclone DDS on
// loopback): the test writes the Scene, ServerStatus and chunks itself, so it
// can leave a brick out.
#include <gtest/gtest.h>

#include <array>
#include <chrono>
#include <cstring>
#include <vector>

#include "client/core/session_mirror.h"
#include "common/dds/endpoint.h"
#include "common/dds/topics.h"
#include "common/volume/volume.h"
#include "tests/support/subprocess.h"

namespace kwsim {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

TEST(VolumeResyncDue, OnlyWhenBricksAreMissingTheServerIsAliveNotHeldAndTheWaitIsOver) {
  EXPECT_TRUE(client::VolumeResyncDue(true, true, false, 2s, 2s));
  EXPECT_TRUE(client::VolumeResyncDue(true, true, false, 5s, 2s));
  EXPECT_FALSE(client::VolumeResyncDue(true, true, false, 1999ms, 2s));
  EXPECT_FALSE(client::VolumeResyncDue(false, true, false, 5s, 2s));  // nothing missing
  EXPECT_FALSE(client::VolumeResyncDue(true, false, false, 5s, 2s));  // server gone: its history is gone too
  EXPECT_FALSE(client::VolumeResyncDue(true, true, true, 5s, 2s));    // held for a new session's Scene
  EXPECT_FALSE(client::VolumeResyncDue(true, true, false, 5s, 0s));   // turned off
}

// A server of three bricks (24 × 8 × 8 voxels of 0.5 mm) that writes what the test says.
class ScriptedServer {
 public:
  explicit ScriptedServer(unsigned domain)
      : p_({domain, "", "scripted-server"}),
        scene_w_(p_),
        chunk_w_(p_),
        status_w_(p_, dds::TopicTraits<kwsim_ServerStatus>::kProfile, dds::TopicTraits<kwsim_ServerStatus>::kName,
                  {.history_depth = 0, .liveliness_lease_ns = 500'000'000}) {}

  void WriteSceneAndStatus() {
    kwsim_Scene s{};
    s.schema_version = 4;
    s.session_id = kSession;
    s.attempt_id = 1;
    s.revision = 1;
    std::snprintf(s.scenario_name, sizeof s.scenario_name, "three bricks");
    s.volume.dims[0] = 24;
    s.volume.dims[1] = 8;
    s.volume.dims[2] = 8;
    s.volume.voxel_size_m = 0.5e-3;
    s.volume.stored_bricks = 3;
    s.volume.volume_pose.orientation.w = 1.0;
    s.hand_pose.orientation.w = 1.0;
    s.plan.direction.z = 1.0;
    scene_w_.Write(s);
    kwsim_ServerStatus st{};
    st.session_id = kSession;
    st.attempt_id = 1;
    status_w_.Write(st);
  }
  // Brick `id` filled with cortical bone of a density that names it.
  void WriteBrick(uint32_t id) {
    std::array<volume::Voxel, volume::kBrickVoxels> vox;
    vox.fill(volume::MakeVoxel(volume::Tissue::kCortical, 1.5 + 0.1 * id));
    std::vector<uint8_t> bytes = volume::Volume::EncodeBrickVoxels(vox);
    kwsim_VolumeChunk c{};
    c.brick_id = id;
    c.attempt_id = 1;
    c.edit_seq = 0;
    c.raw_bytes = static_cast<uint32_t>(volume::kBrickRawBytes);
    c.compression = kwsim_COMPRESSION_ZSTD;
    c.brick_hash = volume::Volume::HashBrickVoxels(vox);
    c.data._buffer = bytes.data();
    c.data._length = c.data._maximum = static_cast<uint32_t>(bytes.size());
    c.data._release = false;
    chunk_w_.Write(c);
  }
  bool WaitForMirror() { return chunk_w_.WaitForReaders(1, 20s) && status_w_.WaitForReaders(1, 20s); }

 private:
  static constexpr uint64_t kSession = 0x5eed;
  dds::Participant p_;
  dds::Writer<kwsim_Scene> scene_w_;
  dds::Writer<kwsim_VolumeChunk> chunk_w_;
  dds::Writer<kwsim_ServerStatus> status_w_;
};

double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

TEST(SessionMirrorResync, AMissingBrickRenewsTheChunkReaderWithAWaitThatDoublesAndACompleteVolumeStopsIt) {
  const unsigned domain = test::IsolatedDomain();
  ScriptedServer server(domain);
  dds::Participant p({domain, "", "mirror"});
  client::SessionMirror m(p, {.recent_tool_samples = 10, .volume_stall_resync = 400ms});
  ASSERT_TRUE(server.WaitForMirror());
  server.WriteSceneAndStatus();
  server.WriteBrick(0);
  server.WriteBrick(1);  // brick 2 left out

  std::vector<Clock::time_point> resyncs;
  std::vector<int32_t> changed_after_first_resync;
  Clock::time_point last_brick_at{};
  const auto poll_for = [&](Clock::duration d) {
    for (const auto end = Clock::now() + d; Clock::now() < end;) {
      const client::MirrorChanges ch = m.Poll(10ms);
      if (!ch.changed_bricks.empty()) last_brick_at = Clock::now();
      if (!resyncs.empty())
        changed_after_first_resync.insert(changed_after_first_resync.end(), ch.changed_bricks.begin(),
                                          ch.changed_bricks.end());
      if (ch.volume_resync) resyncs.push_back(Clock::now());
    }
  };
  poll_for(2500ms);
  ASSERT_TRUE(m.volume());
  EXPECT_EQ(m.bricks_received(), 2u);
  EXPECT_EQ(m.bricks_missing(), 1u);
  // First try 0.4 s after the last chunk, the next 0.8 s after that (then 1.6 s: beyond this window).
  ASSERT_EQ(resyncs.size(), 2u) << "tries at 0.4 s and 0.8 s after the last brick, then 1.6 s later";
  const double first_s = Seconds(resyncs[0] - last_brick_at), second_s = Seconds(resyncs[1] - resyncs[0]);
  std::printf("[resync] first try %.2f s after the last brick (wait 0.4 s), second %.2f s later (wait 0.8 s)\n",
              first_s, second_s);
  EXPECT_GE(first_s, 0.39);
  EXPECT_LT(first_s, 0.9);
  EXPECT_GE(second_s, 0.79);
  EXPECT_LT(second_s, 1.4);
  // The renewed readers were sent bricks 0 and 1 again: nothing changed.
  EXPECT_TRUE(changed_after_first_resync.empty()) << changed_after_first_resync.size() << " bricks re-applied";
  EXPECT_EQ(m.volume_resyncs(), 2u);

  // The brick comes: the volume is complete and the tries stop.
  server.WriteBrick(2);
  poll_for(2s);
  EXPECT_TRUE(m.volume_complete());
  EXPECT_EQ(m.bricks_missing(), 0u);
  EXPECT_EQ(m.volume_resyncs(), 2u) << "no try once nothing is missing";
  ASSERT_TRUE(m.volume());
  // Brick 2's density as written (1.7 g/cc), at a voxel centre inside it.
  EXPECT_NEAR(m.volume()->DensityAt_gcc(Vec3(10.25e-3, 2.25e-3, 2.25e-3)), 1.7, 1e-3);
}

TEST(SessionMirrorResync, TurnedOffItNeverRenewsTheReader) {
  const unsigned domain = test::IsolatedDomain();
  ScriptedServer server(domain);
  dds::Participant p({domain, "", "mirror"});
  client::SessionMirror m(p, {.recent_tool_samples = 10, .volume_stall_resync = 0ms});
  ASSERT_TRUE(server.WaitForMirror());
  server.WriteSceneAndStatus();
  server.WriteBrick(0);
  uint64_t flagged = 0;
  for (const auto end = Clock::now() + 1500ms; Clock::now() < end;) flagged += m.Poll(10ms).volume_resync ? 1 : 0;
  EXPECT_EQ(m.bricks_missing(), 2u);
  EXPECT_EQ(flagged, 0u);
  EXPECT_EQ(m.volume_resyncs(), 0u);
}

}  // namespace
}  // namespace kwsim
