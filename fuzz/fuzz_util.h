// Helpers of the fuzz targets: a scratch folder for the file-based loaders and
// the invariant check. Thread: one at a time.
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>

#include "fuzz/fuzz_targets.h"

namespace kwsim::fuzz {

// A folder of this process's own (made once under $TMPDIR or /tmp, removed at exit).
const std::filesystem::path& ScratchDir();
// Writes (truncates) `path` with `bytes`; aborts when it cannot (the harness, not the input, failed).
void WriteScratchFile(const std::filesystem::path& path, std::span<const uint8_t> bytes);
inline void WriteScratchFile(const std::filesystem::path& path, std::string_view text) {
  WriteScratchFile(path, std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(text.data()), text.size()));
}

// With KWSIM_FUZZ_VERBOSE set, prints why an input was refused (to see what a seed does).
void NoteRejection(const char* target, const std::string& why);

}  // namespace kwsim::fuzz

#define KWSIM_FUZZ_CHECK(target, cond) \
  do {                                 \
    if (!(cond)) ::kwsim::fuzz::Die(target, #cond); \
  } while (0)
