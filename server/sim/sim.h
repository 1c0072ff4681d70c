// The drilling simulation step: one servo tick of the paper's system — FSM
// (Table 1, Fig. 3), the active virtual fixture (Eqs 1–11), the Eq 12 feed
// with voxel erosion, the Free-state Bullet contact, saturation and the
// device watchdog — as Step(model, input, state) -> output.
//
// Model (SimModel) is read-only after MakeSimModel: parameters, the wire
// catalogue, the plan, the pristine volume. State (SimState) is everything
// that changes per tick, including the eroded volume and the contact world,
// all sized at construction.
//
// Thread: MakeSimModel, MakeSimState, ResetSimState and the command helpers
// marked non-RT run on a non-real-time thread. SimStep runs on the servo
// thread and is real-time safe: no allocation, no locks, no I/O, no throw.
//
// Frames: W world; H the hand (the bone volume moves with it); C the device
// control point (the drill chuck, +z along the wire toward its tip); plan:
// origin at the planned entry, +z into the bone. Everything anchored to the
// bone (entry, lock point, drilled axis, discarded wires) is stored in H so
// the fixtures stay consistent when the tracked hand moves.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>

#include "common/math/spatial.h"
#include "common/volume/volume.h"
#include "server/contact/contact_world.h"
#include "server/device/device.h"
#include "server/device/thermal.h"
#include "server/physics/fixtures.h"
#include "server/physics/fsm.h"
#include "server/physics/passivity.h"
#include "server/sim/scenario.h"

namespace kwsim::sim {

inline constexpr int kMaxPlacedWires = 16;   // wires left in the bone per session
inline constexpr int kMaxEventsPerTick = 8;
inline constexpr int kMaxEditedBricksPerTick = 256;

struct SimModel {
  Scenario scenario;
  volume::Volume pristine;      // the volume at load, for reset
  Pose X_HV;                    // volume frame in the hand frame
  contact::ContactModel contact;
  std::vector<contact::ContactMesh> bone_meshes;  // in the volume frame V, coarse lattice (bone_collider.h)
  // The outer surface of the hand (every non-air label), coarse lattice, in
  // V: it stops the driller, the wire goes through (MeshStops::kDrillerOnly).
  contact::ContactMesh skin_mesh;
  double dt_s = 1e-3;
  double ramp_alpha = 0.999;
  // A CT scenario's named bones (issue 13), in the hand frame H (= the CT's).
  std::vector<volume::CtBone> ct_bones;
};

// A wire in the bone: mounted (drilling) or left behind (#5).
struct PlacedWire {
  int catalogue_id = 0;
  int instance = 0;          // 1.. per session, as in Scene.wires
  Vec3 entry_H_m = Vec3::Zero();
  Vec3 axis_H = Vec3::UnitZ();  // into the bone
  double tip_depth_m = 0.0;     // tip position along the axis from the entry
  double bore_depth_m = 0.0;    // deepest drilled point of this bore
  bool in_use = false;
};

// What the drilling physics remembers about the bore and the mounted wire.
struct DrillingState {
  int wire_id = 0;               // catalogue id of the mounted wire, 0 = none
  double free_length_m = 0.0;    // chuck to tip
  int bore = -1;                 // index into SimState::wires of the active bore
  Vec3 lock_H_m = Vec3::Zero();  // Eq 3 X_lock (Point locked), the tip proxy
  Vec3 normal_H = Vec3::UnitZ(); // outward bone surface normal at the entry
  Pose proxy_H;                  // C's proxy for the locked states, in H
  // #10: the Point-locked tip proxy starts where the tip spring renders the
  // force Axis locked rendered (the proxy initialised consistently), then
  // glides onto the bore with Eq 7's α.
  Vec3 lock_offset_H_m = Vec3::Zero();
  // Drilling layers along the bore (cortex, spongiosa, far cortex, out).
  int layers_crossed = 0;        // bone→non-bone changes along the tip's path
  bool tip_in_bone = false;
  double exit_depth_m = 0.0;     // depth where the tip last left bone
  double far_cortex_overshoot_m = 0.0;
  bool breakthrough = false;
};

struct SimCounters {
  uint64_t ticks = 0;
  uint32_t transitions = 0;
  uint32_t slips = 0;             // #12
  uint32_t wires_used = 0;
  uint32_t device_faults = 0;
  double peak_force_N = 0.0;
  double peak_torque_Nm = 0.0;
  double max_force_step_N = 0.0;  // largest |ΔF| between two ticks
  double removed_bone_m3 = 0.0;
  double max_depth_m = 0.0;
  double derated_s = 0.0;         // time the continuous limit held the force below the peak
  uint16_t risk_touched = 0;      // TissueMask of risk labels the tip met
  std::array<uint32_t, 13> transition_count{};  // by number
};

struct SimState {
  explicit SimState(const SimModel& model);
  SimState(const SimState&) = delete;
  SimState& operator=(const SimState&) = delete;

  double time_s = 0.0;
  physics::DrillState fsm = physics::DrillState::kFree;
  physics::GainRamp ramp;
  physics::AlignPath align_path;
  double align_s = 0.0;
  int align_wire = -1;           // index of the wire being realigned
  bool align_requested = false;
  DrillingState drill;
  std::array<PlacedWire, kMaxPlacedWires> wires{};
  int next_instance = 1;
  Pose X_W_hand;
  volume::Volume volume;
  std::unique_ptr<contact::ContactWorld> contact;
  double contact_wire_length_m = -1.0;  // what the contact tool was built for
  int contact_wire_id = 0;
  bool contact_tool_stale = false;      // the mounted wire changed: RefreshContactTool
  // The wires left in the bone are colliders for the Free-state tool: one
  // contact mesh (in the volume frame) rebuilt by RefreshContactTool after
  // #5 or #7 changed which wires are left.
  int contact_wires_mesh = -1;
  bool contact_wires_stale = false;
  bool contact_wires_shown = false;     // the wires mesh holds at least one wire
  // The bone collider (bone_collider.h): the base and the bores meshes, and
  // whether drilling changed them from the pristine ones (then a reset puts
  // those back). The skin mesh stops only the driller.
  int contact_bone_mesh = -1;
  int contact_bores_mesh = -1;
  int contact_skin_mesh = -1;
  bool bone_collider_drilled = false;
  // The pristine collider, built ahead (PreparePristineCollider), so that a
  // reset swaps it in at once instead of building a BVH with the servo
  // paused; used up by that reset.
  contact::MeshGeometryPtr pristine_bone_geometry, pristine_bores_geometry;
  device::StalenessWatchdog watchdog;
  device::RecoveryRamp recovery;
  // The actuators' heat (continuous-force supervision): the device's, so a
  // RESET does not cool it.
  device::ThermalState thermal;
  Wrench last_wrench;             // rendered in the last tick, held by the device since
  // Time-domain passivity (passivity.h): the observer's energy and the
  // proxy it watched last tick (its motion is credited, its jumps are not).
  physics::PassivityState passivity;
  Pose last_proxy_W;
  bool last_proxy_valid = false;
  SimCounters counters;
};

enum class SimEventKind : uint8_t {
  kTransition,   // fsm holds the FSM event
  kDeviceFault,  // the watchdog stopped trusting the device
  kDeviceRecovered,
  kBoneEntered,  // the tip went from soft tissue / air into bone
  kBoneExited,   // breakthrough of a cortex
  kRiskTouched,  // the tip met a tendon, nerve or vessel
  kWireDiscarded,
  kWireRemounted,
};
const char* ToString(SimEventKind kind);

struct SimEvent {
  SimEventKind kind = SimEventKind::kTransition;
  physics::FsmEvent fsm;
  double time_s = 0.0;
  double depth_m = 0.0;
  uint16_t tissue = 0;  // TissueMask or label, by kind
  device::DeviceFault fault = device::DeviceFault::kNone;
};

// Commands the tick understands (validated and decoded at the edge).
struct SimCommand {
  enum class Kind : uint8_t { kNone, kSelectWire, kAlignWire };
  Kind kind = Kind::kNone;
  int wire_id = 0;      // kSelectWire: catalogue id
  int instance = 0;     // kAlignWire: placed wire instance (0: the last discarded)
};

struct SimInput {
  device::DeviceReading reading;  // the latest reading (fresh or not)
  double now_s = 0.0;             // server clock, for the watchdog
  std::optional<Pose> X_W_hand;   // tracked hand pose, when it moved
  SimCommand command;
};

struct SimOutput {
  Wrench wrench;                 // to render, saturated, about C, in W
  std::array<SimEvent, kMaxEventsPerTick> events{};
  int event_count = 0;
  bool command_accepted = false;
  // The device was not trusted this tick: the command was not looked at;
  // pass it again (the server keeps it until the device is back).
  bool command_deferred = false;
  physics::FsmRefusal command_refusal = physics::FsmRefusal::kNone;
  const char* command_reason = "";  // static text
  std::array<int32_t, kMaxEditedBricksPerTick> edited_bricks{};
  int edited_brick_count = 0;
  bool edits_overflowed = false;
  // Telemetry for ToolState.
  Pose X_W_cp;
  Twist V_W_cp;
  Pose X_W_driller;
  Vec3 p_W_tip_m = Vec3::Zero();
  Vec3 wire_axis_W = Vec3::UnitZ();
  double depth_m = 0.0;
  double thrust_N = 0.0;
  double feed_mps = 0.0;
  double tip_density_gcc = 0.0;
  uint8_t tip_tissue = 0;
  double incidence_rad = 0.0;
  device::DeviceFault fault = device::DeviceFault::kNone;
  bool contact = false;
  // Continuous-force supervision (thermal.h): 0 cold … 1 at the limit, and
  // the force the device may render now (below the peak: derating).
  double continuous_load = 0.0;
  double force_limit_N = 0.0;
  // Passivity observer/controller (passivity.h): the energy the simulation
  // has absorbed from the user (>= 0: passive), what the controller's
  // damping took out, the ticks it acted, and the damping it added now.
  double passivity_energy_J = 0.0;
  double passivity_dissipated_J = 0.0;
  uint64_t passivity_active_ticks = 0;
  double passivity_damping_Nspm = 0.0;
};

// Non-RT. Builds the volume (phantom or file), the meshes and validates.
// Throws std::invalid_argument / std::runtime_error naming the source.
std::unique_ptr<SimModel> MakeSimModel(const Scenario& scenario);
// Non-RT. The same on a given volume (already placed in world), e.g. a test
// specimen or an imported CT.
std::unique_ptr<SimModel> MakeSimModel(const Scenario& scenario, volume::Volume volume);
// Non-RT. Back to the start: pristine volume, no wires placed, Free.
void ResetSimState(const SimModel& model, SimState* state);
// Non-RT. Rebuilds the Free-state contact tool for the mounted wire after
// SimStep flagged state->contact_tool_stale (a wire was discarded, selected
// or shifted), and the discarded wires' collider (contact_wires_stale);
// until then the contact renders nothing.
void RefreshContactTool(const SimModel& model, SimState* state);

// Non-RT, any time (the servo never touches these two members): builds the
// pristine bone collider's geometry for the next reset if it is not ready.
void PreparePristineCollider(const SimModel& model, SimState* state);

// RT. One servo tick.
void SimStep(const SimModel& model, const SimInput& input, SimState* state, SimOutput* out) noexcept;

// Non-RT. The discarded wires as closed 8-sided prisms of their diameter
// from rear end to tip, in the volume frame (a far-away speck when none is
// left: a contact mesh cannot be empty).
contact::ContactMesh DiscardedWiresMesh_V(const SimModel& model, const SimState& state);

// Bone surface normal (outward) at a world point from the density gradient;
// falls back to `fallback` where the gradient vanishes. RT.
Vec3 SurfaceNormal_W(const volume::Volume& v, const Vec3& p_W, const Vec3& fallback) noexcept;

}  // namespace kwsim::sim
