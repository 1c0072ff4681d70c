#include "server/sim/scenario.h"

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

#include "common/config/json_reader.h"
#include "common/mesh/mesh_spec.h"

namespace kwsim::sim {
namespace {

using config::JsonReader;
constexpr double kMm = 1e-3;
constexpr double kDeg = M_PI / 180.0;

Quat FromRpyDeg(const Vec3& rpy_deg) {
  const Vec3 r = rpy_deg * kDeg;
  return (Eigen::AngleAxisd(r.z(), Vec3::UnitZ()) * Eigen::AngleAxisd(r.y(), Vec3::UnitY()) *
          Eigen::AngleAxisd(r.x(), Vec3::UnitX()))
      .normalized();
}

// A rotation whose +z is `z` (the remaining roll chosen by the shortest arc from +z).
Quat WithZAxis(const Vec3& z) { return Quat::FromTwoVectors(Vec3::UnitZ(), z.normalized()).normalized(); }

Pose ReadPose(const JsonReader& r) {
  r.RejectUnknown({"position_mm", "rpy_deg"});
  Pose X;
  X.p_m = r.Required("position_mm").Vector3(-2000, 2000, kMm);
  if (auto rpy = r.Optional("rpy_deg")) X.q = FromRpyDeg(rpy->Vector3(-360, 360));
  return X;
}

void ReadVolume(const JsonReader& r, Scenario* s) {
  r.RejectUnknown({"phantom", "file"});
  if (auto f = r.Optional("file")) {
    s->volume_file = f->String();
    if (s->volume_file.empty()) f->Fail("must name a volume file");
    // Relative paths are relative to the scenario file.
    std::filesystem::path p(s->volume_file);
    if (p.is_relative() && s->source.find('<') == std::string::npos)
      s->volume_file = (std::filesystem::path(s->source).parent_path() / p).string();
  }
  if (auto ph = r.Optional("phantom")) {
    ph->RejectUnknown({"voxel_size_mm", "region_bone", "region_margin_mm", "soft_tissue", "tendons", "nerves", "vessels",
                       "cortical_density_gcc", "cancellous_density_gcc", "soft_tissue_density_gcc"});
    auto& p = s->phantom;
    p.voxel_size_m = ph->NumberOr("voxel_size_mm", p.voxel_size_m / kMm, 0.05, 5.0) * kMm;
    if (auto rb = ph->Optional("region_bone")) {
      const std::string bone = rb->String();
      try {
        const double margin = ph->NumberOr("region_margin_mm", 3.0, 0.0, 50.0) * kMm;
        p.region_H = volume::BoneBox_H(volume::FindBone(bone), margin);
      } catch (const std::invalid_argument& e) {
        rb->Fail(e.what());
      }
    }
    p.soft_tissue = ph->BoolOr("soft_tissue", p.soft_tissue);
    p.tendons = ph->BoolOr("tendons", p.tendons);
    p.nerves = ph->BoolOr("nerves", p.nerves);
    p.vessels = ph->BoolOr("vessels", p.vessels);
    p.cortical_density_gcc = ph->NumberOr("cortical_density_gcc", p.cortical_density_gcc, 0.3, 4.0);
    p.cancellous_density_gcc = ph->NumberOr("cancellous_density_gcc", p.cancellous_density_gcc, 0.05, 2.0);
    p.soft_tissue_density_gcc = ph->NumberOr("soft_tissue_density_gcc", p.soft_tissue_density_gcc, 0.5, 1.5);
  }
}

// ---- CT (issue 13 item 1) ----
Vec3 ReadBoxCorner(const JsonReader& r, const char* key) { return r.Required(key).Vector3(-1e5, 1e5); }

void ReadCt(const JsonReader& r, Scenario* s) {
  r.RejectUnknown({"file", "format", "calibration", "labels", "crop_mm", "crop_index", "voxel_size_mm", "bones",
                   "series_uid", "rescale_intercept", "rescale_slope"});
  const JsonReader file = r.Required("file");
  s->ct_file = file.String();
  if (s->ct_file.empty()) file.Fail("must name a CT file or DICOM directory");
  auto relative = [&](const std::string& p) {
    const std::filesystem::path fp(p);
    if (fp.is_relative() && s->source.find('<') == std::string::npos)
      return (std::filesystem::path(s->source).parent_path() / fp).string();
    return p;
  };
  s->ct_file = relative(s->ct_file);
  auto& o = s->ct_options;
  if (auto f = r.Optional("format")) {
    s->ct_format = f->String();
    if (s->ct_format != "mha" && s->ct_format != "nrrd" && s->ct_format != "nifti" && s->ct_format != "dicom")
      f->Fail("unknown format (expected mha, nrrd, nifti or dicom)");
  }
  if (auto u = r.Optional("series_uid")) o.dicom_series_uid = u->String();
  o.hu.rescale_slope = r.NumberOr("rescale_slope", 1.0, -1e6, 1e6);
  if (o.hu.rescale_slope == 0.0) r.Required("rescale_slope").Fail("must not be 0");
  o.hu.rescale_intercept = r.NumberOr("rescale_intercept", 0.0, -1e6, 1e6);
  if (auto c = r.Optional("calibration")) {
    if (c->value().is_string()) {
      const std::string k = c->String();
      if (k == "drr") o.calibration.kind = volume::DensityCalibration::Kind::kDrrPiecewise;
      else if (k == "linear") o.calibration.kind = volume::DensityCalibration::Kind::kLinear;
      else c->Fail("unknown calibration (expected \"drr\", \"linear\" or {\"table\": [[HU, g/cc], ...]})");
    } else {
      c->RejectUnknown({"table"});
      const JsonReader t = c->Required("table");
      o.calibration.kind = volume::DensityCalibration::Kind::kTable;
      for (size_t i = 0; i < t.ArraySize(); ++i) {
        const JsonReader p = t.At(i);
        if (p.ArraySize() != 2) p.Fail("needs [HU, density_gcc]");
        const double hu = p.At(0).Number(-1e5, 1e5), rho = p.At(1).Number(0, 4.095);
        if (!o.calibration.table.empty() && !(hu > o.calibration.table.back().first)) p.At(0).Fail("HU must increase");
        o.calibration.table.emplace_back(hu, rho);
      }
      if (o.calibration.table.size() < 2) t.Fail("needs at least 2 points");
    }
  }
  if (auto l = r.Optional("labels")) {
    l->RejectUnknown({"file", "tissues"});
    o.labels.file = relative(l->Required("file").String());
    const JsonReader t = l->Required("tissues");
    t.RequireObject();
    for (const auto& [key, val] : t.value().items()) {
      const JsonReader v = t.Required(key.c_str());
      int label = 0;
      try {
        size_t used = 0;
        label = std::stoi(key, &used);
        if (used != key.size()) throw std::invalid_argument(key);
      } catch (const std::exception&) {
        v.Fail("the key must be an integer label value");
      }
      const std::string name = v.String();
      bool found = false;
      for (int k = 0; k < volume::kTissueCount; ++k)
        if (name == volume::TissueName(static_cast<volume::Tissue>(k))) {
          o.labels.tissue_of[label] = static_cast<volume::Tissue>(k);
          found = true;
        }
      if (!found) v.Fail("unknown tissue (air, soft_tissue, cancellous, cortical, tendon, nerve, vessel, metal)");
    }
  }
  if (auto c = r.Optional("crop_mm")) {
    c->RejectUnknown({"min", "max"});
    o.crop.kind = volume::CropBox::Kind::kWorld;
    o.crop.min_mm = ReadBoxCorner(*c, "min");
    o.crop.max_mm = ReadBoxCorner(*c, "max");
    if (!(o.crop.min_mm.array() < o.crop.max_mm.array()).all()) c->Fail("min must be below max on every axis");
  }
  if (auto c = r.Optional("crop_index")) {
    if (r.Optional("crop_mm")) c->Fail("give crop_mm or crop_index, not both");
    c->RejectUnknown({"lo", "hi"});
    o.crop.kind = volume::CropBox::Kind::kIndex;
    o.crop.lo = c->Required("lo").Vector3(0, 16384).cast<int>();
    o.crop.hi = c->Required("hi").Vector3(1, 16384).cast<int>();
  }
  if (auto v = r.Optional("voxel_size_mm")) o.voxel_size_m = v->Number(0.05, 5.0) * kMm;
  const JsonReader bones = r.Required("bones");
  if (bones.ArraySize() == 0) bones.Fail("must name at least one bone (the plan's)");
  for (size_t i = 0; i < bones.ArraySize(); ++i) {
    const JsonReader b = bones.At(i);
    b.RejectUnknown({"name", "label", "region_mm"});
    volume::BoneSpec spec;
    spec.name = b.Required("name").String();
    if (spec.name.empty()) b.Required("name").Fail("must not be empty");
    for (const auto& other : o.bones)
      if (other.name == spec.name) b.Required("name").Fail("duplicate bone name");
    if (auto l = b.Optional("label")) {
      if (o.labels.file.empty()) l->Fail("a label value needs /ct/labels");
      spec.label_value = l->Integer(-32768, 65535);
    }
    if (auto g = b.Optional("region_mm")) {
      if (spec.label_value) g->Fail("give label or region_mm, not both");
      g->RejectUnknown({"min", "max"});
      const Vec3 lo = ReadBoxCorner(*g, "min"), hi = ReadBoxCorner(*g, "max");
      if (!(lo.array() < hi.array()).all()) g->Fail("min must be below max on every axis");
      spec.region_mm = Eigen::AlignedBox3d(lo, hi);
    }
    if (!spec.label_value && !spec.region_mm) b.Fail("needs label (a value of /ct/labels) or region_mm");
    o.bones.push_back(spec);
  }
}

void ReadPlan(const JsonReader& r, Scenario* s) {
  r.RejectUnknown({"bone", "from_base_mm", "side", "entry_mm", "direction", "length_mm", "max_angle_error_deg"});
  auto& plan = s->plan;
  plan.bone = r.Required("bone").String();
  if (!s->ct_file.empty()) {
    // A CT's bones are known by name only until it is loaded: the entry and
    // direction are given in its frame.
    bool known = false;
    std::string names;
    for (const auto& b : s->ct_options.bones) {
      known = known || b.name == plan.bone;
      names += (names.empty() ? "" : ", ") + b.name;
    }
    if (!known) r.Required("bone").Fail("not a bone of /ct/bones (" + names + ")");
    if (!r.Optional("entry_mm")) r.Fail("a CT plan needs entry_mm (the CT's frame, LPS mm)", false);
    if (!r.Optional("direction")) r.Fail("a CT plan needs direction", false);
    plan.entry_H_m = r.Required("entry_mm").Vector3(-1e5, 1e5, kMm);
    plan.direction_H = r.Required("direction").Direction();
    plan.length_m = r.NumberOr("length_mm", 10.0, 0.5, 200.0) * kMm;
    plan.max_angle_error_rad = r.NumberOr("max_angle_error_deg", 10.0, 0.1, 90.0) * kDeg;
    return;
  }
  const volume::BoneSegment* bone = nullptr;
  try {
    bone = &volume::FindBone(plan.bone);
  } catch (const std::invalid_argument& e) {
    r.Required("bone").Fail(e.what());
  }
  Vec3 side = Vec3::UnitZ();
  if (auto sd = r.Optional("side")) side = sd->Direction();
  if (auto e = r.Optional("entry_mm")) {
    plan.entry_H_m = e->Vector3(-1000, 1000, kMm);
  } else {
    const auto fb = r.Required("from_base_mm");
    const double from_base_m = fb.Number(0, 1000) * kMm;
    if (from_base_m > bone->length_m()) fb.Fail("beyond the bone's length of " + std::to_string(bone->length_m() / kMm) + " mm");
    try {
      plan.entry_H_m = volume::BoneSurfacePoint_H(*bone, from_base_m, side);
    } catch (const std::invalid_argument& ex) {
      r.Required("side").Fail(ex.what());
    }
  }
  // Default direction: straight into the bone along the surface normal, i.e.
  // −side made perpendicular to the bone's axis (as BoneSurfacePoint_H does).
  Vec3 into = -(side - bone->axis() * side.dot(bone->axis()));
  if (into.norm() < 1e-9) into = -side;
  plan.direction_H = r.Optional("direction") ? r.Required("direction").Direction() : Vec3(into.normalized());
  plan.length_m = r.NumberOr("length_mm", 10.0, 0.5, 200.0) * kMm;
  plan.max_angle_error_rad = r.NumberOr("max_angle_error_deg", 10.0, 0.1, 90.0) * kDeg;
}

void ReadWires(const JsonReader& r, Scenario* s) {
  const size_t n = r.ArraySize();
  if (n == 0) r.Fail("must list at least one wire");
  s->wires.clear();
  for (size_t i = 0; i < n; ++i) {
    const JsonReader w = r.At(i);
    w.RejectUnknown({"id", "diameter_mm", "length_mm", "cutting_tip_mm"});
    WireSpec spec;
    spec.id = w.Required("id").Integer(1, 64);
    spec.diameter_m = w.Required("diameter_mm").Number(0.5, 3.0) * kMm;
    spec.length_m = w.Required("length_mm").Number(20, 300) * kMm;
    spec.cutting_tip_m = w.NumberOr("cutting_tip_mm", 2.0, 0.3, 10.0) * kMm;
    for (const auto& other : s->wires)
      if (other.id == spec.id) w.Required("id").Fail("duplicate wire id");
    s->wires.push_back(spec);
  }
}

// Device profiles (DESIGN section 6): the limits the server keeps. Explicit
// fields in the scenario override the profile's; "generic" has none and
// needs them all.
void ApplyDeviceProfile(const JsonReader& profile, const JsonReader& device, Scenario* s) {
  auto& d = s->device;
  const std::string name = profile.String();
  if (name == "virtuose-6d-desktop") {
    // Paper section 4: 3 N continuous, 10 N peak.
    d.name = "Haption Virtuose 6D Desktop";
    d.max_force_peak_N = 10.0;
    d.max_force_continuous_N = 3.0;
    d.max_torque_peak_Nm = 0.5;
  } else if (name == "virtuose-6d") {
    // Paper section 4: the stronger device, 9.5 N continuous, 35 N peak.
    // ASSUMPTION (no data sheet here): 3 N·m peak torque.
    d.name = "Haption Virtuose 6D";
    d.max_force_peak_N = 35.0;
    d.max_force_continuous_N = 9.5;
    d.max_torque_peak_Nm = 3.0;
  } else if (name == "generic") {
    d.name = "generic";
    for (const char* k : {"peak_force_N", "continuous_force_N", "peak_torque_Nm"})
      if (!device.Optional(k)) device.Fail(std::string("profile 'generic' needs explicit limits: ") + k + " is missing", false);
  } else {
    profile.Fail("unknown device profile (expected virtuose-6d-desktop, virtuose-6d or generic)");
  }
}

void ReadDevice(const JsonReader& r, Scenario* s) {
  r.RejectUnknown({"profile", "name", "peak_force_N", "continuous_force_N", "peak_torque_Nm", "peak_time_s",
                   "thrust_scale", "mass_kg", "damping_N_s_per_m", "friction_N", "stale_after_ms"});
  auto& d = s->device;
  if (auto p = r.Optional("profile")) ApplyDeviceProfile(*p, r, s);
  if (auto n = r.Optional("name")) d.name = n->String();
  d.max_force_peak_N = r.NumberOr("peak_force_N", d.max_force_peak_N, 0.5, 50);
  d.max_force_continuous_N = r.NumberOr("continuous_force_N", d.max_force_continuous_N, 0.1, 50);
  if (d.max_force_continuous_N > d.max_force_peak_N)
    r.Required(r.Optional("continuous_force_N") ? "continuous_force_N" : "peak_force_N")
        .Fail("the continuous force must not exceed the peak force");
  d.max_torque_peak_Nm = r.NumberOr("peak_torque_Nm", d.max_torque_peak_Nm, 0.01, 5);
  s->drilling.thrust_scale = r.NumberOr("thrust_scale", s->drilling.thrust_scale, 0.5, 5.0);
  s->sim_device.mass_kg = r.NumberOr("mass_kg", s->sim_device.mass_kg, 0.01, 5.0);
  s->sim_device.damping_N_s_per_m = r.NumberOr("damping_N_s_per_m", s->sim_device.damping_N_s_per_m, 0.0, 100.0);
  s->sim_device.friction_N = r.NumberOr("friction_N", s->sim_device.friction_N, 0.0, 5.0);
  s->watchdog.max_age_s = r.NumberOr("stale_after_ms", s->watchdog.max_age_s * 1e3, 1.0, 100.0) * 1e-3;
  s->fixtures.device.peak_force_N = d.max_force_peak_N;
  s->fixtures.device.continuous_force_N = d.max_force_continuous_N;
  s->fixtures.device.peak_torque_Nm = d.max_torque_peak_Nm;
  s->fixtures.device.continuous_torque_Nm = std::min(s->fixtures.device.continuous_torque_Nm, d.max_torque_peak_Nm);
  s->fixtures.device.peak_time_s = r.NumberOr("peak_time_s", s->fixtures.device.peak_time_s, 0.1, 3600.0);
}

void ReadFsm(const JsonReader& r, Scenario* s) {
  r.RejectUnknown({"max_incidence_deg", "immersion_hysteresis_mm", "pullout_margin_mm", "rotation_threshold_rpm"});
  auto& f = s->fsm;
  f.max_incidence_angle_rad = r.NumberOr("max_incidence_deg", f.max_incidence_angle_rad / kDeg, 5, 85) * kDeg;
  f.immersion_hysteresis_m = r.NumberOr("immersion_hysteresis_mm", f.immersion_hysteresis_m / kMm, 0, 5) * kMm;
  f.pullout_margin_m = r.NumberOr("pullout_margin_mm", f.pullout_margin_m / kMm, 0, 20) * kMm;
  f.rotation_threshold_rpm = r.NumberOr("rotation_threshold_rpm", f.rotation_threshold_rpm, 0, 1000);
}

void ReadFixtures(const JsonReader& r, Scenario* s) {
  r.RejectUnknown({"k_trans_max_N_per_m", "k_rot_max_Nm_per_rad", "b_trans_max_Ns_per_m", "b_rot_max_Nms_per_rad",
                   "ramp_alpha_at_1kHz", "align_speed_mm_per_s", "align_angular_speed_deg_per_s", "align_offset_mm",
                   "passivity_controller", "passivity_max_damping_Ns_per_m", "passivity_max_damping_Nms_per_rad"});
  auto& f = s->fixtures;
  f.passivity.enabled = r.BoolOr("passivity_controller", f.passivity.enabled);
  f.passivity.max_damping_Nspm = r.NumberOr("passivity_max_damping_Ns_per_m", f.passivity.max_damping_Nspm, 0, 400);
  f.passivity.max_damping_Nmsprad =
      r.NumberOr("passivity_max_damping_Nms_per_rad", f.passivity.max_damping_Nmsprad, 0, 5);
  f.k_trans_max_Npm = r.NumberOr("k_trans_max_N_per_m", f.k_trans_max_Npm, 10, 10000);
  f.k_rot_max_Nmprad = r.NumberOr("k_rot_max_Nm_per_rad", f.k_rot_max_Nmprad, 0.01, 100);
  f.b_trans_max_Nspm = r.NumberOr("b_trans_max_Ns_per_m", f.b_trans_max_Nspm, 0, 200);
  f.b_rot_max_Nmsprad = r.NumberOr("b_rot_max_Nms_per_rad", f.b_rot_max_Nmsprad, 0, 5);
  if (auto a = r.Optional("ramp_alpha_at_1kHz")) {
    const double alpha = a->Number(0.0, 0.99999);
    f.gain_ramp_time_constant_s = alpha <= 0.0 ? 0.0 : -1e-3 / std::log(alpha);
  }
  f.align_speed_mps = r.NumberOr("align_speed_mm_per_s", f.align_speed_mps / kMm, 0.5, 200) * kMm;
  f.align_angular_speed_radps = r.NumberOr("align_angular_speed_deg_per_s", f.align_angular_speed_radps / kDeg, 1, 360) * kDeg;
  f.align_axial_offset_m = r.NumberOr("align_offset_mm", f.align_axial_offset_m / kMm, 0.1, 20) * kMm;
}

void ReadDrilling(const JsonReader& r, Scenario* s) {
  r.RejectUnknown({"min_cut_density_gcc", "bone_meal_friction_N", "max_feed_mm_per_s", "soft_tissue_damping_Ns_per_m"});
  auto& d = s->drilling;
  d.min_cut_density_gcc = r.NumberOr("min_cut_density_gcc", d.min_cut_density_gcc, 0.0, 2.0);
  d.bone_meal_friction_N = r.NumberOr("bone_meal_friction_N", d.bone_meal_friction_N, 0.0, 5.0);
  d.max_feed_mps = r.NumberOr("max_feed_mm_per_s", d.max_feed_mps / kMm, 0.01, 100) * kMm;
  d.soft_tissue_damping_Nspm = r.NumberOr("soft_tissue_damping_Ns_per_m", d.soft_tissue_damping_Nspm, 1.0, 10000.0);
}

void ReadOperator(const JsonReader& r, Scenario* s) {
  r.RejectUnknown({"stiffness_N_per_m", "damping_N_s_per_m", "rot_stiffness_Nm_per_rad", "rot_damping_Nm_s_per_rad",
                   "max_force_N"});
  auto& o = s->op;
  o.stiffness_N_per_m = r.NumberOr("stiffness_N_per_m", o.stiffness_N_per_m, 0, 5000);
  o.damping_N_s_per_m = r.NumberOr("damping_N_s_per_m", o.damping_N_s_per_m, 0, 500);
  o.rot_stiffness_Nm_per_rad = r.NumberOr("rot_stiffness_Nm_per_rad", o.rot_stiffness_Nm_per_rad, 0, 50);
  o.rot_damping_Nm_s_per_rad = r.NumberOr("rot_damping_Nm_s_per_rad", o.rot_damping_Nm_s_per_rad, 0, 5);
  o.max_force_N = r.NumberOr("max_force_N", o.max_force_N, 0.1, 100);
}

}  // namespace

const WireSpec* Scenario::FindWire(int id) const {
  for (const auto& w : wires)
    if (w.id == id) return &w;
  return nullptr;
}

Pose Scenario::X_W_plan() const {
  const Pose X_H_plan{plan.entry_H_m, WithZAxis(plan.direction_H)};
  return X_W_hand * X_H_plan;
}

void Scenario::ValidateOrThrow() const {
  auto fail = [&](const std::string& what) { throw std::invalid_argument(source + ": " + what); };
  if (wires.empty()) fail("/wires: empty catalogue");
  if (!FindWire(initial_wire_id)) fail("/initial_wire: " + std::to_string(initial_wire_id) + " is not in /wires");
  if (!AllFinite(X_W_hand)) fail("/hand_pose: not finite");
  if (!(duration_s > 0)) fail("/duration_s: must be positive");
  try {
    fsm.ValidateOrThrow();
    fixtures.ValidateOrThrow();
    device.ValidateOrThrow();
    sim_device.ValidateOrThrow();
    watchdog.ValidateOrThrow();
    op.ValidateOrThrow();
    timeline.ValidateOrThrow(source);
    if (volume_file.empty() && ct_file.empty()) phantom.ValidateOrThrow();
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    if (what.rfind(source, 0) == 0) throw;
    fail(what);
  }
}

Scenario ParseScenario(const std::string& text, const std::string& source) {
  const nlohmann::json doc = config::ParseJsonText(text, source);
  const JsonReader root(doc, source);
  root.RejectUnknown({"name", "volume", "hand_pose", "plan", "wires", "initial_wire", "device", "fsm", "fixtures",
                      "drilling", "operator", "start_tip_mm", "duration_s", "timeline", "meshes", "ct"});
  Scenario s;
  s.source = source;
  if (auto n = root.Optional("name")) s.name = n->String();
  if (auto v = root.Optional("volume")) ReadVolume(*v, &s);
  if (auto c = root.Optional("ct")) {
    if (root.Optional("volume")) c->Fail("a scenario names a CT or a /volume (phantom or file), not both", false);
    ReadCt(*c, &s);
  }
  if (auto h = root.Optional("hand_pose")) s.X_W_hand = ReadPose(*h);
  s.phantom.X_WH = s.X_W_hand;
  ReadPlan(root.Required("plan"), &s);
  ReadWires(root.Required("wires"), &s);
  s.initial_wire_id = root.Optional("initial_wire") ? root.Required("initial_wire").Integer(1, 64) : s.wires.front().id;
  if (!s.FindWire(s.initial_wire_id)) root.Required("initial_wire").Fail("not an id in /wires");
  if (auto d = root.Optional("device")) ReadDevice(*d, &s);
  if (auto f = root.Optional("fsm")) ReadFsm(*f, &s);
  if (auto f = root.Optional("fixtures")) ReadFixtures(*f, &s);
  if (auto d = root.Optional("drilling")) ReadDrilling(*d, &s);
  if (auto o = root.Optional("operator")) ReadOperator(*o, &s);
  if (auto m = root.Optional("meshes")) {
    // Relative mesh paths are relative to the scenario file.
    const bool built_in = source.find('<') != std::string::npos;
    s.meshes = mesh::ReadMeshSet(*m, built_in ? "" : std::filesystem::path(source).parent_path().string());
  }
  s.duration_s = root.NumberOr("duration_s", s.duration_s, 0.1, 24 * 3600.0);
  s.op.X_W_plan = s.X_W_plan();
  // The handle starts with the wire along the plan, its tip at start_tip_mm
  // (plan frame; default 30 mm above the entry).
  const Vec3 tip_plan = root.Optional("start_tip_mm") ? root.Required("start_tip_mm").Vector3(-500, 500, kMm)
                                                      : Vec3(0, 0, -30e-3);
  // The tip is the mounted wire's, not the whole wire's: the chuck holds part of it.
  const double L = MountedFreeLength(*s.FindWire(s.initial_wire_id));
  const Pose X_W_plan = s.X_W_plan();
  s.device_start_X_W_cp = {X_W_plan.Apply(tip_plan - Vec3(0, 0, L)), X_W_plan.q};
  if (auto t = root.Optional("timeline")) {
    try {
      s.timeline = device::ParseTimeline(t->value(), source + ": /timeline");
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(e.what());
    }
  }
  s.ValidateOrThrow();
  return s;
}

Scenario LoadScenarioFile(const std::string& path) { return ParseScenario(config::ReadTextFile(path), path); }

Scenario DefaultScenario() { return ParseScenario(DefaultScenarioJson(), "<built-in default>"); }

Scenario LoadScenario(const std::string& name_or_path) {
  return name_or_path == "default" ? DefaultScenario() : LoadScenarioFile(name_or_path);
}

}  // namespace kwsim::sim
