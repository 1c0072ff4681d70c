// A reader of serialized samples: what the recorder stores. It takes
// Cyclone's serdata (dds_takecdr) and copies out the serialized form,
// encapsulation header included, exactly as it came off the wire.
// Thread: one at a time. Real-time safe: no.
#pragma once

#include <dds/dds.h>

#include <chrono>
#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "common/dds/endpoint.h"

namespace kwsim::dds {

struct RawSampleInfo {
  int64_t source_timestamp_ns = 0;  // the writer's stamp (Cyclone: wall clock, ns since the epoch)
  uint64_t publication_handle = 0;  // which writer (instance of a writer across samples)
};

class RawReader {
 public:
  RawReader(const Participant& p, const dds_topic_descriptor_t& type, const std::string& topic_name, QosProfile profile,
            const QosOverrides& overrides = {});
  // Takes what is there and calls fn(bytes, info) per valid sample; returns
  // how many. The bytes are valid during the call.
  size_t TakeEach(const std::function<void(std::span<const uint8_t>, const RawSampleInfo&)>& fn);
  // Samples the reader lost or rejected (DDS sample-lost and
  // sample-rejected statuses, totals since creation).
  uint64_t LostSamples() const;
  uint64_t RejectedSamples() const;
  int MatchedWriters() const;
  // Matched writers whose liveliness holds (a killed writer's lease lapses).
  int AliveWriters() const;
  dds_entity_t condition() const { return condition_.get(); }
  const std::string& topic_name() const { return name_; }

 private:
  std::string name_;
  Entity topic_;
  Entity reader_;
  Entity condition_;
  std::vector<uint8_t> buffer_;
};

}  // namespace kwsim::dds
