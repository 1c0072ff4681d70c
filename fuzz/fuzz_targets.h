// The fuzz entry points (issue 12): one function per target, shared by the
// libFuzzer executables (fuzz/<target>_fuzz.cc, clang, KWSIM_FUZZ=ON) and by
// the corpus replay test (tests/fuzz, the normal gcc build), so CI under
// ASan/UBSan replays every committed seed through the same code.
//
// Each function feeds one input to the code under test. Bad input must end in
// the error the API documents (an exception with a message, an error string);
// anything else (a crash, a sanitizer report, a broken invariant checked
// here) aborts the process, which libFuzzer reports as a crash.
//
// Thread: one call at a time (the file-based targets share a scratch folder).
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

namespace kwsim::fuzz {

enum class Outcome {
  kAccepted,  // the input was valid and every invariant held
  kRejected,  // the input was refused with a message, as documented
};

// server/sim/scenario.h ParseScenario on the input as scenario JSON text.
Outcome FuzzScenario(std::span<const uint8_t> data);
// common/volume/volume_io.h ReadVolumeFile on the input written as a file:
// "NRRD..." → .nrrd/.nhdr, else MetaImage .mha/.mhd. Bytes after a line
// "KWSIM-FUZZ-DATA-FILE" go to data.raw beside it (detached data), and the
// header part alone is the volume file. A volume read back is written with
// WriteMetaImage and read again: the voxels must survive.
Outcome FuzzVolume(std::span<const uint8_t> data);
// common/validate/validate.h on the input decoded as XCDR1 (common/dds/cdr.h)
// Command, DeviceInput and HandPose, and on the raw bytes copied into each
// struct (non-finite doubles, unterminated strings, any enum value).
// Accepted: at least one type decoded and validated.
Outcome FuzzValidate(std::span<const uint8_t> data);
// client/mcap/mcap.h Reader::Open on the input as a file, then ReadMessages
// over all time and over a window; then the same on a prefix of the file
// (a recording cut short: the linear-scan path).
Outcome FuzzMcap(std::span<const uint8_t> data);
// The client's chunk path (client/core/session_mirror.cc ApplyChunk): the
// input as a VolumeChunk sample's CDR bytes into a fixed 20x20x20 volume
// (DecodeBrickInto, BrickHash, ContentHasher), and the raw input as one
// brick's zstd bytes.
Outcome FuzzChunk(std::span<const uint8_t> data);

// A failed invariant: prints and aborts (a crash to libFuzzer and ctest).
[[noreturn]] void Die(const char* target, const char* what);

}  // namespace kwsim::fuzz

// The libFuzzer entry of one target file (left out in the replay test).
#ifdef KWSIM_FUZZ_NO_ENTRY
#define KWSIM_FUZZ_ENTRY(fn)
#else
#define KWSIM_FUZZ_ENTRY(fn)                                                    \
  extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {     \
    (void)fn(std::span<const uint8_t>(data, size));                             \
    return 0;                                                                   \
  }
#endif
