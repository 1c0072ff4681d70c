// Helpers shared by the MCAP tests: temp paths, whole-file bytes, reading every message.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>
#include <vector>

#include "client/mcap/mcap.h"

namespace kwsim::mcap::test {

using Bytes = std::vector<uint8_t>;

struct Msg {
  uint16_t channel_id = 0;
  uint32_t sequence = 0;
  uint64_t log_time_ns = 0;
  uint64_t publish_time_ns = 0;
  Bytes data;
  bool operator==(const Msg&) const = default;
};

inline std::filesystem::path TempPath(const std::string& name) {
  return std::filesystem::temp_directory_path() /
         ("kwsim_mcap_" + std::to_string(::getpid()) + "_" + name + ".mcap");
}

inline Bytes ReadBytes(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + p.string());
  return Bytes(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

inline void WriteBytes(const std::filesystem::path& p, const Bytes& b) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
  if (!out) throw std::runtime_error("cannot write " + p.string());
}

inline std::vector<Msg> ReadAll(Reader& r) {
  std::vector<Msg> out;
  r.ReadMessages(0, UINT64_MAX, [&](const MessageView& m) {
    out.push_back({m.channel_id, m.sequence, m.log_time_ns, m.publish_time_ns, Bytes(m.data.begin(), m.data.end())});
    return true;
  });
  return out;
}

}  // namespace kwsim::mcap::test
