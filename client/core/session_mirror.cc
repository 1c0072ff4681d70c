#include "client/core/session_mirror.h"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <limits>

#include "common/dds/endpoint.h"
#include "common/validate/validate.h"

namespace kwsim::client {
namespace {

constexpr uint64_t kNever = std::numeric_limits<uint64_t>::max();

Vec3 FromIdl(const kwsim_Vec3& v) { return {v.x, v.y, v.z}; }
Pose FromIdl(const kwsim_Pose& p) {
  return {FromIdl(p.position_m), Quat(p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z).normalized()};
}
template <size_t N>
std::string Text(const char (&s)[N]) {
  return std::string(s, strnlen(s, N));
}

}  // namespace

struct SessionMirror::Readers {
  explicit Readers(const dds::Participant& p)
      : participant(p),
        scene(p),
        chunk(std::make_unique<dds::Reader<kwsim_VolumeChunk>>(p)),
        edit(p),
        fsm(p),
        status(p),
        // A deeper reader history than the writer's keep-last 1, so a burst
        // of ticks between two takes (a second at 1 kHz: the first Poll
        // decodes the whole volume) is not overwritten (docs/protocol.md).
        tool(p, dds::TopicTraits<kwsim_ToolState>::kProfile, dds::TopicTraits<kwsim_ToolState>::kName,
             {.history_depth = 1024, .liveliness_lease_ns = 0}),
        hand(p),
        waitset(p) {
    waitset.Attach(hand);
    waitset.Attach(scene);
    waitset.Attach(*chunk);
    waitset.Attach(edit);
    waitset.Attach(fsm);
    waitset.Attach(status);
    waitset.Attach(tool);
  }
  // A new chunk reader in place of the old one: the writer sends a new
  // transient-local reader its whole history (every brick's latest chunk).
  void RenewChunkReader() {
    auto fresh = std::make_unique<dds::Reader<kwsim_VolumeChunk>>(participant);
    waitset.Detach(*chunk);
    chunk = std::move(fresh);
    waitset.Attach(*chunk);
  }
  const dds::Participant& participant;
  dds::Reader<kwsim_Scene> scene;
  std::unique_ptr<dds::Reader<kwsim_VolumeChunk>> chunk;
  dds::Reader<kwsim_VoxelEdit> edit;
  dds::Reader<kwsim_FsmTransition> fsm;
  dds::Reader<kwsim_ServerStatus> status;
  dds::Reader<kwsim_ToolState> tool;
  dds::Reader<kwsim_HandPose> hand;
  dds::WaitSet waitset;
  // Samples that wait for their Scene (after the server was gone).
  std::vector<kwsim_FsmTransition> held_transitions;
  bool hold = false;
};

SessionMirror::SessionMirror(const dds::Participant& participant, MirrorOptions options)
    : options_(options), readers_(std::make_unique<Readers>(participant)) {}

SessionMirror::~SessionMirror() = default;

void SessionMirror::ResetSession() {
  scene_.reset();
  volume_.reset();
  hasher_ = {};
  brick_edit_seq_.clear();
  bricks_received_ = 0;
  newest_edit_seq_ = 0;
  pending_edits_.clear();
  pending_status_.reset();
  hash_check_ = {};
  edits_received_ = edits_verified_ = 0;
  removed_bone_m3_ = 0.0;
  transitions_.clear();
  transition_gaps_ = 0;
  latest_tool_.reset();
  recent_tools_.clear();
  status_.reset();
  // Early chunks may already be the new session's: they are kept and sorted
  // out by attempt when its Scene arrives.
}

MirrorChanges SessionMirror::Poll(std::chrono::milliseconds timeout) {
  MirrorChanges ch;
  auto& r = *readers_;
  r.waitset.Wait(timeout);
  // Scene first, so chunks taken in the same poll land in its volume.
  r.scene.TakeEach([&](const kwsim_Scene& s, const dds::SampleInfo&) { OnScene(s, &ch); });
  r.chunk->TakeEach(
      [&](const kwsim_VolumeChunk& c, const dds::SampleInfo&) {
        last_chunk_at_ = std::chrono::steady_clock::now();
        OnChunk(c.brick_id, {c.attempt_id, c.edit_seq, c.brick_hash, std::vector<uint8_t>(c.data._buffer, c.data._buffer + c.data._length)},
                &ch);
      },
      4096);
  r.edit.TakeEach([&](const kwsim_VoxelEdit& e, const dds::SampleInfo&) {
    if (!scene_ || e.attempt_id != scene_->attempt_id) return;
    last_chunk_at_ = std::chrono::steady_clock::now();  // its chunks are due now: the stall clock starts again
    ++edits_received_;
    removed_bone_m3_ += e.removed_bone_m3;
    pending_edits_.push_back({e.seq, e.volume_hash, std::vector<uint32_t>(e.brick_ids._buffer, e.brick_ids._buffer + e.brick_ids._length)});
  });
  r.fsm.TakeEach([&](const kwsim_FsmTransition& t, const dds::SampleInfo&) {
    if (r.hold) {
      r.held_transitions.push_back(t);
    } else {
      OnTransition(t, &ch);
    }
  });
  r.status.TakeEach([&](const kwsim_ServerStatus& s, const dds::SampleInfo&) {
    if (session_id_ != 0 && s.session_id != session_id_ && !r.hold && !s.stopping) {
      // A restarted server whose Scene is still on its way: hold until it comes.
      r.hold = true;
    }
    if (r.hold && session_id_ != 0 && s.session_id == session_id_ && scene_ && volume_) {
      // The same session back (the network was cut for less than the
      // discovery lease): its Scene is not sent again, so what was held is
      // this session's.
      ReleaseHeld(&ch);
    }
    if (r.hold) return;
    stopped_ = s.stopping;
    session_id_ = s.session_id;
    status_ = s;
    pending_status_ = s;
    ch.status = true;
  });
  r.tool.TakeEach([&](const kwsim_ToolState& t, const dds::SampleInfo&) { OnTool(t, &ch); });
  // The tracked hand, as the server takes it (docs/protocol.md, HandPose):
  // the volume frame in world is HandPose.pose ∘ X_HV.
  r.hand.TakeEach([&](const kwsim_HandPose& h, const dds::SampleInfo&) {
    if (ValidateHandPose(h) || !h.tracked) return;
    hand_pose_ = FromIdl(h.pose);
    ch.hand_moved = true;
  });
  if (ch.hand_moved || ch.scene) ApplyHandPose();
  CheckHash(&ch);
  UpdateLiveness(&ch);
  MaybeResyncVolume(&ch);
  return ch;
}

bool VolumeResyncDue(bool bricks_missing, bool server_alive, bool holding,
                     std::chrono::steady_clock::duration since_last_chunk, std::chrono::steady_clock::duration wait) {
  return bricks_missing && server_alive && !holding && wait.count() > 0 && since_last_chunk >= wait;
}

size_t SessionMirror::bricks_missing() const {
  if (!scene_ || !volume_) return 0;
  return bricks_received_ >= scene_->stored_bricks ? 0 : scene_->stored_bricks - bricks_received_;
}

void SessionMirror::MaybeResyncVolume(MirrorChanges* ch) {
  if (!scene_ || !volume_) return;
  const auto now = std::chrono::steady_clock::now();
  // CheckHash has taken every live edit whose bricks are all in: one left
  // waits for a brick.
  const bool missing = !volume_complete() || !pending_edits_.empty();
  if (!missing) {
    resync_backoff_ = 0;
    return;
  }
  const auto wait = options_.volume_stall_resync * (1 << resync_backoff_);
  if (!VolumeResyncDue(missing, liveness_ == Liveness::kAlive, readers_->hold, now - last_chunk_at_, wait)) return;
  readers_->RenewChunkReader();
  last_chunk_at_ = now;
  resync_backoff_ = std::min(resync_backoff_ + 1, 5);
  ++volume_resyncs_;
  ch->volume_resync = true;
}

Pose SessionMirror::X_W_hand() const {
  if (hand_pose_) return *hand_pose_;
  return scene_ ? scene_->X_W_hand : Pose{};
}

Vec3 SessionMirror::ToCurrentWorld(const Vec3& p_W) const {
  if (!scene_ || !hand_pose_) return p_W;
  return (*hand_pose_ * scene_->X_W_hand.Inverse()).Apply(p_W);
}

void SessionMirror::ApplyHandPose() {
  if (!scene_ || !volume_ || !hand_pose_) return;
  const Pose X_HV = scene_->X_W_hand.Inverse() * scene_->X_WV;
  volume_->set_X_WV(*hand_pose_ * X_HV);
}

void SessionMirror::UpdateLiveness(MirrorChanges* ch) {
  const bool alive = readers_->status.AliveWriters() > 0 && !stopped_;
  if (alive && liveness_ != Liveness::kAlive) {
    liveness_ = Liveness::kAlive;
    ch->server_up = true;
  } else if (!alive && liveness_ == Liveness::kAlive) {
    liveness_ = Liveness::kGone;
    ch->server_gone = true;
    // Whatever comes next may be a new session: hold it until its Scene.
    readers_->hold = true;
  }
}

void SessionMirror::OnScene(const kwsim_Scene& s, MirrorChanges* ch) {
  if (session_id_ != 0 && s.session_id != session_id_) {
    ResetSession();
    ch->new_session = true;
  }
  session_id_ = s.session_id;
  const Eigen::Vector3i dims(static_cast<int>(s.volume.dims[0]), static_cast<int>(s.volume.dims[1]),
                             static_cast<int>(s.volume.dims[2]));
  const Pose X_WV = FromIdl(s.volume.volume_pose);
  const bool new_attempt = !scene_ || s.attempt_id != scene_->attempt_id || dims != scene_->dims_vox ||
                           s.volume.voxel_size_m != scene_->voxel_size_m;
  SceneInfo info;
  info.schema_version = s.schema_version;
  info.session_id = s.session_id;
  info.attempt_id = s.attempt_id;
  info.revision = s.revision;
  info.scenario_name = Text(s.scenario_name);
  info.dims_vox = dims;
  info.voxel_size_m = s.volume.voxel_size_m;
  info.stored_bricks = s.volume.stored_bricks;
  info.X_WV = X_WV;
  for (uint32_t i = 0; i < s.bones._length; ++i) {
    const auto& b = s.bones._buffer[i];
    info.bones.push_back({Text(b.name), FromIdl(b.base_m), FromIdl(b.head_m), b.shaft_radius_m, b.cortex_thickness_m});
  }
  for (uint32_t i = 0; i < s.wires._length; ++i) {
    const auto& w = s.wires._buffer[i];
    info.wires.push_back({w.wire_id, w.instance, w.diameter_m, w.length_m, w.status, FromIdl(w.tip_m), FromIdl(w.rear_m)});
  }
  for (uint32_t i = 0; i < s.risk_structures._length; ++i) {
    const auto& k = s.risk_structures._buffer[i];
    info.risk_structures.push_back({Text(k.name), k.label, FromIdl(k.start_m), FromIdl(k.end_m), k.radius_m});
  }
  info.plan = {Text(s.plan.bone), FromIdl(s.plan.entry_m), FromIdl(s.plan.direction), FromIdl(s.plan.target_m),
               s.plan.max_angle_error_rad};
  info.X_W_hand = FromIdl(s.hand_pose);
  info.device_max_force_N = s.device_max_force_N;
  info.device_max_torque_Nm = s.device_max_torque_Nm;
  info.thrust_scale = s.thrust_scale;
  if (new_attempt) {
    try {
      volume_.emplace(dims, s.volume.voxel_size_m, X_WV);
    } catch (const std::exception& e) {
      last_error_ = std::string("Scene.volume: ") + e.what();
      volume_.reset();
      return;
    }
    hasher_ = volume::ContentHasher(dims, s.volume.voxel_size_m);
    brick_edit_seq_.assign(static_cast<size_t>(volume_->brick_count()), kNever);
    bricks_received_ = 0;
    newest_edit_seq_ = 0;
    pending_edits_.clear();
    hash_check_ = {};
    edits_received_ = edits_verified_ = 0;
    removed_bone_m3_ = 0.0;
    last_chunk_at_ = std::chrono::steady_clock::now();
    resync_backoff_ = 0;
    ch->new_attempt = true;
  } else if (volume_) {
    volume_->set_X_WV(X_WV);
  }
  scene_ = std::move(info);
  ch->scene = true;
  ReleaseHeld(ch);
}

void SessionMirror::ReleaseHeld(MirrorChanges* ch) {
  auto& r = *readers_;
  // Chunks that came before their Scene: this attempt's now, newer ones later.
  for (auto it = early_chunks_.begin(); it != early_chunks_.end();) {
    if (it->second.attempt_id == scene_->attempt_id) {
      ApplyChunk(it->first, it->second, ch);
      it = early_chunks_.erase(it);
    } else if (it->second.attempt_id < scene_->attempt_id) {
      it = early_chunks_.erase(it);
    } else {
      ++it;
    }
  }
  if (r.hold) {
    r.hold = false;
    for (const auto& t : r.held_transitions) OnTransition(t, ch);
    r.held_transitions.clear();
  }
}

void SessionMirror::OnChunk(uint32_t brick_id, PendingChunk chunk, MirrorChanges* ch) {
  if (readers_->hold || !scene_ || !volume_ || chunk.attempt_id > scene_->attempt_id) {
    auto& slot = early_chunks_[brick_id];
    if (slot.data.empty() || chunk.attempt_id > slot.attempt_id ||
        (chunk.attempt_id == slot.attempt_id && chunk.edit_seq >= slot.edit_seq))
      slot = std::move(chunk);
    return;
  }
  if (chunk.attempt_id < scene_->attempt_id) return;  // an older attempt's brick
  ApplyChunk(brick_id, chunk, ch);
}

void SessionMirror::ApplyChunk(uint32_t brick_id, const PendingChunk& chunk, MirrorChanges* ch) {
  const auto id = static_cast<int32_t>(brick_id);
  if (id < 0 || id >= volume_->brick_count()) {
    last_error_ = "VolumeChunk.brick_id: " + std::to_string(brick_id) + " is outside [0, " +
                  std::to_string(volume_->brick_count()) + ")";
    return;
  }
  auto& seen = brick_edit_seq_[static_cast<size_t>(id)];
  // The same brick again (a renewed reader's history, a re-send): nothing changed.
  if (seen != kNever && seen == chunk.edit_seq && hasher_.brick_hash(id) == chunk.brick_hash) return;
  try {
    volume_->DecodeBrickInto(id, chunk.data);
  } catch (const std::exception& e) {
    last_error_ = e.what();
    ++brick_hash_failures_;
    return;
  }
  const uint64_t h = volume_->BrickHash(id);
  if (h != chunk.brick_hash) {
    ++brick_hash_failures_;
    last_error_ = "VolumeChunk " + std::to_string(brick_id) + ": voxels hash to " + HexHash(h) + ", brick_hash says " +
                  HexHash(chunk.brick_hash);
  }
  hasher_.Update(id, h);
  if (seen == kNever) ++bricks_received_;
  seen = chunk.edit_seq;
  newest_edit_seq_ = std::max(newest_edit_seq_, chunk.edit_seq);
  ch->changed_bricks.push_back(id);
}

void SessionMirror::OnTransition(const kwsim_FsmTransition& t, MirrorChanges* ch) {
  Transition x;
  x.seq = t.seq;
  x.attempt_id = t.attempt_id;
  x.sim_time_s = t.sim_time_s;
  std::memcpy(&x.number, &t.number, sizeof(int));
  x.from = t.from_state;
  x.to = t.to_state;
  x.cause = t.cause;
  x.wire_tip_m = FromIdl(t.wire_tip_m);
  x.depth_m = t.depth_m;
  x.incidence_angle_rad = t.incidence_angle_rad;
  auto pos = std::lower_bound(transitions_.begin(), transitions_.end(), x.seq,
                              [](const Transition& a, uint64_t seq) { return a.seq < seq; });
  if (pos != transitions_.end() && pos->seq == x.seq) return;  // already have it
  const uint64_t last = transitions_.empty() ? 0 : transitions_.back().seq;
  if (pos == transitions_.end() && x.seq > last + 1) transition_gaps_ += x.seq - last - 1;
  if (pos != transitions_.end() && transition_gaps_ > 0) --transition_gaps_;  // filled a hole
  transitions_.insert(pos, x);
  ++ch->new_transitions;
}

void SessionMirror::OnTool(const kwsim_ToolState& t, MirrorChanges* ch) {
  if (status_ && status_->toolstate_every_ticks > 0 && t.seq % status_->toolstate_every_ticks != 0) ++tool_off_grid_;
  if (latest_tool_ && t.seq > latest_tool_->seq && status_ && status_->toolstate_every_ticks > 0) {
    const uint64_t every = status_->toolstate_every_ticks;
    const uint64_t steps = (t.seq - latest_tool_->seq) / every;
    if (steps > 1) tool_missed_ += steps - 1;
  }
  latest_tool_ = t;
  recent_tools_.push_back(t);
  while (recent_tools_.size() > options_.recent_tool_samples) recent_tools_.pop_front();
  ++tool_received_;
  ++ch->tool_samples;
}

void SessionMirror::Compare(uint64_t edit_seq, uint64_t server_hash, MirrorChanges* ch) {
  const uint64_t ours = hasher_.Value();
  const bool again = hash_check_.done && hash_check_.matched && hash_check_.edit_seq == edit_seq &&
                     hash_check_.server_hash == server_hash && ours == server_hash;
  hash_check_ = {true, ours == server_hash, edit_seq, server_hash, ours};
  if (again) return;  // the same check passed before: nothing new to say
  if (hash_check_.matched) {
    ch->volume_verified = true;
  } else {
    ch->volume_mismatch = true;
    last_error_ = "volume hash " + HexHash(ours) + " differs from the server's " + HexHash(server_hash) + " after edit " +
                  std::to_string(edit_seq);
  }
}

void SessionMirror::CheckHash(MirrorChanges* ch) {
  if (!scene_ || !volume_) return;
  // Live edits: once every brick an edit lists has arrived (and nothing newer
  // has), the volume is exactly the server's after that edit.
  while (!pending_edits_.empty()) {
    const PendingEdit& e = pending_edits_.front();
    const bool complete = std::all_of(e.bricks.begin(), e.bricks.end(), [&](uint32_t id) {
      return id < brick_edit_seq_.size() && brick_edit_seq_[id] != kNever && brick_edit_seq_[id] >= e.seq;
    });
    if (!complete) break;
    if (newest_edit_seq_ == e.seq && volume_complete()) {
      Compare(e.seq, e.volume_hash, ch);
      if (hash_check_.matched) ++edits_verified_;
    }
    pending_edits_.pop_front();
  }
  // ServerStatus (what a late joiner has): its hash is after its edit_seq.
  if (pending_status_ && pending_status_->attempt_id == scene_->attempt_id && pending_status_->session_id == session_id_) {
    const uint64_t e = pending_status_->edit_seq;
    const bool edit_in_flight = std::any_of(pending_edits_.begin(), pending_edits_.end(),
                                            [&](const PendingEdit& p) { return p.seq <= e; });
    if (newest_edit_seq_ > e) {
      pending_status_.reset();  // we are past it; the next one will do
    } else if (newest_edit_seq_ == e && volume_complete() && !edit_in_flight) {
      Compare(e, pending_status_->volume_hash, ch);
      pending_status_.reset();
    }
  }
}

bool SessionMirror::volume_complete() const {
  return scene_ && volume_ && bricks_received_ >= scene_->stored_bricks;
}

SessionMirror::Backlog SessionMirror::backlog() const {
  return {readers_->hold,
          early_chunks_.size(),
          pending_edits_.size(),
          pending_status_.has_value(),
          readers_->chunk->SamplesLost(),
          readers_->chunk->SamplesRejected()};
}

uint64_t SessionMirror::volume_hash() const { return volume_ ? hasher_.Value() : 0; }

kwsim_DrillState SessionMirror::state() const {
  if (latest_tool_) return latest_tool_->state;
  if (scene_) {
    for (auto it = transitions_.rbegin(); it != transitions_.rend(); ++it)
      if (it->attempt_id == scene_->attempt_id) return it->to;
  }
  return kwsim_DRILL_FREE;
}

const char* ToString(kwsim_DrillState s) {
  switch (s) {
    case kwsim_DRILL_FREE: return "Free";
    case kwsim_DRILL_POINT_LOCKED: return "Point locked";
    case kwsim_DRILL_AXIS_LOCKED: return "Axis locked";
    case kwsim_DRILL_FULLY_LOCKED: return "Fully locked";
    case kwsim_DRILL_SHIFT_WIRE: return "Shift wire";
    case kwsim_DRILL_ALIGN_WIRE: return "Align wire";
  }
  return "?";
}

const char* ToString(kwsim_DeviceHealth h) {
  switch (h) {
    case kwsim_DEVICE_OK: return "ok";
    case kwsim_DEVICE_STALE: return "stale";
    case kwsim_DEVICE_NON_FINITE: return "non-finite";
    case kwsim_DEVICE_POSE_JUMP: return "pose jump";
    case kwsim_DEVICE_DISCONNECTED: return "disconnected";
    case kwsim_DEVICE_RECOVERING: return "recovering";
  }
  return "?";
}

const char* ToString(kwsim_TransitionCause c) {
  switch (c) {
    case kwsim_CAUSE_CONDITION: return "condition";
    case kwsim_CAUSE_COMMAND: return "command";
    case kwsim_CAUSE_RESET: return "reset";
    case kwsim_CAUSE_FAULT: return "fault";
  }
  return "?";
}


}  // namespace kwsim::client
