#include "common/dds/raw_reader.h"

#include <dds/ddsi/ddsi_serdata.h>

namespace kwsim::dds {

RawReader::RawReader(const Participant& p, const dds_topic_descriptor_t& type, const std::string& topic_name,
                     QosProfile profile, const QosOverrides& overrides)
    : name_(topic_name),
      topic_(Check(dds_create_topic(p.handle(), WireDescriptor(type, p.naming()),
                                    WireTopicName(topic_name, p.naming()).c_str(), nullptr, nullptr),
                   "dds_create_topic", topic_name)) {
  Qos qos(profile, overrides);
  reader_ = Entity(Check(dds_create_reader(p.handle(), topic_.get(), qos.get(), nullptr), "dds_create_reader", name_));
  condition_ = Entity(Check(dds_create_readcondition(reader_.get(), DDS_ANY_STATE), "dds_create_readcondition", name_));
}

size_t RawReader::TakeEach(const std::function<void(std::span<const uint8_t>, const RawSampleInfo&)>& fn) {
  constexpr uint32_t kBatch = 64;
  size_t delivered = 0;
  for (;;) {
    ddsi_serdata* buf[kBatch] = {nullptr};
    dds_sample_info_t info[kBatch];
    const dds_return_t n = dds_takecdr(reader_.get(), buf, kBatch, info, DDS_ANY_STATE);
    Check(n, "dds_takecdr", name_);
    for (int i = 0; i < n; ++i) {
      if (info[i].valid_data) {
        const uint32_t size = ddsi_serdata_size(buf[i]);
        buffer_.resize(size);
        ddsi_serdata_to_ser(buf[i], 0, size, buffer_.data());
        RawSampleInfo si;
        si.source_timestamp_ns = info[i].source_timestamp;
        si.publication_handle = info[i].publication_handle;
        fn(std::span<const uint8_t>(buffer_.data(), size), si);
        ++delivered;
      }
      ddsi_serdata_unref(buf[i]);
    }
    if (static_cast<uint32_t>(n) < kBatch) break;
  }
  return delivered;
}

uint64_t RawReader::LostSamples() const {
  dds_sample_lost_status_t st{};
  Check(dds_get_sample_lost_status(reader_.get(), &st), "dds_get_sample_lost_status", name_);
  return st.total_count;
}

uint64_t RawReader::RejectedSamples() const {
  dds_sample_rejected_status_t st{};
  Check(dds_get_sample_rejected_status(reader_.get(), &st), "dds_get_sample_rejected_status", name_);
  return st.total_count;
}

int RawReader::MatchedWriters() const {
  dds_subscription_matched_status_t st{};
  Check(dds_get_subscription_matched_status(reader_.get(), &st), "dds_get_subscription_matched_status", name_);
  return static_cast<int>(st.current_count);
}

int RawReader::AliveWriters() const {
  dds_liveliness_changed_status_t st{};
  Check(dds_get_liveliness_changed_status(reader_.get(), &st), "dds_get_liveliness_changed_status", name_);
  return static_cast<int>(st.alive_count);
}

}  // namespace kwsim::dds
