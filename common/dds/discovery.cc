#include "common/dds/discovery.h"

#include <algorithm>

namespace kwsim::dds {

PublicationDirectory::PublicationDirectory(const Participant& p)
    : reader_(Check(dds_create_reader(p.handle(), DDS_BUILTIN_TOPIC_DCPSPUBLICATION, nullptr, nullptr),
                    "dds_create_reader", "DCPSPublication")),
      naming_(p.naming()) {}

std::vector<ParticipantKey> PublicationDirectory::Publishing(const std::string& logical_topic) {
  const std::string topic = WireTopicName(logical_topic, naming_);
  std::vector<ParticipantKey> keys;
  constexpr int kBatch = 256;
  void* buf[kBatch] = {nullptr};
  dds_sample_info_t info[kBatch];
  // Read, not take: the directory is the reader's history (one sample per
  // writer instance, disposed when the writer leaves).
  const dds_return_t n = dds_read(reader_.get(), buf, info, kBatch, kBatch);
  Check(n, "dds_read", "DCPSPublication");
  for (int i = 0; i < n; ++i) {
    if (!info[i].valid_data || info[i].instance_state != DDS_IST_ALIVE) continue;
    const auto* e = static_cast<const dds_builtintopic_endpoint_t*>(buf[i]);
    if (e->topic_name == nullptr || topic != e->topic_name) continue;
    ParticipantKey k;
    std::memcpy(k.data(), e->participant_key.v, k.size());
    if (std::find(keys.begin(), keys.end(), k) == keys.end()) keys.push_back(k);
  }
  if (n > 0) dds_return_loan(reader_.get(), buf, n);
  return keys;
}

}  // namespace kwsim::dds
