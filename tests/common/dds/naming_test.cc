// DDS naming (common/dds/naming.h): the ROS 2 names of every kwsim topic and
// type, the setting's parsing, and that the naming decides who matches whom
// on real Cyclone DDS. The Fast DDS interop test checks the names against
// another stack (tests/interop/fastdds).
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <map>
#include <set>
#include <string>
#include <thread>

#include "common/dds/endpoint.h"
#include "common/dds/naming.h"
#include "common/dds/raw_reader.h"
#include "tests/support/subprocess.h"

namespace kwsim::dds {
namespace {

using namespace std::chrono_literals;

TEST(DdsNaming, EveryTopicHasItsRos2NameAndType) {
  // Written out by hand: what `ros2 topic list -t` shows, less "rt".
  const std::map<std::string, std::pair<std::string, std::string>> want = {
      {"kwsim/ToolState", {"rt/kwsim/tool_state", "kwsim_msgs::msg::dds_::ToolState_"}},
      {"kwsim/FsmTransition", {"rt/kwsim/fsm_transition", "kwsim_msgs::msg::dds_::FsmTransition_"}},
      {"kwsim/Scene", {"rt/kwsim/scene", "kwsim_msgs::msg::dds_::Scene_"}},
      {"kwsim/VolumeChunk", {"rt/kwsim/volume_chunk", "kwsim_msgs::msg::dds_::VolumeChunk_"}},
      {"kwsim/VoxelEdit", {"rt/kwsim/voxel_edit", "kwsim_msgs::msg::dds_::VoxelEdit_"}},
      {"kwsim/Command", {"rt/kwsim/command", "kwsim_msgs::msg::dds_::Command_"}},
      {"kwsim/CommandReply", {"rt/kwsim/command_reply", "kwsim_msgs::msg::dds_::CommandReply_"}},
      {"kwsim/DeviceInput", {"rt/kwsim/device_input", "kwsim_msgs::msg::dds_::DeviceInput_"}},
      {"kwsim/DeviceWrench", {"rt/kwsim/device_wrench", "kwsim_msgs::msg::dds_::DeviceWrench_"}},
      {"kwsim/HandPose", {"rt/kwsim/hand_pose", "kwsim_msgs::msg::dds_::HandPose_"}},
      {"kwsim/XrayRequest", {"rt/kwsim/xray_request", "kwsim_msgs::msg::dds_::XrayRequest_"}},
      {"kwsim/XrayImage", {"rt/kwsim/xray_image", "kwsim_msgs::msg::dds_::XrayImage_"}},
      {"kwsim/ServerStatus", {"rt/kwsim/server_status", "kwsim_msgs::msg::dds_::ServerStatus_"}},
      {"kwsim/Assessment", {"rt/kwsim/assessment", "kwsim_msgs::msg::dds_::Assessment_"}}};
  size_t seen = 0;
  ForEachTopicType([&]<typename T>() {
    const std::string name = TopicTraits<T>::kName;
    auto it = want.find(name);
    ASSERT_NE(it, want.end()) << name << ": a topic this test does not know";
    ++seen;
    EXPECT_EQ(WireTopicName(name, Naming::kKwsim), name);
    EXPECT_EQ(WireTopicName(name, Naming::kRos2), it->second.first);
    const dds_topic_descriptor_t* d = TopicTraits<T>::Descriptor();
    EXPECT_EQ(WireDescriptor(*d, Naming::kKwsim), d);
    const dds_topic_descriptor_t* r = WireDescriptor(*d, Naming::kRos2);
    EXPECT_EQ(std::string(r->m_typename), it->second.second);
    EXPECT_EQ(WireDescriptor(*d, Naming::kRos2), r) << "one copy per type";
    EXPECT_EQ(r->m_ops, d->m_ops);
    EXPECT_EQ(r->m_size, d->m_size);
    EXPECT_EQ(r->m_flagset & DDS_TOPIC_XTYPES_METADATA, 0u);
  });
  EXPECT_EQ(seen, want.size());
  EXPECT_EQ(WireTopicName("kwsim/ToolState/echo", Naming::kRos2), "rt/kwsim/tool_state/echo");
}

TEST(DdsNaming, TheSettingIsKwsimOrRos2AndABadValueIsNamed) {
  unsetenv("KWSIM_DDS_NAMING");
  EXPECT_EQ(NamingFromEnv(), Naming::kKwsim);
  EXPECT_EQ(ParseNaming("", "test"), Naming::kKwsim);
  setenv("KWSIM_DDS_NAMING", "ros2", 1);
  EXPECT_EQ(NamingFromEnv(), Naming::kRos2);
  EXPECT_EQ(ParseNaming("", "test"), Naming::kRos2);
  EXPECT_EQ(ParseNaming("kwsim", "test"), Naming::kKwsim) << "an explicit setting wins over the environment";
  setenv("KWSIM_DDS_NAMING", "ROS2", 1);
  try {
    NamingFromEnv();
    ADD_FAILURE() << "no error for KWSIM_DDS_NAMING=ROS2";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("KWSIM_DDS_NAMING"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("'ROS2'"), std::string::npos) << e.what();
  }
  unsetenv("KWSIM_DDS_NAMING");
  EXPECT_THROW(Participant({0, "", "bad", "ros"}), std::invalid_argument);
}

// Two participants on one domain: same naming matches, different naming
// does not; the recorder's raw reader follows the participant's naming.
TEST(DdsNaming, OnlyParticipantsOnTheSameNamingMatch) {
  const unsigned domain = test::IsolatedDomain();
  Participant ros_a({domain, "", "ros-a", "ros2"});
  Participant ros_b({domain, "", "ros-b", "ros2"});
  Participant plain({domain, "", "plain", "kwsim"});
  Writer<kwsim_CommandReply> w(ros_a);
  Reader<kwsim_CommandReply> ros_r(ros_b);
  Reader<kwsim_CommandReply> plain_r(plain);
  RawReader raw(ros_b, *TopicTraits<kwsim_CommandReply>::Descriptor(), TopicTraits<kwsim_CommandReply>::kName,
                TopicTraits<kwsim_CommandReply>::kProfile);
  ASSERT_TRUE(w.WaitForReaders(2, 10s)) << w.MatchedReaders();
  ASSERT_TRUE(PollUntil([&] { return raw.MatchedWriters() == 1; }, 10s));
  kwsim_CommandReply reply{};
  std::snprintf(reply.client_id, sizeof reply.client_id, "%s", "naming-test");
  reply.command_id = 7;
  w.Write(reply);
  uint64_t got = 0;
  size_t raw_bytes = 0;
  ASSERT_TRUE(PollUntil([&] {
    ros_r.TakeEach([&](const kwsim_CommandReply& r, const SampleInfo&) { got = r.command_id; });
    raw.TakeEach([&](std::span<const uint8_t> b, const RawSampleInfo&) { raw_bytes = b.size(); });
    return got != 0 && raw_bytes != 0;
  }, 10s));
  EXPECT_EQ(got, 7u);
  EXPECT_GT(raw_bytes, 4u);
  // Give the other naming time to match, had it been going to.
  std::this_thread::sleep_for(300ms);
  EXPECT_EQ(plain_r.MatchedWriters(), 0);
  EXPECT_EQ(w.MatchedReaders(), 2);
}

}  // namespace
}  // namespace kwsim::dds
