#include "server/sim/procedure.h"

#include <array>
#include <chrono>
#include <memory>

#include "server/sim/bone_collider.h"

namespace kwsim::sim {

SimCommand ToSimCommand(const device::OperatorCommand& c) {
  SimCommand s;
  switch (c.kind) {
    case device::CommandKind::kSelectWire:
      s.kind = SimCommand::Kind::kSelectWire;
      s.wire_id = c.wire_id;
      break;
    case device::CommandKind::kAlignWire:
      s.kind = SimCommand::Kind::kAlignWire;
      break;
    case device::CommandKind::kXrayShot:
    case device::CommandKind::kReset:
      break;
  }
  return s;
}

std::unique_ptr<device::SimulatedDevice> MakeScenarioDevice(const SimModel& model) {
  const Scenario& sc = model.scenario;
  device::SimulatedDeviceConfig cfg;
  cfg.spec = sc.device;
  cfg.model = sc.sim_device;
  cfg.initial.X_W_cp = sc.device_start_X_W_cp;
  cfg.op = sc.op;
  const WireSpec* w = sc.FindWire(sc.initial_wire_id);
  cfg.wire_length_m = w ? MountedFreeLength(*w) : 0.0;
  // The lab registers the hand in the middle of the arm's reach: the
  // workspace is centred on the chuck's place with the wire tip on the
  // planned entry (the start is 30 mm back from there, by default).
  cfg.workspace_centre_W_m = sc.X_W_plan().Apply(Vec3(0, 0, -cfg.wire_length_m));
  cfg.dt_s = model.dt_s;
  auto dev = std::make_unique<device::SimulatedDevice>(cfg, sc.timeline);
  dev->Open();
  return dev;
}

ProcedureResult RunProcedure(const SimModel& model, SimState* state, const ProcedureOptions& options) {
  ProcedureResult r;
  const double duration = options.duration_s > 0 ? options.duration_s : model.scenario.duration_s;
  const auto ticks = static_cast<uint64_t>(duration / model.dt_s + 0.5);
  if (options.trace_every > 0) r.trace.reserve(ticks / static_cast<uint64_t>(options.trace_every) + 2);
  r.events.reserve(4096);
  auto dev = MakeScenarioDevice(model);
  SimOutput out;
  SimInput in;
  const double t0 = state->time_s;
  r.states_visited.push_back(state->fsm);
  std::unique_ptr<BoneColliderMesher> mesher;
  if (options.follow_bores_every > 0 && state->contact && state->contact_bone_mesh >= 0)
    mesher = std::make_unique<BoneColliderMesher>(state->volume, model.bone_meshes[0]);
  std::array<volume::Voxel, volume::kBrickVoxels> brick;
  const auto wall0 = std::chrono::steady_clock::now();
  for (uint64_t k = 1; k <= ticks; ++k) {
    const double now = t0 + static_cast<double>(k) * model.dt_s;
    dev->Read(&in.reading);
    in.reading.time_s = now;  // the server's clock stamps the sample
    in.now_s = now;
    in.command = {};
    if (const auto& cmd = dev->CommandThisTick()) {
      in.command = ToSimCommand(*cmd);
      if (cmd->kind == device::CommandKind::kXrayShot) ++r.xray_requests;
      if (cmd->kind == device::CommandKind::kReset) ++r.reset_requests;
    }
    SimStep(model, in, state, &out);
    dev->Write(out.wrench);
    if (state->contact_tool_stale) RefreshContactTool(model, state);  // between ticks, as the server does
    if (mesher) {
      for (int i = 0; i < out.edited_brick_count; ++i) {
        state->volume.CopyBrick(out.edited_bricks[static_cast<size_t>(i)], brick);
        mesher->SetBrick(out.edited_bricks[static_cast<size_t>(i)], brick);
      }
      if (mesher->dirty() && k % static_cast<uint64_t>(options.follow_bores_every) == 0) {
        const BoneColliderUpdate u = mesher->Rebuild();
        if (u.base_changed) state->contact->ReplaceMesh(state->contact_bone_mesh, contact::ViewOf(u.base));
        state->contact->ReplaceMesh(state->contact_bores_mesh, contact::ViewOf(u.bores));
        state->bone_collider_drilled = true;
        ++r.collider_rebuilds;
      }
    }
    dev->SetWireLength(state->drill.wire_id > 0 ? state->drill.free_length_m : 0.0);
    for (int i = 0; i < out.event_count; ++i) {
      r.events.push_back(out.events[static_cast<size_t>(i)]);
      if (out.events[static_cast<size_t>(i)].kind == SimEventKind::kTransition)
        r.states_visited.push_back(out.events[static_cast<size_t>(i)].fsm.to);
    }
    if (options.trace_every > 0 && k % static_cast<uint64_t>(options.trace_every) == 0)
      r.trace.push_back({now, state->fsm, out.wrench.force_N, out.wrench.torque_Nm, out.depth_m, out.thrust_N, out.feed_mps,
                         out.tip_density_gcc});
    if (options.on_tick) options.on_tick(*state, out, *dev);
  }
  r.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  r.sim_time_s = static_cast<double>(ticks) * model.dt_s;
  r.counters = state->counters;
  r.energy = dev->Energy();
  return r;
}

}  // namespace kwsim::sim
