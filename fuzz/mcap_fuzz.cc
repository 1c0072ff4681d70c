// Fuzz target: the MCAP reader replay and report use (client/mcap/mcap.h).
// Each input is written to a scratch file and opened; every message is read
// (all time, then stopping after the first); then the same for the input's
// first two thirds, a recording cut short, which takes the linear scan.
// Bad input must throw std::runtime_error naming the file; messages must
// arrive in log-time order inside the window asked for; a scanned (not
// indexed) file has had its chunks checked already, so reading it must not
// throw and cannot yield more messages than the scan counted.
#include <cstdint>
#include <exception>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>

#include "client/mcap/mcap.h"
#include "fuzz/fuzz_util.h"

namespace kwsim::fuzz {
namespace {

constexpr const char* kTarget = "mcap";

bool ReadFile(const std::filesystem::path& path) {
  const std::string name = path.string();
  auto names_file = [&](const std::exception& e) {
    NoteRejection(kTarget, e.what());
    KWSIM_FUZZ_CHECK(kTarget, std::string(e.what()).find(name) != std::string::npos);
  };
  std::optional<mcap::Reader> reader;
  try {
    reader.emplace(mcap::Reader::Open(path));
  } catch (const std::runtime_error& e) {
    names_file(e);
    return false;
  }
  mcap::Reader& r = *reader;
  KWSIM_FUZZ_CHECK(kTarget, !(r.indexed() && r.truncated()));
  for (const mcap::Channel& c : r.channels()) (void)c.topic.size();
  uint64_t count = 0, last_t = 0, checksum = 0;
  constexpr uint64_t kEnd = std::numeric_limits<uint64_t>::max();
  bool ok = true;
  try {
    r.ReadMessages(0, kEnd, [&](const mcap::MessageView& m) {
      KWSIM_FUZZ_CHECK(kTarget, count == 0 || m.log_time_ns >= last_t);
      KWSIM_FUZZ_CHECK(kTarget, m.log_time_ns < kEnd);
      last_t = m.log_time_ns;
      ++count;
      for (const uint8_t b : m.data) checksum += b;  // every byte must be readable
      return true;
    });
  } catch (const std::runtime_error& e) {
    names_file(e);
    KWSIM_FUZZ_CHECK(kTarget, r.indexed());  // a scanned file's chunks were all decoded already
    ok = false;
  }
  if (!r.indexed()) KWSIM_FUZZ_CHECK(kTarget, count <= r.statistics().message_count);
  // Stopping early: exactly one message when there are any.
  uint64_t first = 0;
  try {
    r.ReadMessages(0, kEnd, [&](const mcap::MessageView&) {
      ++first;
      return false;
    });
  } catch (const std::runtime_error& e) {
    names_file(e);
  }
  KWSIM_FUZZ_CHECK(kTarget, first <= 1);
  if (ok) KWSIM_FUZZ_CHECK(kTarget, first == (count > 0 ? 1u : 0u));
  (void)checksum;
  return ok;
}

}  // namespace

Outcome FuzzMcap(std::span<const uint8_t> data) {
  const auto path = ScratchDir() / "in.mcap";
  WriteScratchFile(path, data);
  const bool ok = ReadFile(path);
  WriteScratchFile(path, data.first(data.size() * 2 / 3));
  ReadFile(path);
  return ok ? Outcome::kAccepted : Outcome::kRejected;
}

}  // namespace kwsim::fuzz

KWSIM_FUZZ_ENTRY(kwsim::fuzz::FuzzMcap)
