#include "common/dds/naming.h"

#include <cctype>
#include <cstdlib>
#include <map>
#include <memory>
#include <mutex>
#include <stdexcept>

namespace kwsim::dds {

Naming ParseNaming(std::string_view value, std::string_view where) {
  if (value.empty()) return NamingFromEnv();
  if (value == "kwsim") return Naming::kKwsim;
  if (value == "ros2") return Naming::kRos2;
  throw std::invalid_argument(std::string(where) + ": DDS naming must be 'kwsim' or 'ros2', got '" + std::string(value) +
                              "'");
}

Naming NamingFromEnv() {
  const char* env = std::getenv("KWSIM_DDS_NAMING");
  if (env == nullptr || *env == '\0') return Naming::kKwsim;
  return ParseNaming(env, "KWSIM_DDS_NAMING");
}

const char* ToString(Naming naming) { return naming == Naming::kRos2 ? "ros2" : "kwsim"; }

std::string WireTopicName(std::string_view topic, Naming naming) {
  if (naming == Naming::kKwsim) return std::string(topic);
  std::string out = "rt/";
  for (size_t i = 0; i < topic.size(); ++i) {
    const char c = topic[i];
    if (std::isupper(static_cast<unsigned char>(c))) {
      // An underscore before a capital that follows a lower-case letter or
      // digit, or that starts a word after an acronym ("XRayImage").
      const bool after_word = i > 0 && std::isalnum(static_cast<unsigned char>(topic[i - 1])) &&
                              !std::isupper(static_cast<unsigned char>(topic[i - 1]));
      const bool acronym_end = i > 0 && std::isupper(static_cast<unsigned char>(topic[i - 1])) &&
                               i + 1 < topic.size() && std::islower(static_cast<unsigned char>(topic[i + 1]));
      if (after_word || acronym_end) out += '_';
      out += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    } else {
      out += c;
    }
  }
  return out;
}

std::string Ros2TypeName(std::string_view idl_type) {
  // ROS 2 puts every message of package P in module P::msg, its DDS name
  // carrying a dds_ module and a trailing underscore.
  const size_t sep = idl_type.rfind("::");
  const std::string_view module = sep == std::string_view::npos ? std::string_view("kwsim") : idl_type.substr(0, sep);
  const std::string_view name = sep == std::string_view::npos ? idl_type : idl_type.substr(sep + 2);
  std::string package;
  for (size_t i = 0; i < module.size(); ++i) {
    if (module.substr(i, 2) == "::") {
      package += '_';
      ++i;
    } else {
      package += module[i];
    }
  }
  return package + "_msgs::msg::dds_::" + std::string(name) + "_";
}

namespace {

struct Ros2Descriptor {
  std::string type_name;
  std::unique_ptr<dds_topic_descriptor_t> desc;
};

}  // namespace

const dds_topic_descriptor_t* WireDescriptor(const dds_topic_descriptor_t& type, Naming naming) {
  if (naming == Naming::kKwsim) return &type;
  static std::mutex mutex;
  static std::map<const dds_topic_descriptor_t*, Ros2Descriptor> copies;
  std::lock_guard lock(mutex);
  auto [it, fresh] = copies.try_emplace(&type);
  if (fresh) {
    it->second.type_name = Ros2TypeName(type.m_typename);
    // Its members are const: build the copy field by field.
    it->second.desc.reset(new dds_topic_descriptor_t{
        type.m_size, type.m_align, type.m_flagset & ~static_cast<uint32_t>(DDS_TOPIC_XTYPES_METADATA), type.m_nkeys,
        it->second.type_name.c_str(), type.m_keys, type.m_nops, type.m_ops, type.m_meta, {nullptr, 0}, {nullptr, 0},
        type.restrict_data_representation});
  }
  return it->second.desc.get();
}

}  // namespace kwsim::dds
