// XCDR1 encoding and decoding of the IDL types without a DDS entity: the
// bytes a recorder stores (Cyclone's serialized samples, 4-byte
// encapsulation header included) back into the C structs, and the C
// structs into such bytes. Uses the marshalling ops idlc put in each
// type's descriptor (Cyclone's own dds_stream_* routines), after
// dds_stream_normalize_data has checked every length and bound in the
// bytes, so malformed input is an error, never an out-of-bounds read.
// Thread: any. Real-time safe: no (allocates).
#pragma once

#include <dds/dds.h>

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "common/dds/topics.h"

namespace kwsim::dds {

// The largest serialized sample accepted (XrayImage's 8 MiB PNG bound and its header).
inline constexpr size_t kMaxCdrBytes = 9u << 20;

// Decodes `bytes` (encapsulation header + XCDR1 payload, either byte order)
// into *sample, which the caller zero-initialised. Returns "" or what is wrong.
// On success the sample owns heap memory for its sequences and strings:
// release it with FreeCdrSample.
std::string DecodeCdr(const dds_topic_descriptor_t& type, std::span<const uint8_t> bytes, void* sample);
void FreeCdrSample(const dds_topic_descriptor_t& type, void* sample);

// Encodes *sample as XCDR1 little endian with the encapsulation header
// (00 01 00 00), as Cyclone writes a @final type.
std::vector<uint8_t> EncodeCdr(const dds_topic_descriptor_t& type, const void* sample);

// A decoded sample of T that frees itself.
template <typename T>
class DecodedSample {
 public:
  DecodedSample() = default;
  ~DecodedSample() { Reset(); }
  DecodedSample(const DecodedSample&) = delete;
  DecodedSample& operator=(const DecodedSample&) = delete;
  // "" or the error; on error the sample is zero.
  std::string Decode(std::span<const uint8_t> bytes) {
    Reset();
    std::string error = DecodeCdr(*TopicTraits<T>::Descriptor(), bytes, &sample_);
    owned_ = error.empty();
    return error;
  }
  const T& get() const { return sample_; }
  T* mutable_get() { return &sample_; }
  void Reset() {
    if (owned_) FreeCdrSample(*TopicTraits<T>::Descriptor(), &sample_);
    owned_ = false;
    sample_ = T{};
  }

 private:
  T sample_{};
  bool owned_ = false;
};

template <typename T>
std::vector<uint8_t> EncodeCdr(const T& sample) {
  return EncodeCdr(*TopicTraits<T>::Descriptor(), &sample);
}

}  // namespace kwsim::dds
