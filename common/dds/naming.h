// How kwsim's topics and types are named on the wire. kKwsim: as declared
// (topic "kwsim/ToolState", type "kwsim::ToolState"). kRos2: as ROS 2's
// middleware names them, so ROS 2 tools see the topics without a bridge:
// ROS topic /kwsim/tool_state is DDS topic "rt/kwsim/tool_state", message
// kwsim_msgs/msg/ToolState is DDS type "kwsim_msgs::msg::dds_::ToolState_".
// Chosen per participant (ParticipantOptions::naming, else
// $KWSIM_DDS_NAMING), so one setting switches a whole lab.
// Thread: any. Real-time safe: no (allocates).
#pragma once

#include <dds/dds.h>

#include <string>
#include <string_view>

namespace kwsim::dds {

enum class Naming { kKwsim, kRos2 };

// "kwsim" or "ros2"; "" means $KWSIM_DDS_NAMING, and "kwsim" when that is
// unset or empty. Throws std::invalid_argument naming `where` and the value.
Naming ParseNaming(std::string_view value, std::string_view where);
Naming NamingFromEnv();
const char* ToString(Naming naming);

// "kwsim/ToolState" -> "rt/kwsim/tool_state" under kRos2 (every path segment
// CamelCase -> snake_case, as ROS 2 names are conventionally lower case).
std::string WireTopicName(std::string_view topic, Naming naming);
// "kwsim::ToolState" -> "kwsim_msgs::msg::dds_::ToolState_".
std::string Ros2TypeName(std::string_view idl_type);
// The descriptor to create a topic with: `type` itself under kKwsim; under
// kRos2 a copy (kept for the process's life) with the ROS 2 type name and no
// XTypes TypeInformation, whose TypeObjects still name the IDL type and so
// would contradict the ROS 2 name; without it, endpoints match on type name
// alone, as ROS 2's own Fast DDS and Cyclone middlewares do.
const dds_topic_descriptor_t* WireDescriptor(const dds_topic_descriptor_t& type, Naming naming);

}  // namespace kwsim::dds
