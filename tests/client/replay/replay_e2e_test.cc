// kwsim-record then kwsim-replay, as separate processes on real Cyclone DDS:
// a replayed session gives a client the same FsmTransition sequence and
// the same final volume (hash verified against the replayed ServerStatus)
// as the live one did, at 1x and at 10x, marked as a replay; a replay
// started halfway gives a late joiner the state up to there at once.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "client/core/session_mirror.h"
#include "client/mcap/mcap.h"
#include "client/replay/player.h"
#include "common/dds/endpoint.h"
#include "tests/server/app/server_fixture.h"
#include "tests/support/subprocess.h"

namespace kwsim {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;
using test::Subprocess;

struct Seen {
  std::vector<int> numbers;
  std::vector<uint64_t> seqs;
  uint64_t volume_hash = 0;
  uint64_t status_hash = 0;
  bool hash_matched = false;
  bool replay_flag = false;
  double replay_speed = 0;
  double first_transition_s = -1, last_transition_s = -1;  // wall time since the start
};

// Watches with a fresh participant until `done` says so (or the timeout).
template <typename Done>
Seen Watch(Subprocess* source, Done&& done, std::chrono::seconds timeout) {
  dds::Participant p({dds::DomainFromEnv(0), "", "replay-test-watcher"});
  client::SessionMirror m(p);
  Seen s;
  const auto t0 = Clock::now();
  const auto end = t0 + timeout;
  size_t had = 0;
  while (Clock::now() < end) {
    m.Poll(20ms);
    if (m.transitions().size() != had) {
      const double t = std::chrono::duration<double>(Clock::now() - t0).count();
      if (had == 0) s.first_transition_s = t;
      s.last_transition_s = t;
      had = m.transitions().size();
    }
    if (done(m, *source)) break;
  }
  for (const auto& t : m.transitions()) {
    s.numbers.push_back(t.number);
    s.seqs.push_back(t.seq);
  }
  s.volume_hash = m.volume_hash();
  s.hash_matched = m.last_hash_check().done && m.last_hash_check().matched;
  if (m.status()) {
    s.status_hash = m.status()->volume_hash;
    s.replay_flag = m.status()->replay;
    s.replay_speed = m.status()->replay_speed;
  }
  return s;
}

class ReplayE2E : public test::ServerFixture {
 protected:
  // Records the default procedure (virtual clock: the whole of it in a few
  // seconds of wall time) and what a live client saw of it.
  // realtime: a short real-time run instead (a steady 250 Hz ToolState
  // stream; only the first transitions).
  void RecordSession(bool realtime = false) {
    mcap_ = (dir_ / "session.mcap").string();
    auto rec = std::make_unique<Subprocess>(std::vector<std::string>{
        test::BinPath("kwsim-record"), "-o", mcap_, "--until-server-finished", "--status-interval", "0"});
    ASSERT_TRUE(rec->WaitForLine("kwsim-record: recording", 20s)) << rec->output();
    auto server = realtime ? Server({"--clock", "realtime", "--duration", "5", "--linger", "1"})
                           : Server({"--clock", "virtual", "--linger", "4"});
    live_ = Watch(server.get(), [](const client::SessionMirror& m, Subprocess&) {
      return m.status() && m.status()->phase == kwsim_SERVO_FINISHED && m.last_hash_check().done;
    }, 120s);
    ASSERT_EQ(server->Wait(60s), 0) << server->output();
    ASSERT_EQ(rec->Wait(30s), 0) << rec->output();
    std::printf("[replay] live: %zu transitions, volume hash %016llx (server's %016llx, verified %d)\n",
                live_.numbers.size(), static_cast<unsigned long long>(live_.volume_hash),
                static_cast<unsigned long long>(live_.status_hash), live_.hash_matched);
    if (realtime) {
      ASSERT_GE(live_.numbers.size(), 1u);
    } else {
      ASSERT_EQ(live_.numbers, (std::vector<int>{1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11}));
    }
    ASSERT_TRUE(live_.hash_matched);
    ASSERT_EQ(live_.volume_hash, live_.status_hash);
    ASSERT_FALSE(live_.replay_flag);
  }

  Seen Replay(std::vector<std::string> extra, double* wall_s) {
    std::vector<std::string> args{test::BinPath("kwsim-replay"), mcap_, "--linger", "3", "--status-interval", "0"};
    args.insert(args.end(), extra.begin(), extra.end());
    auto replay = std::make_unique<Subprocess>(args);
    EXPECT_TRUE(replay->WaitForLine("kwsim-replay: ", 20s)) << replay->output();
    const auto t0 = Clock::now();
    const Seen s = Watch(replay.get(), [&](const client::SessionMirror&, Subprocess& r) {
      return r.WaitForLine("kwsim-replay: done", 1ms);
    }, 120s);
    *wall_s = std::chrono::duration<double>(Clock::now() - t0).count();
    EXPECT_EQ(replay->Wait(30s), 0) << replay->output();
    return s;
  }

  std::string mcap_;
  Seen live_;
};

TEST_F(ReplayE2E, AtOneAndTenTimesTheTransitionsAndTheFinalVolumeAreTheLiveOnes) {
  ASSERT_NO_FATAL_FAILURE(RecordSession());
  double wall1 = 0, wall10 = 0;
  const Seen x1 = Replay({"--speed", "1"}, &wall1);
  const Seen x10 = Replay({"--speed", "10"}, &wall10);
  std::printf("[replay] 1x: %zu transitions (first %.2f s, last %.2f s), hash %016llx, verified %d, replay flag %d "
              "speed %.0f; done after %.2f s\n",
              x1.numbers.size(), x1.first_transition_s, x1.last_transition_s,
              static_cast<unsigned long long>(x1.volume_hash), x1.hash_matched, x1.replay_flag, x1.replay_speed, wall1);
  std::printf("[replay] 10x: %zu transitions (first %.2f s, last %.2f s), hash %016llx, verified %d, replay flag %d "
              "speed %.0f; done after %.2f s\n",
              x10.numbers.size(), x10.first_transition_s, x10.last_transition_s,
              static_cast<unsigned long long>(x10.volume_hash), x10.hash_matched, x10.replay_flag, x10.replay_speed,
              wall10);
  for (const Seen* s : {&x1, &x10}) {
    EXPECT_EQ(s->numbers, live_.numbers);
    EXPECT_EQ(s->seqs, live_.seqs);
    EXPECT_EQ(s->volume_hash, live_.volume_hash);
    EXPECT_TRUE(s->hash_matched) << "the replayed ServerStatus' hash matches the volume rebuilt from the replay";
    EXPECT_TRUE(s->replay_flag) << "a replayed ServerStatus says so";
  }
  EXPECT_EQ(x1.replay_speed, 1.0);
  EXPECT_EQ(x10.replay_speed, 10.0);
  // Timing kept: the replay of the recording (the procedure and the
  // recorder's 1.5 s after the finish) takes its length at 1x, a tenth at 10x.
  const mcap::Reader r = mcap::Reader::Open(mcap_);
  const double duration_s = static_cast<double>(r.statistics().message_end_time_ns - r.statistics().message_start_time_ns) * 1e-9;
  std::printf("[replay] %.2f s recorded: replayed in %.2f s at 1x, %.2f s at 10x (from the start to 'done')\n", duration_s,
              wall1, wall10);
  EXPECT_GT(duration_s, 2.0);
  EXPECT_GT(wall1, duration_s * 0.95);
  EXPECT_LT(wall1, duration_s + 2.0);
  EXPECT_GT(wall10, duration_s / 10 * 0.95);
  EXPECT_LT(wall10, duration_s / 10 + 2.0);
}

TEST_F(ReplayE2E, StartedNearTheEndALateJoinerGetsTheWholeStateAtOnce) {
  ASSERT_NO_FATAL_FAILURE(RecordSession());
  const mcap::Reader r = mcap::Reader::Open(mcap_);
  const double duration_s = static_cast<double>(r.statistics().message_end_time_ns - r.statistics().message_start_time_ns) * 1e-9;
  const double start_s = std::max(0.0, duration_s - 0.5);
  double wall = 0;
  const Seen s = Replay({"--start-s", std::to_string(start_s)}, &wall);
  std::printf("[replay] from %.2f of %.2f s: %zu transitions, the first %.2f s and the last %.2f s after the start, "
              "hash verified %d\n", start_s, duration_s, s.numbers.size(), s.first_transition_s, s.last_transition_s,
              s.hash_matched);
  EXPECT_EQ(s.numbers, live_.numbers);
  EXPECT_EQ(s.volume_hash, live_.volume_hash);
  EXPECT_TRUE(s.hash_matched);
  // The history came in the fast-forward, not at its recorded spacing.
  EXPECT_LT(s.last_transition_s - s.first_transition_s, 0.5);
}

TEST_F(ReplayE2E, PauseHoldsTheStreamSeekJumpsAndLoopPlaysTheSessionAgain) {
  ASSERT_NO_FATAL_FAILURE(RecordSession(/*realtime=*/true));
  dds::Participant rp({dds::DomainFromEnv(0), "", "replay-in-process"});
  replay::PlayerOptions o;
  o.loop = true;
  replay::Player player(rp, mcap_, o);
  dds::Participant wp({dds::DomainFromEnv(0), "", "replay-watcher"});
  dds::QosOverrides deep;
  deep.history_depth = 1000;  // every ToolState between two drains, not only the newest
  dds::Reader<kwsim_ToolState> tool_r(wp, dds::QosProfile::kStateStream, dds::TopicTraits<kwsim_ToolState>::kName, deep);
  dds::Reader<kwsim_FsmTransition> fsm_r(wp);
  std::thread runner([&] { player.Run(); });
  size_t tools = 0, transitions = 0;
  auto drain = [&] {
    tool_r.TakeEach([&](const kwsim_ToolState&, const dds::SampleInfo&) { ++tools; });
    fsm_r.TakeEach([&](const kwsim_FsmTransition&, const dds::SampleInfo&) { ++transitions; });
  };
  ASSERT_TRUE(dds::PollUntil([&] { drain(); return tools > 200; }, 10s));  // 0.8 s into the 250 Hz stream
  player.Pause();
  std::this_thread::sleep_for(100ms);  // what was in flight
  drain();
  const size_t at_pause = tools;
  const double pos_pause = player.position_s();
  std::this_thread::sleep_for(600ms);
  drain();
  const size_t during_pause = tools - at_pause;
  const double pos_after = player.position_s();
  player.Resume();
  const bool resumed = dds::PollUntil([&] { drain(); return tools > at_pause + 10; }, 3s);
  // Seek to near the end: the position jumps there at once.
  player.Seek(player.duration_s() - 0.2);
  const bool jumped = dds::PollUntil([&] { return player.position_s() >= player.duration_s() - 0.3; }, 1s);
  // Loop: the writers start over and a reader gets the history again.
  const bool looped = dds::PollUntil([&] { drain(); return player.counts().loops >= 1 && transitions >= 2 * live_.numbers.size(); }, 20s);
  player.Stop();
  runner.join();
  std::printf("[replay] paused at %.3f s: %zu ToolStates in 0.6 s of pause (position %.3f -> %.3f); resumed %d; seek "
              "to the end %d; after %llu loop(s) %zu transitions (%zu live)\n",
              pos_pause, during_pause, pos_pause, pos_after, resumed, jumped,
              static_cast<unsigned long long>(player.counts().loops), transitions, live_.numbers.size());
  EXPECT_EQ(during_pause, 0u);
  EXPECT_EQ(pos_after, pos_pause);
  EXPECT_TRUE(resumed);
  EXPECT_TRUE(jumped);
  EXPECT_TRUE(looped);
  EXPECT_GE(transitions, 2 * live_.numbers.size());
}

}  // namespace
}  // namespace kwsim
