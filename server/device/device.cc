#include "server/device/device.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace kwsim::device {
namespace {

void RequirePositive(const char* owner, const char* field, double value) {
  if (!std::isfinite(value) || value <= 0.0) {
    std::ostringstream msg;
    msg << owner << "." << field << " must be a finite number > 0, got " << value;
    throw std::invalid_argument(msg.str());
  }
}

void RequireNonNegative(const char* owner, const char* field, double value) {
  if (!std::isfinite(value) || value < 0.0) {
    std::ostringstream msg;
    msg << owner << "." << field << " must be a finite number >= 0, got " << value;
    throw std::invalid_argument(msg.str());
  }
}

// Clock comparisons allow 1 ns so that times built from tick counts (k·dt)
// do not miss a limit by a rounding error.
constexpr double kTimeEpsilon_s = 1e-9;

bool ReadingFinite(const DeviceReading& r, double quat_norm_tolerance) {
  if (!AllFinite(r.X_W_cp) || !AllFinite(r.V_W_cp) || !std::isfinite(r.drill_rpm) ||
      !std::isfinite(r.time_s)) {
    return false;
  }
  return std::abs(r.X_W_cp.q.norm() - 1.0) <= quat_norm_tolerance;
}

// Angle of the rotation taking a to b, in [0, pi].
double AngleBetween(const Quat& a, const Quat& b) {
  const double d = std::min(1.0, std::abs(a.dot(b)) / (a.norm() * b.norm()));
  return 2.0 * std::acos(d);
}

}  // namespace

void DeviceSpec::ValidateOrThrow() const {
  RequirePositive("DeviceSpec", "max_force_continuous_N", max_force_continuous_N);
  RequirePositive("DeviceSpec", "max_force_peak_N", max_force_peak_N);
  RequirePositive("DeviceSpec", "max_torque_peak_Nm", max_torque_peak_Nm);
  RequirePositive("DeviceSpec", "max_stiffness_N_per_m", max_stiffness_N_per_m);
  RequirePositive("DeviceSpec", "max_rot_stiffness_Nm_per_rad", max_rot_stiffness_Nm_per_rad);
  RequirePositive("DeviceSpec", "workspace_radius_m", workspace_radius_m);
  RequirePositive("DeviceSpec", "rate_hz", rate_hz);
  if (max_force_continuous_N > max_force_peak_N) {
    std::ostringstream msg;
    msg << "DeviceSpec.max_force_continuous_N (" << max_force_continuous_N
        << ") exceeds max_force_peak_N (" << max_force_peak_N << ")";
    throw std::invalid_argument(msg.str());
  }
}

void WatchdogConfig::ValidateOrThrow() const {
  RequirePositive("WatchdogConfig", "max_age_s", max_age_s);
  RequireNonNegative("WatchdogConfig", "jump_m", jump_m);
  RequireNonNegative("WatchdogConfig", "max_speed_mps", max_speed_mps);
  RequireNonNegative("WatchdogConfig", "jump_rad", jump_rad);
  RequireNonNegative("WatchdogConfig", "max_rate_radps", max_rate_radps);
  RequireNonNegative("WatchdogConfig", "recovery_hold_s", recovery_hold_s);
  RequirePositive("WatchdogConfig", "quat_norm_tolerance", quat_norm_tolerance);
}

const char* ToString(DeviceFault fault) noexcept {
  switch (fault) {
    case DeviceFault::kNone: return "none";
    case DeviceFault::kStale: return "stale";
    case DeviceFault::kNonFinite: return "non-finite";
    case DeviceFault::kPoseJump: return "pose-jump";
  }
  return "unknown";
}

void StalenessWatchdog::Reset() noexcept {
  const WatchdogConfig c = config;
  *this = StalenessWatchdog(c);
}

WatchdogVerdict StalenessWatchdog::Check(const DeviceReading& reading, double now_s) noexcept {
  DeviceFault trouble = DeviceFault::kNone;
  const bool finite = ReadingFinite(reading, config.quat_norm_tolerance) && std::isfinite(now_s);
  const bool is_new = !have_seq || reading.seq > last_seq;
  if (is_new) {
    have_seq = true;
    last_seq = reading.seq;
    last_new_sample_now_s = now_s;
  }

  if (!finite) {
    trouble = DeviceFault::kNonFinite;
  } else if (now_s - last_new_sample_now_s > config.max_age_s + kTimeEpsilon_s ||
             std::abs(now_s - reading.time_s) > config.max_age_s + kTimeEpsilon_s) {
    // Either the seq stopped advancing or the sample itself is old (or
    // stamped in the future, which a correctly stamped backend never does).
    trouble = DeviceFault::kStale;
  } else if (is_new && have_trusted) {
    const double dt_s = std::max(0.0, reading.time_s - last_trusted_time_s);
    const double moved_m = (reading.X_W_cp.p_m - last_trusted_X_W_cp.p_m).norm();
    const double turned_rad = AngleBetween(reading.X_W_cp.q, last_trusted_X_W_cp.q);
    if (moved_m > config.jump_m + config.max_speed_mps * dt_s ||
        turned_rad > config.jump_rad + config.max_rate_radps * dt_s) {
      trouble = DeviceFault::kPoseJump;
    }
  }
  // The newest finite sample is the reference for the next jump test, even
  // after a jump: where the device jumped to is where it now is.
  if (is_new && finite) {
    have_trusted = true;
    last_trusted_X_W_cp = reading.X_W_cp;
    last_trusted_time_s = reading.time_s;
  }

  WatchdogVerdict verdict;
  if (trouble != DeviceFault::kNone) {
    verdict.fault_started = fault == DeviceFault::kNone;
    fault = trouble;
    clean = false;
  } else if (fault != DeviceFault::kNone) {
    if (!clean) {
      clean = true;
      clean_since_s = now_s;
    }
    if (now_s - clean_since_s + kTimeEpsilon_s >= config.recovery_hold_s) {
      fault = DeviceFault::kNone;
      verdict.recovered = true;
      verdict.first_trust = !ever_trusted;
      ever_trusted = true;
    }
  }
  verdict.fault = fault;
  return verdict;
}

double RecoveryRamp::Advance(double dt_s) noexcept {
  if (!(duration_s > 0.0)) {
    scale = 1.0;
  } else {
    scale = std::min(1.0, scale + std::max(0.0, dt_s) / duration_s);
  }
  return scale;
}

}  // namespace kwsim::device
