// What the desk device reads of the server's session, and nothing more: the
// Scene's plan and device limits, the newest ToolState (FSM state, depth,
// force limit, the wire's free length), ServerStatus (liveness through its
// 500 ms lease and the stopping flag), the FSM transitions to log, the
// tracked hand (the plan moves with it), and every DeviceWrench. Unlike the
// client library's SessionMirror it never mirrors the voxel volume: a device
// beside a 1 kHz servo on a 2-core PC decodes no bricks it does not draw.
//
// Thread: one thread at a time (the main thread). Not real-time.
#pragma once

#include <chrono>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/dds/participant.h"
#include "common/math/spatial.h"
#include "kwsim.h"

namespace kwsim::desk {

struct PlanInfo {
  std::string scenario_name;
  uint64_t session_id = 0;
  uint32_t attempt_id = 0;
  Vec3 entry_m = Vec3::Zero();     // world, when the Scene was written
  Vec3 direction = Vec3::UnitZ();  // unit, into the bone
  Pose X_W_hand;                   // the hand then
  double max_force_N = 0.0;        // device limits in force
  double max_torque_Nm = 0.0;
};

struct LinkChanges {
  bool server_up = false;
  bool server_gone = false;
  bool scene = false;
  std::vector<kwsim_FsmTransition> transitions;  // new ones, in arrival order
  std::vector<kwsim_DeviceWrench> wrenches;      // every one taken
};

class ServerLink {
 public:
  explicit ServerLink(const dds::Participant& participant);
  ~ServerLink();
  ServerLink(const ServerLink&) = delete;
  ServerLink& operator=(const ServerLink&) = delete;

  // Waits up to `timeout` for any sample, takes everything available.
  LinkChanges Poll(std::chrono::milliseconds timeout);

  bool alive() const { return alive_; }
  const std::optional<PlanInfo>& plan() const { return plan_; }
  const std::optional<kwsim_ToolState>& tool() const { return tool_; }
  const std::optional<kwsim_ServerStatus>& status() const { return status_; }
  // A point or direction of the Scene (world when written) where it is now,
  // after the tracked hand moved (placed wires and the plan are fixed in H).
  Vec3 ToCurrentWorld(const Vec3& p_W) const;
  Vec3 DirectionNow(const Vec3& d_W) const;

 private:
  struct Readers;
  std::unique_ptr<Readers> r_;
  bool alive_ = false;
  bool stopping_ = false;
  std::optional<PlanInfo> plan_;
  std::optional<kwsim_ToolState> tool_;
  std::optional<kwsim_ServerStatus> status_;
  std::optional<Pose> hand_;
};

}  // namespace kwsim::desk
