// A scenario: everything one training exercise is made of — the bone model
// (embedded phantom or a CT file), the hand's pose, the planned entry and
// trajectory, the wire catalogue, the device, every physics parameter and the
// scripted operator's timeline. Parsed and validated once at the edge (JSON,
// mm and degrees); afterwards every value is typed and SI.
//
// Thread: non-real-time (parsing allocates and throws).
#pragma once

#include <algorithm>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <vector>

#include "common/math/spatial.h"
#include "common/mesh/mesh_spec.h"
#include "common/volume/phantom.h"
#include "common/volume/volume_io.h"
#include "server/device/device.h"
#include "server/device/operator.h"
#include "server/device/sim_device.h"
#include "server/physics/params.h"

namespace kwsim::sim {

// One K-wire of the catalogue (paper Fig. 1a: 0.8–2.0 mm diameters).
struct WireSpec {
  int id = 1;
  double diameter_m = 1.2e-3;
  double length_m = 0.10;
  // Trocar tip: #2 fires once the tip is this deep (paper section 2.3.2).
  double cutting_tip_m = 2.0e-3;
};

// The wire's length between chuck and tip once mounted: the chuck holds
// 30 mm of it (at most two thirds of a short wire).
inline double MountedFreeLength(const WireSpec& w) { return std::max(w.length_m - 30e-3, w.length_m / 3.0); }

// The planned wire placement, in the hand frame H (moves with the hand).
struct DrillPlan {
  std::string bone = "metacarpal_4";
  Vec3 entry_H_m = Vec3::Zero();   // on the bone surface
  Vec3 direction_H = Vec3::UnitZ(); // unit, into the bone
  double length_m = 0.0;           // planned depth to the target
  double max_angle_error_rad = 0.1745;  // 10°: the assessment's tolerance
};

// Drilling model parameters beyond Eq 12's constants.
struct DrillingParams {
  // Paper section 4: the desktop device renders at most 3 N continuous, so
  // the user's axial force is scaled by 2 before Eq 12.
  double thrust_scale = 2.0;
  // Voxels below this density do not resist the wire (air, fat): the proxy
  // follows the device there instead of advancing at Eq 12's feed.
  double min_cut_density_gcc = 0.2;
  // Paper section 2.2: pulling back with rotation, bone meal rubs the wire.
  double bone_meal_friction_N = 0.6;
  // Eq 12 would let the feed run away as thrust grows; no drill advances
  // faster than this through bone.
  double max_feed_mps = 5e-3;
  // Viscous resistance of soft tissue to the wire tip [N·s/m]: with the
  // axial stiffness k it sets how fast the tip proxy catches up with the
  // device outside bone (time constant c/k, 0.1 s at the defaults).
  double soft_tissue_damping_Nspm = 200.0;
};

// ---- Mesh files (issue 13 item 2): the "meshes" block, read by common/mesh ----
// The pose places each in its parent frame: the hand frame H for the skin
// and bones, the chuck frame C for the driller (common/mesh/mesh_spec.h).
//  - driller: the contact world's driller capsule is sized to enclose it
//    (contact_model.h: the narrow phase is capsule–triangle);
//  - skin: replaces the skin collider made from the volume (it stops the
//    driller, the wire goes through);
//  - bones: together they replace the pristine bone collider made from the
//    volume (bone_collider.h still re-meshes drilled chunks from the voxels,
//    so the volume must hold the same bones).
using MeshFileSpec = mesh::MeshFileSpec;
using ScenarioMeshes = mesh::MeshSet;

struct Scenario {
  std::string name = "default";
  std::string source = "<built-in default>";  // file the scenario came from

  // The bone model: the phantom (default) or a CT volume file.
  volume::PhantomParams phantom;
  std::string volume_file;  // empty: phantom
  // ---- CT (issue 13 item 1): the "ct" block instead of the phantom ----
  // Its world frame (LPS mm in the file) is the hand frame H; the plan's bone
  // must be one of ct_options.bones, and the plan needs entry_mm and
  // direction (H = the CT's frame). Scene.bones come from the bones' voxels.
  std::string ct_file;  // empty: no CT
  std::string ct_format;  // "" = by extension (mha, nrrd, nifti, dicom)
  volume::VolumeReadOptions ct_options;
  Pose X_W_hand;            // hand frame H in world

  DrillPlan plan;
  std::vector<WireSpec> wires;
  int initial_wire_id = 1;

  physics::FsmModel fsm;
  physics::FixtureParams fixtures;
  DrillingParams drilling;

  device::DeviceSpec device;
  device::SimDeviceModel sim_device;
  device::OperatorModel op;  // op.X_W_plan is derived from the plan
  device::Timeline timeline;
  Pose device_start_X_W_cp;  // where the simulated handle starts
  device::WatchdogConfig watchdog;
  double duration_s = 60.0;  // headless run length
  ScenarioMeshes meshes;     // "meshes": files for the driller, skin and bones

  const WireSpec* FindWire(int id) const;
  // The plan frame in world: origin at the entry, +z along the direction.
  Pose X_W_plan() const;
  // Throws std::invalid_argument naming the source, field and value.
  void ValidateOrThrow() const;
};

// Parses a scenario document. Errors read
// "<source>: <json path>: <problem>, got <value>" and, for JSON syntax
// errors, "<source>:<line>:<column>: <problem>".
Scenario ParseScenario(const std::string& text, const std::string& source);
// Reads and parses a file; an unreadable file is an error naming it.
Scenario LoadScenarioFile(const std::string& path);
// The embedded default: a dorsal K-wire through the 4th metacarpal shaft of
// the procedural phantom, with the full scripted procedure.
Scenario DefaultScenario();
// "default" or a path.
Scenario LoadScenario(const std::string& name_or_path);
// The embedded default's JSON text (kwsim-server --print-default-scenario).
const char* DefaultScenarioJson();

}  // namespace kwsim::sim
