#include "server/sim/sim.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "common/mesh/mesh_spec.h"
#include "common/volume/marching_cubes.h"
#include "common/volume/phantom.h"
#include "common/volume/volume_io.h"
#include "server/physics/feed_model.h"
#include "server/sim/bone_collider.h"

namespace kwsim::sim {
namespace {

using physics::DrillState;
using volume::kBoneMask;
using volume::kRiskMask;
using volume::Tissue;

// A rotation taking +z to `z_new`, applied on the left of q: the smallest
// swing that aligns q's z axis with z_new, keeping q's roll about it.
Quat AlignZ(const Quat& q, const Vec3& z_new) {
  const Vec3 z_old = q * Vec3::UnitZ();
  return (Quat::FromTwoVectors(z_old, z_new) * q).normalized();
}

double AngleBetween(const Vec3& a, const Vec3& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

void Emit(SimOutput* out, const SimEvent& e) {
  if (out->event_count < kMaxEventsPerTick) out->events[static_cast<size_t>(out->event_count++)] = e;
}

const WireSpec* MountedWire(const SimModel& m, const SimState& s) {
  return s.drill.wire_id > 0 ? m.scenario.FindWire(s.drill.wire_id) : nullptr;
}

// The free length a freshly mounted wire has: the chuck grips it 30 mm from
// its rear end (at least a third of the wire stays in front of the chuck).

int FreeWireSlot(const SimState& s) {
  for (int i = 0; i < kMaxPlacedWires; ++i)
    if (!s.wires[static_cast<size_t>(i)].in_use) return i;
  return -1;
}

constexpr double kRelockMargin_rad = 3.0 * M_PI / 180.0;
// SurfaceNormal_W's lattice: (2·3 + 1)³ = 343 samples at most.
constexpr int kSurfaceNormalHalfWidth = 3;

struct Frame {
  Pose X_W_cp;
  Twist V_W_cp;
  double L = 0.0;         // free length
  Vec3 p_W_tip = Vec3::Zero();
  Vec3 a_W = Vec3::UnitZ();  // wire axis
  // Free: the coupled tool (the contact body, held outside the meshes) —
  // its tip and axis decide contact, and where it touches bone is the entry.
  Vec3 p_W_tool_tip = Vec3::Zero();
  Vec3 a_W_tool = Vec3::UnitZ();
  Vec3 p_W_entry = Vec3::Zero();  // on the bone surface (#1's lock point)
};

}  // namespace

const char* ToString(SimEventKind kind) {
  switch (kind) {
    case SimEventKind::kTransition: return "transition";
    case SimEventKind::kDeviceFault: return "device_fault";
    case SimEventKind::kDeviceRecovered: return "device_recovered";
    case SimEventKind::kBoneEntered: return "bone_entered";
    case SimEventKind::kBoneExited: return "bone_exited";
    case SimEventKind::kRiskTouched: return "risk_touched";
    case SimEventKind::kWireDiscarded: return "wire_discarded";
    case SimEventKind::kWireRemounted: return "wire_remounted";
  }
  return "?";
}

Vec3 SurfaceNormal_W(const volume::Volume& v, const Vec3& p_W, const Vec3& fallback) noexcept {
  // From the point away from the centroid of the bone within 1.5 mm: robust
  // on a staircase voxel surface where a local density gradient swings by
  // tens of degrees. Sampled on a lattice of at most 7³ points (spacing the
  // larger of h and 0.5 mm) anchored at the point, so the cost is bounded
  // whatever the voxel size (the voxel-by-voxel scan read 227,000 voxels a
  // tick at 0.05 mm).
  constexpr double kRadius_m = 1.5e-3;
  const double step = std::max(v.voxel_size_m(), kRadius_m / kSurfaceNormalHalfWidth);
  const int n = std::max(1, static_cast<int>(std::ceil(kRadius_m / step - 1e-9)));  // <= kSurfaceNormalHalfWidth
  const double r2 = (n * step) * (n * step) * (1.0 + 1e-9);
  const Vec3 p_V = v.ToVolume(p_W);
  const double h = v.voxel_size_m();
  Vec3 sum = Vec3::Zero();
  int count = 0;
  for (int k = -n; k <= n; ++k)
    for (int j = -n; j <= n; ++j)
      for (int i = -n; i <= n; ++i) {
        const Vec3 d = Vec3(i, j, k) * step;
        if (d.squaredNorm() > r2) continue;
        const Vec3 q = p_V + d;
        const Eigen::Vector3i ijk = (q / h).array().floor().cast<int>();
        if (!volume::InMask(kBoneMask, volume::LabelOf(v.Get(ijk)))) continue;
        sum += d;
        ++count;
      }
  if (count == 0) return fallback;
  const Vec3 away_V = -sum / count;
  if (!(away_V.norm() > 1e-9)) return fallback;
  return v.X_WV().q * away_V.normalized();
}

namespace {

// ---- Mesh files of the scenario (issue 13 item 2) ----
// Reads one (units, axes and pose applied by common/mesh) into the frame
// X_target_parent maps its parent to; errors name the scenario, key and file.
contact::ContactMesh PlacedMesh(const Scenario& s, const MeshFileSpec& spec, const std::string& key,
                                const Pose& X_target_parent) {
  mesh::TriangleMesh m;
  try {
    m = mesh::LoadPlacedMesh(spec);
  } catch (const std::exception& e) {
    throw std::runtime_error(s.source + ": /meshes/" + key + ": " + e.what());
  }
  contact::ContactMesh out;
  out.vertices_m.reserve(m.vertices_m.size());
  for (const Vec3& v : m.vertices_m) out.vertices_m.push_back(X_target_parent.Apply(v));
  out.indices = std::move(m.indices);
  return out;
}

void ApplyScenarioMeshes(const Scenario& s, SimModel* model) {
  const ScenarioMeshes& files = s.meshes;
  // Skin and bones are given in the hand frame H; the colliders live in the
  // volume frame V (they move with the hand: SetMeshPose(X_WV)).
  const Pose X_VH = model->X_HV.Inverse();
  if (files.skin) model->skin_mesh = PlacedMesh(s, *files.skin, "skin", X_VH);
  if (!files.bones.empty()) {
    // One pristine base for the bone collider (bone_collider.h), which drops
    // its triangles in drilled chunks and re-meshes those from the voxels.
    contact::ContactMesh all;
    for (size_t i = 0; i < files.bones.size(); ++i) {
      contact::ContactMesh b = PlacedMesh(s, files.bones[i], "bones/" + std::to_string(i), X_VH);
      const auto base = static_cast<uint32_t>(all.vertices_m.size());
      all.vertices_m.insert(all.vertices_m.end(), b.vertices_m.begin(), b.vertices_m.end());
      for (uint32_t k : b.indices) all.indices.push_back(base + k);
    }
    model->bone_meshes.assign(1, std::move(all));
  }
  if (files.driller) {
    // The narrow phase is capsule–triangle (contact_model.h), so the driller
    // stays a capsule along −z from the chuck, sized to the mesh: radius the
    // farthest vertex from the wire axis, length the mesh's reach behind the
    // chuck (at least the capsule's 2 radii). A mesh reaching past the chuck
    // (z > 1 mm in C) would need the wire moved: refused.
    const contact::ContactMesh d = PlacedMesh(s, *files.driller, "driller", Pose{});
    double r = 0.0, z_min = 0.0, z_max = -1e9;
    for (const Vec3& v : d.vertices_m) {
      r = std::max(r, v.head<2>().norm());
      z_min = std::min(z_min, v.z());
      z_max = std::max(z_max, v.z());
    }
    const std::string where = s.source + ": /meshes/driller: mesh file '" + files.driller->file + "': ";
    if (z_max > 1e-3)
      throw std::invalid_argument(where + "reaches " + std::to_string(z_max * 1e3) +
                                  " mm past the chuck (z > 0 in the chuck frame: +z runs along the wire)");
    model->contact.driller_radius_m = r;
    model->contact.driller_length_m = std::max(-z_min, 2.0 * r);
    try {
      model->contact.ValidateOrThrow();
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(where + "the capsule around it: " + e.what());
    }
  }
}

}  // namespace

std::unique_ptr<SimModel> MakeSimModel(const Scenario& scenario) {
  scenario.ValidateOrThrow();
  if (!scenario.ct_file.empty()) {
    volume::ImportedCt ct = volume::ImportCt(scenario.ct_file, scenario.ct_format, scenario.ct_options);
    ct.volume.set_X_WV(scenario.X_W_hand * ct.volume.X_WV());
    auto model = MakeSimModel(scenario, std::move(ct.volume));
    model->ct_bones = std::move(ct.bones);
    return model;
  }
  if (!scenario.volume_file.empty()) {
    volume::Volume vol = volume::ReadVolumeFile(scenario.volume_file);
    vol.set_X_WV(scenario.X_W_hand * vol.X_WV());
    return MakeSimModel(scenario, std::move(vol));
  }
  return MakeSimModel(scenario, volume::BuildHandPhantom(scenario.phantom));
}

std::unique_ptr<SimModel> MakeSimModel(const Scenario& scenario, volume::Volume vol) {
  scenario.ValidateOrThrow();
  auto model = std::unique_ptr<SimModel>(new SimModel{scenario, std::move(vol), {}, {}, {}, {}, 1e-3, 0.999, {}});
  model->X_HV = scenario.X_W_hand.Inverse() * model->pristine.X_WV();
  model->ramp_alpha = physics::RampAlpha(scenario.fixtures.gain_ramp_time_constant_s, model->dt_s);
  // Collision surfaces of the bones for the Free state (coarse: a 1 mm
  // lattice is ample for a shaft and driller that are millimetres wide).
  // Mesh files named by the scenario take the place of these (ApplyScenarioMeshes).
  const ScenarioMeshes& files = scenario.meshes;
  const int stride = BoneColliderStrides(model->pristine.voxel_size_m()).coarse;
  if (files.bones.empty()) {
    auto mesh = volume::ExtractSurface(model->pristine, kBoneMask, stride);
    if (mesh.triangle_count() > 0) model->bone_meshes.push_back({std::move(mesh.vertices_m), std::move(mesh.indices)});
  }
  // The skin only has to stop the driller (millimetres wide, round-nosed): a
  // 2 mm lattice, a quarter of the triangles of the bone's 1 mm one, which
  // keeps the contact world's warm-up after a wire change short.
  if (!files.skin) {
    const int skin_stride =
        std::clamp(static_cast<int>(std::lround(2.0e-3 / model->pristine.voxel_size_m())), 1, 16);
    auto skin = volume::ExtractSurface(model->pristine, volume::kAnyTissueMask, skin_stride);
    model->skin_mesh = skin.triangle_count() > 0
                           ? contact::ContactMesh{std::move(skin.vertices_m), std::move(skin.indices)}
                           : FarSpeckMesh();
  }
  ApplyScenarioMeshes(scenario, model.get());
  return model;
}

SimState::SimState(const SimModel& model) : volume(model.pristine), watchdog(model.scenario.watchdog) {
  const WireSpec* w = model.scenario.FindWire(model.scenario.initial_wire_id);
  const double L = w ? MountedFreeLength(*w) : 0.0;
  contact = std::make_unique<contact::ContactWorld>(model.contact, L, w ? w->diameter_m : 1e-3);
  for (size_t i = 0; i < model.bone_meshes.size(); ++i) {
    const int id = contact->AddMesh(model.bone_meshes[i], volume.X_WV(), "bone_" + std::to_string(i));
    if (i == 0) contact_bone_mesh = id;
  }
  contact_bores_mesh = contact->AddMesh(FarSpeckMesh(), volume.X_WV(), "bores");
  contact_skin_mesh = contact->AddMesh(model.skin_mesh, volume.X_WV(), "skin", contact::MeshStops::kDrillerOnly);
  PreparePristineCollider(model, this);
  contact_wires_mesh = contact->AddMesh(DiscardedWiresMesh_V(model, *this), volume.X_WV(), "discarded_wires");
  contact_wire_length_m = L;
  contact_wire_id = w ? w->id : 0;
  ResetSimState(model, this);
}

contact::ContactMesh DiscardedWiresMesh_V(const SimModel& m, const SimState& s) {
  contact::ContactMesh mesh;
  const Pose X_VH = m.X_HV.Inverse();
  constexpr int kSides = 8;
  for (int i = 0; i < kMaxPlacedWires; ++i) {
    const PlacedWire& b = s.wires[static_cast<size_t>(i)];
    const bool discarded = b.in_use && i != s.drill.bore && b.catalogue_id > 0 && b.bore_depth_m > 0.0;
    const WireSpec* w = discarded ? m.scenario.FindWire(b.catalogue_id) : nullptr;
    if (!w) continue;
    const Vec3 tip_V = X_VH.Apply(b.entry_H_m + b.axis_H * b.tip_depth_m);
    const Vec3 rear_V = X_VH.Apply(b.entry_H_m + b.axis_H * (b.tip_depth_m - w->length_m));
    const Vec3 a = (tip_V - rear_V).normalized();
    const Vec3 u = a.unitOrthogonal(), v = a.cross(u);
    const auto base = static_cast<uint32_t>(mesh.vertices_m.size());
    const double r = 0.5 * w->diameter_m;
    for (int k = 0; k < kSides; ++k) {
      const double t = 2.0 * M_PI * k / kSides;
      const Vec3 radial = r * (std::cos(t) * u + std::sin(t) * v);
      mesh.vertices_m.push_back(rear_V + radial);
      mesh.vertices_m.push_back(tip_V + radial);
    }
    mesh.vertices_m.push_back(rear_V);
    mesh.vertices_m.push_back(tip_V);
    const uint32_t c_rear = base + 2 * kSides, c_tip = c_rear + 1;
    for (int k = 0; k < kSides; ++k) {
      const uint32_t r0 = base + 2 * k, t0 = r0 + 1, r1 = base + 2 * ((k + 1) % kSides), t1 = r1 + 1;
      // Sides (outward: counter-clockwise seen from outside) and end caps;
      // the contact world turns closed parts outward in any case.
      mesh.indices.insert(mesh.indices.end(), {r0, r1, t1, r0, t1, t0, c_rear, r1, r0, c_tip, t0, t1});
    }
  }
  if (mesh.indices.empty()) mesh = FarSpeckMesh();
  return mesh;
}

void PreparePristineCollider(const SimModel& model, SimState* s) {
  if (!s->contact) return;
  if (!s->pristine_bone_geometry && !model.bone_meshes.empty())
    s->pristine_bone_geometry = contact::BuildMeshGeometry(model.contact, ViewOf(model.bone_meshes[0]), "bone_0");
  if (!s->pristine_bores_geometry)
    s->pristine_bores_geometry = contact::BuildMeshGeometry(model.contact, ViewOf(FarSpeckMesh()), "bores");
}

void RefreshContactTool(const SimModel& model, SimState* s) {
  if (!s->contact) return;
  if (s->contact_wires_stale && s->contact_wires_mesh >= 0) {
    const contact::ContactMesh wires = DiscardedWiresMesh_V(model, *s);
    s->contact->ReplaceMesh(s->contact_wires_mesh, ViewOf(wires));
    s->contact_wires_shown = wires.indices.size() > 3;  // more than the far speck
    s->contact->SetMeshPose(s->contact_wires_mesh, s->volume.X_WV());
    s->contact_wires_stale = false;
  }
  const WireSpec* w = MountedWire(model, *s);
  const double L = w ? s->drill.free_length_m : 0.0;
  s->contact->SetTool(L, w ? w->diameter_m : 1e-3);
  s->contact->Reset(s->contact->state().X_W_body);
  s->contact_wire_length_m = L;
  s->contact_wire_id = w ? w->id : 0;
  s->contact_tool_stale = false;
}

void ResetSimState(const SimModel& model, SimState* s) {
  const double old_time_s = s->time_s;
  s->time_s = 0.0;
  s->fsm = DrillState::kFree;
  s->ramp = {};
  s->align_path = {};
  s->align_s = 0.0;
  s->align_wire = -1;
  s->align_requested = false;
  s->drill = {};
  s->wires = {};
  s->next_instance = 1;
  s->X_W_hand = model.scenario.X_W_hand;
  if (s->volume.ContentHash() != model.pristine.ContentHash()) s->volume = model.pristine;
  s->volume.set_X_WV(s->X_W_hand * model.X_HV);
  const WireSpec* w = model.scenario.FindWire(model.scenario.initial_wire_id);
  s->drill.wire_id = w ? w->id : 0;
  s->drill.free_length_m = w ? MountedFreeLength(*w) : 0.0;
  // The scene restarts, the device does not: a trusted device stays trusted
  // (no 20 ms re-qualification after every RESET), on the restarted clock.
  s->watchdog.Rebase(-old_time_s);
  s->recovery = device::RecoveryRamp(s->recovery.duration_s);
  s->last_wrench = {};
  s->passivity = {};
  s->last_proxy_valid = false;
  s->counters = {};
  s->counters.wires_used = w ? 1 : 0;
  if (s->contact) {
    if (s->bone_collider_drilled) {  // the pristine bone again: swapped in when built ahead
      PreparePristineCollider(model, s);
      if (s->contact_bone_mesh >= 0)
        s->contact->SwapMeshGeometry(s->contact_bone_mesh, std::move(s->pristine_bone_geometry));
      s->contact->SwapMeshGeometry(s->contact_bores_mesh, std::move(s->pristine_bores_geometry));
      s->pristine_bone_geometry.reset();
      s->pristine_bores_geometry.reset();
      s->bone_collider_drilled = false;
    }
    if (s->contact_wires_mesh >= 0 && s->contact_wires_shown) {
      s->contact_wires_stale = true;
      RefreshContactTool(model, s);  // no wire left in the bone
    }
    for (int i = 0; i < s->contact->mesh_count(); ++i) s->contact->SetMeshPose(i, s->volume.X_WV());
    if (std::abs(s->contact_wire_length_m - s->drill.free_length_m) > 1e-6 || s->contact_wire_id != s->drill.wire_id)
      RefreshContactTool(model, s);
    s->contact->Reset(model.scenario.device_start_X_W_cp);
  }
}

namespace {

// Bone occupancy at a point, trilinear between voxel centres (1 inside, 0
// outside; the surface is its 0.5 level, where marching cubes puts it too).
double BoneOccupancy(const volume::Volume& v, const Vec3& p_W) {
  const double h = v.voxel_size_m();
  const Vec3 g = v.ToVolume(p_W) / h - Vec3::Constant(0.5);
  const Eigen::Vector3i i0 = g.array().floor().cast<int>();
  const Vec3 t = g - i0.cast<double>();
  double occ = 0.0;
  for (int c = 0; c < 8; ++c) {
    const Eigen::Vector3i d(c & 1, (c >> 1) & 1, (c >> 2) & 1);
    const double w = (d.x() ? t.x() : 1.0 - t.x()) * (d.y() ? t.y() : 1.0 - t.y()) * (d.z() ? t.z() : 1.0 - t.z());
    if (volume::InMask(kBoneMask, volume::LabelOf(v.Get(i0 + d)))) occ += w;
  }
  return occ;
}

// How far a point inside bone lies below the surface along `dir` (unit,
// outward): marching out in half-voxel steps to the occupancy's 0.5 level,
// linearly interpolated; at most reach_m. Bounded: reach / (h/2) samples.
double DepthBelowSurface_m(const volume::Volume& v, const Vec3& p_W, const Vec3& dir, double reach_m) {
  const double step = 0.5 * v.voxel_size_m();
  double prev_o = BoneOccupancy(v, p_W);
  if (prev_o < 0.5) return 0.0;
  for (double d = step; d <= reach_m + 1e-12; d += step) {
    const double o = BoneOccupancy(v, p_W + dir * d);
    if (o < 0.5) return d - step + (prev_o - 0.5) / (prev_o - o) * step;
    prev_o = o;
  }
  return reach_m;
}

volume::Voxel VoxelAt(const volume::Volume& v, const Vec3& p_W) {
  const Eigen::Vector3i ijk = (v.ToVolume(p_W) / v.voxel_size_m()).array().floor().cast<int>();
  return v.Get(ijk);
}

// Depth of the point along a bore's axis from its entry.
double DepthAlong(const PlacedWire& b, const Pose& X_W_hand, const Vec3& p_W) {
  const Vec3 p_H = X_W_hand.Inverse().Apply(p_W);
  return (p_H - b.entry_H_m).dot(b.axis_H);
}

Vec3 BorePoint_W(const PlacedWire& b, const Pose& X_W_hand, double depth_m) {
  return X_W_hand.Apply(b.entry_H_m + b.axis_H * depth_m);
}

// The point whose voxel is "just ahead of the tip" at depth d: 0.1 h ahead,
// unless that voxel was bone at load and is no longer — on an oblique bore
// it may be one the swept capsule already removed, and taking it for air
// made the tip drop 1 % of the spring's compression in one tick; then
// 0.9 h ahead, where any voxel's centre is ahead of the tip (a centre is
// within √3/2 h of every point of its voxel), so this bore never removed it.
// A voxel that never was bone (a real gap) is what is ahead.
Vec3 AheadOfTip_W(const PlacedWire& b, const Pose& X_W_hand, const volume::Volume& v, const volume::Volume& pristine,
                  double d) {
  const double h = v.voxel_size_m();
  const Vec3 near_W = BorePoint_W(b, X_W_hand, d + 0.1 * h);
  const Eigen::Vector3i ijk = (v.ToVolume(near_W) / h).array().floor().cast<int>();
  const bool bone_now = volume::InMask(kBoneMask, volume::LabelOf(v.Get(ijk)));
  const bool bone_at_load = volume::InMask(kBoneMask, volume::LabelOf(pristine.Get(ijk)));
  if (bone_now || !bone_at_load) return near_W;
  return BorePoint_W(b, X_W_hand, d + 0.9 * h);
}

// A bore the tip is entering again (Free state): tip inside the bore's
// cylinder near or below its mouth and the wire roughly along it. -1: none.
int FindBoreAtTip(const SimModel& m, const SimState& s, const Frame& f) {
  const WireSpec* w = MountedWire(m, s);
  if (!w) return -1;
  for (int i = 0; i < kMaxPlacedWires; ++i) {
    const PlacedWire& b = s.wires[static_cast<size_t>(i)];
    if (!b.in_use || b.bore_depth_m < 0.5e-3) continue;
    const Vec3 tip_H = s.X_W_hand.Inverse().Apply(f.p_W_tool_tip);
    const double d = (tip_H - b.entry_H_m).dot(b.axis_H);
    const double radial = ((tip_H - b.entry_H_m) - b.axis_H * d).norm();
    const Vec3 a_H = s.X_W_hand.q.conjugate() * f.a_W_tool;
    if (d > -0.3e-3 && d < b.bore_depth_m && radial < 0.5 * w->diameter_m + 0.3e-3 && AngleBetween(a_H, b.axis_H) < 0.26)
      return i;
  }
  return -1;
}

// Entry actions of each transition (paper Fig. 3).
void OnTransition(const SimModel& m, SimState* s, const Frame& f, const physics::FsmEvent& ev, int reentry_bore,
                  const Vec3& normal_W, SimOutput* out) {
  const auto& fix = m.scenario.fixtures;
  const Pose X_H_W = s->X_W_hand.Inverse();
  PlacedWire* bore = s->drill.bore >= 0 ? &s->wires[static_cast<size_t>(s->drill.bore)] : nullptr;
  switch (ev.number) {
    case 1: {  // Free → Point locked: lock the tip where it touched
      int slot = reentry_bore >= 0 ? reentry_bore : FreeWireSlot(*s);
      if (slot < 0) slot = 0;  // table full: reuse the oldest record
      PlacedWire& b = s->wires[static_cast<size_t>(slot)];
      if (reentry_bore < 0) {
        b = {};
        b.in_use = true;
        b.catalogue_id = s->drill.wire_id;
        b.instance = s->next_instance++;
        b.entry_H_m = X_H_W.Apply(f.p_W_entry);
        b.axis_H = X_H_W.q * f.a_W_tool;
      } else {
        b.tip_depth_m = std::clamp(DepthAlong(b, s->X_W_hand, f.p_W_tool_tip), 0.0, b.bore_depth_m);
        b.catalogue_id = s->drill.wire_id;
      }
      s->drill.bore = slot;
      s->drill.normal_H = X_H_W.q * normal_W;
      s->drill.lock_H_m = b.entry_H_m + b.axis_H * b.tip_depth_m;
      s->drill.lock_offset_H_m = Vec3::Zero();
      if (reentry_bore < 0) {
        s->drill.tip_in_bone = false;  // the tip rests on the surface, not yet in bone
        s->drill.breakthrough = false;
        s->drill.exit_depth_m = 0.0;
        s->drill.far_cortex_overshoot_m = 0.0;
      }
      s->ramp.current = s->ramp.target = physics::PointLockedGains(fix, f.L);
      break;
    }
    case 2:  // Point locked → Axis locked: the axis is now the bore's
      // The hinge's rest axis leans toward the tip Point locked held, so
      // the hinge torque starts as the tip spring's torque
      // about C (Eq 2's Δ × F) instead of jumping to zero: with k_rot =
      // K_tip·L² (the ramp's start) and the lateral offset e of the tip,
      // K_R (A_cp × A_proxy) = L A_cp × K_tip e. The force row is already
      // continuous (same lateral gain, same offset).
      if (bore) {
        // Only the lateral offset leans the axis (the axial compression
        // has no lever about C).
        const Vec3 a_H = X_H_W.q * f.a_W;
        const Vec3 e_H = s->drill.lock_H_m - X_H_W.Apply(f.p_W_tip);
        const Vec3 lean_H = a_H * f.L + (e_H - e_H.dot(a_H) * a_H);
        const Vec3 hinge_H = f.L > 1e-6 ? Vec3(lean_H.normalized()) : bore->axis_H;
        s->drill.proxy_H.q = AlignZ(X_H_W.q * f.X_W_cp.q, hinge_H);
      }
      break;
    case 9:  // Fully locked → Axis locked
    case 3:  // Axis locked → Fully locked: the same rest axis, C's roll held
      if (bore) s->drill.proxy_H.q = AlignZ(X_H_W.q * f.X_W_cp.q, s->drill.proxy_H.q * Vec3::UnitZ());
      break;
    case 8:  // Shift wire → Fully locked: the sliding hinge's axis is the bore's
      if (bore) s->drill.proxy_H.q = AlignZ(X_H_W.q * f.X_W_cp.q, bore->axis_H);
      break;
    case 5:  // Shift wire → Free: the wire stays in the bone
      if (bore) {
        SimEvent e;
        e.kind = SimEventKind::kWireDiscarded;
        e.time_s = ev.time_s;
        e.depth_m = bore->tip_depth_m;
        Emit(out, e);
      }
      s->drill.wire_id = 0;
      s->drill.free_length_m = 0.0;
      s->drill.bore = -1;
      // The contact body was left where Free last saw it (before #1): put it
      // on the device, or its coupling would pull the hand back there.
      if (s->contact) s->contact->Reset(f.X_W_cp);
      s->contact_wires_stale = true;  // the wire left behind is a collider now
      break;
    case 6: {  // Free → Align wire: geodesic to the discarded wire's rear tip
      const PlacedWire& b = s->wires[static_cast<size_t>(s->align_wire)];
      const WireSpec* w = m.scenario.FindWire(b.catalogue_id);
      const double length = w ? w->length_m : 0.1;
      const Pose X_H_rear{b.entry_H_m + b.axis_H * (b.tip_depth_m - length), AlignZ(X_H_W.q * f.X_W_cp.q, b.axis_H)};
      const Pose X_H_target = physics::AlignTargetPose(X_H_rear, fix.align_axial_offset_m);
      s->align_path = physics::MakeAlignPath(X_H_W * f.X_W_cp, X_H_target);
      s->align_s = 0.0;
      // Eq 7 from Free's gains (Eq 1: none): the guide takes hold over the
      // ramp instead of clamping a moving hand in one tick.
      s->ramp.current = {};
      s->align_requested = false;
      break;
    }
    case 7: {  // Align wire → Shift wire: the chuck is on the wire again
      PlacedWire& b = s->wires[static_cast<size_t>(s->align_wire)];
      const WireSpec* w = m.scenario.FindWire(b.catalogue_id);
      s->drill.wire_id = b.catalogue_id;
      s->drill.free_length_m = (w ? w->length_m : 0.1) - fix.align_axial_offset_m;
      s->drill.bore = s->align_wire;
      s->align_wire = -1;
      s->contact_wires_stale = true;  // back in the chuck: no longer an obstacle
      SimEvent e;
      e.kind = SimEventKind::kWireRemounted;
      e.time_s = ev.time_s;
      e.depth_m = b.tip_depth_m;
      Emit(out, e);
      break;
    }
    case 10:  // Axis locked → Point locked: the shallow tip pivots again
      if (bore) {
        // The tip proxy starts where the tip spring renders the force the
        // hinge rendered last tick (Eq 3 solved for X_lock, with the gains
        // Point locked starts from: inside Eq 5's bound), instead of
        // picking up the axis misalignment in one tick. The hinge's torque
        // is let go: the shallow tip pivots (Eq 2 has no torque of its own).
        const Vec3 nominal_H = bore->entry_H_m + bore->axis_H * bore->tip_depth_m;
        const physics::FixtureGains g = physics::ClampToTipBound(s->ramp.current, fix, f.L);
        const Mat3 K = physics::WireFrameMatrix_W(g.k_lateral_Npm, g.k_axial_Npm, f.X_W_cp.q);
        const Mat3 B = physics::WireFrameMatrix_W(g.b_lateral_Nspm, g.b_axial_Nspm, f.X_W_cp.q);
        const Vec3 v_tip = f.V_W_cp.v_mps + f.V_W_cp.w_radps.cross(f.p_W_tip - f.X_W_cp.p_m);
        Vec3 offset_H = Vec3::Zero();
        if (g.k_lateral_Npm > 1.0 && g.k_axial_Npm > 1.0) {
          const Vec3 lock_W = f.p_W_tip + K.inverse() * (s->last_wrench.force_N + B * v_tip);
          offset_H = X_H_W.Apply(lock_W) - nominal_H;
        }
        // Never more than the tip's lateral play in a shallow bore.
        s->drill.lock_offset_H_m = offset_H.norm() > 5e-3 ? Vec3(offset_H * (5e-3 / offset_H.norm())) : offset_H;
        s->drill.lock_H_m = nominal_H + s->drill.lock_offset_H_m;
      }
      break;
    case 11:
    case 12:  // Point locked → Free: pulled out, or slipped (the bore stays)
      if (bore && bore->bore_depth_m < 0.1e-3) bore->in_use = false;  // a mere touch leaves no bore
      // The wire leaves with the chuck: an empty bore, no wire left in it
      // (Scene, align #6 and the volume export count catalogue_id > 0 as one).
      if (bore) bore->catalogue_id = 0;
      s->drill.bore = -1;
      if (s->contact) s->contact->Reset(f.X_W_cp);
      if (ev.number == 12) ++s->counters.slips;
      break;
    default:
      break;
  }
}

// Eq 12 drilling along the active bore (Point locked and Axis locked): the
// tip proxy advances at the feed rate into bone, follows the device through
// soft tissue and existing bores, and comes back with the device when pulled
// (with bone-meal friction while rotating in Axis locked). Erodes the newly
// swept cylinder. Returns the device-held tip depth.
double Drill(const SimModel& m, SimState* s, const Frame& f, const device::DeviceReading& r, volume::BrickIdSink& sink,
             SimOutput* out) {
  PlacedWire& b = s->wires[static_cast<size_t>(s->drill.bore)];
  const WireSpec* w = MountedWire(m, *s);
  const double radius = w ? 0.5 * w->diameter_m : 0.6e-3;
  const auto& dp = m.scenario.drilling;
  const double dt = m.dt_s;
  const double depth_dev = DepthAlong(b, s->X_W_hand, f.p_W_tip);
  const double d0 = b.tip_depth_m;
  const double k_axial = std::max(1.0, s->ramp.current.k_axial_Npm);
  // Eq 12's thrust is the force "directly received from the haptic device"
  // (paper section 2.5): the axial part of the wrench the device rendered
  // last tick, after every limit, times the thrust scale. Pushing harder
  // than the device can render does not drill faster than its peak allows.
  const Vec3 axis_W = s->X_W_hand.q * b.axis_H;
  const double thrust = std::max(0.0, -s->last_wrench.force_N.dot(axis_W)) * dp.thrust_scale;
  const bool rotating = r.drill_button && r.drill_rpm >= m.scenario.fsm.rotation_threshold_rpm;
  // The voxel just ahead of the tip decides what is cut and how fast. Its
  // own density, not a trilinear blend, which would mix in the eroded voxels
  // behind the tip and make every cortex feel softer than it is.
  const Vec3 ahead_W = AheadOfTip_W(b, s->X_W_hand, s->volume, m.pristine, d0);
  const volume::Voxel ahead_voxel = VoxelAt(s->volume, ahead_W);
  const Tissue ahead = volume::LabelOf(ahead_voxel);
  const double rho = volume::DensityOf_gcc(ahead_voxel);
  double d1 = d0;
  double feed = 0.0;
  if (depth_dev > d0) {
    if (d0 < b.bore_depth_m) {
      d1 = std::min(depth_dev, b.bore_depth_m);  // an existing bore: no cutting
    } else if (volume::InMask(kBoneMask, ahead) && rho >= dp.min_cut_density_gcc) {
      if (rotating) {
        feed = std::min(physics::FeedRate_mps(thrust, r.drill_rpm, rho), dp.max_feed_mps);
        d1 = std::min(d0 + feed * dt, depth_dev);
      }
    } else {
      // Soft tissue, air: nothing to cut. The tip moves with the device, but
      // no further than the next bone along the axis (at most 2 mm a tick).
      // Soft tissue resists like a viscous medium (c), so the tip follows
      // with a time constant c/k instead of jumping: a breakthrough drops
      // the force quickly but without a step.
      const double reach = std::min((depth_dev - d0) * std::min(1.0, k_axial * dt / dp.soft_tissue_damping_Nspm), 2e-3);
      const auto probe = s->volume.ProbeSegment(ahead_W, BorePoint_W(b, s->X_W_hand, d0 + reach), kBoneMask);
      if (probe.first_hit_fraction >= 0.0) {
        // The probe's first bone sample may lie inside the voxel it hit:
        // back off to the surface (the occupancy's 0.5 level along the
        // axis), or a hard push would skip up to a sample of bone uncut.
        const double hit = d0 + probe.first_hit_fraction * reach;
        const double back = DepthBelowSurface_m(s->volume, BorePoint_W(b, s->X_W_hand, hit), -axis_W,
                                                s->volume.voxel_size_m());
        d1 = std::max(d0, hit - back);
      } else {
        d1 = d0 + reach;
      }
    }
  } else if (depth_dev < d0) {
    if (s->fsm == DrillState::kPointLocked) {
      // A shallow tip comes back toward the surface, viscously as above.
      d1 = std::max(d0 + (depth_dev - d0) * std::min(1.0, k_axial * dt / dp.soft_tissue_damping_Nspm),
                    std::min(d0, 0.0));
    } else if (rotating) {
      // Bone meal: the proxy trails the device so the spring renders the friction.
      d1 = std::min(d0, depth_dev + dp.bone_meal_friction_N / k_axial);
    }
  }
  if (d1 > b.bore_depth_m && rotating) {
    // The swept cylinder of the wire; its rounded front ends at the tip
    // (the trocar point cuts no further than where it is).
    const double from = std::max(d0, b.bore_depth_m);
    const auto er = s->volume.ErodeCapsule(BorePoint_W(b, s->X_W_hand, from - radius),
                                           BorePoint_W(b, s->X_W_hand, d1 - radius), radius, kBoneMask, sink);
    s->counters.removed_bone_m3 += er.removed_m3;
    out->edits_overflowed = out->edits_overflowed || er.sink_overflowed;
  }
  b.bore_depth_m = std::max(b.bore_depth_m, d1);
  b.tip_depth_m = d1;
  s->counters.max_depth_m = std::max(s->counters.max_depth_m, d1);

  // Layers along the path: entering and leaving bone, far-cortex overshoot.
  const Vec3 tip_W = BorePoint_W(b, s->X_W_hand, d1);
  const Tissue at_tip = s->volume.LabelAt(AheadOfTip_W(b, s->X_W_hand, s->volume, m.pristine, d1));
  const bool in_bone = volume::InMask(kBoneMask, at_tip) || (d1 < b.bore_depth_m - 0.5e-3);
  if (in_bone != s->drill.tip_in_bone && d1 >= b.bore_depth_m - 1e-9) {
    SimEvent e;
    e.kind = in_bone ? SimEventKind::kBoneEntered : SimEventKind::kBoneExited;
    e.time_s = s->time_s;
    e.depth_m = d1;
    e.tissue = static_cast<uint16_t>(at_tip);
    Emit(out, e);
    if (!in_bone && d1 > 1e-3) {
      s->drill.exit_depth_m = d1;
      s->drill.breakthrough = true;
    }
    if (in_bone) s->drill.breakthrough = false;
    s->drill.tip_in_bone = in_bone;
  }
  if (s->drill.breakthrough)
    s->drill.far_cortex_overshoot_m = std::max(s->drill.far_cortex_overshoot_m, d1 - s->drill.exit_depth_m);
  const uint16_t risk = s->volume.CapsuleLabels(tip_W, tip_W, radius) & kRiskMask;
  if (risk & ~s->counters.risk_touched) {
    SimEvent e;
    e.kind = SimEventKind::kRiskTouched;
    e.time_s = s->time_s;
    e.depth_m = d1;
    e.tissue = risk;
    Emit(out, e);
    s->counters.risk_touched |= risk;
  }
  out->thrust_N = thrust;
  out->feed_mps = feed;
  out->tip_density_gcc = rho;
  out->tip_tissue = static_cast<uint8_t>(ahead);
  return depth_dev;
}

void HandleCommand(const SimModel& m, SimState* s, const SimCommand& c, SimOutput* out, bool* align_now) {
  out->command_accepted = false;
  switch (c.kind) {
    case SimCommand::Kind::kNone:
      return;
    case SimCommand::Kind::kSelectWire: {
      const WireSpec* w = m.scenario.FindWire(c.wire_id);
      if (!w) {
        out->command_reason = "no wire with this id in the catalogue";
      } else if (s->fsm != DrillState::kFree) {
        out->command_refusal = physics::FsmRefusal::kWrongState;
        out->command_reason = "a wire can be changed only in Free";
      } else {
        s->drill.wire_id = w->id;
        s->drill.free_length_m = MountedFreeLength(*w);
        ++s->counters.wires_used;
        out->command_accepted = true;
      }
      return;
    }
    case SimCommand::Kind::kAlignWire: {
      int found = -1;
      for (int i = 0; i < kMaxPlacedWires; ++i) {
        const PlacedWire& b = s->wires[static_cast<size_t>(i)];
        const bool discarded = b.in_use && i != s->drill.bore && b.catalogue_id > 0 && b.bore_depth_m > 0.0;
        if (discarded && (c.instance == 0 || b.instance == c.instance)) found = i;
      }
      const auto r = physics::FsmRequestAlign(s->fsm, found >= 0, s->time_s);
      out->command_refusal = r.refusal;
      if (!r.accepted()) {
        // Static texts (no formatting in the tick) that name every failed
        // condition: the state, the missing wire, or both.
        static constexpr const char* kWrongState[2][6] = {
            {"", "align wire needs Free and a discarded wire: the FSM is in Point locked and no discarded wire exists",
             "align wire needs Free and a discarded wire: the FSM is in Axis locked and no discarded wire exists",
             "align wire needs Free and a discarded wire: the FSM is in Fully locked and no discarded wire exists",
             "align wire needs Free and a discarded wire: the FSM is in Shift wire and no discarded wire exists",
             "align wire needs Free and a discarded wire: the FSM is in Align wire and no discarded wire exists"},
            {"", "align wire needs Free: the FSM is in Point locked", "align wire needs Free: the FSM is in Axis locked",
             "align wire needs Free: the FSM is in Fully locked", "align wire needs Free: the FSM is in Shift wire",
             "align wire needs Free: the FSM is in Align wire"}};
        if (r.refusal == physics::FsmRefusal::kNoDiscardedWire) {
          out->command_reason = c.instance == 0 ? "align wire needs a discarded wire: none is left in the bone"
                                                : "align wire needs a discarded wire: no discarded wire has this instance";
        } else {
          out->command_reason = kWrongState[found >= 0 ? 1 : 0][static_cast<int>(s->fsm)];
        }
        return;
      }
      if (s->drill.wire_id != 0) {
        // The chuck must be empty to take the discarded wire back.
        s->drill.wire_id = 0;
        s->drill.free_length_m = 0.0;
      }
      s->align_wire = found;
      *align_now = true;
      out->command_accepted = true;
      return;
    }
  }
}

}  // namespace

void SimStep(const SimModel& m, const SimInput& in, SimState* s, SimOutput* out) noexcept {
  out->event_count = 0;
  out->edited_brick_count = 0;
  out->edits_overflowed = false;
  out->command_accepted = false;
  out->command_deferred = false;
  out->command_refusal = physics::FsmRefusal::kNone;
  out->command_reason = "";
  out->thrust_N = out->feed_mps = out->tip_density_gcc = 0.0;
  out->tip_tissue = 0;
  const double dt = m.dt_s;
  s->time_s = in.now_s;
  ++s->counters.ticks;

  if (in.X_W_hand && AllFinite(*in.X_W_hand)) {
    s->X_W_hand = {in.X_W_hand->p_m, in.X_W_hand->q.normalized()};
    s->volume.set_X_WV(s->X_W_hand * m.X_HV);
    for (int i = 0; s->contact && i < s->contact->mesh_count(); ++i) s->contact->SetMeshPose(i, s->volume.X_WV());
  }

  // Safety first: untrusted device data render nothing and freeze the physics.
  const device::WatchdogVerdict verdict = s->watchdog.Check(in.reading, in.now_s);
  out->fault = verdict.fault;
  if (verdict.fault_started) {
    ++s->counters.device_faults;
    SimEvent e;
    e.kind = SimEventKind::kDeviceFault;
    e.time_s = in.now_s;
    e.fault = verdict.fault;
    Emit(out, e);
  }
  // A device qualifying for the first time did not recover from anything.
  if (verdict.recovered && !verdict.first_trust) {
    SimEvent e;
    e.kind = SimEventKind::kDeviceRecovered;
    e.time_s = in.now_s;
    Emit(out, e);
  }
  if (verdict.fault != device::DeviceFault::kNone) {
    out->command_deferred = in.command.kind != SimCommand::Kind::kNone;
    s->recovery.Hold();
    out->wrench = {};
    s->last_wrench = {};
    s->last_proxy_valid = false;
    // Nothing rendered: the actuators cool.
    s->thermal = device::ThermalStep(m.scenario.fixtures.device, s->thermal, 0.0, m.dt_s);
    out->continuous_load = device::ThermalLoad(m.scenario.fixtures.device, s->thermal);
    out->force_limit_N = device::ThermalAllowedForce_N(m.scenario.fixtures.device, s->thermal);
    return;
  }

  Frame f;
  f.X_W_cp = {in.reading.X_W_cp.p_m, in.reading.X_W_cp.q.normalized()};
  f.V_W_cp = in.reading.V_W_cp;
  f.L = s->drill.wire_id > 0 ? s->drill.free_length_m : 0.0;
  f.a_W = f.X_W_cp.q * Vec3::UnitZ();
  f.p_W_tip = f.X_W_cp.p_m + f.a_W * f.L;
  f.p_W_tool_tip = f.p_W_entry = f.p_W_tip;
  f.a_W_tool = f.a_W;

  bool align_now = false;
  HandleCommand(m, s, in.command, out, &align_now);
  f.L = s->drill.wire_id > 0 ? s->drill.free_length_m : 0.0;
  f.p_W_tip = f.X_W_cp.p_m + f.a_W * f.L;

  std::array<int32_t, kMaxEditedBricksPerTick> edit_storage;
  volume::BrickIdSink sink(edit_storage);
  const WireSpec* wire = MountedWire(m, *s);
  const auto& fix = m.scenario.fixtures;

  physics::FsmConditions c;
  c.drill_button_pressed = in.reading.drill_button;
  c.spindle_speed_rpm = in.reading.drill_rpm;
  c.lever_pressed = in.reading.lever_pressed;
  c.cutting_tip_length_m = wire ? wire->cutting_tip_m : 2e-3;
  c.align_requested = false;  // #6 arrives as a command (FsmRequestAlign)
  int reentry_bore = -1;
  Vec3 normal_W = -f.a_W;
  Wrench contact_wrench;
  out->contact = false;
  out->X_W_driller = f.X_W_cp;

  PlacedWire* bore = s->drill.bore >= 0 ? &s->wires[static_cast<size_t>(s->drill.bore)] : nullptr;
  switch (s->fsm) {
    case DrillState::kFree: {
      // The Bullet tool must match the mounted wire; rebuilding it allocates,
      // so a changed wire is flagged for RefreshContactTool (non-RT) and the
      // contact waits for it (Eq 1: nothing is rendered meanwhile).
      const double tool_L = s->drill.wire_id > 0 ? s->drill.free_length_m : 0.0;
      s->contact_tool_stale = std::abs(tool_L - s->contact_wire_length_m) > 1e-6 ||
                              (s->drill.wire_id > 0 && s->drill.wire_id != s->contact_wire_id) ||
                              s->contact_wires_stale;
      if (s->contact && !s->contact_tool_stale) {
        const auto co = s->contact->Step(f.X_W_cp, f.V_W_cp, dt);
        contact_wrench = co.coupling_wrench;
        out->contact = co.in_contact;
        out->X_W_driller = co.X_W_body;
      }
      // The coupled tool: where the contact holds the body (the device's
      // pose while nothing touches).
      f.a_W_tool = out->X_W_driller.q * Vec3::UnitZ();
      f.p_W_tool_tip = out->X_W_driller.p_m + f.a_W_tool * f.L;
      f.p_W_entry = f.p_W_tool_tip;
      if (wire) {
        reentry_bore = FindBoreAtTip(m, *s, f);
        // The trocar point itself meets bone (not a wire-radius sphere,
        // which touched 0.5 mm above the surface and put #2 1.5 mm deep).
        const bool in_bone = BoneOccupancy(s->volume, f.p_W_tool_tip) >= 0.5;
        if (reentry_bore >= 0 || in_bone) {
          normal_W = reentry_bore >= 0 ? Vec3(-(s->X_W_hand.q * s->wires[static_cast<size_t>(reentry_bore)].axis_H))
                                       : SurfaceNormal_W(s->volume, f.p_W_tool_tip, -f.a_W_tool);
          out->incidence_rad = AngleBetween(f.a_W_tool, -normal_W);
          // The sharp tip holds only under the incidence limit; steeper, it
          // skids over the surface (paper section 2.2) and nothing locks.
          // A small margin below the slip angle: a wire that just slipped
          // (#12) does not lock again at the same angle.
          c.tip_touches_bone = out->incidence_rad <= m.scenario.fsm.max_incidence_angle_rad - kRelockMargin_rad;
          if (reentry_bore < 0) {
            // Where the tip is inside bone, the surface is at most a short
            // way back along the normal (a bounded probe): that is the entry,
            // and while the tip skids it is the tip's proxy.
            const double depth = DepthBelowSurface_m(s->volume, f.p_W_tool_tip, normal_W, 2e-3);
            f.p_W_entry = f.p_W_tool_tip + normal_W * depth;
            if (!c.tip_touches_bone) {
              // Skidding: the surface pushes the tip out along its normal
              // (frictionless), with Eq 5's tip stiffness and damping, so
              // the tip rides on the bone instead of sinking into it.
              const physics::FixtureGains g = physics::PointLockedGains(fix, f.L);
              const Vec3 lever = f.p_W_tip - f.X_W_cp.p_m;
              const Vec3 v_tip = f.V_W_cp.v_mps + f.V_W_cp.w_radps.cross(lever);
              const double push = g.k_lateral_Npm * depth - g.b_lateral_Nspm * std::min(0.0, v_tip.dot(normal_W));
              const Vec3 F = normal_W * std::max(0.0, push);
              contact_wrench.force_N += F;
              contact_wrench.torque_Nm += lever.cross(F);
              out->contact = true;
            }
          }
        }
      }
      break;
    }
    case DrillState::kPointLocked: {
      // The shallow bore turns with the wire about the tip.
      bore->axis_H = s->X_W_hand.q.conjugate() * f.a_W;
      const double depth_dev = Drill(m, s, f, in.reading, sink, out);
      s->drill.lock_offset_H_m *= m.ramp_alpha;  // #10's offset glides out (Eq 7's α)
      s->drill.lock_H_m = bore->entry_H_m + bore->axis_H * bore->tip_depth_m + s->drill.lock_offset_H_m;
      c.wire_tip_depth_m = bore->tip_depth_m;
      c.device_tip_depth_m = depth_dev;
      out->incidence_rad = AngleBetween(f.a_W, -(s->X_W_hand.q * s->drill.normal_H));
      c.incidence_angle_rad = out->incidence_rad;
      break;
    }
    case DrillState::kAxisLocked: {
      const double depth_dev = Drill(m, s, f, in.reading, sink, out);
      c.wire_tip_depth_m = bore->tip_depth_m;
      c.device_tip_depth_m = depth_dev;
      break;
    }
    case DrillState::kFullyLocked:
      c.wire_tip_depth_m = bore ? bore->tip_depth_m : 0.0;
      c.device_tip_depth_m = c.wire_tip_depth_m;
      break;
    case DrillState::kShiftWire: {
      // The chuck slides along the wire fixed in the bone (Eq 10).
      const Vec3 tip_W = BorePoint_W(*bore, s->X_W_hand, bore->tip_depth_m);
      const Vec3 axis_W = s->X_W_hand.q * bore->axis_H;
      const double L = (tip_W - f.X_W_cp.p_m).dot(axis_W);
      const double L_min = bore->tip_depth_m + 5e-3;  // the chuck stops short of the skin
      s->drill.free_length_m = std::max(L, L_min);
      c.wire_length_exceeded = wire && L > wire->length_m;
      c.wire_tip_depth_m = bore->tip_depth_m;
      c.device_tip_depth_m = bore->tip_depth_m;
      break;
    }
    case DrillState::kAlignWire: {
      // The guide leads only as firmly as it holds: its speed grows with the
      // Eq 7 ramp from Free's zero gains (#6), so the hand is not left behind.
      const double held = std::clamp(s->ramp.current.k_lateral_Npm / fix.k_trans_max_Npm, 0.0, 1.0);
      const auto st = physics::AlignPathStep(s->align_path, s->align_s, held * fix.align_speed_mps,
                                             held * fix.align_angular_speed_radps, dt);
      s->align_s = st.s;
      const Pose X_W_rp = s->X_W_hand * st.X_W_rp;
      c.align_target_reached =
          st.reached && physics::PoseWithin(X_W_rp, f.X_W_cp, fix.align_position_tolerance_m, fix.align_angle_tolerance_rad);
      break;
    }
  }

  // At most one transition per tick: the GUI's #6, else the guards.
  std::optional<physics::FsmEvent> ev;
  if (align_now) {
    ev = physics::FsmRequestAlign(s->fsm, true, s->time_s).event;
  } else {
    ev = physics::FsmStep(m.scenario.fsm, s->fsm, c, s->time_s);
  }
  if (ev) {
    // The event reports the tip where it was when the transition fired
    // (before #5 detaches the wire).
    const double depth_at_event = bore ? bore->tip_depth_m : 0.0;
    OnTransition(m, s, f, *ev, reentry_bore, normal_W, out);
    s->fsm = ev->to;
    ++s->counters.transitions;
    ++s->counters.transition_count[ev->number];
    SimEvent e;
    e.kind = SimEventKind::kTransition;
    e.fsm = *ev;
    e.time_s = ev->time_s;
    e.depth_m = depth_at_event;
    Emit(out, e);
    // The wire may have changed (#5, #7): recompute what depends on it.
    f.L = s->drill.wire_id > 0 ? s->drill.free_length_m : 0.0;
    f.p_W_tip = f.X_W_cp.p_m + f.a_W * f.L;
    wire = MountedWire(m, *s);
    bore = s->drill.bore >= 0 ? &s->wires[static_cast<size_t>(s->drill.bore)] : nullptr;
  }

  // Eqs 7–8: the gains glide toward the active state's.
  if (s->fsm == DrillState::kPointLocked) {
    s->ramp.target = physics::PointLockedGains(fix, f.L);
    // Eq 5 holds in every tick: after #10 the ramp would start from the
    // locked gains, K_lat·L² = 9.8–28.8 N·m/rad about the control point
    // against K_R^max = 7.2. The ramp starts (and stays) inside the bound.
    s->ramp.current = physics::ClampToTipBound(s->ramp.current, fix, f.L);
  } else if (s->fsm != DrillState::kFree) {
    s->ramp.target = physics::LockedGains(fix);
  }
  if (s->fsm != DrillState::kFree) s->ramp = physics::StepGainRamp(s->ramp, m.ramp_alpha);

  // The active fixture's proxy and wrench.
  physics::FixtureInput fi;
  fi.gains = s->ramp.current;
  fi.X_W_cp = f.X_W_cp;
  fi.V_W_cp = f.V_W_cp;
  fi.p_CT_C_m = Vec3(0, 0, f.L);
  Wrench raw;
  // The proxy the fixture pulls C toward, and whether its motion since the
  // last tick is the fixture's own (credited by the passivity observer).
  Pose proxy_W = f.X_W_cp;
  bool has_proxy = true;
  bool proxy_turns = true;  // Point locked's proxy is a point: no angular port
  switch (s->fsm) {
    case DrillState::kFree:
      raw = contact_wrench;  // Eq 1 in free space, the coupling on contact
      has_proxy = false;     // the contact world, body and all, is observed
      break;
    case DrillState::kPointLocked:
      // The bore's point is the credited proxy; #10's gliding offset is not.
      proxy_W = {s->X_W_hand.Apply(s->drill.lock_H_m - s->drill.lock_offset_H_m), f.X_W_cp.q};
      proxy_turns = false;
      fi.X_W_proxy = {s->X_W_hand.Apply(s->drill.lock_H_m), f.X_W_cp.q};
      raw = physics::FixtureWrench(s->fsm, fi);
      break;
    case DrillState::kAxisLocked:
    case DrillState::kFullyLocked: {
      const Vec3 tip_W = BorePoint_W(*bore, s->X_W_hand, bore->tip_depth_m);
      const Vec3 axis_W = s->X_W_hand.q * bore->axis_H;
      fi.X_W_proxy = {tip_W - axis_W * f.L, (s->X_W_hand.q * s->drill.proxy_H.q).normalized()};
      proxy_W = fi.X_W_proxy;
      raw = physics::FixtureWrench(s->fsm, fi);
      // The force row's wire frame is the bore's: the hinge's rest axis
      // (#2) may lean by the tip's lateral play, and with lateral and axial
      // gains unequal a leaning frame would mix thrust into the side force.
      physics::FixtureInput along_bore = fi;
      along_bore.X_W_proxy.q = AlignZ(fi.X_W_proxy.q, axis_W);
      raw.force_N = physics::FixtureWrench(s->fsm, along_bore).force_N;
      break;
    }
    case DrillState::kShiftWire: {
      const Vec3 tip_W = BorePoint_W(*bore, s->X_W_hand, bore->tip_depth_m);
      const Vec3 axis_W = s->X_W_hand.q * bore->axis_H;
      fi.X_W_proxy = {tip_W, AlignZ(f.X_W_cp.q, axis_W)};
      proxy_W = fi.X_W_proxy;
      raw = physics::FixtureWrench(s->fsm, fi);
      // End stop: the chuck cannot slide onto the skin.
      const double L = (tip_W - f.X_W_cp.p_m).dot(axis_W);
      const double L_min = bore->tip_depth_m + 5e-3;
      if (L < L_min) raw.force_N -= axis_W * fi.gains.k_axial_Npm * (L_min - L);
      break;
    }
    case DrillState::kAlignWire:
      fi.X_W_proxy = s->X_W_hand * physics::AlignPathPose(s->align_path, s->align_s);
      proxy_W = fi.X_W_proxy;
      raw = physics::FixtureWrench(s->fsm, fi);
      break;
  }
  if (!AllFinite(raw)) raw = {};

  // No bumpless offset: a transition changes the fixture, and the proxies
  // are initialised so that the wrench carries on (#2, #10 above; the Eq 7
  // ramp starts inside Eq 5's bound, and from zero into Align wire); into
  // Free (#5, #11, #12) the lock releases at once, the cue a slip exists to
  // give.
  //
  // Time-domain passivity: observe the interval the last wrench was held
  // over, then let the controller damp the new one if the simulation would
  // hand the user more energy than it took.
  Twist V_proxy;
  if (has_proxy && s->last_proxy_valid && !ev) {
    V_proxy = physics::ProxyTwist(s->last_proxy_W, proxy_W, dt);
    if (!proxy_turns) V_proxy.w_radps.setZero();
  }
  s->passivity = physics::ObservePassivity(s->passivity, s->last_wrench, f.V_W_cp, V_proxy, dt);
  const auto pc = physics::ControlPassivity(fix.passivity, s->passivity, raw, f.V_W_cp, V_proxy, dt);
  s->passivity = pc.state;
  s->last_proxy_W = proxy_W;
  s->last_proxy_valid = has_proxy;
  out->passivity_energy_J = s->passivity.energy_J;
  out->passivity_dissipated_J = s->passivity.dissipated_J;
  out->passivity_active_ticks = s->passivity.active_ticks;
  out->passivity_damping_Nspm = s->passivity.last_alpha_Nspm;
  const Wrench& blended = pc.wrench;

  // The device's peak, lowered smoothly by the continuous-force supervision.
  physics::DeviceLimits limits = fix.device;
  limits.peak_force_N = device::ThermalAllowedForce_N(fix.device, s->thermal);
  Wrench w = physics::SaturateFor(s->fsm, blended, limits);
  w = s->recovery.Gate(verdict, w, dt);
  s->thermal = device::ThermalStep(fix.device, s->thermal, w.force_N.norm(), dt);
  out->continuous_load = device::ThermalLoad(fix.device, s->thermal);
  out->force_limit_N = limits.peak_force_N;
  if (limits.peak_force_N < fix.device.peak_force_N - 1e-9) s->counters.derated_s += dt;
  const double step = (w.force_N - s->last_wrench.force_N).norm();
  if (s->counters.ticks > 1) s->counters.max_force_step_N = std::max(s->counters.max_force_step_N, step);
  s->last_wrench = w;
  s->counters.peak_force_N = std::max(s->counters.peak_force_N, w.force_N.norm());
  s->counters.peak_torque_Nm = std::max(s->counters.peak_torque_Nm, w.torque_Nm.norm());
  out->wrench = w;

  // Edited bricks for the network.
  const auto ids = sink.ids();
  out->edited_brick_count = static_cast<int>(ids.size());
  std::copy(ids.begin(), ids.end(), out->edited_bricks.begin());
  out->edits_overflowed = out->edits_overflowed || sink.overflowed();

  out->X_W_cp = f.X_W_cp;
  out->V_W_cp = f.V_W_cp;
  out->p_W_tip_m = bore ? BorePoint_W(*bore, s->X_W_hand, bore->tip_depth_m) : f.p_W_tip;
  out->wire_axis_W = bore && s->fsm != DrillState::kPointLocked ? Vec3(s->X_W_hand.q * bore->axis_H) : f.a_W;
  out->depth_m = bore ? bore->tip_depth_m : 0.0;
}

}  // namespace kwsim::sim
