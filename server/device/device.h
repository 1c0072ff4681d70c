// The one haptic device interface the server talks to (CHAI3D style), the
// device specification it clamps gains and wrenches to, and the safety pieces
// that sit between a device reading and the wrench written back: a staleness
// watchdog and a recovery ramp.
//
// Thread: HapticDevice::Open/Close and DeviceSpec::ValidateOrThrow on a
// non-real-time thread (they may allocate and throw); HapticDevice::Read,
// Write, Spec and everything in StalenessWatchdog / RecoveryRamp on the servo
// thread. Real-time safe: Read, Write, Spec, StalenessWatchdog::Check,
// RecoveryRamp::* (no allocation, no locks, no throw).
#pragma once

#include <cstdint>
#include <string>

#include "common/math/spatial.h"

namespace kwsim::device {

// What the device can render. Defaults are the Haption Virtuose 6D Desktop
// the paper uses (section 2.1, ref [17]):
//  - 3 N continuous / 10 N peak force: stated in the paper's discussion and
//    in DESIGN section 3 (the reason for the thrust scale of 2).
//  - K_T^max = 2000 N/m, K_R^max = 7.2 N·m/rad: DESIGN section 4 defaults;
//    with them Eq 5 halves the tip stiffness at L = 6 cm as the paper says
//    (1 + 0.06² · 2000 / 7.2 = 2).
//  - Torque, workspace and rate are ASSUMPTIONS (no datasheet in this repo):
//    0.5 N·m peak torque, a usable sphere of 6 cm radius around the home
//    pose (desktop 6-DoF devices of this class reach roughly 12 cm cubes),
//    1 kHz servo rate (the paper's simulation clock, section 2.5).
// A vendor backend overwrites these with what its SDK reports.
struct DeviceSpec {
  // Not copied per tick: the servo reads it through HapticDevice::Spec().
  std::string name = "Haption Virtuose 6D Desktop";
  double max_force_continuous_N = 3.0;
  double max_force_peak_N = 10.0;
  double max_torque_peak_Nm = 0.5;
  double max_stiffness_N_per_m = 2000.0;
  double max_rot_stiffness_Nm_per_rad = 7.2;
  double workspace_radius_m = 0.06;
  double rate_hz = 1000.0;

  // Throws std::invalid_argument naming the field and value when a number is
  // non-finite or not positive, or when continuous force exceeds peak.
  void ValidateOrThrow() const;
};

// One sample from the device. The pose and twist are of the control point
// (cp): the drill chuck on the handle, +z along the K-wire toward its tip.
struct DeviceReading {
  Pose X_W_cp;         // pose of cp in world
  Twist V_W_cp;        // velocity of cp's origin and angular velocity, in world
  double drill_rpm = 0.0;   // from the replica's stepless drill button
  bool drill_button = false;  // drill button pressed (rotation requested)
  bool lever_pressed = false;  // pin-driver lever (FSM #4 / #8)
  double time_s = 0.0;  // when the sample was taken, on the server's clock
  std::uint64_t seq = 0;  // increases by one per fresh sample
  // A remote device's own sample number and clock (DeviceInput.seq and
  // stamp_ns), echoed in DeviceWrench; 0 for local devices.
  std::uint64_t source_seq = 0;
  std::uint64_t source_stamp_ns = 0;
};

// The adapter interface. Each backend implements it: the simulated device
// (sim_device.h), a remote device over the DeviceInput topic, and vendor SDK
// adapters (Haption Virtuose API, Force Dimension DHD, OpenHaptics HD). The
// wrench is about the control point, expressed in world, in SI units; a
// backend converts to its SDK's frames and units and saturates to its limits.
class HapticDevice {
 public:
  virtual ~HapticDevice() = default;

  // Non-real-time: connect, calibrate, start the backend. Throws
  // std::runtime_error with the backend's reason on failure.
  virtual void Open() = 0;
  // Real-time safe. Fills *out and returns true when a fresh sample is
  // available since the last call; returns false (leaving *out untouched)
  // when there is none or the device is not open.
  virtual bool Read(DeviceReading* out) noexcept = 0;
  // Real-time safe. Commands the wrench about cp, in world. Held until the
  // next Write (zero-order hold, like the hardware).
  virtual void Write(const Wrench& wrench_W_cp) noexcept = 0;
  virtual const DeviceSpec& Spec() const = 0;
  // Renders zero wrench and releases the backend. Safe to call twice.
  virtual void Close() noexcept = 0;
};

// Why the watchdog does not trust a sample.
enum class DeviceFault : std::uint8_t {
  kNone = 0,
  kStale,      // no fresh sample for longer than max_age_s (or none yet)
  kNonFinite,  // NaN/inf anywhere, or a quaternion far from unit length
  kPoseJump,   // position/orientation moved more than allowed since the last
               // trusted sample: never turned into a force spike
};

const char* ToString(DeviceFault fault) noexcept;

struct WatchdogConfig {
  // DESIGN section 3: zero wrench when device data are older than 5 ms.
  double max_age_s = 0.005;
  // A pose jump is a move beyond jump_m + max_speed_mps·Δt (Δt since the
  // last trusted sample): 2 m/s is faster than a hand moves a drill.
  double jump_m = 0.005;
  double max_speed_mps = 2.0;
  double jump_rad = 0.1;
  double max_rate_radps = 20.0;
  // Consecutive trouble-free time before a fault is declared over; keeps a
  // flickering link from switching the wrench on and off.
  double recovery_hold_s = 0.02;
  // A unit quaternion whose norm is off by more than this counts as bad data.
  double quat_norm_tolerance = 1e-3;

  void ValidateOrThrow() const;
};

struct WatchdogVerdict {
  DeviceFault fault = DeviceFault::kStale;  // kNone means: render the wrench
  bool fault_started = false;  // this tick went from trusted to faulted
  bool recovered = false;      // this tick the fault ended: start the ramp
  bool first_trust = false;    // ... and it was the device's first qualification, not a fault ending
};

// Judges each servo tick whether the latest reading can be trusted. Plain
// state, no I/O. Call Check once per tick with the latest reading (whether or
// not Read() returned a fresh one) and the server's clock. A sample counts as
// new when its seq is greater than the last one seen.
struct StalenessWatchdog {
  WatchdogConfig config;

  // What the watchdog remembers; zeroed by Reset().
  bool have_trusted = false;
  Pose last_trusted_X_W_cp;
  double last_trusted_time_s = 0.0;
  bool have_seq = false;
  std::uint64_t last_seq = 0;
  double last_new_sample_now_s = 0.0;  // server clock when seq last advanced
  DeviceFault fault = DeviceFault::kStale;
  double clean_since_s = 0.0;  // server clock since which no trouble was seen
  bool clean = false;
  bool ever_trusted = false;   // the device qualified once since Reset()

  StalenessWatchdog() = default;
  explicit StalenessWatchdog(const WatchdogConfig& c) : config(c) {}

  // Forget everything (after re-opening a device: its seq restarts).
  void Reset() noexcept;
  // The server clock jumped by `shift_s` (a scene reset restarts it at 0)
  // while the device went on: keep its trust, move the remembered times.
  void Rebase(double shift_s) noexcept {
    last_trusted_time_s += shift_s;
    last_new_sample_now_s += shift_s;
    clean_since_s += shift_s;
  }
  WatchdogVerdict Check(const DeviceReading& reading, double now_s) noexcept;
};

// Wrench scale 0 → 1 after a fault ends, so recovery has no force step: the
// largest change per tick is |wrench|·dt/duration (10 N over 200 ms at 1 kHz:
// 0.05 N per tick, the DESIGN section 8 bound).
struct RecoveryRamp {
  double duration_s = 0.2;
  double scale = 0.0;  // starts at zero: nothing is rendered before trust

  RecoveryRamp() = default;
  explicit RecoveryRamp(double duration) : duration_s(duration) {}

  // While faulted: render nothing and restart the ramp from zero.
  void Hold() noexcept { scale = 0.0; }
  // While trusted: move the scale toward 1 by dt/duration. Returns the scale.
  double Advance(double dt_s) noexcept;
  Wrench Apply(const Wrench& w) const noexcept {
    return {w.force_N * scale, w.torque_Nm * scale};
  }
  // One tick of the server's safety gate: Hold on a fault, Advance otherwise,
  // then scale the wrench.
  Wrench Gate(const WatchdogVerdict& verdict, const Wrench& w, double dt_s) noexcept {
    if (verdict.fault != DeviceFault::kNone) {
      Hold();
    } else {
      Advance(dt_s);
    }
    return Apply(w);
  }
};

}  // namespace kwsim::device
