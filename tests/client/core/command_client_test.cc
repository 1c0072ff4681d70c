// The command client against a real kwsim-server: every kind of command gets
// exactly one reply, with the reason when rejected; ALIGN_WIRE's refusal
// names the failed condition; a server that is not there is a clear error,
// not a hang; replies arrive within milliseconds while the servo runs.
#include <gtest/gtest.h>
#include <signal.h>

#include <algorithm>
#include <chrono>
#include <map>
#include <vector>

#include "client/core/command_client.h"
#include "common/dds/endpoint.h"
#include "client/core/session_mirror.h"
#include "common/validate/validate.h"
#include "tests/server/app/server_fixture.h"
#include "tests/support/subprocess.h"

namespace kwsim {
namespace {

using namespace std::chrono_literals;
using client::CommandClient;
using test::Subprocess;

class CommandClientE2E : public test::ServerFixture {};

TEST_F(CommandClientE2E, NoServerIsAnErrorWithinTheTimeout) {
  dds::Participant p({domain_, "", "lonely"});
  CommandClient c(p, "lonely");
  const auto t0 = std::chrono::steady_clock::now();
  const auto out = c.Send(CommandClient::XrayShot(kwsim_XRAY_AP), 300ms);
  EXPECT_FALSE(out.reply.has_value());
  EXPECT_NE(out.error.find("no server"), std::string::npos) << out.error;
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 2s);
}

TEST_F(CommandClientE2E, ARecordersCommandReaderIsNotTakenForTheServer) {
  // A recorder reads kwsim/Command and writes nothing: before the server is
  // up, a command would be lost if its reader counted as the server's.
  dds::Participant rec({domain_, "", "recorder-like"});
  dds::Reader<kwsim_Command> rec_commands(rec);
  dds::Reader<kwsim_CommandReply> rec_replies(rec);
  dds::Participant p({domain_, "", "gui"});
  CommandClient c(p, "test-gui");
  ASSERT_TRUE(rec_commands.WaitForWriters(1, 10s)) << "the recorder-like reader matched our Command writer";
  std::this_thread::sleep_for(300ms);
  EXPECT_FALSE(c.ServerMatched());
  EXPECT_EQ(c.MatchedCommandReaders(), 1) << "the recorder's reader is matched";
  EXPECT_EQ(c.ActingCommandReaders(), 0) << "but it does not act on commands";
  auto server = Server({"--clock", "realtime", "--duration", "20"});
  ASSERT_TRUE(c.WaitForServer(20s));
  EXPECT_TRUE(dds::PollUntil([&] { return c.ActingCommandReaders() == 1; }, 5s)) << c.ActingCommandReaders();
  EXPECT_EQ(c.MatchedCommandReaders(), 2);
  const auto reply = c.Send(CommandClient::SelectWire(1), 2s);
  EXPECT_TRUE(reply.reply.has_value()) << reply.error;
}

TEST_F(CommandClientE2E, EveryKindIsAnsweredWithinMillisecondsWhileTheServoRuns) {
  auto server = Server({"--clock", "realtime", "--duration", "60"});
  dds::Participant p({domain_, "", "gui"});
  CommandClient c(p, "test-gui");
  ASSERT_TRUE(c.WaitForServer(20s));

  // ALIGN_WIRE at the start: in Free, but no wire is left in the bone yet.
  const auto align = c.Send(CommandClient::AlignWire(0), 2s);
  ASSERT_TRUE(align.reply.has_value()) << align.error;
  EXPECT_FALSE(align.reply->accepted);
  EXPECT_NE(align.reply->reason.find("discarded wire"), std::string::npos) << align.reply->reason;
  EXPECT_EQ(align.reply->reason.find("the FSM is in"), std::string::npos) << align.reply->reason;
  // A parameter that is set in the scenario, not at run time: the reason says where.
  const auto density = c.Send(CommandClient::SetParameter("cortical_density_gcc", 2.0), 2s);
  ASSERT_TRUE(density.reply.has_value());
  EXPECT_FALSE(density.reply->accepted);
  EXPECT_NE(density.reply->reason.find("/volume/phantom/cortical_density_gcc"), std::string::npos) << density.reply->reason;

  // Every kind, round robin, with a RESET every 100th: one reply each.
  size_t n_specs = 0;
  const ParameterSpec* specs = ParameterSpecs(&n_specs);
  std::vector<const ParameterSpec*> runtime;
  for (size_t i = 0; i < n_specs; ++i)
    if (specs[i].runtime) runtime.push_back(&specs[i]);
  std::map<std::string, std::vector<double>> latency_ms;
  int timeouts = 0;
  const int kCommands = 1000;
  for (int i = 0; i < kCommands; ++i) {
    kwsim_Command cmd;
    std::string kind;
    if (i % 100 == 99) {
      cmd = CommandClient::Reset(), kind = "reset";
    } else {
      switch (i % 4) {
        case 0: cmd = CommandClient::XrayShot(kwsim_XRAY_LATERAL), kind = "xray_shot"; break;
        case 1: cmd = CommandClient::SelectWire(1), kind = "select_wire"; break;
        case 2: cmd = CommandClient::AlignWire(0), kind = "align_wire"; break;
        default: {
          // The scenario's own values, so the procedure goes on unchanged.
          const ParameterSpec* s = runtime[static_cast<size_t>(i / 4) % runtime.size()];
          const std::map<std::string, double> defaults = {
              {"thrust_scale", 2.0},          {"k_translation_max_N_per_m", 2000.0}, {"k_rotation_max_Nm_per_rad", 7.2},
              {"ramp_alpha", 0.999},          {"incidence_limit_rad", 0.785398},     {"max_force_N", 10.0},
              {"max_torque_Nm", 0.5},         {"align_speed_mps", 0.01}};
          const auto it = defaults.find(s->name);
          cmd = CommandClient::SetParameter(s->name, it != defaults.end() ? it->second : (s->min + s->max) / 2);
          kind = "set_parameter";
        }
      }
    }
    const auto out = c.Send(cmd, 2s);
    if (!out.reply) {
      ++timeouts;
      continue;
    }
    if (out.reply->latency_ms > 5.0)
      std::printf("[commands] slow: #%d %s %.2f ms (%s)\n", i, kind.c_str(), out.reply->latency_ms, out.reply->reason.c_str());
    latency_ms[kind].push_back(out.reply->latency_ms);
    latency_ms["all"].push_back(out.reply->latency_ms);
    if (kind == "xray_shot" || kind == "reset" || kind == "set_parameter") {
      EXPECT_TRUE(out.reply->accepted) << kind << ": " << out.reply->reason;
    }
    if (!out.reply->accepted) {
      EXPECT_FALSE(out.reply->reason.empty()) << kind;
    }
  }
  EXPECT_EQ(timeouts, 0);
  ASSERT_EQ(latency_ms["all"].size(), static_cast<size_t>(kCommands));
  for (auto& [kind, v] : latency_ms) {
    std::sort(v.begin(), v.end());
    const double p99 = v[std::min(v.size() - 1, static_cast<size_t>(0.99 * v.size()))];
    std::printf("[commands] %-14s n %4zu  p99 %6.2f ms\n", kind.c_str(), v.size(), p99);
    EXPECT_GE(v.size(), 10u) << kind;  // every kind was sent and answered
    // The contract is p99 <= 5 ms (kwsim-bench-contract measures it). A reply
    // stuck behind a poll took 7-100 ms, one behind the device's 20 ms
    // re-qualification after a RESET 23 ms: both fail here. Sanitizer builds
    // are too slow for a latency bound.
#if !defined(__SANITIZE_ADDRESS__)
    EXPECT_LE(p99, 10.0) << kind;
#endif
  }
  server->Kill(SIGTERM);
  EXPECT_EQ(server->Wait(20s), 0) << server->output();
}

// What the Scene shows of the parameters is what is in force: an accepted
// SET_PARAMETER writes a new Scene (revision + 1) with the new limit.
TEST_F(CommandClientE2E, AnAcceptedParameterWritesANewSceneWithTheValueInForce) {
  auto server = Server({"--clock", "realtime", "--duration", "20"});
  dds::Participant p({domain_, "", "gui"});
  client::SessionMirror mirror(p);
  CommandClient c(p, "test-gui");
  const auto end = std::chrono::steady_clock::now() + 20s;
  while (!mirror.scene() && std::chrono::steady_clock::now() < end) mirror.Poll(20ms);
  ASSERT_TRUE(mirror.scene().has_value());
  const uint32_t revision = mirror.scene()->revision;
  EXPECT_DOUBLE_EQ(mirror.scene()->device_max_force_N, 10.0);  // the Virtuose 6D Desktop's peak
  const auto out = c.Send(CommandClient::SetParameter("max_force_N", 8.0), 2s);
  ASSERT_TRUE(out.ok()) << out.error << (out.reply ? out.reply->reason : "");
  while (mirror.scene()->revision == revision && std::chrono::steady_clock::now() < end) mirror.Poll(20ms);
  EXPECT_EQ(mirror.scene()->revision, revision + 1);
  EXPECT_DOUBLE_EQ(mirror.scene()->device_max_force_N, 8.0);
  server->Kill(SIGTERM);
  EXPECT_EQ(server->Wait(20s), 0);
}

}  // namespace
}  // namespace kwsim
