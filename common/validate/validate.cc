#include "common/validate/validate.h"

#include <cmath>
#include <cstring>
#include <sstream>

namespace kwsim {
namespace {

constexpr ParameterSpec kParameters[] = {
    {"thrust_scale", 0.5, 5.0, "", true, "", "factor on the device's axial force in Eq 12 (2 for the desktop device)"},
    {"k_translation_max_N_per_m", 100.0, 3000.0, "N/m", true, "", "K_T^max of Eqs 4-8"},
    {"k_rotation_max_Nm_per_rad", 0.1, 20.0, "N·m/rad", true, "", "K_R^max of Eq 5 and the torque rows"},
    {"ramp_alpha", 0.0, 0.9999, "", true, "", "IIR ramp factor of Eq 7 at 1 kHz"},
    {"incidence_limit_rad", 0.1, 1.4, "rad", true, "", "slip angle of transition #12"},
    {"max_force_N", 0.5, 35.0, "N", true, "", "peak force rendered to the device"},
    {"max_torque_Nm", 0.05, 3.0, "N·m", true, "", "peak torque rendered to the device"},
    {"align_speed_mps", 0.001, 0.2, "m/s", true, "", "proxy speed of the Align wire fixture (Eq 11)"},
    {"toolstate_rate_hz", 10.0, 1000.0, "Hz", false, "kwsim-server --toolstate-rate", "ToolState publication rate"},
    {"cortical_density_gcc", 0.5, 3.0, "g/cc", false, "scenario /volume/phantom/cortical_density_gcc",
     "bone density of cortical voxels in Eq 12 (the volume is built with it)"},
    {"cancellous_density_gcc", 0.05, 1.5, "g/cc", false, "scenario /volume/phantom/cancellous_density_gcc",
     "bone density of cancellous voxels in Eq 12 (the volume is built with it)"},
};

template <typename T>
std::string Str(const T& v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

// A bounded IDL string arrives as char[N+1]; a malformed sample may lack the NUL.
bool Terminated(const char* s, size_t capacity) { return std::memchr(s, '\0', capacity) != nullptr; }

ValidationError CheckFinite(const char* field, double v) {
  if (!std::isfinite(v)) return std::string(field) + ": not a finite number (" + Str(v) + ")";
  return std::nullopt;
}

// "7 N" or, dimensionless, "7".
std::string WithUnit(double v, const char* unit) { return *unit ? Str(v) + " " + unit : Str(v); }

ValidationError CheckRange(const char* field, double v, double lo, double hi, const char* unit) {
  if (auto e = CheckFinite(field, v)) return e;
  if (v < lo || v > hi)
    return std::string(field) + ": " + WithUnit(v, unit) + " is outside [" + Str(lo) + ", " + WithUnit(hi, unit) + "]";
  return std::nullopt;
}

ValidationError CheckVec(const std::string& field, const kwsim_Vec3& v, double max_norm, const char* unit) {
  const double c[3] = {v.x, v.y, v.z};
  const char* axis[3] = {".x", ".y", ".z"};
  for (int i = 0; i < 3; ++i)
    if (auto e = CheckFinite((field + axis[i]).c_str(), c[i])) return e;
  const double n = std::sqrt(v.x * v.x + v.y * v.y + v.z * v.z);
  if (n > max_norm) return field + ": magnitude " + Str(n) + " " + unit + " exceeds " + Str(max_norm);
  return std::nullopt;
}

ValidationError CheckPose(const std::string& field, const kwsim_Pose& p) {
  if (auto e = CheckVec(field + ".position_m", p.position_m, kMaxPosition_m, "m")) return e;
  const double q[4] = {p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z};
  const char* name[4] = {".w", ".x", ".y", ".z"};
  double n2 = 0;
  for (int i = 0; i < 4; ++i) {
    if (auto e = CheckFinite((field + ".orientation" + name[i]).c_str(), q[i])) return e;
    n2 += q[i] * q[i];
  }
  const double n = std::sqrt(n2);
  if (std::abs(n - 1.0) > kQuaternionNormTolerance)
    return field + ".orientation: quaternion norm " + Str(n) + " is not 1 (tolerance " + Str(kQuaternionNormTolerance) + ")";
  return std::nullopt;
}

}  // namespace

const ParameterSpec* FindParameter(std::string_view name) {
  for (const auto& p : kParameters)
    if (name == p.name) return &p;
  return nullptr;
}

const ParameterSpec* ParameterSpecs(size_t* count) {
  *count = sizeof(kParameters) / sizeof(kParameters[0]);
  return kParameters;
}

ValidationError ValidateCommand(const kwsim_Command& c) {
  if (!Terminated(c.client_id, sizeof(c.client_id))) return std::string("Command.client_id: not NUL-terminated");
  if (c.client_id[0] == '\0') return std::string("Command.client_id: empty (replies are keyed by it)");
  if (!Terminated(c.text, sizeof(c.text))) return std::string("Command.text: not NUL-terminated");
  // Read enums through their bytes: a peer may send any integer, and loading
  // an out-of-range value as the enum type is undefined behaviour.
  int kind = 0;
  std::memcpy(&kind, &c.kind, sizeof kind);
  switch (kind) {
    case kwsim_COMMAND_SELECT_WIRE:
      if (c.wire_id == 0 || c.wire_id > kMaxWireId)
        return "Command.wire_id: " + Str(c.wire_id) + " is outside [1, " + Str(kMaxWireId) + "]";
      return std::nullopt;
    case kwsim_COMMAND_ALIGN_WIRE:  // wire_instance 0: the last discarded wire
      return std::nullopt;
    case kwsim_COMMAND_XRAY_SHOT: {
      int view = 0;
      std::memcpy(&view, &c.xray_view, sizeof view);
      if (view < kwsim_XRAY_AP || view > kwsim_XRAY_CUSTOM) return "Command.xray_view: unknown value " + Str(view);
      if (view == kwsim_XRAY_CUSTOM) {
        if (auto e = CheckRange("Command.carm_angles_rad[0]", c.carm_angles_rad[0], -M_PI, M_PI, "rad")) return e;
        if (auto e = CheckRange("Command.carm_angles_rad[1]", c.carm_angles_rad[1], -M_PI / 2, M_PI / 2, "rad")) return e;
      }
      return std::nullopt;
    }
    case kwsim_COMMAND_FLUORO_PEDAL:
      if (!(c.value == 0.0 || c.value == 1.0))
        return "Command.value: " + Str(c.value) + " for FLUORO_PEDAL, expected 1 (pressed) or 0 (released)";
      return std::nullopt;
    case kwsim_COMMAND_START_SESSION: {
      const size_t n = strnlen(c.text, sizeof c.text);
      if (n > 64) return "Command.text: trainee id of " + Str(static_cast<double>(n)) + " characters, at most 64";
      return std::nullopt;
    }
    case kwsim_COMMAND_RESET:
      return std::nullopt;
    case kwsim_COMMAND_EXPORT_VOLUME:
      // value: bit 0 density (else HU), bit 1 uncompressed; the path is
      // checked by the server, which knows its file system.
      if (!(c.value == 0.0 || c.value == 1.0 || c.value == 2.0 || c.value == 3.0))
        return "Command.value: " + Str(c.value) + " for EXPORT_VOLUME, expected 0 (HU), 1 (density), +2 uncompressed";
      return std::nullopt;
    case kwsim_COMMAND_LOAD_SCENARIO:
      if (c.text[0] == '\0') return std::string("Command.text: empty, expected a scenario path or 'default'");
      return std::nullopt;
    case kwsim_COMMAND_SET_PARAMETER: {
      const ParameterSpec* spec = FindParameter(c.text);
      if (!spec) return std::string("Command.text: unknown parameter '") + c.text + "'";
      if (!spec->runtime)
        return std::string("Command.text: parameter '") + spec->name + "' cannot change while the server runs; it is set by " +
               spec->set_in;
      return CheckRange((std::string("Command.value (") + spec->name + ")").c_str(), c.value, spec->min, spec->max, spec->unit);
    }
  }
  return "Command.kind: unknown value " + Str(kind);
}

ValidationError ValidateDeviceInput(const kwsim_DeviceInput& d) {
  if (!Terminated(d.device_id, sizeof(d.device_id))) return std::string("DeviceInput.device_id: not NUL-terminated");
  if (auto e = CheckPose("DeviceInput.pose", d.pose)) return e;
  if (auto e = CheckVec("DeviceInput.velocity_mps", d.velocity_mps, kMaxDeviceSpeed_mps, "m/s")) return e;
  if (auto e = CheckVec("DeviceInput.angular_velocity_radps", d.angular_velocity_radps, kMaxDeviceAngularSpeed_radps, "rad/s"))
    return e;
  return CheckRange("DeviceInput.drill_rpm", d.drill_rpm, 0.0, kMaxDrillSpeed_rpm, "rpm");
}

ValidationError ValidateHandPose(const kwsim_HandPose& h) {
  if (!Terminated(h.marker_set, sizeof(h.marker_set))) return std::string("HandPose.marker_set: not NUL-terminated");
  if (auto e = CheckPose("HandPose.pose", h.pose)) return e;
  return CheckRange("HandPose.residual_m", h.residual_m, 0.0, 1.0, "m");
}

}  // namespace kwsim
