// The client library's session mirror: everything a client needs of the
// server's session, rebuilt from the latched topics when it joins (at any
// time) and kept current from the live ones (docs/protocol.md):
// - Scene (plan, bones, wires, risk structures, volume geometry),
// - the voxel volume from VolumeChunk, each brick's hash checked, and the
//   whole volume's content hash checked against VoxelEdit and ServerStatus,
// - the FsmTransition history in seq order (every attempt),
// - the latest and recent ToolState, and ServerStatus,
// - the tracked hand (HandPose): the volume's pose follows it,
// - server liveness: gone within ~0.5 s (ServerStatus' liveliness lease),
//   at once when it stops cleanly (ServerStatus.stopping), back again, and a
//   new session (server restart) rebuilt from scratch.
// Poll() says what changed (which bricks, which transitions are new, ...).
//
// Thread: one thread at a time (Poll and the accessors). Not real-time.
#pragma once

#include <chrono>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/dds/participant.h"
#include "common/math/spatial.h"
#include "common/volume/volume.h"
#include "kwsim.h"

namespace kwsim::client {

struct BoneInfo {
  std::string name;
  Vec3 base_m = Vec3::Zero();  // hand frame
  Vec3 head_m = Vec3::Zero();
  double shaft_radius_m = 0.0;
  double cortex_thickness_m = 0.0;
};

struct WireInfo {
  int wire_id = 0;
  int instance = 0;  // 0: catalogue entry; 1..: placed wire
  double diameter_m = 0.0;
  double length_m = 0.0;
  kwsim_WireStatus status = kwsim_WIRE_IN_CATALOGUE;
  Vec3 tip_m = Vec3::Zero();  // placed wires, world
  Vec3 rear_m = Vec3::Zero();
};

struct RiskStructure {
  std::string name;
  kwsim_TissueLabel label = kwsim_TISSUE_NERVE;
  Vec3 start_m = Vec3::Zero();  // hand frame
  Vec3 end_m = Vec3::Zero();
  double radius_m = 0.0;
};

struct DrillPlan {
  std::string bone;
  Vec3 entry_m = Vec3::Zero();  // world
  Vec3 direction = Vec3::UnitZ();
  Vec3 target_m = Vec3::Zero();
  double max_angle_error_rad = 0.0;
};

// Scene as plain C++ values (the IDL sample's sequences copied out).
struct SceneInfo {
  uint16_t schema_version = 0;
  uint64_t session_id = 0;
  uint32_t attempt_id = 0;
  uint32_t revision = 0;
  std::string scenario_name;
  Eigen::Vector3i dims_vox = Eigen::Vector3i::Zero();
  double voxel_size_m = 0.0;
  uint32_t stored_bricks = 0;
  Pose X_WV;  // volume frame in world
  std::vector<BoneInfo> bones;
  std::vector<WireInfo> wires;
  std::vector<RiskStructure> risk_structures;
  DrillPlan plan;
  Pose X_W_hand;
  double device_max_force_N = 0.0;
  double device_max_torque_Nm = 0.0;
  double thrust_scale = 0.0;
};

struct Transition {
  uint64_t seq = 0;
  uint32_t attempt_id = 0;
  double sim_time_s = 0.0;
  int number = 0;  // 1..12
  kwsim_DrillState from = kwsim_DRILL_FREE;
  kwsim_DrillState to = kwsim_DRILL_FREE;
  kwsim_TransitionCause cause = kwsim_CAUSE_CONDITION;
  Vec3 wire_tip_m = Vec3::Zero();
  double depth_m = 0.0;
  double incidence_angle_rad = 0.0;
};

enum class Liveness { kWaiting, kAlive, kGone };

// What one Poll() changed.
struct MirrorChanges {
  bool server_up = false;      // first seen, or back after being gone
  bool server_gone = false;
  bool new_session = false;    // a different session_id: the mirror was rebuilt
  bool new_attempt = false;    // RESET / LOAD_SCENARIO: a fresh volume
  bool scene = false;          // a new Scene sample
  std::vector<int32_t> changed_bricks;  // bricks (re)written into the volume
  size_t new_transitions = 0;  // the last n of transitions()
  bool status = false;
  size_t tool_samples = 0;
  bool volume_verified = false;  // the hash matched the server's just now
  bool volume_mismatch = false;  // the hash differed where it must match
  bool hand_moved = false;       // a valid tracked HandPose: the volume follows it
  // Bricks were still missing and no VolumeChunk had come for a while: the
  // chunk reader was made anew to fetch the latched volume again.
  bool volume_resync = false;
  bool any() const {
    return server_up || server_gone || new_session || new_attempt || scene || !changed_bricks.empty() ||
           new_transitions > 0 || status || tool_samples > 0 || volume_verified || volume_mismatch || hand_moved ||
           volume_resync;
  }
};

struct MirrorOptions {
  size_t recent_tool_samples = 1000;  // how many ToolStates recent_tools() keeps
  // A reliable reader can still end up short of bricks: Cyclone DDS 0.10.2
  // was seen (7-12 % packet loss, a reader matched while the server wrote
  // its volume) to report the reader in sync with a few samples never
  // delivered. When bricks are missing (the volume incomplete, or a live
  // edit's bricks not all in) and no VolumeChunk came for this long, the
  // mirror makes its chunk reader anew: a new transient-local reader is sent
  // the whole latched volume. The wait doubles after each try (up to 32×).
  // 0 turns it off.
  std::chrono::milliseconds volume_stall_resync{2000};
};

// When the mirror should fetch the latched volume again (see
// MirrorOptions::volume_stall_resync): bricks are missing, the server is
// alive and not held for a new session, and no chunk came for `wait`.
bool VolumeResyncDue(bool bricks_missing, bool server_alive, bool holding,
                     std::chrono::steady_clock::duration since_last_chunk, std::chrono::steady_clock::duration wait);

class SessionMirror {
 public:
  // Creates the readers on `participant` (which must outlive the mirror).
  explicit SessionMirror(const dds::Participant& participant, MirrorOptions options = {});
  ~SessionMirror();
  SessionMirror(const SessionMirror&) = delete;
  SessionMirror& operator=(const SessionMirror&) = delete;

  // Waits up to `timeout` for data, takes everything available, applies it.
  MirrorChanges Poll(std::chrono::milliseconds timeout);

  Liveness liveness() const { return liveness_; }
  const std::optional<SceneInfo>& scene() const { return scene_; }
  // The volume of the current attempt (empty until its Scene arrived).
  const std::optional<volume::Volume>& volume() const { return volume_; }
  // Distinct bricks of the current attempt received so far.
  size_t bricks_received() const { return bricks_received_; }
  // Every stored brick of the attempt has arrived (Scene.volume.stored_bricks).
  bool volume_complete() const;
  uint64_t volume_hash() const;           // our content hash of volume()
  uint64_t newest_edit_seq() const { return newest_edit_seq_; }
  // The last time our hash was compared with the server's.
  struct HashCheck {
    bool done = false;
    bool matched = false;
    uint64_t edit_seq = 0;
    uint64_t server_hash = 0;
    uint64_t our_hash = 0;
  };
  const HashCheck& last_hash_check() const { return hash_check_; }
  // Live only (VoxelEdit is volatile): this attempt's edits since joining,
  // how many of them were checked equal to the server's hash, bone removed.
  uint64_t edits_received() const { return edits_received_; }
  uint64_t edits_verified() const { return edits_verified_; }
  double removed_bone_m3() const { return removed_bone_m3_; }
  uint64_t brick_hash_failures() const { return brick_hash_failures_; }  // chunks whose data did not match brick_hash
  // Times the chunk reader was made anew to fetch missing bricks (MirrorOptions::volume_stall_resync).
  uint64_t volume_resyncs() const { return volume_resyncs_; }
  // Bricks the current attempt still lacks (Scene.volume.stored_bricks − bricks_received()).
  size_t bricks_missing() const;
  const std::string& last_error() const { return last_error_; }
  // What waits: held for a Scene (after "server gone"), chunks of an attempt
  // whose Scene has not arrived, live edits whose bricks are still due, and
  // whether a ServerStatus hash waits for its edit. For diagnostics.
  struct Backlog {
    bool holding = false;
    size_t early_chunks = 0;
    size_t pending_edits = 0;
    bool status_pending = false;
    uint64_t chunks_lost = 0;      // VolumeChunk samples Cyclone reports lost
    uint64_t chunks_rejected = 0;  // ... and rejected
  };
  Backlog backlog() const;

  // Every transition of the session (all attempts), in seq order.
  const std::vector<Transition>& transitions() const { return transitions_; }
  uint64_t transition_gaps() const { return transition_gaps_; }  // seq numbers never received
  kwsim_DrillState state() const;  // from the latest ToolState, else the history

  const std::optional<kwsim_ToolState>& latest_tool() const { return latest_tool_; }
  const std::deque<kwsim_ToolState>& recent_tools() const { return recent_tools_; }
  uint64_t tool_received() const { return tool_received_; }
  uint64_t tool_missed() const { return tool_missed_; }  // gaps in seq beyond the published decimation
  // Samples whose tick is not a multiple of ServerStatus.toolstate_every_ticks.
  uint64_t tool_off_grid() const { return tool_off_grid_; }
  const std::optional<kwsim_ServerStatus>& status() const { return status_; }
  // The hand in world now: the newest valid tracked HandPose (the volume()
  // follows it), else the Scene's hand pose.
  Pose X_W_hand() const;
  // A point the Scene gives in world (placed wires, the plan) where it is
  // now: it moves with the hand (fixed in H).
  Vec3 ToCurrentWorld(const Vec3& p_W) const;

 private:
  struct Readers;
  struct PendingChunk {
    uint32_t attempt_id;
    uint64_t edit_seq;
    uint64_t brick_hash;
    std::vector<uint8_t> data;
  };
  struct PendingEdit {
    uint64_t seq;
    uint64_t volume_hash;
    std::vector<uint32_t> bricks;
  };

  void ResetSession();
  void OnScene(const kwsim_Scene& s, MirrorChanges* ch);
  // Applies what was held since the server was gone (this attempt's chunks, the transitions).
  void ReleaseHeld(MirrorChanges* ch);
  void OnChunk(uint32_t brick_id, PendingChunk chunk, MirrorChanges* ch);
  void ApplyChunk(uint32_t brick_id, const PendingChunk& chunk, MirrorChanges* ch);
  void OnTransition(const kwsim_FsmTransition& t, MirrorChanges* ch);
  void OnTool(const kwsim_ToolState& t, MirrorChanges* ch);
  void CheckHash(MirrorChanges* ch);
  void Compare(uint64_t edit_seq, uint64_t server_hash, MirrorChanges* ch);
  void UpdateLiveness(MirrorChanges* ch);
  void ApplyHandPose();
  void MaybeResyncVolume(MirrorChanges* ch);

  MirrorOptions options_;
  std::unique_ptr<Readers> readers_;
  Liveness liveness_ = Liveness::kWaiting;
  bool stopped_ = false;  // the server said it is stopping (ServerStatus.stopping)
  uint64_t session_id_ = 0;
  std::optional<SceneInfo> scene_;
  std::optional<volume::Volume> volume_;
  volume::ContentHasher hasher_;
  std::vector<uint64_t> brick_edit_seq_;  // per brick of the attempt, ~0 = never received
  size_t bricks_received_ = 0;
  uint64_t newest_edit_seq_ = 0;
  std::map<uint32_t, PendingChunk> early_chunks_;  // chunks of an attempt whose Scene has not arrived
  std::deque<PendingEdit> pending_edits_;
  std::optional<kwsim_ServerStatus> pending_status_;  // status whose edit we have not reached yet
  HashCheck hash_check_;
  uint64_t edits_received_ = 0;
  uint64_t edits_verified_ = 0;
  double removed_bone_m3_ = 0.0;
  uint64_t brick_hash_failures_ = 0;
  std::string last_error_;
  std::vector<Transition> transitions_;
  uint64_t transition_gaps_ = 0;
  std::optional<kwsim_ToolState> latest_tool_;
  std::deque<kwsim_ToolState> recent_tools_;
  uint64_t tool_received_ = 0;
  uint64_t tool_missed_ = 0;
  uint64_t tool_off_grid_ = 0;
  std::optional<kwsim_ServerStatus> status_;
  std::optional<Pose> hand_pose_;  // newest valid tracked HandPose
  std::chrono::steady_clock::time_point last_chunk_at_{};  // a chunk or edit taken, a new attempt, or a resync
  int resync_backoff_ = 0;  // the wait is volume_stall_resync << resync_backoff_
  uint64_t volume_resyncs_ = 0;
};

const char* ToString(kwsim_DrillState s);
const char* ToString(kwsim_DeviceHealth h);
const char* ToString(kwsim_TransitionCause c);
// "0x" + 16 lowercase hex digits: how hashes are written in JSON and text.
using volume::HexHash;

}  // namespace kwsim::client
