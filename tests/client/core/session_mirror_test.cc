// The client library's session mirror against a real kwsim-server process on
// loopback DDS: a late joiner gets every transition in order and the
// server's volume (hash checked) after the whole procedure, after a RESET and
// after a LOAD_SCENARIO; a mirror that stays follows every attempt live; a
// killed server is seen gone within 1 s and a restarted one as a new session.
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <vector>

#include "client/core/command_client.h"
#include "client/core/session_mirror.h"
#include "common/dds/endpoint.h"
#include "common/dds/topics.h"
#include "tests/server/app/server_fixture.h"
#include "tests/support/subprocess.h"

namespace kwsim {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;
using test::Subprocess;

class SessionMirrorE2E : public test::ServerFixture {
 protected:
  // Polls until `done` holds or the timeout passes.
  static bool PollUntil(client::SessionMirror& m, const std::function<bool()>& done, std::chrono::milliseconds timeout) {
    const auto end = Clock::now() + timeout;
    while (!done()) {
      if (Clock::now() > end) return false;
      m.Poll(20ms);
    }
    return true;
  }
  static std::vector<int> Numbers(const client::SessionMirror& m) {
    std::vector<int> n;
    for (const auto& t : m.transitions()) n.push_back(t.number);
    return n;
  }
  // A fresh participant and mirror that joins now; returns once its volume
  // is verified against the server's hash (or the timeout passed).
  struct Joiner {
    std::unique_ptr<dds::Participant> p;
    std::unique_ptr<client::SessionMirror> m;
  };
  Joiner Join(const char* name, size_t transitions, uint32_t attempt) {
    Joiner j;
    j.p = std::make_unique<dds::Participant>(dds::ParticipantOptions{domain_, "", name});
    j.m = std::make_unique<client::SessionMirror>(*j.p);
    auto& m = *j.m;
    EXPECT_TRUE(PollUntil(
        m,
        [&] {
          return m.scene() && m.scene()->attempt_id == attempt && m.transitions().size() >= transitions &&
                 m.last_hash_check().done && m.last_hash_check().matched && m.volume_complete();
        },
        40s))
        << name << ": scene " << (m.scene() ? m.scene()->attempt_id : 0) << ", " << m.transitions().size()
        << " transitions, bricks " << m.bricks_received() << ", hash check done " << m.last_hash_check().done
        << " matched " << m.last_hash_check().matched << ", error '" << m.last_error() << "'";
    return j;
  }
};

const std::vector<int> kProcedure = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11};

std::vector<int> Repeat(int times) {
  std::vector<int> v;
  for (int i = 0; i < times; ++i) v.insert(v.end(), kProcedure.begin(), kProcedure.end());
  return v;
}

TEST_F(SessionMirrorE2E, LateJoinersGetEveryTransitionAndTheServersVolumeAfterTheProcedureResetAndLoad) {
  auto server = Server({"--clock", "virtual", "--linger", "120"});
  ASSERT_TRUE(server->WaitForLine("serving DDS", 60s)) << server->output();

  // 1. Join after the whole default procedure.
  auto first = Join("late-1", 11, 1);
  auto& m1 = *first.m;
  EXPECT_EQ(Numbers(m1), kProcedure);
  for (size_t i = 0; i < m1.transitions().size(); ++i) {
    EXPECT_EQ(m1.transitions()[i].seq, i + 1);
    EXPECT_EQ(m1.transitions()[i].attempt_id, 1u);
  }
  EXPECT_EQ(m1.transition_gaps(), 0u);
  ASSERT_TRUE(m1.status().has_value());
  EXPECT_EQ(m1.volume_hash(), m1.status()->volume_hash);
  EXPECT_EQ(m1.brick_hash_failures(), 0u) << m1.last_error();
  EXPECT_EQ(m1.scene()->schema_version, kwsim_SCHEMA_VERSION);
  // Holes exist: the pristine phantom hashes differently.
  const uint64_t pristine = volume::BuildHandPhantom(sim::LoadScenarioFile(scenario_).phantom).ContentHash();
  EXPECT_NE(m1.volume_hash(), pristine);
  const uint64_t drilled_hash = m1.volume_hash();
  std::printf("[mirror] late joiner: %zu transitions, %zu bricks, hash %s (pristine %s)\n", m1.transitions().size(),
              m1.bricks_received(), client::HexHash(drilled_hash).c_str(), client::HexHash(pristine).c_str());

  // 2. RESET: the lingering server runs the procedure again (attempt 2).
  client::CommandClient commands(*first.p, "mirror-test");
  const auto reset = commands.Send(client::CommandClient::Reset(), 5s);
  ASSERT_TRUE(reset.ok()) << reset.error << (reset.reply ? reset.reply->reason : "");
  ASSERT_TRUE(server->WaitForLine("serving DDS", 60s)) << server->output();
  // The mirror that stayed saw the new attempt and follows it to the end.
  ASSERT_TRUE(PollUntil(
      m1, [&] { return m1.scene()->attempt_id == 2 && m1.transitions().size() == 22 && m1.last_hash_check().matched &&
                       m1.last_hash_check().edit_seq > 0 && m1.status() && m1.status()->attempt_id == 2 &&
                       m1.newest_edit_seq() == m1.status()->edit_seq; },
      40s))
      << "attempt " << m1.scene()->attempt_id << ", " << m1.transitions().size() << " transitions";
  EXPECT_EQ(m1.volume_hash(), m1.status()->volume_hash);
  EXPECT_EQ(m1.volume_hash(), drilled_hash);  // the same procedure drills the same holes
  auto second = Join("late-2", 22, 2);
  EXPECT_EQ(Numbers(*second.m), Repeat(2));
  EXPECT_EQ(second.m->transitions()[11].attempt_id, 2u);
  EXPECT_EQ(second.m->transitions().back().seq, 22u);
  EXPECT_EQ(second.m->volume_hash(), second.m->status()->volume_hash);

  // 3. LOAD_SCENARIO (the same file): attempt 3 on a new model, same session.
  const auto load = commands.Send(client::CommandClient::LoadScenario(scenario_), 30s);
  ASSERT_TRUE(load.ok()) << load.error << (load.reply ? load.reply->reason : "");
  ASSERT_TRUE(server->WaitForLine("serving DDS", 60s)) << server->output();
  auto third = Join("late-3", 33, 3);
  EXPECT_EQ(Numbers(*third.m), Repeat(3));
  EXPECT_EQ(third.m->scene()->session_id, first.m->scene()->session_id);
  EXPECT_EQ(third.m->volume_hash(), third.m->status()->volume_hash);
  EXPECT_EQ(third.m->volume_hash(), drilled_hash);
  EXPECT_EQ(third.m->transition_gaps(), 0u);
  std::printf("[mirror] after RESET and LOAD_SCENARIO: %zu transitions over 3 attempts, hash %s\n",
              third.m->transitions().size(), client::HexHash(third.m->volume_hash()).c_str());
  server->Kill(SIGTERM);
  EXPECT_EQ(server->Wait(20s), 0) << server->output();
}

// A mirror that is there from the start sees every VoxelEdit: their removed
// bone adds up to the server's own count, and their hashes check out.
TEST_F(SessionMirrorE2E, ALiveMirrorVerifiesTheEditsAndTheirRemovedBoneAddsUpToTheServers) {
  dds::Participant p({domain_, "", "live"});
  client::SessionMirror m(p);
  const std::string summary = (dir_ / "summary.json").string();
  auto server = Server({"--clock", "virtual", "--linger", "30", "--summary-json", summary});
  ASSERT_TRUE(server->WaitForLine("serving DDS", 60s));
  ASSERT_TRUE(PollUntil(m, [&] { return m.transitions().size() == 11 && m.status() && m.status()->edit_seq > 0 &&
                                        m.newest_edit_seq() == m.status()->edit_seq && m.last_hash_check().matched; },
                        40s));
  server->Kill(SIGTERM);
  ASSERT_EQ(server->Wait(20s), 0);
  std::ifstream in(summary);
  const auto j = nlohmann::json::parse(in);
  const double server_mm3 = j["removed_bone_mm3"].get<double>();
  std::printf("[mirror] live: %llu VoxelEdits (%llu verified), bone removed %.4f mm^3 (server %.4f mm^3)\n",
              static_cast<unsigned long long>(m.edits_received()), static_cast<unsigned long long>(m.edits_verified()),
              m.removed_bone_m3() * 1e9, server_mm3);
  EXPECT_GT(server_mm3, 1.0);
  EXPECT_NEAR(m.removed_bone_m3() * 1e9, server_mm3, 1e-6 * server_mm3);
  EXPECT_EQ(m.edits_received(), m.status()->edit_seq);  // none lost
  EXPECT_GT(m.edits_verified(), 0u);
  EXPECT_EQ(j["volume_hash"].get<std::string>(), client::HexHash(m.volume_hash()));
}

TEST_F(SessionMirrorE2E, AKilledServerIsGoneWithinOneSecondAndARestartIsANewSession) {
  auto server = Server({"--clock", "virtual", "--linger", "60"});
  ASSERT_TRUE(server->WaitForLine("serving DDS", 60s));
  auto j = Join("watcher", 11, 1);
  auto& m = *j.m;
  ASSERT_EQ(m.liveness(), client::Liveness::kAlive);
  const uint64_t session = m.scene()->session_id;

  const auto killed = Clock::now();
  server->Kill(SIGKILL);
  ASSERT_TRUE(PollUntil(m, [&] { return m.liveness() == client::Liveness::kGone; }, 5s));
  const double gone_after_s = std::chrono::duration<double>(Clock::now() - killed).count();
  std::printf("[mirror] SIGKILLed server seen gone after %.3f s\n", gone_after_s);
  EXPECT_LE(gone_after_s, 1.0);
  EXPECT_EQ(m.transitions().size(), 11u);  // what was seen stays for the instructor

  auto again = Server({"--clock", "virtual", "--linger", "60"});
  ASSERT_TRUE(again->WaitForLine("serving DDS", 60s));
  bool new_session = false, back = false;
  const auto end = Clock::now() + 40s;
  while (Clock::now() < end && !(new_session && back && m.transitions().size() == 11 && m.last_hash_check().matched)) {
    const auto ch = m.Poll(20ms);
    new_session |= ch.new_session;
    back |= ch.server_up;
  }
  EXPECT_TRUE(new_session);
  EXPECT_TRUE(back);
  EXPECT_EQ(m.liveness(), client::Liveness::kAlive);
  EXPECT_EQ(m.transitions().size(), 11u);
  EXPECT_TRUE(m.last_hash_check().matched) << m.last_error();
  EXPECT_NE(m.scene()->session_id, session);
  EXPECT_EQ(m.transitions().front().seq, 1u);
  again->Kill(SIGTERM);
  EXPECT_EQ(again->Wait(20s), 0);
}

}  // namespace
}  // namespace kwsim

namespace kwsim {
namespace {

TEST_F(SessionMirrorE2E, TheVolumeFollowsATrackedHandPoseAndIgnoresUntrackedOrMalformedOnes) {
  auto server = Server({"--clock", "virtual", "--linger", "60"});
  ASSERT_TRUE(server->WaitForLine("serving DDS", 60s));
  dds::Participant p({domain_, "", "tracker"});
  client::SessionMirror m(p);
  dds::Writer<kwsim_HandPose> hand_w(p);
  ASSERT_TRUE(PollUntil(m, [&] { return m.scene() && m.volume(); }, 20s));
  const Pose X_WH0 = m.scene()->X_W_hand, X_WV0 = m.scene()->X_WV;
  EXPECT_EQ(m.X_W_hand().p_m, X_WH0.p_m);
  // The hand moved 10 mm along x and turned 90° about its z (by hand: a
  // point of H at (1, 0, 0) is then at (0, 1, 0) + the new origin).
  kwsim_HandPose h{};
  std::snprintf(h.marker_set, sizeof h.marker_set, "hand");
  h.tracked = true;
  h.residual_m = 1e-4;
  const Vec3 origin = X_WH0.p_m + Vec3(0.01, 0, 0);
  h.pose = {{origin.x(), origin.y(), origin.z()}, {std::sqrt(0.5), 0, 0, std::sqrt(0.5)}};  // w, x, y, z
  ASSERT_TRUE(hand_w.WaitForReaders(2, 20s));  // the server's and the mirror's
  hand_w.Write(h);
  ASSERT_TRUE(PollUntil(m, [&] { return (m.X_W_hand().p_m - origin).norm() < 1e-12; }, 10s));
  // The volume keeps its place in the hand: X_WV = X_WH · X_HV.
  const Pose X_HV = X_WH0.Inverse() * X_WV0;
  const Vec3 corner_H = X_HV.Apply(Vec3(0.02, 0.0, 0.0));
  const Vec3 want = origin + Vec3(-corner_H.y(), corner_H.x(), corner_H.z());  // Rot(z, 90°) of the hand-frame point
  EXPECT_LT((m.volume()->ToWorld(Vec3(0.02, 0.0, 0.0)) - want).norm(), 1e-9);
  const Vec3 plan_H = X_WH0.Inverse().Apply(m.scene()->plan.target_m);
  EXPECT_LT((m.ToCurrentWorld(m.scene()->plan.target_m) - (origin + Vec3(-plan_H.y(), plan_H.x(), plan_H.z()))).norm(), 1e-9);
  // Untracked, or not a rotation: ignored.
  h.tracked = false;
  h.pose.position_m.x += 0.05;
  hand_w.Write(h);
  h.tracked = true;
  h.pose.orientation = {2.0, 0, 0, 0};
  hand_w.Write(h);
  for (auto end = std::chrono::steady_clock::now() + 1s; std::chrono::steady_clock::now() < end;) m.Poll(50ms);
  EXPECT_LT((m.X_W_hand().p_m - origin).norm(), 1e-12);
  server->Kill(SIGTERM);
  EXPECT_EQ(server->Wait(20s), 0);
}

}  // namespace
}  // namespace kwsim
