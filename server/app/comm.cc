#include "server/app/comm.h"

#include <pthread.h>
#include <sys/resource.h>
#include <time.h>

#include <chrono>
#include <cstring>
#include <map>
#include <optional>

#include "common/dds/endpoint.h"
#include "common/rt/thread_priority.h"
#include "common/validate/validate.h"
#include "common/volume/phantom.h"
#include "server/app/volume_export_job.h"

namespace kwsim::server {
namespace {

using namespace kwsim::dds;
using Clock = std::chrono::steady_clock;

uint64_t NowNs() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<uint64_t>(ts.tv_sec) * 1000000000ull + static_cast<uint64_t>(ts.tv_nsec);
}

kwsim_Vec3 ToIdl(const Vec3& v) { return {v.x(), v.y(), v.z()}; }
kwsim_Pose ToIdl(const Pose& p) { return {ToIdl(p.p_m), {p.q.w(), p.q.x(), p.q.y(), p.q.z()}}; }
Vec3 FromIdl(const kwsim_Vec3& v) { return {v.x, v.y, v.z}; }
Pose FromIdl(const kwsim_Pose& p) {
  return {FromIdl(p.position_m), Quat(p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z).normalized()};
}

template <size_t N>
void Text(char (&dst)[N], const std::string& s) {
  std::strncpy(dst, s.c_str(), N - 1);
  dst[N - 1] = '\0';
}

kwsim_DrillState ToIdl(physics::DrillState s) { return static_cast<kwsim_DrillState>(static_cast<int>(s)); }

kwsim_DeviceHealth Health(device::DeviceFault f) {
  switch (f) {
    case device::DeviceFault::kNone: return kwsim_DEVICE_OK;
    case device::DeviceFault::kStale: return kwsim_DEVICE_STALE;
    case device::DeviceFault::kNonFinite: return kwsim_DEVICE_NON_FINITE;
    case device::DeviceFault::kPoseJump: return kwsim_DEVICE_POSE_JUMP;
  }
  return kwsim_DEVICE_DISCONNECTED;
}

}  // namespace

struct CommBridge::Impl {
  Impl(const CommOptions& o, const sim::SimModel& m, const sim::SimState& s, ServoLoop& sv)
      : options(o),
        model(&m),
        state_for_scene(&s),
        servo(&sv),
        mirror(s.volume),
        hasher(mirror),
        participant({o.domain, o.dds_config, "kwsim-server", o.naming}),
        tool_w(participant),
        fsm_w(participant),
        scene_w(participant),
        chunk_w(participant),
        edit_w(participant),
        reply_w(participant),
        status_w(participant, TopicTraits<kwsim_ServerStatus>::kProfile, TopicTraits<kwsim_ServerStatus>::kName,
                 {.history_depth = 0, .liveliness_lease_ns = kLivelinessLeaseNs}),
        wrench_w(participant),
        command_r(participant),
        device_r(participant),
        hand_r(participant),
        rx_waitset(participant) {
    rx_waitset.Attach(command_r);
    rx_waitset.Attach(device_r);
    rx_waitset.Attach(hand_r);
    device_id.Store(DeviceId{"remote"});
  }

  // ServerStatus' liveliness lease: a killed server is seen gone this soon.
  static constexpr int64_t kLivelinessLeaseNs = 500'000'000;

  // The parts of the state a Scene shows (from the state itself while the
  // servo is stopped or paused, from the servo's snapshot while it runs).
  struct SceneView {
    int wire_id;
    int active_bore;
    const std::array<sim::PlacedWire, sim::kMaxPlacedWires>* wires;
    Pose X_W_hand;
    Pose X_WV;
  };
  static SceneView ViewOf(const sim::SimState& s) {
    return {s.drill.wire_id, s.drill.bore, &s.wires, s.X_W_hand, s.volume.X_WV()};
  }
  static SceneView ViewOf(const ToolSnapshot& t) { return {t.wire_id, t.active_bore, &t.wires, t.X_W_hand, t.X_WV}; }

  void PublishScene(const sim::SimModel& m, const SceneView& s) {
    kwsim_Scene scene{};
    scene.schema_version = kwsim_SCHEMA_VERSION;
    scene.session_id = options.session_id;
    scene.attempt_id = attempt_id;
    scene.revision = ++scene_revision;
    Text(scene.scenario_name, m.scenario.name);
    const auto& v = mirror;
    for (int i = 0; i < 3; ++i) {
      scene.volume.dims[i] = static_cast<uint32_t>(v.dims_vox()[i]);
      scene.volume.brick_dims[i] = static_cast<uint32_t>(v.brick_dims()[i]);
    }
    scene.volume.voxel_size_m = v.voxel_size_m();
    scene.volume.brick_edge = volume::kBrickEdge;
    scene.volume.stored_bricks = static_cast<uint32_t>(v.stored_brick_count());
    scene.volume.volume_pose = ToIdl(s.X_WV);
    std::vector<kwsim_BoneInfo> bones;
    auto add_bone = [&](const std::string& name, const Vec3& base_m, const Vec3& head_m, double radius_m,
                        double cortex_m) {
      if (bones.size() == 32) return;  // the IDL's bound
      kwsim_BoneInfo bi{};
      Text(bi.name, name);
      bi.base_m = ToIdl(base_m);
      bi.head_m = ToIdl(head_m);
      bi.shaft_radius_m = radius_m;
      bi.cortex_thickness_m = cortex_m;
      bones.push_back(bi);
    };
    for (const auto& b : m.ct_bones)  // a CT scenario's named bones (H frame)
      add_bone(b.name, b.base_m, b.head_m, b.shaft_radius_m, b.cortex_thickness_m);
    if (m.scenario.volume_file.empty() && m.scenario.ct_file.empty()) {
      for (const auto& b : volume::DefaultHandAnatomy().bones)
        add_bone(b.name, b.base_m, b.head_m, b.shaft_radius_m, b.cortex_m);
    }
    std::vector<kwsim_WireInfo> wires;
    for (const auto& w : m.scenario.wires)
      wires.push_back({static_cast<uint16_t>(w.id), 0, w.diameter_m, w.length_m,
                       w.id == s.wire_id ? kwsim_WIRE_MOUNTED : kwsim_WIRE_IN_CATALOGUE, {}, {}});
    for (int i = 0; i < sim::kMaxPlacedWires && wires.size() < 64; ++i) {
      const auto& p = (*s.wires)[static_cast<size_t>(i)];
      if (!p.in_use || i == s.active_bore || p.catalogue_id == 0) continue;
      const sim::WireSpec* spec = m.scenario.FindWire(p.catalogue_id);
      const double len = spec ? spec->length_m : 0.1;
      wires.push_back({static_cast<uint16_t>(p.catalogue_id), static_cast<uint16_t>(p.instance), spec ? spec->diameter_m : 0,
                       len, kwsim_WIRE_DISCARDED, ToIdl(s.X_W_hand.Apply(p.entry_H_m + p.axis_H * p.tip_depth_m)),
                       ToIdl(s.X_W_hand.Apply(p.entry_H_m + p.axis_H * (p.tip_depth_m - len)))});
    }
    std::vector<kwsim_RiskStructure> risks;
    if (m.scenario.volume_file.empty() && m.scenario.ct_file.empty()) {
      for (const auto& t : volume::DefaultHandAnatomy().tubes) {
        if (risks.size() == 256) break;
        kwsim_RiskStructure r{};
        Text(r.name, t.name);
        r.label = static_cast<kwsim_TissueLabel>(static_cast<int>(t.tissue));
        r.start_m = ToIdl(t.start_m);
        r.end_m = ToIdl(t.end_m);
        r.radius_m = t.radius_m;
        risks.push_back(r);
      }
    }
    scene.bones = {static_cast<uint32_t>(bones.size()), static_cast<uint32_t>(bones.size()), bones.data(), false};
    scene.wires = {static_cast<uint32_t>(wires.size()), static_cast<uint32_t>(wires.size()), wires.data(), false};
    scene.risk_structures = {static_cast<uint32_t>(risks.size()), static_cast<uint32_t>(risks.size()), risks.data(), false};
    Text(scene.plan.bone, m.scenario.plan.bone);
    const Pose X_W_plan = m.scenario.X_W_plan();
    scene.plan.entry_m = ToIdl(X_W_plan.p_m);
    scene.plan.direction = ToIdl(Vec3(X_W_plan.q * Vec3::UnitZ()));
    scene.plan.target_m = ToIdl(X_W_plan.Apply(Vec3(0, 0, m.scenario.plan.length_m)));
    scene.plan.max_angle_error_rad = m.scenario.plan.max_angle_error_rad;
    scene.hand_pose = ToIdl(s.X_W_hand);
    // The limits the fixtures render to now (SET_PARAMETER max_force_N / max_torque_Nm).
    scene.device_max_force_N = m.scenario.fixtures.device.peak_force_N;
    scene.device_max_torque_Nm = m.scenario.fixtures.device.peak_torque_Nm;
    scene.thrust_scale = m.scenario.drilling.thrust_scale;
    Text(scene.device_name, m.scenario.device.name);
    scene.device_continuous_force_N = m.scenario.fixtures.device.continuous_force_N;
    scene_w.Write(scene);
  }

  void PublishBrick(int32_t id, uint64_t edit_seq) {
    std::array<volume::Voxel, volume::kBrickVoxels> vox;
    mirror.CopyBrick(id, vox);
    const auto bytes = volume::Volume::EncodeBrickVoxels(vox);
    kwsim_VolumeChunk c{};
    c.brick_id = static_cast<uint32_t>(id);
    c.attempt_id = attempt_id;
    c.edit_seq = edit_seq;
    c.raw_bytes = static_cast<uint32_t>(volume::kBrickRawBytes);
    c.compression = kwsim_COMPRESSION_ZSTD;
    c.brick_hash = hasher.brick_hash(id);
    c.data = {static_cast<uint32_t>(bytes.size()), static_cast<uint32_t>(bytes.size()), const_cast<uint8_t*>(bytes.data()),
              false};
    chunk_w.Write(c);
  }

  // A new attempt's volume: every stored brick, and bricks of the previous
  // attempt that this volume lacks disposed (late joiners never see them).
  void PublishAllBricks() {
    std::vector<bool> now(static_cast<size_t>(mirror.brick_count()), false);
    for (int32_t id = 0; id < mirror.brick_count(); ++id) {
      if (!mirror.BrickStored(id)) continue;
      now[static_cast<size_t>(id)] = true;
      PublishBrick(id, 0);
    }
    for (size_t id = 0; id < published_bricks.size(); ++id) {
      if (!published_bricks[id] || (id < now.size() && now[id])) continue;
      kwsim_VolumeChunk c{};
      c.brick_id = static_cast<uint32_t>(id);
      chunk_w.Dispose(c);
    }
    published_bricks = std::move(now);
  }

  void HandleCommand(const kwsim_Command& c) {
    const std::string client = std::string(c.client_id, strnlen(c.client_id, sizeof c.client_id));
    if (auto err = ValidateCommand(c)) {
      Reply(c.command_id, client, false, *err);
      return;
    }
    CommandMessage m;
    m.command_id = c.command_id;
    Text(m.client_id, client);
    if ((c.kind == kwsim_COMMAND_SELECT_WIRE || c.kind == kwsim_COMMAND_ALIGN_WIRE) &&
        phase.load() != static_cast<int>(ServoPhase::kRunning)) {
      // The servo applies these in its tick; it is not ticking.
      Reply(c.command_id, client, false,
            phase.load() == static_cast<int>(ServoPhase::kWaiting)
                ? "the session has not started yet: the servo applies wire commands once it runs"
                : "the run is over: the servo is stopped (RESET or LOAD_SCENARIO runs it again)");
      return;
    }
    switch (c.kind) {
      case kwsim_COMMAND_SELECT_WIRE:
        m.command.kind = sim::SimCommand::Kind::kSelectWire;
        m.command.wire_id = c.wire_id;
        break;
      case kwsim_COMMAND_ALIGN_WIRE:
        m.command.kind = sim::SimCommand::Kind::kAlignWire;
        m.command.instance = c.wire_instance;
        break;
      case kwsim_COMMAND_XRAY_SHOT:
        // X-ray clients take the same Command sample; the server only counts it.
        ++xray_requests;
        Reply(c.command_id, client, true, "");
        return;
      case kwsim_COMMAND_FLUORO_PEDAL:  // for the X-ray clients too
        Reply(c.command_id, client, true, "");
        return;
      case kwsim_COMMAND_EXPORT_VOLUME: {
        // The comm thread resolves the path and copies its mirror; the
        // export worker writes and replies.
        ExportRequest r{std::string(c.text, strnlen(c.text, sizeof c.text)), c.value, c.command_id, client};
        {
          std::lock_guard lock(export_mutex);
          if (export_requests.size() < kMaxQueuedExports) {
            export_requests.push_back(std::move(r));
            return;
          }
        }
        Reply(c.command_id, client, false, "server busy: " + std::to_string(kMaxQueuedExports) + " exports already queued");
        return;
      }
      case kwsim_COMMAND_START_SESSION: {
        std::string reason;
        {
          std::lock_guard lock(start_mutex);
          if (!start_accepting) {
            reason = "this server starts by itself; START_SESSION needs a server run with --wait-for-start";
          } else if (start_requested) {
            reason = "the session has already started";
          } else {
            start_requested = true;
            trainee_id = std::string(c.text, strnlen(c.text, sizeof c.text));
          }
        }
        if (reason.empty()) start_cv.notify_one();
        Reply(c.command_id, client, reason.empty(), reason);
        return;
      }
      case kwsim_COMMAND_RESET:
      case kwsim_COMMAND_LOAD_SCENARIO:
      case kwsim_COMMAND_SET_PARAMETER: {
        ControlRequest r;
        r.kind = c.kind == kwsim_COMMAND_RESET           ? ControlRequest::Kind::kReset
                 : c.kind == kwsim_COMMAND_LOAD_SCENARIO ? ControlRequest::Kind::kLoadScenario
                                                         : ControlRequest::Kind::kSetParameter;
        r.text = c.text;
        r.value = c.value;
        r.command_id = c.command_id;
        r.client_id = client;
        {
          std::lock_guard lock(control_mutex);
          control.push_back(r);
        }
        control_cv.notify_one();
        return;
      }
    }
    if (!servo->commands().TryPush(m)) Reply(c.command_id, client, false, "server busy: command queue full");
  }

  void Reply(uint64_t id, const std::string& client, bool ok, const std::string& reason) {
    kwsim_CommandReply r{};
    Text(r.client_id, client);
    r.command_id = id;
    r.status = ok ? kwsim_COMMAND_ACCEPTED : kwsim_COMMAND_REJECTED;
    Text(r.reason, reason);
    reply_w.Write(r);
  }

  // ---- receiver thread: commands, device samples, hand pose as they arrive
  void ReceiveLoop() {
    while (!stop) {
      rx_waitset.Wait(std::chrono::milliseconds(100));
      command_r.TakeEach([&](const kwsim_Command& c, const SampleInfo&) { HandleCommand(c); });
      device_r.TakeEach([&](const kwsim_DeviceInput& d, const SampleInfo&) { HandleDeviceInput(d); });
      hand_r.TakeEach([&](const kwsim_HandPose& h, const SampleInfo&) {
        if (ValidateHandPose(h) || !h.tracked) return;
        servo->hand_pose().Store(FromIdl(h.pose));
      });
    }
  }

  void HandleDeviceInput(const kwsim_DeviceInput& d) {
    if (!options.remote) return;
    device::DeviceReading reading;
    if (auto err = ValidateDeviceInput(d)) {
      // A broken sample still counts as a sample: the watchdog sees NaN
      // and renders nothing (never a spike), instead of trusting the last good one.
      reading.X_W_cp.p_m = Vec3::Constant(std::nan(""));
      ++rejected_device_samples;
    } else {
      reading.X_W_cp = FromIdl(d.pose);
      reading.V_W_cp = {FromIdl(d.velocity_mps), FromIdl(d.angular_velocity_radps)};
      reading.drill_rpm = d.drill_rpm;
      reading.drill_button = d.drill_button;
      reading.lever_pressed = d.lever_pressed;
      DeviceId id{};
      std::memcpy(id.text, d.device_id, std::min(sizeof id.text - 1, strnlen(d.device_id, sizeof d.device_id)));
      device_id.Store(id);
    }
    reading.source_seq = d.seq;
    reading.source_stamp_ns = d.stamp_ns;
    reading.time_s = static_cast<double>(static_cast<int64_t>(NowNs()) - servo->epoch_ns()) * 1e-9;
    reading.seq = ++device_seq;
    options.remote->Push(reading);
  }

  // ---- publisher thread: every queued tick's ToolState / DeviceWrench and
  // the servo's command results, as soon as the servo queues them
  void ToolLoop() {
    auto& wake = servo->tool_wake();
    // While the servo is stopped (lingering after the run) the last ToolState
    // is repeated once a second: a client that joins then still learns where
    // the tool and the wire in its chuck are (ToolState is volatile).
    ToolSample last;
    bool have_last = false;
    auto last_published = Clock::now();
    while (!stop) {
      const uint32_t seen = wake.Current();
      ToolSample t;
      bool any = false;
      while (servo->tool_samples().TryPop(&t)) {
        any = true;
        if (t.publish_tool) {
          PublishTool(t);
          last = t;
          have_last = true;
          last_published = Clock::now();
        }
        if (options.remote) PublishWrench(t);
      }
      any = DrainResults() || any;
      if (have_last && !servo->running() && Clock::now() - last_published >= std::chrono::seconds(1)) {
        PublishTool(last, true);
        last_published = Clock::now();
      }
      if (!any) wake.Wait(seen, std::chrono::milliseconds(50));
    }
  }

  // The servo's command results as CommandReply (the publisher thread's, or
  // any thread's while the threads are stopped); true when there were some.
  bool DrainResults() {
    bool any = false;
    CommandResult r;
    while (servo->results().TryPop(&r)) {
      any = true;
      Reply(r.command_id, r.client_id, r.accepted, r.reason);
    }
    return any;
  }

  void PublishWrench(const ToolSample& t) {
    kwsim_DeviceWrench w{};
    Text(w.device_id, device_id.Load().text);
    w.seq = t.tick;
    w.stamp_ns = NowNs();
    w.input_seq = t.input_seq;
    w.input_stamp_ns = t.input_stamp_ns;
    w.force_N = ToIdl(t.wrench.force_N);
    w.torque_Nm = ToIdl(t.wrench.torque_Nm);
    wrench_w.Write(w);
  }

  // `repeat`: the last sample again while the servo is stopped (not counted
  // in ServerStatus.toolstate_published, which counts ticks published).
  void PublishTool(const ToolSample& s, bool repeat = false) {
    kwsim_ToolState t{};
    t.seq = s.tick;
    t.stamp_ns = NowNs();
    t.sim_time_s = s.sim_time_s;
    t.state = ToIdl(s.state);
    t.device_pose = ToIdl(s.X_W_cp);
    t.driller_pose = ToIdl(s.X_W_driller);
    t.velocity_mps = ToIdl(s.V_W_cp.v_mps);
    t.angular_velocity_radps = ToIdl(s.V_W_cp.w_radps);
    t.wire_tip_m = ToIdl(s.p_W_tip_m);
    t.wire_axis = ToIdl(s.wire_axis_W);
    t.force_N = ToIdl(s.wrench.force_N);
    t.torque_Nm = ToIdl(s.wrench.torque_Nm);
    t.drill_rpm = s.drill_rpm;
    t.drill_button = s.drill_button;
    t.lever_pressed = s.lever_pressed;
    t.wire_id = static_cast<uint16_t>(s.wire_id);
    t.wire_free_length_m = s.wire_free_length_m;
    t.depth_m = s.depth_m;
    t.thrust_N = s.thrust_N;
    t.feed_rate_mps = s.feed_mps;
    t.tip_density_gcc = s.tip_density_gcc;
    t.tip_tissue = static_cast<kwsim_TissueLabel>(s.tip_tissue);
    t.incidence_angle_rad = s.incidence_rad;
    t.device_health = Health(s.fault);
    t.force_limit_N = s.force_limit_N;
    t.continuous_load = s.continuous_load;
    tool_w.Write(t);
    if (!repeat) published.fetch_add(1, std::memory_order_relaxed);
  }

  // ---- communication thread: events, edits, replies, Scene, ServerStatus
  void Loop() {
    auto next_status = Clock::now();
    while (!stop) {
      TakeAttemptRequest();
      DrainServo();
      TakeExportRequests();
      const auto now = Clock::now();
      if (now >= next_status) {
        next_status = now + std::chrono::seconds(1);
        PublishStatus();
      }
      if (scene_dirty.exchange(false)) {
        // Discarded wires are part of the scene (from the servo's snapshot).
        const ToolSnapshot snap = servo->tool().Load();
        PublishScene(*model, ViewOf(snap));
      }
      std::this_thread::sleep_for(std::chrono::microseconds(500));
    }
  }

  // What the servo queued for this thread: transitions and edits.
  void DrainServo() {
    {
      // Events: FSM transitions on the reliable event log.
      EventMessage e;
      while (servo->events().TryPop(&e)) {
        if (e.event.kind != sim::SimEventKind::kTransition) continue;
        kwsim_FsmTransition t{};
        t.seq = ++transition_seq;
        t.attempt_id = attempt_id;
        t.stamp_ns = NowNs();
        t.sim_time_s = e.event.time_s;
        t.number = static_cast<kwsim_TransitionNumber>(e.event.fsm.number);
        t.from_state = ToIdl(e.event.fsm.from);
        t.to_state = ToIdl(e.event.fsm.to);
        t.cause = e.event.fsm.cause == physics::Cause::kGuiCommand ? kwsim_CAUSE_COMMAND : kwsim_CAUSE_CONDITION;
        t.wire_tip_m = ToIdl(e.p_W_tip_m);
        t.wire_axis = ToIdl(e.wire_axis_W);
        t.depth_m = e.depth_m;
        t.incidence_angle_rad = e.incidence_rad;
        fsm_w.Write(t);
        if (e.event.fsm.number == 5 || e.event.fsm.number == 7) scene_dirty = true;
      }
    }
    while (PublishEdits()) {
    }
  }

  // Edited bricks: into the mirror and the hasher; each brick once as a
  // VolumeChunk, then one VoxelEdit listing them with the hash after it.
  // Up to one VoxelEdit's worth (4096 distinct bricks) of what is queued;
  // false when nothing was.
  bool PublishEdits() {
    std::vector<uint32_t> ids;
    std::vector<bool> listed;
    double removed_m3 = 0.0;
    double sim_time_s = 0.0;
    BrickMessage b;
    while (ids.size() < 4096 && servo->bricks().TryPop(&b)) {
      mirror.SetBrick(b.id, b.voxels);
      hasher.Update(b.id, volume::Volume::HashBrickVoxels(b.voxels));
      removed_m3 += b.batch_removed_m3;
      sim_time_s = b.sim_time_s;
      if (listed.empty()) listed.assign(static_cast<size_t>(mirror.brick_count()), false);
      if (!listed[static_cast<size_t>(b.id)]) {
        listed[static_cast<size_t>(b.id)] = true;
        ids.push_back(static_cast<uint32_t>(b.id));
      }
    }
    if (ids.empty()) return false;
    const uint64_t seq = edit_seq + 1;
    for (const uint32_t id : ids) PublishBrick(static_cast<int32_t>(id), seq);
    kwsim_VoxelEdit ve{};
    ve.seq = seq;
    ve.attempt_id = attempt_id;
    ve.sim_time_s = sim_time_s;
    ve.brick_ids = {static_cast<uint32_t>(ids.size()), static_cast<uint32_t>(ids.size()), ids.data(), false};
    ve.removed_bone_m3 = removed_m3;
    ve.volume_hash = hasher.Value();
    edit_w.Write(ve);
    edit_seq = seq;
    volume_hash = ve.volume_hash;
    return true;
  }

  void PublishStatus(bool stopping = false) {
    const LoopStats s = servo->stats().Load();
    const ToolSnapshot snap = servo->tool().Load();
    kwsim_ServerStatus st{};
    st.session_id = options.session_id;
    st.attempt_id = attempt_id;
    st.stamp_ns = NowNs();
    st.sim_time_s = snap.sim_time_s;
    st.clock = options.clock == ClockMode::kRealtime ? kwsim_CLOCK_REALTIME : kwsim_CLOCK_VIRTUAL;
    st.realtime_scheduling = servo->scheduling().realtime_granted;
    st.memory_locked = servo->scheduling().memory_locked;
    Text(st.scheduling_note, servo->scheduling().note);
    st.stats_window_s = s.window_s;
    st.stats_window_end_ns = static_cast<uint64_t>(s.window_end_ns);
    st.loop_rate_hz = s.rate_hz;
    st.period_error_p50_us = s.period_error_p50_us;
    st.period_error_p99_us = s.period_error_p99_us;
    st.period_error_p999_us = s.period_error_p999_us;
    st.period_error_max_us = s.period_error_max_us;
    st.compute_p50_us = s.compute_p50_us;
    st.compute_p99_us = s.compute_p99_us;
    st.compute_max_us = s.compute_max_us;
    st.ticks = s.ticks;
    st.overruns = s.overruns;
    st.device_health = Health(snap.out.fault);
    Text(st.device_name, options.remote ? "remote" : "simulated");
    st.device_faults = s.faults;
    st.force_limit_N = snap.out.force_limit_N;
    st.continuous_load = snap.out.continuous_load;
    st.passivity_energy_J = snap.out.passivity_energy_J;
    st.passivity_dissipated_J = snap.out.passivity_dissipated_J;
    st.passivity_active_ticks = snap.out.passivity_active_ticks;
    st.passivity_damping_Nspm = snap.out.passivity_damping_Nspm;
    st.state = ToIdl(snap.state);
    st.scene_revision = scene_revision;
    st.edit_seq = edit_seq;
    st.volume_hash = volume_hash;
    st.toolstate_every_ticks = options.toolstate_every_ticks;
    st.toolstate_published = published.load(std::memory_order_relaxed);
    st.toolstate_dropped = s.tool_dropped;
    st.dropped_samples = s.dropped;
    st.stopping = stopping;
    switch (static_cast<ServoPhase>(phase.load())) {
      case ServoPhase::kWaiting: st.phase = kwsim_SERVO_WAITING; break;
      case ServoPhase::kRunning: st.phase = kwsim_SERVO_RUNNING; break;
      case ServoPhase::kFinished: st.phase = kwsim_SERVO_FINISHED; break;
    }
    {
      std::lock_guard lock(start_mutex);
      Text(st.trainee_id, trainee_id);
    }
    status_w.Write(st);
  }

  // ---- volume export (COMMAND_EXPORT_VOLUME) --------------------------
  struct ExportRequest {
    std::string text;
    double value = 0.0;
    uint64_t command_id = 0;
    std::string client_id;
  };
  struct ExportJob {
    std::unique_ptr<volume::Volume> volume;  // a copy of the mirror
    std::filesystem::path path;
    volume::ExportOptions options;
    uint64_t command_id = 0;
    std::string client_id;
  };
  // Each queued job holds a copy of the volume: a bound on memory.
  static constexpr size_t kMaxQueuedExports = 2;

  // The comm thread (or the main thread with the threads stopped), with
  // the mirror drained: copies what each request writes for the worker.
  void TakeExportRequests() {
    std::deque<ExportRequest> requests;
    {
      std::lock_guard lock(export_mutex);
      if (export_requests.empty()) return;
      requests.swap(export_requests);
    }
    for (ExportRequest& r : requests) {
      // A bad request is answered, never allowed to end this thread.
      try {
        QueueExport(r);
      } catch (const std::exception& e) {
        Reply(r.command_id, r.client_id, false, std::string("export: ") + e.what());
      }
    }
  }

  void QueueExport(const ExportRequest& r) {
    std::filesystem::path path;
    std::string tag = "c";
    tag += std::to_string(r.command_id);
    const std::string stem = DefaultExportStem(model->scenario.name, tag);
    if (auto err = ResolveExportPath(r.text, options.export_dir, stem, &path)) {
      Reply(r.command_id, r.client_id, false, *err);
      return;
    }
    // The servo's snapshot once it has ticked; before, the attempt's state.
    const ToolSnapshot snap = servo->tool().Load();
    const bool ticked = snap.tick > 0;
    const SceneView view = ticked ? ViewOf(snap) : attempt_view;
    auto job = std::make_unique<ExportJob>();
    try {
      // A fresh copy faults in its pages (~70 ms for the 25 MB default
      // phantom); a recycled one is a memcpy (~1.3 ms).
      {
        std::lock_guard lock(job_mutex);
        if (spare_volume) job->volume = std::move(spare_volume);
      }
      if (job->volume) {
        *job->volume = mirror;
      } else {
        job->volume = std::make_unique<volume::Volume>(mirror);
      }
    } catch (const std::exception& e) {
      Reply(r.command_id, r.client_id, false, std::string("export: cannot copy the volume: ") + e.what());
      return;
    }
    job->volume->set_X_WV(view.X_WV);
    job->path = path;
    job->options = ExportOptionsForValue(r.value);
    job->options.wires = WiresInBone(model->scenario, *view.wires, view.active_bore, ticked ? snap.wire_id : 0,
                                     ticked ? snap.wire_free_length_m : 0.0, view.X_W_hand);
    char desc[160];
    std::snprintf(desc, sizeof desc, "kwsim drilled volume, scenario %s, attempt %u, sim time %.3f s",
                  model->scenario.name.c_str(), attempt_id, snap.sim_time_s);
    job->options.description = desc;
    job->command_id = r.command_id;
    job->client_id = r.client_id;
    {
      std::lock_guard lock(job_mutex);
      jobs.push_back(std::move(job));
      if (!export_thread.joinable()) export_thread = std::thread([this] { ExportLoop(); });
    }
    job_cv.notify_one();
  }

  // The export worker: writes each job's files and replies.
  void ExportLoop() {
    // Background work, as the bone mesher: it yields to every other thread
    // (a slow export is late, never the samples).
    setpriority(PRIO_PROCESS, static_cast<id_t>(rt::CurrentThreadId()), 19);
    pthread_setname_np(pthread_self(), "kwsim-export");
    for (;;) {
      std::unique_ptr<ExportJob> job;
      {
        std::unique_lock lock(job_mutex);
        job_cv.wait(lock, [&] { return !jobs.empty() || export_stop; });
        if (jobs.empty()) return;  // stopping, every job done
        job = std::move(jobs.front());
        jobs.pop_front();
      }
      try {
        const volume::ExportResult res = volume::ExportVolume(*job->volume, job->path, job->options);
        Reply(job->command_id, job->client_id, true, DescribeExport(res));
      } catch (const std::exception& e) {
        Reply(job->command_id, job->client_id, false, std::string("export failed: ") + e.what());
      }
      std::lock_guard lock(job_mutex);
      spare_volume = std::move(job->volume);  // the next export copies into it
    }
  }

  // Finishes the queued exports and ends the worker.
  void StopExportWorker() {
    {
      std::lock_guard lock(job_mutex);
      export_stop = true;
    }
    job_cv.notify_all();
    if (export_thread.joinable()) export_thread.join();
  }

  void StartThreads() {
    stop = false;
    servo->set_tool_publication(options.toolstate_every_ticks, options.remote != nullptr);
    comm_thread = std::thread([this] { Loop(); });
    rx_thread = std::thread([this] { ReceiveLoop(); });
    pthread_setname_np(rx_thread.native_handle(), kReceiverThreadName);
    tool_thread = std::thread([this] { ToolLoop(); });
  }

  bool StopThreads() {
    if (!comm_thread.joinable()) return false;
    stop = true;
    rx_waitset.Wake();
    servo->tool_wake().Notify();
    comm_thread.join();
    rx_thread.join();
    tool_thread.join();
    return true;
  }

  // A new volume: mirror, hasher and edit numbering restart (the servo
  // paused or stopped: `s` is read here).
  void PrepareAttempt(const sim::SimModel& m, const sim::SimState& s) {
    model = &m;
    state_for_scene = &s;
    mirror = s.volume;
    hasher = volume::ContentHasher(mirror);
    volume_hash = hasher.Value();
    edit_seq = 0;
    ++attempt_id;
    attempt_view = ViewOf(s);
    attempt_wires = s.wires;
    attempt_view.wires = &attempt_wires;
  }
  void PublishAttempt() {
    PublishScene(*model, attempt_view);
    PublishAllBricks();
  }

  // RESET on the comm thread: the main thread waits only for the copy (servo
  // paused), not for the publication of the whole volume.
  void TakeAttemptRequest() {
    std::unique_lock lock(attempt_mutex);
    if (!attempt_request) return;
    DrainServo();  // what is queued belongs to the old attempt
    PrepareAttempt(*attempt_request->first, *attempt_request->second);
    attempt_request.reset();
    lock.unlock();
    attempt_cv.notify_all();
    PublishAttempt();
  }

  struct DeviceId {
    char text[33];
  };

  CommOptions options;
  const sim::SimModel* model;
  const sim::SimState* state_for_scene;
  ServoLoop* servo;
  volume::Volume mirror;  // the comm thread's copy of the eroded volume
  volume::ContentHasher hasher;
  Participant participant;
  Writer<kwsim_ToolState> tool_w;
  Writer<kwsim_FsmTransition> fsm_w;
  Writer<kwsim_Scene> scene_w;
  Writer<kwsim_VolumeChunk> chunk_w;
  Writer<kwsim_VoxelEdit> edit_w;
  Writer<kwsim_CommandReply> reply_w;
  Writer<kwsim_ServerStatus> status_w;
  Writer<kwsim_DeviceWrench> wrench_w;
  Reader<kwsim_Command> command_r;
  Reader<kwsim_DeviceInput> device_r;
  Reader<kwsim_HandPose> hand_r;
  WaitSet rx_waitset;
  Seqlock<DeviceId> device_id;  // receiver → ToolState publisher
  uint32_t attempt_id = 0;
  SceneView attempt_view{};
  std::array<sim::PlacedWire, sim::kMaxPlacedWires> attempt_wires{};
  std::mutex attempt_mutex;
  std::condition_variable attempt_cv;
  std::optional<std::pair<const sim::SimModel*, const sim::SimState*>> attempt_request;
  uint32_t scene_revision = 0;
  uint64_t transition_seq = 0;
  uint64_t edit_seq = 0;       // VoxelEdit.seq of this attempt
  uint64_t volume_hash = 0;    // after edit_seq
  std::vector<bool> published_bricks;
  uint64_t device_seq = 0;
  uint64_t rejected_device_samples = 0;
  uint64_t xray_requests = 0;
  std::atomic<int> phase{static_cast<int>(ServoPhase::kWaiting)};
  std::mutex start_mutex;  // COMMAND_START_SESSION (receiver thread) -> main thread
  std::condition_variable start_cv;
  bool start_accepting = options.wait_for_start;  // from the first command: a START during start-up is not refused
  bool start_requested = false;
  std::string trainee_id;
  std::atomic<uint64_t> published{0};
  std::atomic<bool> scene_dirty{false};
  std::atomic<bool> stop{false};
  std::thread comm_thread;
  std::thread rx_thread;
  std::thread tool_thread;
  std::mutex control_mutex;
  std::condition_variable control_cv;
  std::deque<ControlRequest> control;
  std::mutex export_mutex;  // receiver -> comm thread
  std::deque<ExportRequest> export_requests;
  std::mutex job_mutex;     // comm thread -> export worker
  std::condition_variable job_cv;
  std::deque<std::unique_ptr<ExportJob>> jobs;
  std::unique_ptr<volume::Volume> spare_volume;  // kept after the first export
  bool export_stop = false;
  std::thread export_thread;
};

CommBridge::CommBridge(const CommOptions& options, const sim::SimModel& model, const sim::SimState& state,
                       ServoLoop& servo)
    : impl_(std::make_unique<Impl>(options, model, state, servo)) {}

CommBridge::~CommBridge() {
  Stop();
  if (impl_) impl_->StopExportWorker();
}

void CommBridge::Start() {
  impl_->PrepareAttempt(*impl_->model, *impl_->state_for_scene);
  impl_->PublishAttempt();
  volume_hash_ = impl_->volume_hash;
  impl_->StartThreads();
}

void CommBridge::Stop() {
  if (!impl_ || !impl_->StopThreads()) return;
  impl_->DrainServo();     // what the servo left in its queues
  impl_->DrainResults();
  // Exports asked for before the stop are written (and answered) first.
  impl_->TakeExportRequests();
  impl_->StopExportWorker();
  // The last figures, marked: readers see the server gone now, not when its
  // writers finish lingering for acknowledgements.
  impl_->PublishStatus(true);
  volume_hash_ = impl_->volume_hash;
  toolstate_published_ = impl_->published.load();
}

bool CommBridge::WaitControl(ControlRequest* out, std::chrono::milliseconds timeout) {
  std::unique_lock lock(impl_->control_mutex);
  if (!impl_->control_cv.wait_for(lock, timeout, [&] { return !impl_->control.empty(); })) return false;
  *out = impl_->control.front();
  impl_->control.pop_front();
  return true;
}

void CommBridge::SetPhase(ServoPhase phase) {
  impl_->phase.store(static_cast<int>(phase));  // the next 1 Hz ServerStatus carries it
}

bool CommBridge::WaitStartSession(std::string* trainee_id, std::chrono::milliseconds timeout) {
  std::unique_lock lock(impl_->start_mutex);
  impl_->start_accepting = true;
  if (!impl_->start_cv.wait_for(lock, timeout, [&] { return impl_->start_requested; })) return false;
  *trainee_id = impl_->trainee_id;
  return true;
}

void CommBridge::SceneChanged() { impl_->scene_dirty = true; }

void CommBridge::Reply(uint64_t command_id, const std::string& client_id, bool accepted, const std::string& reason) {
  impl_->Reply(command_id, client_id, accepted, reason);
}

void CommBridge::Republish(const sim::SimModel& model, const sim::SimState& state, ServoLoop& servo) {
  if (&servo == impl_->servo && impl_->comm_thread.joinable()) {
    // RESET: the comm thread takes it between two passes.
    std::unique_lock lock(impl_->attempt_mutex);
    impl_->attempt_request.emplace(&model, &state);
    impl_->attempt_cv.wait(lock, [&] { return !impl_->attempt_request; });
    return;
  }
  const bool was_running = impl_->StopThreads();
  // What the old servo still queued belongs to the old attempt.
  impl_->DrainServo();
  impl_->DrainResults();
  impl_->servo = &servo;
  impl_->PrepareAttempt(model, state);
  impl_->PublishAttempt();
  volume_hash_ = impl_->volume_hash;
  if (was_running) impl_->StartThreads();
}

}  // namespace kwsim::server
