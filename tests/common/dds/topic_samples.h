// Deterministic samples of every topic type and a canonical text of their
// contents, so a round trip through another process can be compared exactly.
// Test-only.
#pragma once

#include <array>
#include <cstdio>
#include <cstring>
#include <sstream>
#include <string>
#include <vector>

#include "kwsim.h"

namespace kwsim::test {

// Keeps the storage that sequence fields point to alive.
struct SampleStorage {
  std::vector<kwsim_BoneInfo> bones;
  std::vector<kwsim_WireInfo> wires;
  std::vector<kwsim_RiskStructure> risks;
  std::vector<uint8_t> bytes;
  std::vector<uint32_t> ids;
  std::vector<std::array<char, 33>> names;
  std::vector<kwsim_RiskApproach> risk_approaches;
};

inline double V(uint32_t seed, int i) { return seed * 0.001 + i * 1.25 - 3.0; }
inline kwsim_Vec3 Vec(uint32_t s, int i) { return {V(s, i), V(s, i + 1), -V(s, i + 2)}; }
inline kwsim_Pose PoseOf(uint32_t s, int i) { return {Vec(s, i), {0.5, 0.5, -0.5, 0.5}}; }

class Text {
 public:
  template <typename T>
  Text& operator()(const char* name, const T& v) {
    os_ << name << '=' << v << ';';
    return *this;
  }
  Text& operator()(const char* name, const kwsim_Vec3& v) {
    os_ << name << "=(" << v.x << ',' << v.y << ',' << v.z << ");";
    return *this;
  }
  Text& operator()(const char* name, const kwsim_Pose& p) {
    (*this)(name, p.position_m);
    os_ << "q=(" << p.orientation.w << ',' << p.orientation.x << ',' << p.orientation.y << ',' << p.orientation.z << ");";
    return *this;
  }
  std::string str() const { return os_.str(); }

 private:
  std::ostringstream os_;
};

inline void Fill(kwsim_ToolState* s, uint32_t k, SampleStorage*) {
  *s = {};
  s->seq = k; s->stamp_ns = 1000ull * k; s->sim_time_s = k * 1e-3;
  s->state = kwsim_DRILL_AXIS_LOCKED; s->device_pose = PoseOf(k, 1); s->driller_pose = PoseOf(k, 2);
  s->velocity_mps = Vec(k, 3); s->angular_velocity_radps = Vec(k, 4); s->wire_tip_m = Vec(k, 5);
  s->wire_axis = {0, 0, 1}; s->force_N = Vec(k, 6); s->torque_Nm = Vec(k, 7); s->drill_rpm = 1500;
  s->drill_button = true; s->lever_pressed = false; s->wire_id = 3; s->wire_free_length_m = 0.07;
  s->depth_m = 0.004; s->thrust_N = 12.5; s->feed_rate_mps = 3e-4; s->tip_density_gcc = 2.4195;
  s->tip_tissue = kwsim_TISSUE_CORTICAL; s->incidence_angle_rad = 0.3; s->device_health = kwsim_DEVICE_RECOVERING;
  s->force_limit_N = 7.25; s->continuous_load = 0.8125;
}
inline std::string Describe(const kwsim_ToolState& s) {
  return Text()("seq", s.seq)("stamp", s.stamp_ns)("t", s.sim_time_s)("state", s.state)("dev", s.device_pose)
      ("drl", s.driller_pose)("v", s.velocity_mps)("w", s.angular_velocity_radps)("tip", s.wire_tip_m)("ax", s.wire_axis)
      ("F", s.force_N)("T", s.torque_Nm)("rpm", s.drill_rpm)("btn", s.drill_button)("lev", s.lever_pressed)
      ("wire", s.wire_id)("len", s.wire_free_length_m)("depth", s.depth_m)("thrust", s.thrust_N)("feed", s.feed_rate_mps)
      ("rho", s.tip_density_gcc)("tissue", s.tip_tissue)("inc", s.incidence_angle_rad)("health", s.device_health)
      ("flim", s.force_limit_N)("load", s.continuous_load).str();
}

inline void Fill(kwsim_FsmTransition* s, uint32_t k, SampleStorage*) {
  *s = {};
  s->seq = k; s->attempt_id = k + 2; s->stamp_ns = 7ull * k; s->sim_time_s = k * 0.5;
  s->number = kwsim_TRANSITION_12_INCIDENCE_EXCEEDED;
  s->from_state = kwsim_DRILL_POINT_LOCKED; s->to_state = kwsim_DRILL_FREE; s->cause = kwsim_CAUSE_CONDITION;
  s->wire_tip_m = Vec(k, 1); s->wire_axis = {0.0, 0.6, 0.8}; s->depth_m = 0.001 * k; s->incidence_angle_rad = 0.9;
}
inline std::string Describe(const kwsim_FsmTransition& s) {
  return Text()("seq", s.seq)("attempt", s.attempt_id)("stamp", s.stamp_ns)("t", s.sim_time_s)("n", s.number)("from", s.from_state)("to", s.to_state)
      ("cause", s.cause)("tip", s.wire_tip_m)("axis", s.wire_axis)("depth", s.depth_m)("inc", s.incidence_angle_rad).str();
}

inline void Fill(kwsim_Scene* s, uint32_t k, SampleStorage* st) {
  *s = {};
  s->schema_version = kwsim_SCHEMA_VERSION; s->revision = k; s->session_id = 0xabcdef0123456789ull + k;
  s->attempt_id = k + 1;
  std::snprintf(s->scenario_name, sizeof s->scenario_name, "scenario-%u", k);
  s->volume.dims[0] = 400; s->volume.dims[1] = 800; s->volume.dims[2] = 160; s->volume.voxel_size_m = 2.5e-4;
  s->volume.brick_edge = 16; s->volume.brick_dims[0] = 25; s->volume.brick_dims[1] = 50; s->volume.brick_dims[2] = 10;
  s->volume.stored_bricks = 1234; s->volume.volume_pose = PoseOf(k, 9);
  st->bones.resize(3);
  for (int i = 0; i < 3; ++i) {
    st->bones[i] = {};
    std::snprintf(st->bones[i].name, sizeof st->bones[i].name, "metacarpal_%d", i + 2);
    st->bones[i].base_m = Vec(k, i); st->bones[i].head_m = Vec(k, i + 5);
    st->bones[i].shaft_radius_m = 0.005; st->bones[i].cortex_thickness_m = 0.002;
  }
  st->wires.resize(2);
  for (int i = 0; i < 2; ++i)
    st->wires[i] = {static_cast<uint16_t>(i + 1), static_cast<uint16_t>(i), 1.2e-3, 0.1,
                    i ? kwsim_WIRE_DISCARDED : kwsim_WIRE_IN_CATALOGUE, Vec(k, i), Vec(k, i + 3)};
  st->risks.resize(1);
  st->risks[0] = {};
  std::snprintf(st->risks[0].name, sizeof st->risks[0].name, "nerve_%u", k);
  st->risks[0].label = kwsim_TISSUE_NERVE; st->risks[0].start_m = Vec(k, 1); st->risks[0].end_m = Vec(k, 2);
  st->risks[0].radius_m = 1e-3;
  s->bones = {3, 3, st->bones.data(), false};
  s->wires = {2, 2, st->wires.data(), false};
  s->risk_structures = {1, 1, st->risks.data(), false};
  std::snprintf(s->plan.bone, sizeof s->plan.bone, "metacarpal_4");
  s->plan.entry_m = Vec(k, 11); s->plan.direction = {0, 1, 0}; s->plan.target_m = Vec(k, 12);
  s->plan.max_angle_error_rad = 0.1; s->hand_pose = PoseOf(k, 13);
  s->device_max_force_N = 10; s->device_max_torque_Nm = 0.5; s->thrust_scale = 2;
  std::snprintf(s->device_name, sizeof s->device_name, "Haption Virtuose 6D Desktop"); s->device_continuous_force_N = 3;
}
inline std::string Describe(const kwsim_Scene& s) {
  Text t;
  t("schema", s.schema_version)("session", s.session_id)("attempt", s.attempt_id)("rev", s.revision)("name", s.scenario_name)("dims0", s.volume.dims[0])("dims2", s.volume.dims[2])
   ("vox", s.volume.voxel_size_m)("edge", s.volume.brick_edge)("bd1", s.volume.brick_dims[1])("stored", s.volume.stored_bricks)
   ("vpose", s.volume.volume_pose);
  for (uint32_t i = 0; i < s.bones._length; ++i)
    t("bone", s.bones._buffer[i].name)("base", s.bones._buffer[i].base_m)("head", s.bones._buffer[i].head_m)
     ("r", s.bones._buffer[i].shaft_radius_m)("c", s.bones._buffer[i].cortex_thickness_m);
  for (uint32_t i = 0; i < s.wires._length; ++i)
    t("wire", s.wires._buffer[i].wire_id)("inst", s.wires._buffer[i].instance)("d", s.wires._buffer[i].diameter_m)
     ("st", s.wires._buffer[i].status)("tip", s.wires._buffer[i].tip_m)("rear", s.wires._buffer[i].rear_m);
  for (uint32_t i = 0; i < s.risk_structures._length; ++i)
    t("risk", s.risk_structures._buffer[i].name)("lab", s.risk_structures._buffer[i].label)("a", s.risk_structures._buffer[i].start_m);
  t("plan", s.plan.bone)("entry", s.plan.entry_m)("dir", s.plan.direction)("tgt", s.plan.target_m)("hand", s.hand_pose)
   ("F", s.device_max_force_N)("T", s.device_max_torque_Nm)("scale", s.thrust_scale)("device", s.device_name)("cont", s.device_continuous_force_N);
  return t.str();
}

inline void Fill(kwsim_VolumeChunk* s, uint32_t k, SampleStorage* st) {
  *s = {};
  s->brick_id = k; s->attempt_id = 2; s->edit_seq = k * 3; s->raw_bytes = 8192;
  s->compression = kwsim_COMPRESSION_ZSTD; s->brick_hash = 0x1234567890abcdefull ^ k;
  st->bytes.resize(3000 + k % 100);
  for (size_t i = 0; i < st->bytes.size(); ++i) st->bytes[i] = static_cast<uint8_t>((i * 31 + k) & 0xff);
  s->data = {static_cast<uint32_t>(st->bytes.size()), static_cast<uint32_t>(st->bytes.size()), st->bytes.data(), false};
}
inline std::string Describe(const kwsim_VolumeChunk& s) {
  uint64_t sum = 0;
  for (uint32_t i = 0; i < s.data._length; ++i) sum = sum * 131 + s.data._buffer[i];
  return Text()("id", s.brick_id)("attempt", s.attempt_id)("edit", s.edit_seq)("raw", s.raw_bytes)("comp", s.compression)
      ("hash", s.brick_hash)("len", s.data._length)("sum", sum).str();
}

inline void Fill(kwsim_VoxelEdit* s, uint32_t k, SampleStorage* st) {
  *s = {};
  s->seq = k; s->attempt_id = 1; s->sim_time_s = k * 0.01; s->removed_bone_m3 = 1e-9 * k; s->volume_hash = 99ull * k;
  st->ids = {k, k + 1, k + 17, 4000};
  s->brick_ids = {4, 4, st->ids.data(), false};
}
inline std::string Describe(const kwsim_VoxelEdit& s) {
  Text t;
  t("seq", s.seq)("attempt", s.attempt_id)("t", s.sim_time_s)("rm", s.removed_bone_m3)("hash", s.volume_hash);
  for (uint32_t i = 0; i < s.brick_ids._length; ++i) t("id", s.brick_ids._buffer[i]);
  return t.str();
}

inline void Fill(kwsim_Command* s, uint32_t k, SampleStorage*) {
  *s = {};
  std::snprintf(s->client_id, sizeof s->client_id, "gui-%u", k);
  s->command_id = k; s->kind = kwsim_COMMAND_SET_PARAMETER; s->wire_id = 2; s->wire_instance = 1;
  s->xray_view = kwsim_XRAY_OBLIQUE; s->carm_angles_rad[0] = 0.5; s->carm_angles_rad[1] = -0.25;
  std::snprintf(s->text, sizeof s->text, "thrust_scale"); s->value = 2.0;
}
inline std::string Describe(const kwsim_Command& s) {
  return Text()("client", s.client_id)("id", s.command_id)("kind", s.kind)("wire", s.wire_id)("inst", s.wire_instance)
      ("view", s.xray_view)("a0", s.carm_angles_rad[0])("a1", s.carm_angles_rad[1])("text", s.text)("value", s.value).str();
}

inline void Fill(kwsim_CommandReply* s, uint32_t k, SampleStorage*) {
  *s = {};
  std::snprintf(s->client_id, sizeof s->client_id, "gui-%u", k);
  s->command_id = k; s->status = kwsim_COMMAND_REJECTED;
  std::snprintf(s->reason, sizeof s->reason, "Command.value (thrust_scale): 9 is outside [0.5, 5]");
}
inline std::string Describe(const kwsim_CommandReply& s) {
  return Text()("client", s.client_id)("id", s.command_id)("status", s.status)("reason", s.reason).str();
}

inline void Fill(kwsim_DeviceInput* s, uint32_t k, SampleStorage*) {
  *s = {};
  std::snprintf(s->device_id, sizeof s->device_id, "virtuose-%u", k);
  s->seq = k; s->stamp_ns = 5ull * k; s->pose = PoseOf(k, 2); s->velocity_mps = Vec(k, 3);
  s->angular_velocity_radps = Vec(k, 4); s->drill_rpm = 1200; s->drill_button = true; s->lever_pressed = true;
}
inline std::string Describe(const kwsim_DeviceInput& s) {
  return Text()("dev", s.device_id)("seq", s.seq)("stamp", s.stamp_ns)("pose", s.pose)("v", s.velocity_mps)
      ("w", s.angular_velocity_radps)("rpm", s.drill_rpm)("btn", s.drill_button)("lev", s.lever_pressed).str();
}

inline void Fill(kwsim_DeviceWrench* s, uint32_t k, SampleStorage*) {
  *s = {};
  std::snprintf(s->device_id, sizeof s->device_id, "virtuose-%u", k);
  s->seq = k; s->stamp_ns = 3ull * k; s->input_seq = k + 5; s->input_stamp_ns = 11ull * k;
  s->force_N = Vec(k, 1); s->torque_Nm = Vec(k, 2);
}
inline std::string Describe(const kwsim_DeviceWrench& s) {
  return Text()("dev", s.device_id)("seq", s.seq)("stamp", s.stamp_ns)("in", s.input_seq)("instamp", s.input_stamp_ns)
      ("F", s.force_N)("T", s.torque_Nm).str();
}

inline void Fill(kwsim_HandPose* s, uint32_t k, SampleStorage*) {
  *s = {};
  std::snprintf(s->marker_set, sizeof s->marker_set, "hand-%u", k);
  s->seq = k; s->stamp_ns = 11ull * k; s->pose = PoseOf(k, 6); s->tracked = true; s->residual_m = 2e-4;
}
inline std::string Describe(const kwsim_HandPose& s) {
  return Text()("set", s.marker_set)("seq", s.seq)("stamp", s.stamp_ns)("pose", s.pose)("tr", s.tracked)("res", s.residual_m).str();
}

inline kwsim_XrayGeometry GeometryOf(uint32_t k) {
  return {1.0 + 1e-3 * k, 0.75, 0.2, 0.15, 512, 384, true, Vec(k, 8)};
}
inline Text& Add(Text& t, const kwsim_XrayGeometry& g) {
  return t("sdd", g.source_detector_m)("sid", g.source_isocentre_m)("dw", g.detector_width_m)("dh", g.detector_height_m)
      ("cols", g.columns)("rows", g.rows)("iso?", g.isocentre_given)("iso", g.isocentre_m);
}

inline void Fill(kwsim_XrayRequest* s, uint32_t k, SampleStorage*) {
  *s = {};
  std::snprintf(s->client_id, sizeof s->client_id, "dataset-%u", k);
  s->request_id = 1000 + k; s->view = kwsim_XRAY_CUSTOM; s->carm_angles_rad[0] = 0.5; s->carm_angles_rad[1] = -0.25;
  s->geometry = GeometryOf(k); s->line_integrals = true;
}
inline std::string Describe(const kwsim_XrayRequest& s) {
  Text t;
  t("client", s.client_id)("req", s.request_id)("view", s.view)("a0", s.carm_angles_rad[0])("a1", s.carm_angles_rad[1]);
  return Add(t, s.geometry)("li", s.line_integrals).str();
}

inline void Fill(kwsim_XrayImage* s, uint32_t k, SampleStorage* st) {
  *s = {};
  std::snprintf(s->source_id, sizeof s->source_id, "xray-%u", k);
  std::snprintf(s->requester_id, sizeof s->requester_id, "dataset-%u", k + 1);
  s->mode = kwsim_XRAY_MODE_REQUEST; s->image_seq = k; s->request_id = 77; s->session_id = 0x1234567890abull + k;
  s->attempt_id = 3; s->sim_time_s = 12.5; s->volume_edit_seq = 40 + k; s->volume_hash = 0xfeedbeefcafeull; s->wires = 2;
  s->carm = {kwsim_XRAY_LATERAL, 1.5707963267948966, 0.125, GeometryOf(k), Vec(k, 1), Vec(k, 2), {1, 0, 0}, {0, 1, 0}, 2e-4};
  s->width = 256; s->height = 256; s->bits = 16; s->inverted = false;
  st->bytes.resize(256 * 256);
  for (size_t i = 0; i < st->bytes.size(); ++i) st->bytes[i] = static_cast<uint8_t>((i / 256 + i % 256 + k) & 0xff);
  s->png = {static_cast<uint32_t>(st->bytes.size()), static_cast<uint32_t>(st->bytes.size()), st->bytes.data(), false};
  s->render_ms = 61.5; s->shots_total = 4; s->fluoro_frames_total = 150; s->fluoro_time_s = 10.25; s->exposure_time_s = 1.7;
}
inline std::string Describe(const kwsim_XrayImage& s) {
  uint64_t sum = 0;
  for (uint32_t i = 0; i < s.png._length; ++i) sum = sum * 131 + s.png._buffer[i];
  Text t;
  t("src", s.source_id)("req_by", s.requester_id)("mode", s.mode)("seq", s.image_seq)("req", s.request_id)
      ("session", s.session_id)("attempt", s.attempt_id)("t", s.sim_time_s)("edit", s.volume_edit_seq)("hash", s.volume_hash)
      ("wires", s.wires)("view", s.carm.view)("a0", s.carm.primary_angle_rad)("a1", s.carm.secondary_angle_rad);
  Add(t, s.carm.geometry)("S", s.carm.source_m)("D", s.carm.detector_center_m)("u", s.carm.detector_u)("v", s.carm.detector_v)
      ("px", s.carm.pixel_spacing_m)("w", s.width)("h", s.height)("bits", s.bits)("inv", s.inverted)("len", s.png._length)
      ("sum", sum)("ms", s.render_ms)("shots", s.shots_total)("frames", s.fluoro_frames_total)("fluoro", s.fluoro_time_s)
      ("exp", s.exposure_time_s);
  return t.str();
}

inline void Fill(kwsim_ServerStatus* s, uint32_t k, SampleStorage*) {
  *s = {};
  s->session_id = 77ull + k; s->attempt_id = 4; s->stats_window_s = 1.001; s->stats_window_end_ns = 5000000000ull + k;
  s->stamp_ns = k; s->sim_time_s = k; s->clock = kwsim_CLOCK_VIRTUAL; s->realtime_scheduling = false; s->memory_locked = true;
  std::snprintf(s->scheduling_note, sizeof s->scheduling_note, "SCHED_FIFO refused: EPERM");
  s->loop_rate_hz = 1000; s->period_error_p50_us = 3; s->period_error_p99_us = 40; s->period_error_p999_us = 90;
  s->period_error_max_us = 300; s->compute_p50_us = 8; s->compute_p99_us = 20; s->compute_max_us = 60; s->ticks = 1000ull * k;
  s->overruns = 2; s->device_health = kwsim_DEVICE_STALE; std::snprintf(s->device_name, sizeof s->device_name, "sim");
  s->device_faults = 1; s->force_limit_N = 4.5; s->continuous_load = 0.96875; s->passivity_energy_J = 0.015625; s->passivity_dissipated_J = 0.0078125; s->passivity_active_ticks = 77; s->passivity_damping_Nspm = 2.5; s->state = kwsim_DRILL_SHIFT_WIRE; s->scene_revision = 3; s->edit_seq = 41; s->volume_hash = 0xfeedull;
  s->toolstate_every_ticks = 4; s->toolstate_published = 250ull * k; s->toolstate_dropped = 6; s->dropped_samples = 5;
  s->stopping = true; s->phase = kwsim_SERVO_FINISHED; std::snprintf(s->trainee_id, sizeof s->trainee_id, "trainee-%u", k);
  s->replay = true; s->replay_speed = 10.0;
}
inline std::string Describe(const kwsim_ServerStatus& s) {
  return Text()("session", s.session_id)("attempt", s.attempt_id)("window", s.stats_window_s)("window_end", s.stats_window_end_ns)("stamp", s.stamp_ns)
      ("t", s.sim_time_s)("clock", s.clock)("rt", s.realtime_scheduling)("lock", s.memory_locked)
      ("note", s.scheduling_note)("rate", s.loop_rate_hz)("p50", s.period_error_p50_us)("p99", s.period_error_p99_us)
      ("p999", s.period_error_p999_us)("max", s.period_error_max_us)("c50", s.compute_p50_us)("c99", s.compute_p99_us)
      ("cmax", s.compute_max_us)("ticks", s.ticks)("over", s.overruns)("health", s.device_health)("dev", s.device_name)
      ("faults", s.device_faults)("flim", s.force_limit_N)("load", s.continuous_load)("pe", s.passivity_energy_J)("pd", s.passivity_dissipated_J)("pa", s.passivity_active_ticks)("pb", s.passivity_damping_Nspm)("state", s.state)("rev", s.scene_revision)("edit", s.edit_seq)("hash", s.volume_hash)("every", s.toolstate_every_ticks)
      ("tpub", s.toolstate_published)("tdrop", s.toolstate_dropped)("drop", s.dropped_samples)("stopping", s.stopping)("phase", s.phase)("trainee", s.trainee_id)("replay", s.replay)("speed", s.replay_speed).str();
}

inline void Fill(kwsim_Assessment* s, uint32_t k, SampleStorage* st) {
  *s = {};
  s->session_id = 0xabcdull * k; s->attempt_id = k; std::snprintf(s->trainee_id, sizeof s->trainee_id, "trainee-%u", k);
  std::snprintf(s->scenario_name, sizeof s->scenario_name, "default"); s->replayed = true; s->complete = true;
  s->duration_s = 95.5;
  for (int i = 0; i < 6; ++i) s->time_in_state_s[i] = 1.5 * (i + 1);
  s->transitions = 14;
  for (int i = 0; i < 13; ++i) s->transition_counts[i] = static_cast<uint32_t>(i % 3);
  s->entries = 3; s->slips = 1; s->wires_placed = 2; s->xray_shots = 6; s->fluoro_frames = 45; s->exposure_time_s = 3.25;
  s->entry_measured = true; s->entry_error_m = 1.5e-3; s->angle_error_rad = 0.08; s->far_cortex_overshoot_m = 2e-3;
  s->max_force_N = 9.1; s->max_torque_Nm = 0.3; s->max_axial_force_N = 8.5; s->max_continuous_load = 0.75;
  s->bone_removed_m3 = 2.5e-8; s->risk_margin_m = 1e-3;
  st->names.resize(0);
  st->risk_approaches.resize(2);
  std::snprintf(st->risk_approaches[0].name, sizeof st->risk_approaches[0].name, "flexor_tendon_4");
  st->risk_approaches[0].label = kwsim_TISSUE_TENDON; st->risk_approaches[0].min_distance_m = -1e-4;
  st->risk_approaches[0].at_sim_time_s = 12.5;
  std::snprintf(st->risk_approaches[1].name, sizeof st->risk_approaches[1].name, "digital_artery_%u", k);
  st->risk_approaches[1].label = kwsim_TISSUE_VESSEL; st->risk_approaches[1].min_distance_m = 5e-4;
  st->risk_approaches[1].at_sim_time_s = 20.25;
  s->risk_structures = {2, 2, st->risk_approaches.data(), false};
}
inline std::string Describe(const kwsim_Assessment& s) {
  Text t;
  t("session", s.session_id)("id", s.attempt_id)("trainee", s.trainee_id)("scn", s.scenario_name)("replayed", s.replayed)
   ("complete", s.complete)("dur", s.duration_s);
  for (double v : s.time_in_state_s) t("in", v);
  t("tr", s.transitions);
  for (uint32_t v : s.transition_counts) t("n", v);
  t("entries", s.entries)("slips", s.slips)("wires", s.wires_placed)("shots", s.xray_shots)("frames", s.fluoro_frames)
   ("exp", s.exposure_time_s)("em", s.entry_measured)("entry", s.entry_error_m)("angle", s.angle_error_rad)
   ("over", s.far_cortex_overshoot_m)("F", s.max_force_N)("T", s.max_torque_Nm)("Fa", s.max_axial_force_N)
   ("load", s.max_continuous_load)("bone", s.bone_removed_m3)("margin", s.risk_margin_m);
  for (uint32_t i = 0; i < s.risk_structures._length; ++i) {
    const kwsim_RiskApproach& r = s.risk_structures._buffer[i];
    t("risk", r.name)("label", r.label)("d", r.min_distance_m)("at", r.at_sim_time_s);
  }
  return t.str();
}

}  // namespace kwsim::test
