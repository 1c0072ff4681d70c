// kwsim-observe, the reference client, as an instructor uses it, against a
// real kwsim-server: started late, killed, restarted — the same history each
// time; the server stopped — "server gone" within 1 s; four of them at 1 kHz
// receive every tick, and at 250 Hz exactly every 4th tick.
#include <algorithm>
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "tests/server/app/server_fixture.h"
#include "tests/support/subprocess.h"

namespace kwsim {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;
using test::Subprocess;

class ObserveE2E : public test::ServerFixture {
 protected:
  static std::unique_ptr<Subprocess> Observe(std::vector<std::string> args) {
    args.insert(args.begin(), {test::BinPath("kwsim-observe"), "--json"});
    return std::make_unique<Subprocess>(args);
  }
  // The JSON events an observer printed, of one kind (all when empty).
  static std::vector<nlohmann::json> Events(const Subprocess& p, const std::string& kind = "") {
    std::vector<nlohmann::json> out;
    std::istringstream in(p.output());
    for (std::string line; std::getline(in, line);) {
      if (line.empty() || line[0] != '{') continue;
      auto j = nlohmann::json::parse(line, nullptr, false);
      if (j.is_discarded()) continue;
      if (kind.empty() || j["event"] == kind) out.push_back(j);
    }
    return out;
  }
  // (seq, number, sim time) of each transition line.
  static std::vector<std::tuple<uint64_t, int, double>> History(const Subprocess& p) {
    std::vector<std::tuple<uint64_t, int, double>> h;
    for (const auto& j : Events(p, "transition"))
      h.emplace_back(j["seq"].get<uint64_t>(), j["number"].get<int>(), j["sim_time_s"].get<double>());
    return h;
  }
};

TEST_F(ObserveE2E, StartedLateKilledAndRestartedItShowsTheSameHistoryAndTheServerGoneWithinOneSecond) {
  auto server = Server({"--clock", "virtual", "--linger", "60"});
  ASSERT_TRUE(server->WaitForLine("serving DDS", 60s)) << server->output();

  auto first = Observe({});
  ASSERT_TRUE(first->WaitForLine("\"volume_verified\"", 40s)) << first->output();
  ASSERT_TRUE(first->WaitForLine("\"status\"", 10s));
  const auto h1 = History(*first);
  first->Kill(SIGKILL);
  first->Wait(5s);
  ASSERT_EQ(h1.size(), 11u) << first->output();
  for (size_t i = 0; i < h1.size(); ++i) {
    EXPECT_EQ(std::get<0>(h1[i]), i + 1);
    EXPECT_EQ(std::get<1>(h1[i]), static_cast<int>(i + 1));
  }

  auto second = Observe({});
  ASSERT_TRUE(second->WaitForLine("\"volume_verified\"", 40s)) << second->output();
  ASSERT_TRUE(second->WaitForLine("\"status\"", 10s));
  // The history comes from FsmTransition's transient-local writer, the volume
  // from VolumeChunk's: neither waits for the other, so the transitions may
  // still be on their way when the volume is verified.
  for (const auto end = Clock::now() + 10s; History(*second).size() < h1.size() && Clock::now() < end;)
    second->WaitForLine("\"transition\"", 100ms);  // reads what the observer printed since
  EXPECT_EQ(History(*second), h1);
  const auto verified = Events(*second, "volume_verified");
  ASSERT_FALSE(verified.empty());
  EXPECT_EQ(verified.front()["volume_hash"], verified.front()["server_hash"]);
  EXPECT_EQ(verified.front()["volume_hash"].get<std::string>().size(), 18u);  // "0x" + 16 hex digits

  const auto stopped = Clock::now();
  server->Kill(SIGTERM);
  ASSERT_TRUE(second->WaitForLine("\"server_gone\"", 5s)) << second->output();
  const double gone_s = std::chrono::duration<double>(Clock::now() - stopped).count();
  std::printf("[observe] history of %zu transitions twice; server stopped, 'server gone' after %.3f s\n", h1.size(), gone_s);
  EXPECT_LE(gone_s, 1.0);
  EXPECT_EQ(server->Wait(20s), 0);
  second->Kill(SIGTERM);
  second->Wait(5s);
}

TEST_F(ObserveE2E, FourObserversAtOneKilohertzGetEveryTickAndAt250HzEveryFourthTick) {
  {
    auto server = Server({"--clock", "realtime", "--duration", "9", "--toolstate-rate", "1000"});
    std::vector<std::unique_ptr<Subprocess>> observers;
    for (int i = 0; i < 4; ++i) observers.push_back(Observe({"--duration", "6"}));
    std::vector<double> rates;  // ServerStatus.loop_rate_hz, every window the observers saw
    for (size_t i = 0; i < observers.size(); ++i) {
      ASSERT_EQ(observers[i]->Wait(30s), 0);
      const auto exit = Events(*observers[i], "exit");
      ASSERT_EQ(exit.size(), 1u) << observers[i]->output();
      const auto received = exit[0]["toolstate_received"].get<uint64_t>();
      const auto missed = exit[0]["toolstate_missed"].get<uint64_t>();
      const double fraction = static_cast<double>(received) / static_cast<double>(received + missed);
      std::printf("[observe] 1 kHz subscriber %zu: %llu received, %llu missed: %.5f\n", i,
                  static_cast<unsigned long long>(received), static_cast<unsigned long long>(missed), fraction);
      // Delivery is a Release figure: under the sanitizers the observers'
      // first Poll (decoding the whole volume) outlasts the second of ticks
      // its reader holds.
#if !defined(__SANITIZE_ADDRESS__)
      EXPECT_GE(received, 4000u);  // ~5 s of 1 kHz after discovery
      EXPECT_GE(fraction, 0.999);
#else
      EXPECT_GT(received, 0u);
#endif
      EXPECT_EQ(exit[0]["toolstate_off_grid"].get<uint64_t>(), 0u);
      const auto status = Events(*observers[i], "status");
      ASSERT_FALSE(status.empty());
      for (const auto& st : status) {
        if (st.contains("loop_rate_hz") && st["loop_rate_hz"].get<double>() > 0.0) rates.push_back(st["loop_rate_hz"]);
      }
      // The continuous-limit supervision reaches the wire: the desktop
      // device's force limit (10 N cold, never below its 3 N continuous).
      EXPECT_GE(status.back()["force_limit_N"].get<double>(), 3.0);
      EXPECT_LE(status.back()["force_limit_N"].get<double>(), 10.0);
      EXPECT_GE(status.back()["continuous_load"].get<double>(), 0.0);
      EXPECT_LE(status.back()["continuous_load"].get<double>(), 1.0);
    }
    EXPECT_EQ(server->Wait(30s), 0);
    // ServerStatus.loop_rate_hz is measured over its window, not the nominal
    // rate: never above 1000 Hz by more than the window's clock reading, and
    // 1000 Hz in the typical window while four 1 kHz subscribers join and
    // decode the volume on this 2-core machine. One window may lose more on a
    // VM whose host stalls the vCPU (a plain 1 ms sleeper here, idle, under
    // SCHED_FIFO: ~5 wake-ups a second over 1 ms late, the worst 9 ms).
    ASSERT_GE(rates.size(), 4u);
    std::sort(rates.begin(), rates.end());
    const double median = rates[rates.size() / 2];
    std::printf("[observe] loop rate over %zu windows: min %.1f Hz, median %.1f Hz, max %.1f Hz\n", rates.size(),
                rates.front(), median, rates.back());
    EXPECT_LE(rates.back(), 1002.0);
    EXPECT_GE(median, 950.0);
    EXPECT_GE(rates.front(), 700.0);
  }
  {
    auto server = Server({"--clock", "realtime", "--duration", "5"});
    auto observer = Observe({"--duration", "3"});
    ASSERT_EQ(observer->Wait(30s), 0);
    const auto exit = Events(*observer, "exit");
    ASSERT_EQ(exit.size(), 1u);
    const auto received = exit[0]["toolstate_received"].get<uint64_t>();
    std::printf("[observe] 250 Hz: %llu received, %llu missed, %llu off the 4-tick grid\n",
                static_cast<unsigned long long>(received), exit[0]["toolstate_missed"].get<unsigned long long>(),
                exit[0]["toolstate_off_grid"].get<unsigned long long>());
    EXPECT_GE(received, 400u);
    EXPECT_EQ(exit[0]["toolstate_off_grid"].get<uint64_t>(), 0u);
    EXPECT_EQ(exit[0]["toolstate_missed"].get<uint64_t>(), 0u);
    EXPECT_EQ(server->Wait(30s), 0);
  }
}

}  // namespace
}  // namespace kwsim
