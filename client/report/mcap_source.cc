// The report's file input: a kwsim-record MCAP file, each message decoded
// from its CDR bytes and fed to the analyzer in log-time order.
#include <cstdio>
#include <functional>
#include <map>
#include <stdexcept>
#include <string>

#include "client/mcap/mcap.h"
#include "client/report/analyzer.h"
#include "common/dds/cdr.h"
#include "common/dds/topics.h"

namespace kwsim::report {

void ReadSessionFile(const std::string& path, SessionAnalyzer& a) {
  mcap::Reader r = mcap::Reader::Open(path);
  // Channel id -> feeder, for the topics the analyzer reads (the others are skipped).
  std::map<uint16_t, std::function<std::string(std::span<const uint8_t>)>> feed;
  auto bind = [&]<typename T>(const mcap::Channel& c) {
    if (c.topic != dds::TopicTraits<T>::kName) return;
    if (c.message_encoding != "cdr")
      throw std::runtime_error("channel '" + c.topic + "' has message encoding '" + c.message_encoding + "', not cdr");
    feed[c.id] = [&a](std::span<const uint8_t> bytes) {
      dds::DecodedSample<T> s;
      std::string error = s.Decode(bytes);
      if (error.empty()) a.Add(s.get());
      return error;
    };
  };
  for (const auto& c : r.channels()) {
    bind.template operator()<kwsim_Scene>(c);
    bind.template operator()<kwsim_ToolState>(c);
    bind.template operator()<kwsim_FsmTransition>(c);
    bind.template operator()<kwsim_VoxelEdit>(c);
    bind.template operator()<kwsim_XrayImage>(c);
    bind.template operator()<kwsim_ServerStatus>(c);
  }
  r.ReadMessages(0, UINT64_MAX, [&](const mcap::MessageView& m) {
    const auto it = feed.find(m.channel_id);
    if (it == feed.end()) return true;
    if (std::string error = it->second(m.data); !error.empty())
      throw std::runtime_error("message " + std::to_string(m.sequence) + " of channel " + std::to_string(m.channel_id) +
                               " at log time " + std::to_string(m.log_time_ns) + ": " + error);
    return true;
  });
  if (r.truncated())
    std::fprintf(stderr, "kwsim-report: %s was not closed (a killed recorder?): read up to byte %llu (%s)\n",
                 path.c_str(), static_cast<unsigned long long>(r.good_data_end_offset()), r.truncation_reason().c_str());
}

}  // namespace kwsim::report
