// The desk device's kinematics: the control point (the drill chuck, +z along
// the K-wire toward its tip) integrated from the operator's commanded
// velocities, rate- and acceleration-limited so that the server's pose-jump
// watchdog (5 mm + 2 m/s·Δt, 0.1 rad + 20 rad/s·Δt) can never trip and the
// reported twist is the pose's own motion; homing to a goal pose at bounded
// speed; the spindle's speed ramping toward the trigger's.
//
// Frames (common/math/spatial.h): W world, C the control point, T the wire
// tip (the pivot: translations move it, rotations turn about it, so aiming
// the wire keeps its tip where it is).
//
// Thread: any; the desk device's 1 kHz publisher thread calls StepMotion.
// Real-time safe: StepMotion (pure, noexcept, no allocation).
#pragma once

#include <cstdint>

#include "common/math/spatial.h"

namespace kwsim::desk {

// Bounds on the motion; far inside the server's watchdog (DESIGN section 3).
struct MotionLimits {
  double max_speed_mps = 0.10;        // the pivot's speed
  double max_rate_radps = 2.0;
  double max_accel_mps2 = 1.0;        // 0.1 m/s reached in 100 ms: no velocity steps
  double max_ang_accel_radps2 = 20.0;
  double home_speed_mps = 0.05;
  double home_rate_radps = 1.0;
  double rpm_per_s = 3000.0;          // spindle ramp, up and down
};

// What the input thread asks for, SI, in world. Plain values (seqlock).
struct OperatorCommand {
  Vec3 v_W_mps = Vec3::Zero();        // pivot translation
  double advance_mps = 0.0;           // along C's +z (toward the tip); < 0 retracts
  Vec3 w_W_radps = Vec3::Zero();      // rotation about the pivot
  double pivot_offset_m = 0.0;        // p_CT along C's z: the mounted wire's free length
  double drill_rpm = 0.0;             // the spindle speed the trigger asks for
  bool drill_button = false;
  bool lever = false;
  uint32_t home_request = 0;          // +1 per press of Home: move to home_X_W_cp
  Pose home_X_W_cp;
  uint32_t place_request = 0;         // +1: put the device at place_X_W_cp at rest (before the first sample)
  Pose place_X_W_cp;
};

// The integrator's state; what the publisher sends is read from it.
struct MotionState {
  bool placed = false;                // no pose before the first place request
  Pose X_W_cp;
  Twist V_W_cp;                       // this step's motion / dt (finite difference)
  Vec3 v_W_mps = Vec3::Zero();        // the limited pivot velocity being applied
  Vec3 w_W_radps = Vec3::Zero();
  double rpm = 0.0;
  bool drill_button = false;
  bool lever = false;
  bool homing = false;
  uint32_t home_seen = 0;
  uint32_t place_seen = 0;
};

// One step of dt_s: placing, homing (cancelled by any manual motion), the
// velocity and acceleration limits, integration about the pivot, the twist
// from the pose difference, the spindle ramp.
void StepMotion(const MotionLimits& limits, const OperatorCommand& cmd, double dt_s, MotionState* s) noexcept;

// The twist that takes `a` to `b` in dt_s (origin velocity and angular
// velocity, world), by finite difference.
Twist PoseRate(const Pose& a, const Pose& b, double dt_s) noexcept;

// The control point's pose with the wire tip `back_m` before `entry_m` on
// the line along `direction` (unit), +z along it, for a wire of free length
// `free_length_m` in the chuck: the approach to a planned entry.
Pose ApproachPose(const Vec3& entry_m, const Vec3& direction, double back_m, double free_length_m) noexcept;

}  // namespace kwsim::desk
