#include "common/dds/cdr.h"

#include <dds/ddsi/ddsi_cdrstream.h>

#include <cstring>

namespace kwsim::dds {
namespace {

constexpr uint32_t kXcdr1 = 1;  // CDR_ENC_VERSION_1 (q_protocol.h)

}  // namespace

std::string DecodeCdr(const dds_topic_descriptor_t& type, std::span<const uint8_t> bytes, void* sample) {
  if (bytes.size() < 4) return "shorter (" + std::to_string(bytes.size()) + " bytes) than the 4-byte encapsulation header";
  if (bytes.size() > kMaxCdrBytes)
    return std::to_string(bytes.size()) + " bytes, over the " + std::to_string(kMaxCdrBytes) + "-byte bound";
  // Encapsulation identifier, big endian on the wire: 0x0000 CDR_BE, 0x0001 CDR_LE.
  const unsigned id = (unsigned{bytes[0]} << 8) | bytes[1];
  if (id != 0x0000 && id != 0x0001) {
    char hex[8];
    std::snprintf(hex, sizeof hex, "0x%04x", id);
    return std::string("encapsulation ") + hex + " is not plain CDR (XCDR1), which every kwsim type uses";
  }
  const bool little = id == 0x0001;
  constexpr bool kHostLittle = __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__;
  // Normalising swaps in place and checks every count against the bytes.
  const size_t pad = bytes[3] & 3u;  // trailing padding (see EncodeCdr)
  if (bytes.size() < 4 + pad) return "padding of " + std::to_string(pad) + " bytes in an empty payload";
  std::vector<char> payload(bytes.begin() + 4, bytes.end() - static_cast<std::ptrdiff_t>(pad));
  // Every kwsim type has fields; an empty vector's data() is null, which Cyclone must not get.
  if (payload.empty()) return "no payload after the encapsulation header (" + std::to_string(pad) + " padding bytes)";
  const auto size = static_cast<uint32_t>(payload.size());
  uint32_t off = 0;
  if (dds_stream_normalize_data(payload.data(), &off, size, little != kHostLittle, kXcdr1, type.m_ops) == nullptr)
    return "the payload does not decode as " + std::string(type.m_typename) + " (a length or bound is wrong, or it is cut short)";
  std::memset(sample, 0, type.m_size);
  dds_istream_t is;
  dds_istream_init(&is, size, payload.data(), kXcdr1);
  dds_stream_read(&is, static_cast<char*>(sample), type.m_ops);
  dds_istream_fini(&is);
  return {};
}

void FreeCdrSample(const dds_topic_descriptor_t& type, void* sample) {
  dds_stream_free_sample(sample, type.m_ops);
  std::memset(sample, 0, type.m_size);
}

std::vector<uint8_t> EncodeCdr(const dds_topic_descriptor_t& type, const void* sample) {
  dds_ostreamLE_t os;
  dds_ostreamLE_init(&os, 0, kXcdr1);
  dds_stream_writeLE(&os, static_cast<const char*>(sample), type.m_ops);
  // The options' low two bits count the zero bytes that pad the payload
  // to a multiple of 4 (DDS-XTypes 7.6.3.1.2), as Cyclone writes them.
  const uint32_t pad = (4 - os.x.m_index % 4) % 4;
  std::vector<uint8_t> out(4 + os.x.m_index + pad, 0);
  out[0] = 0x00;
  out[1] = 0x01;  // CDR_LE
  out[3] = static_cast<uint8_t>(pad);
  if (os.x.m_index > 0) std::memcpy(out.data() + 4, os.x.m_buffer, os.x.m_index);
  dds_ostreamLE_fini(&os);
  return out;
}

}  // namespace kwsim::dds
