// Byte-level helpers shared by the MCAP writer and reader (not part of the API).
#pragma once

#include <cstdint>
#include <cstring>
#include <string_view>
#include <vector>

#include <zlib.h>

namespace kwsim::mcap::internal {

// zlib's CRC-32 (IEEE), the one the spec names; `crc` is a running value (start at 0).
inline uint32_t Crc32(uint32_t crc, const uint8_t* data, size_t size) {
  return static_cast<uint32_t>(crc32_z(crc, data, size));
}

inline void PutU8(std::vector<uint8_t>& b, uint8_t v) { b.push_back(v); }
inline void PutU16(std::vector<uint8_t>& b, uint16_t v) {
  b.push_back(static_cast<uint8_t>(v));
  b.push_back(static_cast<uint8_t>(v >> 8));
}
inline void PutU32(std::vector<uint8_t>& b, uint32_t v) {
  for (int i = 0; i < 4; ++i) b.push_back(static_cast<uint8_t>(v >> (8 * i)));
}
inline void PutU64(std::vector<uint8_t>& b, uint64_t v) {
  for (int i = 0; i < 8; ++i) b.push_back(static_cast<uint8_t>(v >> (8 * i)));
}
inline void PutBytes(std::vector<uint8_t>& b, const void* data, size_t size) {
  const auto* p = static_cast<const uint8_t*>(data);
  b.insert(b.end(), p, p + size);
}
inline void PutString(std::vector<uint8_t>& b, std::string_view s) {
  PutU32(b, static_cast<uint32_t>(s.size()));
  PutBytes(b, s.data(), s.size());
}
inline void PatchU64(std::vector<uint8_t>& b, size_t at, uint64_t v) {
  for (int i = 0; i < 8; ++i) b[at + i] = static_cast<uint8_t>(v >> (8 * i));
}
inline void PatchU32(std::vector<uint8_t>& b, size_t at, uint32_t v) {
  for (int i = 0; i < 4; ++i) b[at + i] = static_cast<uint8_t>(v >> (8 * i));
}

// Starts a record: opcode and a length placeholder; returns where the content starts.
inline size_t BeginRecord(std::vector<uint8_t>& b, uint8_t op) {
  PutU8(b, op);
  PutU64(b, 0);
  return b.size();
}
// Fills in the length of the record whose content started at `content_start`.
inline void EndRecord(std::vector<uint8_t>& b, size_t content_start) {
  PatchU64(b, content_start - 8, b.size() - content_start);
}

inline uint16_t GetU16(const uint8_t* p) { return static_cast<uint16_t>(p[0] | (p[1] << 8)); }
inline uint32_t GetU32(const uint8_t* p) {
  return uint32_t{p[0]} | (uint32_t{p[1]} << 8) | (uint32_t{p[2]} << 16) | (uint32_t{p[3]} << 24);
}
inline uint64_t GetU64(const uint8_t* p) {
  uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}

const char* OpName(uint8_t op);

}  // namespace kwsim::mcap::internal
