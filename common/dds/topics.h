// Binds each IDL type to its topic name, descriptor and QoS profile, so that
// every process agrees on them. Thread: any. Real-time safe: yes (constants).
#pragma once

#include <dds/dds.h>

#include "common/dds/qos.h"
#include "kwsim.h"

namespace kwsim::dds {

template <typename T>
struct TopicTraits;  // specialised below, one per topic type

#define KWSIM_TOPIC(TYPE, NAME, PROFILE)                          \
  template <>                                                     \
  struct TopicTraits<kwsim_##TYPE> {                              \
    static constexpr const char* kName = NAME;                    \
    static constexpr QosProfile kProfile = QosProfile::PROFILE;   \
    static const dds_topic_descriptor_t* Descriptor() { return &kwsim_##TYPE##_desc; } \
  }

KWSIM_TOPIC(ToolState, "kwsim/ToolState", kStateStream);
KWSIM_TOPIC(FsmTransition, "kwsim/FsmTransition", kEventLog);
KWSIM_TOPIC(Scene, "kwsim/Scene", kLatched);
KWSIM_TOPIC(VolumeChunk, "kwsim/VolumeChunk", kLatched);
KWSIM_TOPIC(VoxelEdit, "kwsim/VoxelEdit", kCommand);
KWSIM_TOPIC(Command, "kwsim/Command", kCommand);
KWSIM_TOPIC(CommandReply, "kwsim/CommandReply", kCommand);
KWSIM_TOPIC(DeviceInput, "kwsim/DeviceInput", kStateStream);
KWSIM_TOPIC(DeviceWrench, "kwsim/DeviceWrench", kStateStream);
KWSIM_TOPIC(HandPose, "kwsim/HandPose", kStateStream);
KWSIM_TOPIC(XrayRequest, "kwsim/XrayRequest", kCommand);
KWSIM_TOPIC(XrayImage, "kwsim/XrayImage", kRecentImages);
KWSIM_TOPIC(ServerStatus, "kwsim/ServerStatus", kLatched);
KWSIM_TOPIC(Assessment, "kwsim/Assessment", kLatched);

#undef KWSIM_TOPIC

// Every topic, for the programs that handle all of them alike (recorder,
// replay): fn.template operator()<T>() per type, in this order.
template <typename Fn>
void ForEachTopicType(Fn&& fn) {
  fn.template operator()<kwsim_ToolState>();
  fn.template operator()<kwsim_FsmTransition>();
  fn.template operator()<kwsim_Scene>();
  fn.template operator()<kwsim_VolumeChunk>();
  fn.template operator()<kwsim_VoxelEdit>();
  fn.template operator()<kwsim_Command>();
  fn.template operator()<kwsim_CommandReply>();
  fn.template operator()<kwsim_DeviceInput>();
  fn.template operator()<kwsim_DeviceWrench>();
  fn.template operator()<kwsim_HandPose>();
  fn.template operator()<kwsim_XrayRequest>();
  fn.template operator()<kwsim_XrayImage>();
  fn.template operator()<kwsim_ServerStatus>();
  fn.template operator()<kwsim_Assessment>();
}

}  // namespace kwsim::dds
