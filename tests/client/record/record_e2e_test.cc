// kwsim-record against a real kwsim-server and a test publisher on real
// Cyclone DDS, its files read by the MCAP reference readers for Node and
// decoded with Foxglove's OMG IDL decoder from the schema in the file:
// every channel and schema there, counts equal to what was published,
// fields equal to what was sent, CRCs valid, seeking by the index; a
// recorder killed with SIGKILL leaves all but at most the last second.
#include <gtest/gtest.h>
#include <signal.h>
#include <time.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <cstdio>
#include <string>
#include <thread>
#include <vector>

#include "client/mcap/mcap.h"
#include "common/dds/endpoint.h"
#include "tests/server/app/server_fixture.h"
#include "tests/support/node_mcap.h"
#include "tests/support/subprocess.h"

namespace kwsim {
namespace {

using namespace std::chrono_literals;
using nlohmann::json;
using test::Subprocess;

uint64_t RealtimeNs() {
  timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<uint64_t>(ts.tv_sec) * 1000000000ull + static_cast<uint64_t>(ts.tv_nsec);
}

uint64_t Count(const json& j, const std::string& topic) {
  return j["topics"].contains(topic) ? j["topics"][topic]["count"].get<uint64_t>() : 0;
}

class RecordE2E : public test::ServerFixture {};

TEST_F(RecordE2E, EveryTopicIsReadBackByTheReferenceReadersWithTheCountsAndFieldsPublished) {
  const std::string file = (dir_ / "session.mcap").string();
  const std::string stats = (dir_ / "stats.json").string();
  auto rec = std::make_unique<Subprocess>(std::vector<std::string>{
      test::BinPath("kwsim-record"), "-o", file, "--until-server-finished", "--trainee", "trainee-42",
      "--status-interval", "0", "--stats-json", stats});
  ASSERT_TRUE(rec->WaitForLine("kwsim-record: recording", 20s)) << rec->output();

  // What the test publishes itself, on topics the server (simulated device)
  // reads but does not act on: untracked hand poses, device input, X-ray
  // requests with no X-ray client.
  dds::Participant p({domain_, "", "record-test-publisher"});
  dds::Writer<kwsim_HandPose> hand_w(p);
  dds::Writer<kwsim_DeviceInput> input_w(p);
  dds::Writer<kwsim_XrayRequest> xray_w(p);
  ASSERT_TRUE(hand_w.WaitForReaders(1, 10s) && input_w.WaitForReaders(1, 10s) && xray_w.WaitForReaders(1, 10s));
  auto server = Server({"--clock", "realtime", "--duration", "4", "--linger", "1"});
  constexpr int kHands = 50, kInputs = 40, kRequests = 30;
  for (int i = 1; i <= kInputs; ++i) {
    kwsim_DeviceInput d{};
    std::snprintf(d.device_id, sizeof d.device_id, "test-arm");
    d.seq = static_cast<uint64_t>(i);
    d.stamp_ns = 1000ull * i;
    d.pose.position_m = {0.001 * i, -0.002 * i, 0.25};
    d.pose.orientation.w = 1;
    d.drill_rpm = 100.0 * i;
    d.lever_pressed = i % 2 == 0;
    input_w.Write(d);
    if (i <= kHands) {
      kwsim_HandPose h{};
      std::snprintf(h.marker_set, sizeof h.marker_set, "hand-%d", i % 3);
      h.tracked = false;  // the server ignores it
      h.pose.position_m = {0.5, 0.25, 0.125 * i};
      h.pose.orientation.w = 1;
      hand_w.Write(h);
    }
    if (i <= kRequests) {
      kwsim_XrayRequest r{};
      std::snprintf(r.client_id, sizeof r.client_id, "record-test");
      r.request_id = 7000 + static_cast<uint64_t>(i);
      r.view = kwsim_XRAY_LATERAL;
      r.carm_angles_rad[0] = 0.5;
      r.carm_angles_rad[1] = -0.25;
      r.geometry.columns = 64;
      xray_w.Write(r);
    }
    std::this_thread::sleep_for(5ms);
  }
  for (int i = kInputs + 1; i <= kHands; ++i) {
    kwsim_HandPose h{};
    std::snprintf(h.marker_set, sizeof h.marker_set, "hand-%d", i % 3);
    h.pose.position_m = {0.5, 0.25, 0.125 * i};
    h.pose.orientation.w = 1;
    hand_w.Write(h);
    std::this_thread::sleep_for(5ms);
  }
  ASSERT_TRUE(xray_w.WaitForAcks(10s));
  ASSERT_EQ(server->Wait(60s), 0) << server->output();
  ASSERT_EQ(rec->Wait(30s), 0) << rec->output();
  std::printf("%s", rec->output().c_str());

  json j;
  ASSERT_TRUE(test::RunMcapCheck(file, &j));
  // Schemas and channels: one per kwsim type and topic, omgidl and cdr.
  const std::vector<std::string> types = {"ToolState", "FsmTransition", "Scene",    "VolumeChunk", "VoxelEdit",
                                          "Command",   "CommandReply",  "DeviceInput", "DeviceWrench", "HandPose",
                                          "XrayRequest", "XrayImage",   "ServerStatus", "Assessment"};
  ASSERT_EQ(j["schemas"].size(), types.size());
  ASSERT_EQ(j["channels"].size(), types.size());
  for (size_t i = 0; i < types.size(); ++i) {
    EXPECT_EQ(j["schemas"][i]["name"], "kwsim::" + types[i]);
    EXPECT_EQ(j["schemas"][i]["encoding"], "omgidl");
    EXPECT_EQ(j["channels"][i]["topic"], "kwsim/" + types[i]);
    EXPECT_EQ(j["channels"][i]["messageEncoding"], "cdr");
    EXPECT_EQ(j["channels"][i]["schemaId"], j["schemas"][i]["id"]);
  }
  EXPECT_EQ(j["header"]["library"].get<std::string>().rfind("kwsim-record", 0), 0u);

  // Counts: what the test published, exactly; what the server published.
  EXPECT_EQ(Count(j, "kwsim/HandPose"), static_cast<uint64_t>(kHands));
  EXPECT_EQ(Count(j, "kwsim/DeviceInput"), static_cast<uint64_t>(kInputs));
  EXPECT_EQ(Count(j, "kwsim/XrayRequest"), static_cast<uint64_t>(kRequests));
  const json& last_status = j["topics"]["kwsim/ServerStatus"]["last"]["decoded"];
  ASSERT_TRUE(last_status.is_object());
  const uint64_t tool_published = std::stoull(last_status["toolstate_published"].get<std::string>());
  std::ifstream sin(stats);
  const json st = json::parse(sin);
  const uint64_t tool_missed = st["topics"]["kwsim/ToolState"]["missed"].get<uint64_t>() +
                               st["topics"]["kwsim/ToolState"]["lost"].get<uint64_t>();
  // While it lingers the server repeats its last ToolState once a second
  // (same seq: the recorder counts it as a repeat, not a new sample).
  const uint64_t tool_repeats = st["topics"]["kwsim/ToolState"]["restarts"].get<uint64_t>();
  std::printf("[record] ToolState: %llu recorded (%llu of them lingering repeats) + %llu missed, the server published "
              "%llu (last ServerStatus)\n",
              static_cast<unsigned long long>(Count(j, "kwsim/ToolState")), static_cast<unsigned long long>(tool_repeats),
              static_cast<unsigned long long>(tool_missed), static_cast<unsigned long long>(tool_published));
  EXPECT_GT(tool_published, 500u);
  EXPECT_LE(tool_repeats, 2u) << "--linger 1";
  EXPECT_EQ(Count(j, "kwsim/ToolState") + tool_missed, tool_published + tool_repeats);
  EXPECT_LE(tool_missed, tool_published / 100) << "loopback loses almost nothing";
  EXPECT_EQ(st["missed"].get<uint64_t>(), tool_missed) << "only best-effort ToolState may miss";
  EXPECT_EQ(Count(j, "kwsim/Scene"), 1u);
  EXPECT_GT(Count(j, "kwsim/VolumeChunk"), 100u);
  EXPECT_GE(Count(j, "kwsim/ServerStatus"), 4u);
  EXPECT_EQ(last_status["stopping"], true);
  // Statistics and the recorder's own metadata agree with the messages.
  uint64_t total = 0;
  for (const auto& [topic, t] : j["topics"].items()) total += t["count"].get<uint64_t>();
  EXPECT_EQ(std::stoull(j["statistics"]["messageCount"].get<std::string>()), total);
  std::map<std::string, std::map<std::string, std::string>> meta;
  for (const auto& m : j["metadata"]) meta[m["name"]] = m["metadata"].get<std::map<std::string, std::string>>();
  ASSERT_TRUE(meta.count("kwsim.session") && meta.count("kwsim.recorder"));
  EXPECT_EQ(meta["kwsim.session"]["trainee_id"], "trainee-42");
  EXPECT_EQ(meta["kwsim.session"]["scenario"], j["topics"]["kwsim/Scene"]["first"]["decoded"]["scenario_name"]);
  EXPECT_EQ(meta["kwsim.session"]["device_profile"], j["topics"]["kwsim/Scene"]["first"]["decoded"]["device_name"]);
  EXPECT_NE(meta["kwsim.session"]["device_profile"].find("Virtuose 6D Desktop"), std::string::npos);
  EXPECT_EQ(meta["kwsim.session"]["software_version"].rfind("kwsim ", 0), 0u);
  EXPECT_EQ(meta["kwsim.recorder"]["messages_total"], std::to_string(total));
  EXPECT_EQ(meta["kwsim.recorder"]["closed_cleanly"], "true");

  // Fields decoded by Foxglove's decoder equal what was sent.
  const json& in_first = j["topics"]["kwsim/DeviceInput"]["first"]["decoded"];
  const json& in_last = j["topics"]["kwsim/DeviceInput"]["last"]["decoded"];
  EXPECT_EQ(in_first["device_id"], "test-arm");
  EXPECT_EQ(in_first["seq"], "1");
  EXPECT_EQ(in_last["seq"], std::to_string(kInputs));
  EXPECT_DOUBLE_EQ(in_last["pose"]["position_m"]["x"].get<double>(), 0.001 * kInputs);
  EXPECT_DOUBLE_EQ(in_last["pose"]["position_m"]["y"].get<double>(), -0.002 * kInputs);
  EXPECT_DOUBLE_EQ(in_last["drill_rpm"].get<double>(), 100.0 * kInputs);
  EXPECT_EQ(in_last["lever_pressed"], kInputs % 2 == 0);
  const json& hand_last = j["topics"]["kwsim/HandPose"]["last"]["decoded"];
  EXPECT_EQ(hand_last["marker_set"], "hand-" + std::to_string(kHands % 3));
  EXPECT_DOUBLE_EQ(hand_last["pose"]["position_m"]["z"].get<double>(), 0.125 * kHands);
  const json& req = j["topics"]["kwsim/XrayRequest"]["last"]["decoded"];
  EXPECT_EQ(req["client_id"], "record-test");
  EXPECT_EQ(req["request_id"], std::to_string(7000 + kRequests));
  EXPECT_EQ(req["view"], static_cast<int>(kwsim_XRAY_LATERAL));
  EXPECT_DOUBLE_EQ(req["carm_angles_rad"][1].get<double>(), -0.25);
  EXPECT_EQ(req["geometry"]["columns"], 64);
  // The server's own: the ToolState's tick grid and its unit axis.
  const json& tool = j["topics"]["kwsim/ToolState"]["last"]["decoded"];
  const double ax = tool["wire_axis"]["x"], ay = tool["wire_axis"]["y"], az = tool["wire_axis"]["z"];
  EXPECT_NEAR(ax * ax + ay * ay + az * az, 1.0, 1e-9);
  EXPECT_EQ(std::stoull(tool["seq"].get<std::string>()) % last_status["toolstate_every_ticks"].get<uint64_t>(), 0u);

  // Seeking by the index: the reference reader from the middle gets exactly
  // the messages at or after that log time (our reader counts them too).
  ASSERT_TRUE(j["seek"].is_object());
  const uint64_t mid = std::stoull(j["seek"]["startTime"].get<std::string>());
  mcap::Reader r = mcap::Reader::Open(file);
  uint64_t from_mid = 0;
  r.ReadMessages(mid, UINT64_MAX, [&](const mcap::MessageView&) { return ++from_mid, true; });
  std::printf("[record] %llu messages in %llu chunks; from the middle log time: %llu by @mcap/core, %llu by ours\n",
              static_cast<unsigned long long>(total), static_cast<unsigned long long>(j["chunkCount"].get<uint64_t>()),
              static_cast<unsigned long long>(j["seek"]["count"].get<uint64_t>()),
              static_cast<unsigned long long>(from_mid));
  EXPECT_GT(j["chunkCount"].get<uint64_t>(), 2u);
  EXPECT_EQ(j["seek"]["count"].get<uint64_t>(), from_mid);
  EXPECT_GT(from_mid, 0u);
  EXPECT_LT(from_mid, total);
}

TEST_F(RecordE2E, KilledWithSigkillItLeavesAllButTheLastSecond) {
  const std::string file = (dir_ / "killed.mcap").string();
  auto rec = std::make_unique<Subprocess>(std::vector<std::string>{test::BinPath("kwsim-record"), "-o", file,
                                                                   "--status-interval", "0"});
  ASSERT_TRUE(rec->WaitForLine("kwsim-record: recording", 20s)) << rec->output();
  auto server = Server({"--clock", "realtime", "--duration", "8"});
  std::this_thread::sleep_for(4s);
  const uint64_t killed_ns = RealtimeNs();
  rec->Kill(SIGKILL);
  rec->Wait(10s);
  json j;
  ASSERT_TRUE(test::RunMcapCheck(file + " --stream", &j));
  const json& tool = j["topics"]["kwsim/ToolState"];
  ASSERT_TRUE(tool.is_object()) << j.dump().substr(0, 2000);
  const uint64_t last_ns = std::stoull(tool["last"]["logTime"].get<std::string>());
  const double lost_s = static_cast<double>(killed_ns - last_ns) * 1e-9;
  std::printf("[record] SIGKILL: the reference stream reader got %llu messages (%llu ToolStates, the last %.3f s before "
              "the kill); stream ended cleanly %d, %llu bytes left over\n",
              static_cast<unsigned long long>(j["stream"]["messages"].get<uint64_t>()),
              static_cast<unsigned long long>(tool["count"].get<uint64_t>()), lost_s,
              j["stream"]["endedCleanly"].get<bool>(), static_cast<unsigned long long>(j["stream"]["bytesRemaining"].get<uint64_t>()));
  EXPECT_LE(lost_s, 1.0) << "at most the last second lost";
  EXPECT_GT(tool["count"].get<uint64_t>(), 500u);
  EXPECT_TRUE(j["stream"]["error"].is_null()) << j["stream"]["error"];
  // The ToolStates that are there have no holes: the tick grid is whole.
  const uint64_t first_seq = std::stoull(tool["first"]["decoded"]["seq"].get<std::string>());
  const uint64_t last_seq = std::stoull(tool["last"]["decoded"]["seq"].get<std::string>());
  const uint64_t every = (last_seq - first_seq) / std::max<uint64_t>(1, tool["count"].get<uint64_t>() - 1);
  EXPECT_EQ(first_seq + every * (tool["count"].get<uint64_t>() - 1), last_seq);
  // Our reader (used by replay and report) keeps the same messages.
  mcap::Reader r = mcap::Reader::Open(file);
  EXPECT_TRUE(r.truncated());
  uint64_t ours = 0;
  r.ReadMessages(0, UINT64_MAX, [&](const mcap::MessageView&) { return ++ours, true; });
  EXPECT_EQ(ours, j["stream"]["messages"].get<uint64_t>());
  EXPECT_EQ(server->Wait(60s), 0) << server->output();
}

TEST_F(RecordE2E, RotatedFilesEachStandAloneAndTogetherHoldEverySample) {
  const std::string base = (dir_ / "rotated.mcap").string();
  const std::string stats = (dir_ / "rotated-stats.json").string();
  auto rec = std::make_unique<Subprocess>(std::vector<std::string>{
      test::BinPath("kwsim-record"), "-o", base, "--split-duration-s", "1.5", "--until-server-finished",
      "--status-interval", "0", "--stats-json", stats});
  ASSERT_TRUE(rec->WaitForLine("kwsim-record: recording", 20s)) << rec->output();
  auto server = Server({"--clock", "realtime", "--duration", "4", "--linger", "1"});
  ASSERT_EQ(server->Wait(60s), 0) << server->output();
  ASSERT_EQ(rec->Wait(30s), 0) << rec->output();
  std::ifstream sin(stats);
  const json st = json::parse(sin);
  const auto files = st["files"].get<std::vector<std::string>>();
  std::printf("[record] rotation every 1.5 s: %zu files\n", files.size());
  ASSERT_GE(files.size(), 3u);
  uint64_t tools = 0, scenes = 0;
  for (size_t i = 0; i < files.size(); ++i) {
    char suffix[32];
    std::snprintf(suffix, sizeof suffix, "-%04zu.mcap", i + 1);
    EXPECT_NE(files[i].find(suffix), std::string::npos) << files[i];
    json j;
    ASSERT_TRUE(test::RunMcapCheck(files[i], &j)) << files[i];
    // Each file stands alone: a reader of it alone gets the scene and the
    // volume (re-written at its start), and the session metadata.
    EXPECT_GE(Count(j, "kwsim/Scene"), 1u) << files[i];
    EXPECT_GT(Count(j, "kwsim/VolumeChunk"), 100u) << files[i];
    bool session_meta = false;
    for (const auto& m : j["metadata"]) session_meta = session_meta || m["name"] == "kwsim.session";
    EXPECT_TRUE(session_meta) << files[i];
    std::printf("[record]   %s: %llu ToolStates, %llu Scenes, %llu VolumeChunks\n", files[i].c_str(),
                static_cast<unsigned long long>(Count(j, "kwsim/ToolState")),
                static_cast<unsigned long long>(Count(j, "kwsim/Scene")),
                static_cast<unsigned long long>(Count(j, "kwsim/VolumeChunk")));
    tools += Count(j, "kwsim/ToolState");
    scenes += Count(j, "kwsim/Scene");
  }
  // Streams are split, not copied: the ToolStates add up to what was received.
  EXPECT_EQ(tools, st["topics"]["kwsim/ToolState"]["messages"].get<uint64_t>());
  EXPECT_EQ(scenes, st["topics"]["kwsim/Scene"]["messages"].get<uint64_t>() + files.size() - 1)
      << "the Scene re-written at the start of every file after the first";
}

TEST_F(RecordE2E, RotationBySizeClosesEachFileJustPastTheLimit) {
  const std::string base = (dir_ / "sized.mcap").string();
  const std::string stats = (dir_ / "sized-stats.json").string();
  auto rec = std::make_unique<Subprocess>(std::vector<std::string>{
      test::BinPath("kwsim-record"), "-o", base, "--split-size-mb", "0.1", "--until-server-finished",
      "--status-interval", "0", "--stats-json", stats});
  ASSERT_TRUE(rec->WaitForLine("kwsim-record: recording", 20s)) << rec->output();
  auto server = Server({"--clock", "realtime", "--duration", "5", "--linger", "1"});
  ASSERT_EQ(server->Wait(60s), 0) << server->output();
  ASSERT_EQ(rec->Wait(30s), 0) << rec->output();
  std::ifstream sin(stats);
  const json st = json::parse(sin);
  const auto files = st["files"].get<std::vector<std::string>>();
  ASSERT_GE(files.size(), 2u);
  // A file is closed at the first poll that finds it holding 0.1 MiB of data
  // beyond the latched state re-written at its start (the volume alone is
  // ~0.1-0.9 MB as it compresses: counting it would start a new file at
  // every poll). Its data section then ends at most what arrived since the
  // last poll past the limit; the summary (one schema per type with the IDL
  // text, the indexes) comes after. The first file takes the volume's
  // initial burst within one poll, so only its lower bound is checked.
  const auto latched = st["files_latched_bytes"].get<std::vector<uint64_t>>();
  ASSERT_EQ(latched.size(), files.size());
  EXPECT_LT(latched[0], 100u) << "the first file has no re-written state, only the header";
  constexpr uint64_t kLimit = 1024 * 1024 / 10, kSlack = 128 * 1024;
  uint64_t tools = 0;
  for (size_t i = 0; i < files.size(); ++i) {
    const uint64_t size = std::filesystem::file_size(files[i]);
    // The Footer (opcode, length, summary_start, summary_offset_start, crc)
    // and the magic close the file: summary_start is where the data ends.
    std::ifstream f(files[i], std::ios::binary);
    f.seekg(static_cast<std::streamoff>(size - 8 - 29 + 9));
    uint8_t b[8] = {};
    f.read(reinterpret_cast<char*>(b), 8);
    uint64_t summary_start = 0;
    for (int k = 7; k >= 0; --k) summary_start = summary_start << 8 | b[k];
    json j;
    ASSERT_TRUE(test::RunMcapCheck(files[i], &j)) << files[i];
    std::printf("[record] split by size: %s %llu bytes, data to %llu (%llu latched), %llu ToolStates, %llu "
                "VolumeChunks\n",
                files[i].c_str(), static_cast<unsigned long long>(size),
                static_cast<unsigned long long>(summary_start), static_cast<unsigned long long>(latched[i]),
                static_cast<unsigned long long>(Count(j, "kwsim/ToolState")),
                static_cast<unsigned long long>(Count(j, "kwsim/VolumeChunk")));
    ASSERT_LT(latched[i], summary_start) << files[i];
    ASSERT_LT(summary_start, size) << files[i];
    const uint64_t fresh = summary_start - latched[i];
    if (i + 1 < files.size()) {
      EXPECT_GE(fresh, kLimit) << files[i] << " closed before it reached the limit";
    }
    if (i > 0) {
      EXPECT_LE(fresh, kLimit + kSlack) << files[i];
      EXPECT_GT(latched[i], 20u * 1024) << files[i] << ": the volume re-written at its start";
      EXPECT_GT(Count(j, "kwsim/ToolState"), 0u) << files[i] << ": each file holds new samples";
    }
    EXPECT_GE(Count(j, "kwsim/Scene"), 1u) << files[i];
    tools += Count(j, "kwsim/ToolState");
  }
  EXPECT_EQ(tools, st["topics"]["kwsim/ToolState"]["messages"].get<uint64_t>());
}

}  // namespace
}  // namespace kwsim
