// Fuzz target: validation of the samples other processes send
// (common/validate/validate.h). Each input is tried two ways per type:
// - as the CDR bytes of a Command, DeviceInput and HandPose, decoded with
//   common/dds/cdr.h DecodeCdr (which fuzzes the decoder too); a decoded
//   sample must encode back to bytes that decode to the same encoding;
// - copied raw into each struct, so non-finite doubles, strings without a
//   NUL and enum values outside the IDL reach the validators as a corrupt
//   or hostile peer could make them (only bool fields are kept 0/1: Cyclone
//   never delivers other bool bytes, and the validators do not read them).
// Validators must return a message or nothing, never crash or read past a
// field.
#include <algorithm>
#include <cstring>
#include <string>
#include <vector>

#include "common/dds/cdr.h"
#include "common/validate/validate.h"
#include "fuzz/fuzz_util.h"

namespace kwsim::fuzz {
namespace {

constexpr const char* kTarget = "validate";

template <typename T>
bool Validate(const T& sample) {
  ValidationError e;
  if constexpr (std::is_same_v<T, kwsim_Command>) e = ValidateCommand(sample);
  if constexpr (std::is_same_v<T, kwsim_DeviceInput>) e = ValidateDeviceInput(sample);
  if constexpr (std::is_same_v<T, kwsim_HandPose>) e = ValidateHandPose(sample);
  if (e) {
    KWSIM_FUZZ_CHECK(kTarget, !e->empty());
    NoteRejection(kTarget, *e);
  }
  return !e;
}

// Decodes, validates, and checks encode(decode(x)) is a fixed point.
template <typename T>
bool FromCdr(std::span<const uint8_t> data) {
  dds::DecodedSample<T> s;
  const std::string error = s.Decode(data);
  if (!error.empty()) {
    NoteRejection(kTarget, error);
    return false;
  }
  const bool ok = Validate(s.get());
  const std::vector<uint8_t> once = dds::EncodeCdr(s.get());
  dds::DecodedSample<T> again;
  KWSIM_FUZZ_CHECK(kTarget, again.Decode(once).empty());
  KWSIM_FUZZ_CHECK(kTarget, dds::EncodeCdr(again.get()) == once);
  return ok;
}

template <typename T>
void ClearBools(T* s) {
  auto fix = [](bool* b) {
    unsigned char c;
    std::memcpy(&c, b, 1);
    c &= 1u;
    std::memcpy(b, &c, 1);
  };
  if constexpr (std::is_same_v<T, kwsim_DeviceInput>) {
    fix(&s->drill_button);
    fix(&s->lever_pressed);
  }
  if constexpr (std::is_same_v<T, kwsim_HandPose>) fix(&s->tracked);
}

template <typename T>
bool FromRaw(std::span<const uint8_t> data) {
  T s;
  std::memset(&s, 0, sizeof s);
  std::memcpy(&s, data.data(), std::min(sizeof s, data.size()));
  ClearBools(&s);
  return Validate(s);
}

}  // namespace

Outcome FuzzValidate(std::span<const uint8_t> data) {
  static_assert(std::is_trivially_copyable_v<kwsim_Command> && std::is_trivially_copyable_v<kwsim_DeviceInput> &&
                std::is_trivially_copyable_v<kwsim_HandPose>);
  bool accepted = false;
  accepted |= FromCdr<kwsim_Command>(data);
  accepted |= FromCdr<kwsim_DeviceInput>(data);
  accepted |= FromCdr<kwsim_HandPose>(data);
  FromRaw<kwsim_Command>(data);
  FromRaw<kwsim_DeviceInput>(data);
  FromRaw<kwsim_HandPose>(data);
  return accepted ? Outcome::kAccepted : Outcome::kRejected;
}

}  // namespace kwsim::fuzz

KWSIM_FUZZ_ENTRY(kwsim::fuzz::FuzzValidate)
