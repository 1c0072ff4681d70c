// kwsim-server as a separate process on real Cyclone DDS (loopback): the
// virtual-time summary, a late joiner rebuilding the eroded volume, commands
// rejected with reasons while the servo goes on, a remote device going silent.
#include <gtest/gtest.h>
#include <sched.h>
#include <sys/resource.h>
#include <time.h>

#include <array>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <thread>

#include "common/dds/endpoint.h"
#include "common/volume/volume.h"
#include "server/sim/scenario.h"
#include "tests/server/app/server_fixture.h"
#include "tests/support/stall_probe.h"
#include "tests/support/subprocess.h"

namespace kwsim {
namespace {

using namespace std::chrono_literals;
using test::Subprocess;

class ServerE2E : public test::ServerFixture {};

TEST_F(ServerE2E, VirtualClockRunsTheProcedureFasterThanRealTimeAndWritesTheSummary) {
  const std::string summary = (dir_ / "summary.json").string();
  auto server = Server({"--clock", "virtual", "--summary-json", summary});
  ASSERT_EQ(server->Wait(120s), 0) << server->output();
  std::ifstream in(summary);
  ASSERT_TRUE(in.good());
  const auto j = nlohmann::json::parse(in);
  std::vector<int> numbers;
  for (const auto& t : j["transitions"]) numbers.push_back(t["number"].get<int>());
  EXPECT_EQ(numbers, (std::vector<int>{1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11}));
  EXPECT_EQ(j["states_visited"].size(), 12u);
  EXPECT_EQ(j["states_visited"][6], "Align wire");
  EXPECT_GT(j["speed_vs_realtime"].get<double>(), 1.0);
  EXPECT_GT(j["peak_force_N"].get<double>(), 0.5);
  EXPECT_LE(j["peak_force_N"].get<double>(), 10.0);  // the device's peak
  for (const auto& t : j["transitions"]) EXPECT_GT(t["time_s"].get<double>(), 0.0);
  // The bone collider's mesher got every edited brick (its rebuilds are
  // checked on the real-time remote-device run: here the whole procedure
  // takes about a second of wall time, and the mesher, at nice 19, may not
  // be given the CPU within it).
  const auto& collider = j["bone_collider"];
  std::printf("[e2e] bone collider: %llu bricks forwarded to the mesher, %llu dropped\n",
              collider["bricks"].get<unsigned long long>(), collider["bricks_dropped"].get<unsigned long long>());
  EXPECT_GT(collider["bricks"].get<uint64_t>(), 0u);
  EXPECT_EQ(collider["bricks_dropped"].get<uint64_t>(), 0u);
}

// Rebuilds the volume from the latched Scene and VolumeChunks alone and
// compares its content hash with the server's ServerStatus.
TEST_F(ServerE2E, LateJoinerReconstructsTheVolumeWithEveryHole) {
  auto server = Server({"--clock", "virtual", "--linger", "60"});
  ASSERT_TRUE(server->WaitForLine("serving DDS", 60s)) << server->output();
  // Join only now: the drilling is over, the holes exist.
  dds::Participant p({domain_, "", "late-joiner"});
  dds::Reader<kwsim_Scene> scene_r(p);
  dds::Reader<kwsim_VolumeChunk> chunk_r(p);
  dds::Reader<kwsim_ServerStatus> status_r(p);
  std::optional<volume::Volume> vol;
  uint32_t stored = 0;
  uint64_t server_hash = 0;
  std::set<uint32_t> seen;
  std::vector<std::pair<uint32_t, std::vector<uint8_t>>> pending;
  const auto end = std::chrono::steady_clock::now() + 40s;
  while (std::chrono::steady_clock::now() < end && (!vol || seen.size() < stored || server_hash == 0)) {
    scene_r.TakeEach([&](const kwsim_Scene& s, const dds::SampleInfo&) {
      const Eigen::Vector3i dims(s.volume.dims[0], s.volume.dims[1], s.volume.dims[2]);
      const auto& q = s.volume.volume_pose;
      vol.emplace(dims, s.volume.voxel_size_m,
                  Pose{{q.position_m.x, q.position_m.y, q.position_m.z},
                       Quat(q.orientation.w, q.orientation.x, q.orientation.y, q.orientation.z)});
      stored = s.volume.stored_bricks;
    });
    chunk_r.TakeEach([&](const kwsim_VolumeChunk& c, const dds::SampleInfo&) {
      pending.emplace_back(c.brick_id, std::vector<uint8_t>(c.data._buffer, c.data._buffer + c.data._length));
      seen.insert(c.brick_id);
    });
    status_r.TakeEach([&](const kwsim_ServerStatus& s, const dds::SampleInfo&) { server_hash = s.volume_hash; });
    std::this_thread::sleep_for(20ms);
  }
  ASSERT_TRUE(vol.has_value()) << "no Scene";
  ASSERT_GT(stored, 0u);
  EXPECT_EQ(seen.size(), stored);
  ASSERT_NE(server_hash, 0u) << "no ServerStatus";
  for (const auto& [id, bytes] : pending) vol->DecodeBrickInto(static_cast<int32_t>(id), bytes);
  EXPECT_EQ(vol->ContentHash(), server_hash);
  // The bore is in the copy: the pristine phantom hashes differently.
  auto pristine = volume::BuildHandPhantom([&] {
    auto sc = sim::LoadScenarioFile(scenario_);
    return sc.phantom;
  }());
  EXPECT_NE(pristine.ContentHash(), server_hash);
  server->Kill(SIGTERM);
  EXPECT_EQ(server->Wait(20s), 0);
}

TEST_F(ServerE2E, MalformedCommandsAreRejectedWithReasonsAndTheServoGoesOn) {
  const std::string summary = (dir_ / "summary.json").string();
  auto server = Server({"--clock", "realtime", "--duration", "8", "--summary-json", summary});
  dds::Participant p({domain_, "", "gui"});
  dds::Writer<kwsim_Command> cmd_w(p);
  dds::Reader<kwsim_CommandReply> reply_r(p);
  dds::Reader<kwsim_ServerStatus> status_r(p);
  ASSERT_TRUE(cmd_w.WaitForReaders(1, 20s));
  ASSERT_TRUE(reply_r.WaitForWriters(1, 20s));
  auto send = [&](uint64_t id, kwsim_CommandKind kind, const char* text, double value) {
    kwsim_Command c{};
    std::snprintf(c.client_id, sizeof c.client_id, "test-gui");
    c.command_id = id;
    c.kind = kind;
    std::snprintf(c.text, sizeof c.text, "%s", text);
    c.value = value;
    c.wire_instance = 1;
    cmd_w.Write(c);
  };
  send(1, kwsim_COMMAND_SET_PARAMETER, "thrust_scale", 9.0);
  // (An enum value outside the IDL's cannot be sent from Cyclone at all: its
  // serializer refuses it. ValidateCommand's unit test covers a foreign peer.)
  send(2, kwsim_COMMAND_SELECT_WIRE, "", 0);  // wire_id 0: out of range
  send(3, kwsim_COMMAND_SET_PARAMETER, "thrust_scale", std::nan(""));
  send(4, kwsim_COMMAND_ALIGN_WIRE, "", 0);  // no discarded wire yet
  send(5, kwsim_COMMAND_SET_PARAMETER, "thrust_scale", 2.5);  // valid
  send(6, kwsim_COMMAND_START_SESSION, "trainee-1", 0);  // this server starts by itself
  std::map<uint64_t, std::pair<int, std::string>> replies;
  const auto end = std::chrono::steady_clock::now() + 20s;
  while (replies.size() < 6 && std::chrono::steady_clock::now() < end)
    reply_r.WaitTakeEach([&](const kwsim_CommandReply& r, const dds::SampleInfo&) {
      replies[r.command_id] = {r.status, r.reason};
    }, 100ms);
  ASSERT_EQ(replies.size(), 6u);
  EXPECT_EQ(replies[6].first, kwsim_COMMAND_REJECTED);
  EXPECT_NE(replies[6].second.find("--wait-for-start"), std::string::npos) << replies[6].second;
  EXPECT_EQ(replies[1].first, kwsim_COMMAND_REJECTED);
  EXPECT_NE(replies[1].second.find("thrust_scale"), std::string::npos) << replies[1].second;
  EXPECT_NE(replies[1].second.find("9"), std::string::npos);
  EXPECT_EQ(replies[2].first, kwsim_COMMAND_REJECTED);
  EXPECT_NE(replies[2].second.find("Command.wire_id"), std::string::npos) << replies[2].second;
  EXPECT_EQ(replies[3].first, kwsim_COMMAND_REJECTED);
  EXPECT_NE(replies[3].second.find("finite"), std::string::npos) << replies[3].second;
  EXPECT_EQ(replies[4].first, kwsim_COMMAND_REJECTED);
  EXPECT_FALSE(replies[4].second.empty());
  EXPECT_EQ(replies[5].first, kwsim_COMMAND_ACCEPTED) << replies[5].second;
  // The servo kept ticking through all of it.
  uint64_t ticks_a = 0, ticks_b = 0;
  status_r.TakeEach([&](const kwsim_ServerStatus& s, const dds::SampleInfo&) { ticks_a = s.ticks; });
  std::this_thread::sleep_for(2200ms);
  status_r.TakeEach([&](const kwsim_ServerStatus& s, const dds::SampleInfo&) { ticks_b = s.ticks; });
  EXPECT_GT(ticks_b, ticks_a) << server->output();  // ServerStatus is 1 Hz: one step at least
  EXPECT_EQ(server->Wait(30s), 0) << server->output();
  std::ifstream in(summary);
  const auto j = nlohmann::json::parse(in);
  std::printf("[e2e] ticks %llu in %.2f s of wall time\n", static_cast<unsigned long long>(j["ticks"].get<uint64_t>()),
              j["wall_time_s"].get<double>());
  EXPECT_GE(j["ticks"].get<uint64_t>(), 7900u);  // 8 s at 1 kHz, despite the commands
}

TEST_F(ServerE2E, WaitForStartHoldsTheServoUntilStartSessionWhichNamesTheTrainee) {
  Subprocess server({test::BinPath("kwsim-server"), "--scenario", scenario_, "--clock", "realtime", "--duration", "2",
                     "--wait-for-start", "--linger", "4"});
  ASSERT_TRUE(server.WaitForLine("COMMAND_START_SESSION", 60s)) << server.output();
  dds::Participant p({domain_, "", "gui"});
  dds::Writer<kwsim_Command> cmd_w(p);
  dds::Reader<kwsim_CommandReply> reply_r(p);
  dds::Reader<kwsim_ServerStatus> status_r(p);
  ASSERT_TRUE(cmd_w.WaitForReaders(1, 20s));
  ASSERT_TRUE(reply_r.WaitForWriters(1, 20s));
  // Until the start: phase WAITING, no tick, over two 1 Hz samples.
  std::vector<kwsim_ServerStatus> waiting;
  for (auto end = std::chrono::steady_clock::now() + 10s; waiting.size() < 2 && std::chrono::steady_clock::now() < end;) {
    status_r.WaitTakeEach([&](const kwsim_ServerStatus& s, const dds::SampleInfo&) { waiting.push_back(s); }, 100ms);
  }
  ASSERT_GE(waiting.size(), 2u);
  for (const auto& s : waiting) {
    EXPECT_EQ(s.phase, kwsim_SERVO_WAITING);
    EXPECT_EQ(s.ticks, 0u);
    EXPECT_STREQ(s.trainee_id, "");
  }
  auto send = [&](uint64_t id, kwsim_CommandKind kind = kwsim_COMMAND_START_SESSION) {
    kwsim_Command c{};
    std::snprintf(c.client_id, sizeof c.client_id, "test-gui");
    c.command_id = id;
    c.kind = kind;
    if (kind == kwsim_COMMAND_START_SESSION) std::snprintf(c.text, sizeof c.text, "trainee-7");
    if (kind == kwsim_COMMAND_SET_PARAMETER) std::snprintf(c.text, sizeof c.text, "thrust_scale");
    c.value = 2.5;
    c.wire_id = 1;
    cmd_w.Write(c);
  };
  // Before the start, what the servo or the main loop would apply is
  // answered at once: refused, with why (not left to time out).
  send(11, kwsim_COMMAND_SELECT_WIRE);
  send(12, kwsim_COMMAND_SET_PARAMETER);
  std::map<uint64_t, std::pair<int, std::string>> replies;
  auto collect = [&](size_t n) {
    for (auto end = std::chrono::steady_clock::now() + 10s; replies.size() < n && std::chrono::steady_clock::now() < end;) {
      reply_r.WaitTakeEach([&](const kwsim_CommandReply& r, const dds::SampleInfo&) {
        replies[r.command_id] = {r.status, r.reason};
      }, 100ms);
    }
  };
  collect(2);
  ASSERT_EQ(replies.size(), 2u);
  for (uint64_t id : {11u, 12u}) {
    EXPECT_EQ(replies[id].first, kwsim_COMMAND_REJECTED) << id;
    EXPECT_NE(replies[id].second.find("not started yet"), std::string::npos) << replies[id].second;
  }
  replies.clear();
  send(1);
  send(2);  // a second press
  collect(2);
  ASSERT_EQ(replies.size(), 2u);
  EXPECT_EQ(replies[1].first, kwsim_COMMAND_ACCEPTED) << replies[1].second;
  EXPECT_EQ(replies[2].first, kwsim_COMMAND_REJECTED);
  EXPECT_NE(replies[2].second.find("already started"), std::string::npos) << replies[2].second;
  // Running with the trainee's id, then finished while the server lingers.
  bool running = false, finished = false;
  uint64_t ticks = 0;
  for (auto end = std::chrono::steady_clock::now() + 15s; !finished && std::chrono::steady_clock::now() < end;) {
    status_r.WaitTakeEach([&](const kwsim_ServerStatus& s, const dds::SampleInfo&) {
      if (s.phase == kwsim_SERVO_RUNNING) {
        running = true;
        EXPECT_STREQ(s.trainee_id, "trainee-7");
      }
      if (s.phase == kwsim_SERVO_FINISHED) {
        finished = true;
        ticks = s.ticks;
        EXPECT_STREQ(s.trainee_id, "trainee-7");
      }
    }, 100ms);
  }
  EXPECT_TRUE(running);
  EXPECT_TRUE(finished) << server.output();
  EXPECT_GE(ticks, 1900u);  // the 2 s run at 1 kHz
  EXPECT_EQ(server.Wait(30s), 0) << server.output();
  EXPECT_NE(server.output().find("session started by trainee trainee-7"), std::string::npos) << server.output();
}

// A START_SESSION written as soon as the server's Command reader is there
// (while it still publishes the volume) is accepted, not refused as if the
// server started by itself; a server stopped while it waits never runs its
// servo.
TEST_F(ServerE2E, StartSessionDuringStartUpIsAcceptedAndAStopWhileWaitingRunsNoTick) {
  {
    Subprocess server({test::BinPath("kwsim-server"), "--scenario", scenario_, "--clock", "realtime", "--duration", "1",
                       "--wait-for-start"});
    dds::Participant p({domain_, "", "early-gui"});
    dds::Writer<kwsim_Command> cmd_w(p);
    dds::Reader<kwsim_CommandReply> reply_r(p);
    ASSERT_TRUE(cmd_w.WaitForReaders(1, 60s)) << server.output();
    ASSERT_TRUE(reply_r.WaitForWriters(1, 20s));
    kwsim_Command c{};
    std::snprintf(c.client_id, sizeof c.client_id, "early-gui");
    c.command_id = 1;
    c.kind = kwsim_COMMAND_START_SESSION;
    cmd_w.Write(c);
    std::optional<kwsim_CommandReply> reply;
    for (auto end = std::chrono::steady_clock::now() + 20s; !reply && std::chrono::steady_clock::now() < end;)
      reply_r.WaitTakeEach([&](const kwsim_CommandReply& r, const dds::SampleInfo&) { reply = r; }, 100ms);
    ASSERT_TRUE(reply) << server.output();
    EXPECT_EQ(reply->status, kwsim_COMMAND_ACCEPTED) << reply->reason;
    EXPECT_EQ(server.Wait(60s), 0) << server.output();
    EXPECT_NE(server.output().find("session started"), std::string::npos) << server.output();
  }
  const std::string summary = (dir_ / "stopped-summary.json").string();
  Subprocess server({test::BinPath("kwsim-server"), "--scenario", scenario_, "--clock", "realtime", "--duration", "5",
                     "--wait-for-start", "--summary-json", summary});
  ASSERT_TRUE(server.WaitForLine("COMMAND_START_SESSION", 60s)) << server.output();
  server.Kill(SIGTERM);
  EXPECT_EQ(server.Wait(30s), 0) << server.output();
  EXPECT_EQ(server.output().find("kwsim-server: ready"), std::string::npos) << server.output();
  std::ifstream in(summary);
  ASSERT_TRUE(in.good()) << server.output();
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j["ticks"].get<uint64_t>(), 0u) << "the servo ran after a stop while waiting";
}

TEST_F(ServerE2E, LoadScenarioCommandRejectsABadFileAndSwapsToAGoodOne) {
  auto j = nlohmann::json::parse(sim::DefaultScenarioJson());
  j["volume"]["phantom"]["voxel_size_mm"] = 0.5;
  j["name"] = "second";
  const std::string second = (dir_ / "second.json").string();
  std::ofstream(second) << j.dump();
  const std::string broken = (dir_ / "broken.json").string();
  std::ofstream(broken) << "{ \"name\": \"x\", \"plan\": { \"bone\": \"metacarpal_9\" } }";
  auto server = Server({"--clock", "realtime", "--duration", "20"});
  dds::Participant p({domain_, "", "gui"});
  dds::Writer<kwsim_Command> cmd_w(p);
  dds::Reader<kwsim_CommandReply> reply_r(p);
  dds::Reader<kwsim_Scene> scene_r(p);
  ASSERT_TRUE(cmd_w.WaitForReaders(1, 20s));
  ASSERT_TRUE(reply_r.WaitForWriters(1, 20s));
  auto load = [&](uint64_t id, const std::string& path) {
    kwsim_Command c{};
    std::snprintf(c.client_id, sizeof c.client_id, "instructor");
    c.command_id = id;
    c.kind = kwsim_COMMAND_LOAD_SCENARIO;
    std::snprintf(c.text, sizeof c.text, "%s", path.c_str());
    cmd_w.Write(c);
    std::pair<int, std::string> reply{-1, ""};
    const auto end = std::chrono::steady_clock::now() + 30s;
    while (reply.first < 0 && std::chrono::steady_clock::now() < end)
      reply_r.WaitTakeEach([&](const kwsim_CommandReply& r, const dds::SampleInfo&) {
        if (r.command_id == id) reply = {r.status, r.reason};
      }, 100ms);
    return reply;
  };
  const auto bad = load(1, broken);
  EXPECT_EQ(bad.first, kwsim_COMMAND_REJECTED);
  EXPECT_NE(bad.second.find("metacarpal_9"), std::string::npos) << bad.second;
  const auto good = load(2, second);
  EXPECT_EQ(good.first, kwsim_COMMAND_ACCEPTED) << good.second;
  // A new participant publishes the new Scene; this reader sees it by name.
  bool seen = false;
  const auto end = std::chrono::steady_clock::now() + 30s;
  while (!seen && std::chrono::steady_clock::now() < end)
    scene_r.WaitTakeEach([&](const kwsim_Scene& s, const dds::SampleInfo&) { seen = seen || std::string(s.scenario_name) == "second"; },
                         100ms);
  EXPECT_TRUE(seen);
  EXPECT_TRUE(server->WaitForLine("loaded scenario 'second'", 10s)) << server->output();
  server->Kill(SIGTERM);
  EXPECT_EQ(server->Wait(30s), 0) << server->output();
}

TEST_F(ServerE2E, ClientKilledMidSessionLeavesTheServoUndisturbed) {
  auto server = Server({"--clock", "realtime", "--duration", "9"});
  std::vector<std::unique_ptr<Subprocess>> clients;
  for (int i = 0; i < 2; ++i) {
    clients.push_back(std::make_unique<Subprocess>(std::vector<std::string>{test::BinPath("kwsim-test-dds-peer"), "tool-sub", "20"}));
    ASSERT_TRUE(clients.back()->WaitForLine("ready", 20s));
  }
  dds::Participant p({domain_, "", "observer"});
  dds::Reader<kwsim_ServerStatus> status_r(p);
  auto latest = [&] {
    kwsim_ServerStatus last{};
    const auto end = std::chrono::steady_clock::now() + 3s;
    bool got = false;
    while (!got && std::chrono::steady_clock::now() < end)
      status_r.WaitTakeEach([&](const kwsim_ServerStatus& s, const dds::SampleInfo&) { last = s; got = true; }, 200ms);
    return last;
  };
  // The VM's own stalls over the same seconds, measured the servo's way.
  test::StallProbe probe;
  std::this_thread::sleep_for(2500ms);
  const kwsim_ServerStatus before = latest();
  clients[0]->Kill(SIGKILL);  // a client dies without saying goodbye
  clients[0]->Wait(5s);
  std::this_thread::sleep_for(3000ms);
  const kwsim_ServerStatus after = latest();
  probe.Stop();
  // The probe over the servo's own seconds (both on CLOCK_MONOTONIC): the
  // overruns between the two statuses' windows, and the period error over
  // the very window after's p99 covers. Stalls come in bursts: a window a
  // second off sees other ones (CI: servo p99 1470 us, probe 62 us a window later).
  const auto end_ns = static_cast<int64_t>(after.stats_window_end_ns);
  const test::StallProbe::Figures noise = probe.Between(static_cast<int64_t>(before.stats_window_end_ns), end_ns);
  const test::StallProbe::Figures noise_window =
      probe.Between(end_ns - static_cast<int64_t>(after.stats_window_s * 1e9), end_ns);
  std::printf("[e2e] before kill: ticks %llu overruns %llu; after: ticks %llu overruns %llu, period error p99 %.0f us max %.0f us "
              "compute max %.0f us over its %.2f s window; probes sleeping the servo's way meanwhile on %d CPUs (%s), "
              "the worst: %llu late over 1 ms, p99 %.0f us max %.0f us over the same window\n",
              static_cast<unsigned long long>(before.ticks), static_cast<unsigned long long>(before.overruns),
              static_cast<unsigned long long>(after.ticks), static_cast<unsigned long long>(after.overruns),
              after.period_error_p99_us, after.period_error_max_us, after.compute_max_us, after.stats_window_s,
              noise.cpus, noise.realtime ? "SCHED_FIFO" : "normal priority", static_cast<unsigned long long>(noise.late_over_1ms),
              noise_window.p99_us, noise_window.max_us);
  ASSERT_GT(before.ticks, 0u);
  EXPECT_GE(after.ticks, before.ticks + 2500);  // still 1 kHz
  // The dead reader costs the servo nothing. A servo that waited on DDS for
  // it would block for the writer's max_blocking_time (100 ms) again and
  // again: a period error of 100 ms and a collapsing tick count. The VM
  // alone stalls even a SCHED_FIFO thread now and then, one vCPU at a time
  // (0-60 overruns in 3 s seen without any kill; once 47 in the servo
  // against 6 in a single unpinned probe), so the bounds are the worst
  // pinned probe's figures with a margin that a blocked servo still exceeds
  // (broken once, 100 ms in one tick a second: compute max 100102 us, fails).
  // The p99 and max are per 1 s window. Sanitizer builds are too slow for timing.
#if !defined(__SANITIZE_ADDRESS__)
  EXPECT_GT(noise.wakeups, 2500u);
  EXPECT_GT(noise_window.wakeups, 500u);
  EXPECT_LE(after.overruns - before.overruns, 2 * noise.late_over_1ms + 100);
  EXPECT_LE(after.period_error_p99_us, std::max(5000.0, 3.0 * noise_window.p99_us));
  EXPECT_LE(after.period_error_max_us, std::max(50000.0, 3.0 * noise_window.max_us));
  EXPECT_LE(after.compute_max_us, std::max(50000.0, 3.0 * noise_window.max_us));  // a tick blocked in DDS
#endif
  EXPECT_EQ(server->Wait(30s), 0) << server->output();
}

TEST_F(ServerE2E, RemoteDeviceSilenceIsReportedStaleAndRendersNothing) {
  auto server = Server({"--device", "remote", "--clock", "realtime", "--duration", "6"});
  dds::Participant p({domain_, "", "remote-device"});
  dds::Writer<kwsim_DeviceInput> in_w(p);
  dds::Reader<kwsim_ToolState> tool_r(p);
  dds::Reader<kwsim_DeviceWrench> wrench_r(p);
  ASSERT_TRUE(in_w.WaitForReaders(1, 20s));
  {
    // The samples' path keeps the servo's side: with SCHED_FIFO granted the
    // DDS receive/delivery threads and the receiver run at FIFO 70 (below
    // the servo's 80); without, at nice 0 while the rest go to nice 5. A
    // receiver at nice 5 woke 11 ms late under CI load: a stale device.
    const bool granted = server->output().find("real-time scheduling granted") != std::string::npos;
    std::map<std::string, std::pair<int, int>> sched;  // name -> (policy, nice or rt priority)
    const std::string task = "/proc/" + std::to_string(server->pid()) + "/task";
    for (const auto& e : std::filesystem::directory_iterator(task)) {
      std::ifstream comm(e.path() / "comm");
      std::string name;
      std::getline(comm, name);
      const pid_t tid = static_cast<pid_t>(std::stoi(e.path().filename().string()));
      const int policy = sched_getscheduler(tid);
      sched_param sp{};
      sched_getparam(tid, &sp);
      errno = 0;
      const int nice = getpriority(PRIO_PROCESS, static_cast<id_t>(tid));
      sched[name] = {policy, policy == SCHED_FIFO ? sp.sched_priority : nice};
    }
    std::printf("[sched] %s:", granted ? "SCHED_FIFO granted" : "no SCHED_FIFO");
    for (const auto& [name, ps] : sched) std::printf(" %s=%s%d", name.c_str(), ps.first == SCHED_FIFO ? "fifo" : "nice", ps.second);
    std::printf("\n");
    for (const char* name : {"kwsim-rx", "recvUC", "dq.user"}) {
      ASSERT_TRUE(sched.count(name)) << name << " is not a thread of the server";
      if (granted) {
        EXPECT_EQ(sched[name], std::make_pair(int{SCHED_FIFO}, 70)) << name;
      } else {
        EXPECT_EQ(sched[name], std::make_pair(int{SCHED_OTHER}, 0)) << name;
      }
    }
    ASSERT_TRUE(sched.count("tev"));  // a thread off the device path, for contrast
    if (granted) {
      EXPECT_EQ(sched["tev"].first, SCHED_OTHER);
    } else {
      EXPECT_EQ(sched["tev"], std::make_pair(int{SCHED_OTHER}, 5));
    }
  }
  kwsim_DeviceInput d{};
  std::snprintf(d.device_id, sizeof d.device_id, "test");
  d.pose.orientation.w = 1;
  d.pose.position_m = {0.0, 0.0, 0.2};  // far above the hand: free space
  int ok_seen = 0;
  for (int i = 0; i < 1000; ++i) {  // 1 s at 1 kHz
    d.seq = static_cast<uint64_t>(i);
    in_w.Write(d);
    tool_r.TakeEach([&](const kwsim_ToolState& t, const dds::SampleInfo&) { ok_seen += t.device_health == kwsim_DEVICE_OK; });
    std::this_thread::sleep_for(1ms);
  }
  EXPECT_GT(ok_seen, 10);
  // Silence.
  std::this_thread::sleep_for(300ms);
  tool_r.TakeEach([](const kwsim_ToolState&, const dds::SampleInfo&) {});
  std::this_thread::sleep_for(100ms);
  int stale = 0, total = 0;
  double max_force = 0;
  tool_r.WaitTakeEach([&](const kwsim_ToolState& t, const dds::SampleInfo&) {
    ++total;
    stale += t.device_health == kwsim_DEVICE_STALE;
    max_force = std::max(max_force, std::sqrt(t.force_N.x * t.force_N.x + t.force_N.y * t.force_N.y + t.force_N.z * t.force_N.z));
  }, 500ms);
  ASSERT_GT(total, 0);
  EXPECT_EQ(stale, total);
  EXPECT_EQ(max_force, 0.0);
  wrench_r.TakeEach([&](const kwsim_DeviceWrench& w, const dds::SampleInfo&) {
    EXPECT_EQ(w.force_N.x, 0.0);
    EXPECT_EQ(w.force_N.z, 0.0);
  });
  EXPECT_EQ(server->Wait(30s), 0) << server->output();
}

}  // namespace
}  // namespace kwsim
