// The DDS layer against real Cyclone DDS on loopback, with a second process
// (kwsim-test-dds-peer) on the other end.
#include <gtest/gtest.h>
#include <time.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <thread>

#include "common/dds/endpoint.h"
#include "tests/common/dds/topic_samples.h"
#include "tests/support/subprocess.h"

namespace kwsim::dds {
namespace {

using namespace std::chrono_literals;
using test::Subprocess;

class DdsLayer : public ::testing::Test {
 protected:
  void SetUp() override {
    domain_ = test::IsolatedDomain();
    participant_ = std::make_unique<Participant>(ParticipantOptions{domain_, "", "test"});
  }
  std::unique_ptr<Subprocess> Peer(std::vector<std::string> args) {
    args.insert(args.begin(), test::BinPath("kwsim-test-dds-peer"));
    auto p = std::make_unique<Subprocess>(args);
    EXPECT_TRUE(p->WaitForLine("ready", 20s)) << "peer did not start: " << p->output();
    return p;
  }
  unsigned domain_ = 0;
  std::unique_ptr<Participant> participant_;
};

// Writes one sample of T to the echo peer and checks that what comes back is
// field for field what was sent. Best-effort topics may drop a sample before
// discovery settles, so the write repeats until the echo arrives.
template <typename T>
void ExpectRoundTrip(const Participant& p, uint32_t seed) {
  SCOPED_TRACE(TopicTraits<T>::kName);
  Writer<T> writer(p);
  Reader<T> reader(p, TopicTraits<T>::kProfile, (std::string(TopicTraits<T>::kName) + "/echo").c_str());
  ASSERT_TRUE(writer.WaitForReaders(1, 20s));
  ASSERT_TRUE(reader.WaitForWriters(1, 20s));
  test::SampleStorage storage;
  T sample;
  test::Fill(&sample, seed, &storage);
  const std::string sent = test::Describe(sample);
  std::string received;
  for (int attempt = 0; attempt < 50 && received.empty(); ++attempt) {
    writer.Write(sample);
    reader.WaitTakeEach([&](const T& s, const SampleInfo&) { received = test::Describe(s); }, 200ms);
  }
  EXPECT_EQ(sent, received);
}

TEST_F(DdsLayer, EveryTopicTypeRoundTripsThroughAnotherProcess) {
  auto peer = Peer({"echo", "60"});
  const Participant& p = *participant_;
  ExpectRoundTrip<kwsim_ToolState>(p, 11);
  ExpectRoundTrip<kwsim_FsmTransition>(p, 12);
  ExpectRoundTrip<kwsim_Scene>(p, 13);
  ExpectRoundTrip<kwsim_VolumeChunk>(p, 14);
  ExpectRoundTrip<kwsim_VoxelEdit>(p, 15);
  ExpectRoundTrip<kwsim_Command>(p, 16);
  ExpectRoundTrip<kwsim_CommandReply>(p, 17);
  ExpectRoundTrip<kwsim_DeviceInput>(p, 18);
  ExpectRoundTrip<kwsim_DeviceWrench>(p, 19);
  ExpectRoundTrip<kwsim_HandPose>(p, 20);
  ExpectRoundTrip<kwsim_XrayRequest>(p, 24);
  ExpectRoundTrip<kwsim_XrayImage>(p, 21);
  ExpectRoundTrip<kwsim_ServerStatus>(p, 22);
  ExpectRoundTrip<kwsim_Assessment>(p, 23);
}

TEST_F(DdsLayer, LateReaderReceivesLatchedSceneAndEveryVolumeChunkKey) {
  Writer<kwsim_Scene> scene_writer(*participant_);
  Writer<kwsim_VolumeChunk> chunk_writer(*participant_);
  test::SampleStorage storage;
  kwsim_Scene scene;
  test::Fill(&scene, 5, &storage);
  scene_writer.Write(scene);
  test::Fill(&scene, 6, &storage);  // a newer scene revision replaces the first
  scene_writer.Write(scene);
  constexpr uint32_t kChunks = 300;
  uint64_t expected_sum = 0;
  for (uint32_t id = 0; id < kChunks; ++id) {
    test::SampleStorage s;
    kwsim_VolumeChunk chunk;
    test::Fill(&chunk, id, &s);
    if (id % 10 == 0) {  // an edited brick: only the last version must survive
      chunk_writer.Write(chunk);
      chunk.brick_hash ^= 0xffff;
    }
    chunk_writer.Write(chunk);
    expected_sum += chunk.brick_hash;
  }
  // The reader process starts only now, after every sample was written.
  auto peer = Peer({"late", "30", std::to_string(kChunks)});
  ASSERT_EQ(peer->Wait(40s), 0);
  EXPECT_NE(peer->output().find("scene=" + test::Describe(scene) + "\n"), std::string::npos) << peer->output();
  EXPECT_NE(peer->output().find("chunks=" + std::to_string(kChunks) + " hashsum=" + std::to_string(expected_sum)),
            std::string::npos)
      << peer->output();
}

TEST_F(DdsLayer, ReliableEventLogLosesNothingOverTenThousandSamples) {
  constexpr int kCount = 10000;
  auto peer = Peer({"count-reliable", std::to_string(kCount), "60"});
  Writer<kwsim_FsmTransition> writer(*participant_);
  ASSERT_TRUE(writer.WaitForReaders(1, 20s));
  kwsim_FsmTransition t;
  test::SampleStorage storage;
  for (int i = 1; i <= kCount; ++i) {
    test::Fill(&t, static_cast<uint32_t>(i), &storage);
    writer.Write(t);
  }
  EXPECT_TRUE(writer.WaitForAcks(30s));
  ASSERT_EQ(peer->Wait(70s), 0);
  EXPECT_NE(peer->output().find("received=10000 in_order=1"), std::string::npos) << peer->output();
}

TEST_F(DdsLayer, BestEffortToolStreamAtOneKilohertzReachesFourSubscriberProcesses) {
  std::vector<std::unique_ptr<Subprocess>> subs;
  for (int i = 0; i < 4; ++i) subs.push_back(Peer({"tool-sub", "6"}));
  Writer<kwsim_ToolState> writer(*participant_);
  ASSERT_TRUE(writer.WaitForReaders(4, 20s));
  constexpr int kSamples = 2000;  // 2 s at 1 kHz, absolute-deadline pacing
  timespec next;
  clock_gettime(CLOCK_MONOTONIC, &next);
  kwsim_ToolState s;
  test::SampleStorage storage;
  for (int i = 1; i <= kSamples; ++i) {
    test::Fill(&s, static_cast<uint32_t>(i), &storage);
    timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    s.stamp_ns = static_cast<uint64_t>(now.tv_sec) * 1000000000ull + static_cast<uint64_t>(now.tv_nsec);
    writer.Write(s);
    next.tv_nsec += 1000000;
    if (next.tv_nsec >= 1000000000) { next.tv_nsec -= 1000000000; ++next.tv_sec; }
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr);
  }
  for (auto& sub : subs) {
    ASSERT_EQ(sub->Wait(20s), 0);
    unsigned long count = 0;
    const auto pos = sub->output().find("count=");
    ASSERT_NE(pos, std::string::npos) << sub->output();
    std::sscanf(sub->output().c_str() + pos, "count=%lu", &count);
    // Keep-last-1 best-effort drops a sample whenever a subscriber is late
    // (by design: only the newest state matters). Four subscribers on a
    // 2-core machine, also under ASan, still get the stream to its end.
    EXPECT_GE(count, kSamples * 3 / 4) << sub->output();
    unsigned long last = 0;
    const auto lpos = sub->output().find("last=");
    ASSERT_NE(lpos, std::string::npos);
    std::sscanf(sub->output().c_str() + lpos, "last=%lu", &last);
    EXPECT_GE(last, static_cast<unsigned long>(kSamples - 5)) << sub->output();
    EXPECT_LE(count, static_cast<unsigned long>(kSamples)) << sub->output();
  }
}

TEST(DdsConfig, MissingConfigFileIsNamedInTheError) {
  try {
    Participant p({test::IsolatedDomain(), "/nonexistent/kwsim-dds.xml", "test"});
    FAIL() << "expected an error";
  } catch (const DdsError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/kwsim-dds.xml"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("does not exist"), std::string::npos) << e.what();
  }
}

TEST(DdsConfig, MalformedConfigFileIsNamedInTheError) {
  const auto dir = std::filesystem::temp_directory_path() / ("kwsim-dds-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::string bad_xml = (dir / "bad.xml").string();
  std::ofstream(bad_xml) << "<CycloneDDS><Domain><General><NoSuchElement>1</NoSuchElement></General></Domain></CycloneDDS>";
  const std::string not_cyclone = (dir / "other.xml").string();
  std::ofstream(not_cyclone) << "<profiles><participant/></profiles>";
  for (const auto& path : {bad_xml, not_cyclone}) {
    try {
      Participant p({test::IsolatedDomain(), path, "test"});
      ADD_FAILURE() << "expected an error for " << path;
    } catch (const DdsError& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    }
  }
  std::filesystem::remove_all(dir);
}

// The lab profile takes each PC's address from KWSIM_DDS_ADDRESS (Cyclone
// expands ${VAR:-default} in its config): with this machine's loopback
// address it is a config Cyclone accepts, unedited; without it the default
// 192.168.10.10, not an address of this machine, is refused.
TEST(DdsConfig, LabProfileIsAcceptedByCycloneWithThisPcsAddress) {
  const std::string path = (std::filesystem::path(KWSIM_SOURCE_DIR) / "deploy/cyclonedds-lab.xml").string();
  ASSERT_TRUE(std::filesystem::is_regular_file(path));
  ASSERT_EQ(setenv("KWSIM_DDS_ADDRESS", "127.0.0.1", 1), 0);
  EXPECT_NO_THROW(Participant p({test::IsolatedDomain(), path, "lab"}));
  ASSERT_EQ(unsetenv("KWSIM_DDS_ADDRESS"), 0);
  EXPECT_THROW(Participant p({test::IsolatedDomain(), path, "lab"}), DdsError)
      << "the default address 192.168.10.10 is not this machine's";
}

}  // namespace
}  // namespace kwsim::dds
