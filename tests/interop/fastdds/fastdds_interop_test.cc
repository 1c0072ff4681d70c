// Fast DDS interop (issue 12, points 3 and 4): kwsim-fastdds-peer, a client
// on eProsima Fast DDS with fastddsgen types, against a real kwsim-server on
// Cyclone over loopback. Every field of every ToolState, FsmTransition and
// Scene the peer decodes must equal what a Cyclone reader in this test got
// for the same sample (same seq; revision for Scene), and a Command from
// Fast DDS must be answered with its client_id and command_id. Then the same
// with ROS 2 names (server --ros2-names; the peer spells the ROS 2 names out
// itself, and the names the server announces are checked here by hand).
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <span>
#include <sstream>
#include <string>
#include <vector>

#include "common/dds/endpoint.h"
#include "common/dds/raw_reader.h"
#include "tests/server/app/server_fixture.h"
#include "tests/support/subprocess.h"

namespace kwsim {
namespace {

using namespace std::chrono_literals;
using nlohmann::json;
using test::Subprocess;

// The Cyclone samples in the JSON form the peer prints (field names as in
// the IDL, enums as ordinals, non-finite numbers as strings): written here
// independently of the peer.
json Num(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return v;
}
json J(const kwsim_Vec3& v) { return {{"x", Num(v.x)}, {"y", Num(v.y)}, {"z", Num(v.z)}}; }
json J(const kwsim_Quat& q) { return {{"w", Num(q.w)}, {"x", Num(q.x)}, {"y", Num(q.y)}, {"z", Num(q.z)}}; }
json J(const kwsim_Pose& p) { return {{"position_m", J(p.position_m)}, {"orientation", J(p.orientation)}}; }
json U(int e) { return static_cast<uint32_t>(e); }

json J(const kwsim_ToolState& s) {
  return {{"seq", s.seq}, {"stamp_ns", s.stamp_ns}, {"sim_time_s", Num(s.sim_time_s)}, {"state", U(s.state)},
          {"device_pose", J(s.device_pose)}, {"driller_pose", J(s.driller_pose)}, {"velocity_mps", J(s.velocity_mps)},
          {"angular_velocity_radps", J(s.angular_velocity_radps)}, {"wire_tip_m", J(s.wire_tip_m)},
          {"wire_axis", J(s.wire_axis)}, {"force_N", J(s.force_N)}, {"torque_Nm", J(s.torque_Nm)},
          {"drill_rpm", Num(s.drill_rpm)}, {"drill_button", s.drill_button}, {"lever_pressed", s.lever_pressed},
          {"wire_id", s.wire_id}, {"wire_free_length_m", Num(s.wire_free_length_m)}, {"depth_m", Num(s.depth_m)},
          {"thrust_N", Num(s.thrust_N)}, {"feed_rate_mps", Num(s.feed_rate_mps)},
          {"tip_density_gcc", Num(s.tip_density_gcc)}, {"tip_tissue", U(s.tip_tissue)},
          {"incidence_angle_rad", Num(s.incidence_angle_rad)}, {"device_health", U(s.device_health)},
          {"force_limit_N", Num(s.force_limit_N)}, {"continuous_load", Num(s.continuous_load)}};
}

json J(const kwsim_FsmTransition& t) {
  return {{"seq", t.seq}, {"attempt_id", t.attempt_id}, {"stamp_ns", t.stamp_ns}, {"sim_time_s", Num(t.sim_time_s)},
          {"number", U(t.number)}, {"from_state", U(t.from_state)}, {"to_state", U(t.to_state)},
          {"cause", U(t.cause)}, {"wire_tip_m", J(t.wire_tip_m)}, {"wire_axis", J(t.wire_axis)},
          {"depth_m", Num(t.depth_m)}, {"incidence_angle_rad", Num(t.incidence_angle_rad)}};
}

json J(const kwsim_Scene& s) {
  const auto& v = s.volume;
  json bones = json::array(), wires = json::array(), risks = json::array();
  for (uint32_t i = 0; i < s.bones._length; ++i) {
    const auto& b = s.bones._buffer[i];
    bones.push_back({{"name", b.name}, {"base_m", J(b.base_m)}, {"head_m", J(b.head_m)},
                     {"shaft_radius_m", Num(b.shaft_radius_m)}, {"cortex_thickness_m", Num(b.cortex_thickness_m)}});
  }
  for (uint32_t i = 0; i < s.wires._length; ++i) {
    const auto& w = s.wires._buffer[i];
    wires.push_back({{"wire_id", w.wire_id}, {"instance", w.instance}, {"diameter_m", Num(w.diameter_m)},
                     {"length_m", Num(w.length_m)}, {"status", U(w.status)}, {"tip_m", J(w.tip_m)},
                     {"rear_m", J(w.rear_m)}});
  }
  for (uint32_t i = 0; i < s.risk_structures._length; ++i) {
    const auto& r = s.risk_structures._buffer[i];
    risks.push_back({{"name", r.name}, {"label", U(r.label)}, {"start_m", J(r.start_m)}, {"end_m", J(r.end_m)},
                     {"radius_m", Num(r.radius_m)}});
  }
  return {{"schema_version", s.schema_version}, {"session_id", s.session_id}, {"attempt_id", s.attempt_id},
          {"revision", s.revision}, {"scenario_name", s.scenario_name},
          {"volume", {{"dims", {v.dims[0], v.dims[1], v.dims[2]}}, {"voxel_size_m", Num(v.voxel_size_m)},
                      {"brick_edge", v.brick_edge}, {"brick_dims", {v.brick_dims[0], v.brick_dims[1], v.brick_dims[2]}},
                      {"stored_bricks", v.stored_bricks}, {"volume_pose", J(v.volume_pose)}}},
          {"bones", bones}, {"wires", wires}, {"risk_structures", risks},
          {"plan", {{"bone", s.plan.bone}, {"entry_m", J(s.plan.entry_m)}, {"direction", J(s.plan.direction)},
                    {"target_m", J(s.plan.target_m)}, {"max_angle_error_rad", Num(s.plan.max_angle_error_rad)}}},
          {"hand_pose", J(s.hand_pose)}, {"device_max_force_N", Num(s.device_max_force_N)},
          {"device_max_torque_Nm", Num(s.device_max_torque_Nm)}, {"thrust_scale", Num(s.thrust_scale)},
          {"device_name", s.device_name}, {"device_continuous_force_N", Num(s.device_continuous_force_N)}};
}

// Leaves by path ("device_pose/position_m/x", "bones/3/name").
void Flatten(const json& j, const std::string& path, std::map<std::string, json>* out) {
  if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it) Flatten(it.value(), path + "/" + it.key(), out);
  } else if (j.is_array()) {
    for (size_t i = 0; i < j.size(); ++i) Flatten(j[i], path + "/" + std::to_string(i), out);
    if (j.empty()) (*out)[path] = "[]";
  } else {
    (*out)[path] = j;
  }
}

struct Comparison {
  size_t samples = 0;  // compared (in both)
  size_t leaves = 0;   // fields compared, all samples together
  size_t mismatches = 0;
  std::set<std::string> varying;  // leaves that took more than one value
};

// Compares every leaf of the samples both sides have, by key; reports the
// first few differences by topic, key and field.
Comparison Compare(const char* topic, const std::map<uint64_t, json>& cyclone, const std::map<uint64_t, json>& fastdds) {
  Comparison c;
  std::map<std::string, json> first;
  for (const auto& [key, want] : cyclone) {
    auto it = fastdds.find(key);
    if (it == fastdds.end()) continue;
    ++c.samples;
    std::map<std::string, json> a, b;
    Flatten(want, "", &a);
    Flatten(it->second, "", &b);
    b.erase("/topic");
    for (const auto& [path, value] : a) {
      ++c.leaves;
      auto f = b.find(path);
      const bool same = f != b.end() && f->second == value;
      if (!same && ++c.mismatches <= 10)
        ADD_FAILURE() << topic << " " << key << " " << path << ": Cyclone " << value.dump() << ", Fast DDS "
                      << (f == b.end() ? "(missing)" : f->second.dump());
      auto [fit, fresh] = first.try_emplace(path, value);
      if (!fresh && fit->second != value) c.varying.insert(path);
    }
    for (const auto& [path, value] : b)
      if (!a.count(path) && ++c.mismatches <= 10) ADD_FAILURE() << topic << " " << key << " " << path << ": only in Fast DDS";
  }
  return c;
}

// Adds the topics and types of the writers Cyclone has discovered so far
// (its DCPSPublication built-in topic) to `out`.
void ReadAnnouncedWriters(dds_entity_t builtin_reader, std::map<std::string, std::string>* out) {
  void* buf[256] = {nullptr};
  dds_sample_info_t info[256];
  const int n = dds_read(builtin_reader, buf, info, 256, 256);
  for (int i = 0; i < n; ++i) {
    const auto* e = static_cast<const dds_builtintopic_endpoint_t*>(buf[i]);
    if (info[i].valid_data && e->topic_name && e->type_name) (*out)[e->topic_name] = e->type_name;
  }
  if (n > 0) dds_return_loan(builtin_reader, buf, n);
}

std::vector<std::string> operator+(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

struct Naming {
  const char* name;
  bool ros2;
};
void PrintTo(const Naming& n, std::ostream* os) { *os << n.name; }

class FastDdsInterop : public test::ServerFixture, public ::testing::WithParamInterface<Naming> {
 protected:
  std::vector<std::string> PeerArgs(const std::string& mode) {
    std::vector<std::string> a = {test::BinPath("kwsim-fastdds-peer"), mode, "--domain", std::to_string(domain_)};
    if (GetParam().ros2) a.push_back("--ros2");
    return a;
  }
};

// One command from Fast DDS; returns the reply line the peer printed.
json SendCommand(const std::vector<std::string>& args) {
  Subprocess peer(args);
  const int rc = peer.Wait(20s);
  EXPECT_EQ(rc, 0) << peer.output();
  std::istringstream lines(peer.output());
  std::string line;
  while (std::getline(lines, line)) {
    auto j = json::parse(line, nullptr, false);
    if (!j.is_discarded() && j.value("topic", "") == "CommandReply") return j;
  }
  ADD_FAILURE() << "no CommandReply from the peer: " << peer.output();
  return json::object();
}

TEST_P(FastDdsInterop, EveryFieldDecodesAlikeAndCommandsAreAnswered) {
  const bool ros2 = GetParam().ros2;
  {
    // A short script: the tip touches the bone and is pulled out, three
    // times in 4 s (transitions #1, #11, #1, #11, #1), for FsmTransitions
    // within a short real-time run.
    std::ifstream in(scenario_);
    auto j = json::parse(in);
    in.close();
    auto at = [](double t_s, double z_mm) {
      return json{{"t_s", t_s}, {"target", {{"frame", "plan"}, {"position_mm", {0, 0, z_mm}}}}};
    };
    j["start_tip_mm"] = {0, 0, -10};
    j["timeline"] = {at(0, -10), at(0.8, 0.8), at(1.6, -10), at(2.4, 0.8), at(3.2, -10), at(4.0, 0.8)};
    std::ofstream(scenario_) << j.dump(2);
  }
  // The Cyclone reference reader: kwsim's own layer, in the same naming.
  dds::Participant p({domain_, "", "interop-reference", ros2 ? "ros2" : "kwsim"});
  const dds::QosOverrides deep{.history_depth = 8192};
  dds::Reader<kwsim_ToolState> tool_r(p, dds::QosProfile::kStateStream, dds::TopicTraits<kwsim_ToolState>::kName, deep);
  dds::Reader<kwsim_FsmTransition> fsm_r(p);
  dds::Reader<kwsim_Scene> scene_r(p);
  dds::Reader<kwsim_CommandReply> reply_r(p);
  // Serialized forms, for the data representation each side puts on the
  // wire: the encapsulation header's first two bytes (00 01: plain CDR,
  // little-endian, i.e. XCDR1; XCDR2 would be 00 07).
  dds::RawReader raw_tool(p, *dds::TopicTraits<kwsim_ToolState>::Descriptor(), dds::TopicTraits<kwsim_ToolState>::kName,
                          dds::QosProfile::kStateStream);
  dds::RawReader raw_cmd(p, *dds::TopicTraits<kwsim_Command>::Descriptor(), dds::TopicTraits<kwsim_Command>::kName,
                         dds::QosProfile::kCommand);
  std::set<std::string> tool_encodings, cmd_encodings;
  auto encoding = [](std::span<const uint8_t> b) {
    char hex[8];
    std::snprintf(hex, sizeof hex, "%02x %02x", b.size() > 0 ? b[0] : 0xff, b.size() > 1 ? b[1] : 0xff);
    return std::string(hex);
  };

  Subprocess sub(PeerArgs("subscribe") + std::vector<std::string>{"--duration", "60"});
  ASSERT_TRUE(sub.WaitForLine("\"event\":\"subscribed\"", 20s)) << sub.output();
  // The servo waits 1.5 s after the server is up so that both readers have
  // matched it before the first ToolState.
  std::vector<std::string> server_args = {"--clock", "realtime", "--duration", "5", "--start-after", "1.5"};
  if (ros2) server_args.push_back("--ros2-names");
  auto server = Server(server_args);

  std::map<uint64_t, json> tools, fsms, scenes;
  std::vector<kwsim_CommandReply> replies;
  auto take = [&] {
    tool_r.TakeEach([&](const kwsim_ToolState& s, const dds::SampleInfo&) { tools[s.seq] = J(s); });
    fsm_r.TakeEach([&](const kwsim_FsmTransition& s, const dds::SampleInfo&) { fsms[s.seq] = J(s); });
    scene_r.TakeEach([&](const kwsim_Scene& s, const dds::SampleInfo&) { scenes[s.revision] = J(s); });
    reply_r.TakeEach([&](const kwsim_CommandReply& r, const dds::SampleInfo&) { replies.push_back(r); });
    raw_tool.TakeEach([&](std::span<const uint8_t> b, const dds::RawSampleInfo&) { tool_encodings.insert(encoding(b)); });
    raw_cmd.TakeEach([&](std::span<const uint8_t> b, const dds::RawSampleInfo&) { cmd_encodings.insert(encoding(b)); });
    sub.WaitForLine("\n\n", 1ms);  // drains the peer's stdout so that it never blocks
  };
  ASSERT_TRUE(dds::PollUntil([&] { take(); return !scenes.empty(); }, 20s)) << "no Scene on Cyclone";
  // What ROS 2 tools would list: the writers' topic and type names, by hand.
  const std::map<std::string, std::string> want_writers =
      ros2 ? std::map<std::string, std::string>{{"rt/kwsim/tool_state", "kwsim_msgs::msg::dds_::ToolState_"},
                                                {"rt/kwsim/fsm_transition", "kwsim_msgs::msg::dds_::FsmTransition_"},
                                                {"rt/kwsim/scene", "kwsim_msgs::msg::dds_::Scene_"},
                                                {"rt/kwsim/command_reply", "kwsim_msgs::msg::dds_::CommandReply_"},
                                                {"rt/kwsim/volume_chunk", "kwsim_msgs::msg::dds_::VolumeChunk_"},
                                                {"rt/kwsim/server_status", "kwsim_msgs::msg::dds_::ServerStatus_"}}
           : std::map<std::string, std::string>{{"kwsim/ToolState", "kwsim::ToolState"},
                                                {"kwsim/FsmTransition", "kwsim::FsmTransition"},
                                                {"kwsim/Scene", "kwsim::Scene"},
                                                {"kwsim/CommandReply", "kwsim::CommandReply"},
                                                {"kwsim/VolumeChunk", "kwsim::VolumeChunk"},
                                                {"kwsim/ServerStatus", "kwsim::ServerStatus"}};
  dds::Entity builtin(dds::Check(dds_create_reader(p.handle(), DDS_BUILTIN_TOPIC_DCPSPUBLICATION, nullptr, nullptr),
                                 "dds_create_reader", "DCPSPublication"));
  std::map<std::string, std::string> announced;
  dds::PollUntil([&] {
    take();
    ReadAnnouncedWriters(builtin.get(), &announced);
    for (const auto& [topic, type] : want_writers)
      if (!announced.count(topic)) return false;
    return true;
  }, 5s);
  for (const auto& [topic, type] : want_writers) {
    auto it = announced.find(topic);
    ASSERT_NE(it, announced.end()) << topic << " not announced";
    EXPECT_EQ(it->second, type) << topic;
  }
  // None under the other naming: a lab on ROS 2 names is on them alone.
  for (const auto& [topic, type] : announced)
    EXPECT_EQ(topic.rfind(ros2 ? "kwsim/" : "rt/", 0), std::string::npos) << topic << " " << type;

  // A Command from Fast DDS while the servo runs: a run-time parameter
  // (accepted; the new Scene must show it) and an out-of-range one
  // (rejected, with a reason that names it).
  const std::string client_id = std::string("fastdds-interop-") + GetParam().name;
  // The command peers take their transport from the XML profile shipped for
  // Fast DDS users; the subscriber sets the same up in code.
  auto cmd = [&](uint64_t id, double value) {
    auto a = PeerArgs("command");
    a.push_back("--min-readers");  // the server's and raw_cmd
    a.push_back("2");
    a.push_back("--xml");
    a.push_back(KWSIM_SOURCE_DIR "/interop/fastdds/fastdds-loopback.xml");
    for (const std::string& s : {std::string("--client-id"), client_id, std::string("--command-id"), std::to_string(id),
                                 std::string("--kind"), std::string("5"), std::string("--text"),
                                 std::string("thrust_scale"), std::string("--value"), std::to_string(value)})
      a.push_back(s);
    return a;
  };
  json accepted, rejected;
  std::thread commands([&] {
    accepted = SendCommand(cmd(41, 1.75));
    rejected = SendCommand(cmd(42, 7.0));
  });
  while (server->Wait(1ms) == -1000) take();
  commands.join();
  EXPECT_EQ(server->Wait(1s), 0) << server->output();
  const auto settle = std::chrono::steady_clock::now() + 1s;
  while (std::chrono::steady_clock::now() < settle) take();
  sub.Kill(SIGTERM);
  EXPECT_EQ(sub.Wait(10s), 0) << sub.output();

  // The replies, on Fast DDS and on Cyclone.
  EXPECT_EQ(accepted.value("client_id", ""), client_id);
  EXPECT_EQ(accepted.value("command_id", 0u), 41u);
  EXPECT_EQ(accepted.value("status", 9u), 0u) << accepted.dump();  // COMMAND_ACCEPTED
  EXPECT_EQ(accepted.value("reason", "?"), "");
  EXPECT_EQ(rejected.value("command_id", 0u), 42u);
  EXPECT_EQ(rejected.value("status", 9u), 1u) << rejected.dump();  // COMMAND_REJECTED
  EXPECT_NE(rejected.value("reason", "").find("thrust_scale"), std::string::npos) << rejected.dump();
  int cyclone_replies = 0;
  for (const auto& r : replies) {
    if (std::string(r.client_id) != client_id) continue;
    ++cyclone_replies;
    const json& fast = r.command_id == 41 ? accepted : rejected;
    EXPECT_EQ(fast.value("reason", "?"), r.reason) << r.command_id;
    EXPECT_EQ(fast.value("status", 9u), static_cast<uint32_t>(r.status)) << r.command_id;
  }
  EXPECT_EQ(cyclone_replies, 2);
  // Both stacks on XCDR1: Cyclone's ToolState, Fast DDS's Command.
  EXPECT_EQ(tool_encodings, (std::set<std::string>{"00 01"}));
  EXPECT_EQ(cmd_encodings, (std::set<std::string>{"00 01"}));
  // The server decoded the Fast DDS Command's text and value: a Scene with
  // thrust_scale 1.75 followed.
  bool applied = false;
  for (const auto& [rev, s] : scenes) applied = applied || s["thrust_scale"] == 1.75;
  EXPECT_TRUE(applied) << "no Scene with thrust_scale 1.75 after the Fast DDS command";

  // The peer's samples against Cyclone's.
  std::map<uint64_t, json> f_tools, f_fsms, f_scenes;
  std::istringstream lines(sub.output());
  std::string line;
  size_t lines_read = 0;
  while (std::getline(lines, line)) {
    auto j = json::parse(line, nullptr, false);
    ASSERT_FALSE(j.is_discarded()) << "not JSON: " << line;
    ++lines_read;
    const std::string topic = j.value("topic", "");
    if (topic == "ToolState") f_tools[j["seq"].get<uint64_t>()] = j;
    if (topic == "FsmTransition") f_fsms[j["seq"].get<uint64_t>()] = j;
    if (topic == "Scene") f_scenes[j["revision"].get<uint64_t>()] = j;
  }
  const Comparison t = Compare("ToolState", tools, f_tools);
  const Comparison f = Compare("FsmTransition", fsms, f_fsms);
  const Comparison s = Compare("Scene", scenes, f_scenes);
  std::printf("[interop %s] ToolState: Cyclone %zu, Fast DDS %zu, compared %zu (%zu fields, %zu varying leaves)\n",
              GetParam().name, tools.size(), f_tools.size(), t.samples, t.leaves, t.varying.size());
  std::printf("[interop %s] FsmTransition: Cyclone %zu, Fast DDS %zu, compared %zu (%zu fields)\n", GetParam().name,
              fsms.size(), f_fsms.size(), f.samples, f.leaves);
  std::printf("[interop %s] Scene: Cyclone %zu, Fast DDS %zu, compared %zu (%zu fields)\n", GetParam().name,
              scenes.size(), f_scenes.size(), s.samples, s.leaves);
  EXPECT_EQ(t.mismatches + f.mismatches + s.mismatches, 0u);
  // Every field: ToolState has 50 leaves, FsmTransition 16; a Scene its 44
  // fixed ones, 9 per bone, 11 per wire and 9 per risk structure (about
  // 1600 with the default phantom).
  EXPECT_EQ(t.leaves, 50 * t.samples);
  EXPECT_EQ(f.leaves, 16 * f.samples);
  EXPECT_GE(s.leaves, 500 * s.samples);
  EXPECT_GE(f_tools.size(), tools.size() * 9 / 10);
  // 5 s at 250 Hz is 1250 ToolStates; best-effort on loopback loses few.
  EXPECT_GE(tools.size(), 1100u);
  EXPECT_GE(t.samples, 1000u);
  EXPECT_GE(t.samples, tools.size() * 9 / 10);
  // The comparison covers data that moves, not constants: at least 20 of
  // ToolState's 50 leaves change during the run.
  EXPECT_GE(t.varying.size(), 20u);
  // Reliable, latched: the same set on both sides.
  std::vector<uint32_t> numbers;
  for (const auto& [seq, t] : fsms) numbers.push_back(t["number"].get<uint32_t>());
  EXPECT_EQ(numbers, (std::vector<uint32_t>{1, 11, 1, 11, 1}));
  EXPECT_EQ(f.samples, fsms.size());
  EXPECT_EQ(f_fsms.size(), fsms.size());
  EXPECT_GE(scenes.size(), 2u);  // the first and the one after the accepted command
  EXPECT_EQ(s.samples, scenes.size());
  EXPECT_EQ(f_scenes.size(), scenes.size());
  EXPECT_GT(lines_read, t.samples);

}

INSTANTIATE_TEST_SUITE_P(Names, FastDdsInterop, ::testing::Values(Naming{"kwsim", false}, Naming{"ros2", true}),
                         [](const auto& info) { return std::string(info.param.name); });

}  // namespace
}  // namespace kwsim
