// The desk device's window drawn with Dear ImGui: the rendered force and
// torque as arrows in the two orthogonal views (view.h), gauges of |F| and
// |τ| against the device limits, the FSM state, depth, device figures and
// the key map. The UI is a function of UiModel, called every frame.
//
// Thread: the main thread (ImGui and GL). Not real-time.
#pragma once

#include <string>
#include <vector>

#include "client/desk/view.h"

namespace kwsim::desk {

struct UiModel {
  // The server's view.
  bool server_up = false;
  std::string state = "-";          // FSM state (ToolState)
  double depth_m = 0.0;
  std::string health = "-";         // ToolState.device_health
  std::string tissue;
  double force_limit_N = 0.0;       // ToolState.force_limit_N (derated peak now)
  double peak_force_N = 10.0;       // Scene device limits
  double peak_torque_Nm = 0.5;
  double thrust_N = 0.0;
  double feed_mps = 0.0;
  // The wrench the server asks the device to render (DeviceWrench).
  Vec3 force_N = Vec3::Zero();
  Vec3 torque_Nm = Vec3::Zero();
  double max_force_N = 0.0;         // over the run
  double latency_ms = 0.0;          // device stamp -> the server's wrench for it (stamp_ns - input_stamp_ns)
  // The device.
  std::string device_id;
  bool tool_placed = false;         // the device has a pose (after the Scene)
  Vec3 tool_axis = Vec3::UnitZ();   // the wire's direction, world
  double rpm = 0.0;
  bool drill_button = false;
  bool lever = false;
  bool homing = false;
  unsigned long long seq = 0;
  double rate_hz = 0.0;             // samples per second over the last second
  double max_gap_ms = 0.0;
  unsigned long long gaps_over_5ms = 0;
  std::string scheduling;
  std::string gamepad;
  std::string script;               // the running step, "" without a script
  std::string note;                 // e.g. "waiting for the Scene"
};

// Draws one frame for a window of width × height pixels; returns the mouse
// drag over the views this frame (pixels; zero when not dragging there).
Eigen::Vector2d DrawUi(const UiModel& m, int width_px, int height_px);

}  // namespace kwsim::desk
