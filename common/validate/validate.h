// Validation of samples arriving from other processes (DESIGN: errors at the
// boundary). Each function returns an empty optional when the sample is
// acceptable, or a message naming the field and the offending value.
// Thread: communication thread. Real-time safe: no (builds strings on error).
#pragma once

#include <optional>
#include <string>
#include <string_view>

#include "kwsim.h"

namespace kwsim {

using ValidationError = std::optional<std::string>;

// A server parameter and its safe range, in SI units: the one table of
// names, units, ranges and whether COMMAND_SET_PARAMETER may change it while
// the server runs (the README's parameter table is checked against it).
struct ParameterSpec {
  const char* name;
  double min;
  double max;
  const char* unit;     // "" for a dimensionless factor
  bool runtime;         // SET_PARAMETER may change it; else where it is set
  const char* set_in;   // runtime: ""; else the scenario field or option that sets it
  const char* what;
};

// Every known parameter (runtime or not); nullptr when unknown.
const ParameterSpec* FindParameter(std::string_view name);
// All of them (for help texts and the GUI).
const ParameterSpec* ParameterSpecs(size_t* count);

ValidationError ValidateCommand(const kwsim_Command& c);
ValidationError ValidateDeviceInput(const kwsim_DeviceInput& d);
ValidationError ValidateHandPose(const kwsim_HandPose& h);

// Limits used by the validators (exposed for tests and documentation).
inline constexpr double kMaxDeviceSpeed_mps = 10.0;
inline constexpr double kMaxDeviceAngularSpeed_radps = 100.0;
inline constexpr double kMaxDrillSpeed_rpm = 30000.0;
inline constexpr double kMaxPosition_m = 10.0;          // |p| beyond a lab's reach
inline constexpr double kQuaternionNormTolerance = 1e-2;  // |q| within 1 +- this
inline constexpr unsigned kMaxWireId = 64;

}  // namespace kwsim
