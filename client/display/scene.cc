#include "client/display/scene.h"

#include <cmath>
#include <filesystem>
#include <stdexcept>

#include "common/config/json_reader.h"
#include "common/mesh/mesh_spec.h"

namespace kwsim::display {
namespace {

Vec3 FromIdl(const kwsim_Vec3& v) { return {v.x, v.y, v.z}; }
Pose FromIdl(const kwsim_Pose& p) {
  return {FromIdl(p.position_m), Quat(p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z).normalized()};
}

}  // namespace

HideFlags ParseHide(std::string_view list) {
  HideFlags h;
  size_t start = 0;
  while (start <= list.size()) {
    const size_t comma = list.find(',', start);
    const std::string_view item = list.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start);
    if (item == "skin") h.skin = true;
    else if (item == "risk") h.risk = true;
    else if (item == "tool") h.tool = true;
    else if (item == "wires") h.wires = true;
    else if (item == "plan") h.plan = true;
    else if (item == "overlay") h.overlay = true;
    else if (!item.empty())
      throw std::invalid_argument("--hide '" + std::string(list) + "': unknown item '" + std::string(item) +
                                  "' (expected skin, risk, tool, wires, plan, overlay)");
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return h;
}

Vec3 MirrorSnapshot::ToCurrentWorld(const Vec3& p_W) const {
  if (!scene) return p_W;
  return (X_W_hand * scene->X_W_hand.Inverse()).Apply(p_W);
}

void AppendDriller(const Pose& X_WD, std::vector<Cylinder>* cylinders, std::vector<Box>* boxes) {
  auto at = [&](double z_mm) { return X_WD.Apply(Vec3(0, 0, z_mm * 1e-3)); };
  cylinders->push_back({at(-15), at(0), 5e-3, kPalette.chuck});
  cylinders->push_back({at(-35), at(-15), 10e-3, kPalette.driller_body});
  cylinders->push_back({at(-150), at(-35), 18e-3, kPalette.driller_body});
  Box grip;
  grip.X_W = X_WD * Pose{Vec3(0, -(18e-3 + 45e-3), -110e-3), Quat::Identity()};
  grip.half_extents_m = Vec3(14e-3, 45e-3, 17e-3);
  grip.colour = kPalette.driller_body;
  boxes->push_back(grip);
}

std::optional<Cylinder> WireInChuck(const client::SceneInfo& scene, const kwsim_ToolState& tool) {
  if (tool.wire_id == 0 || !(tool.wire_free_length_m > 0.0)) return std::nullopt;
  double diameter_m = 0.0;
  for (const client::WireInfo& w : scene.wires)
    if (w.instance == 0 && w.wire_id == tool.wire_id) diameter_m = w.diameter_m;
  const Vec3 tip = FromIdl(tool.wire_tip_m), axis = FromIdl(tool.wire_axis);
  if (!(diameter_m > 0.0) || !tip.allFinite() || std::abs(axis.norm() - 1.0) > 1e-3) return std::nullopt;
  return Cylinder{tip - tool.wire_free_length_m * axis, tip, 0.5 * diameter_m, kPalette.wire};
}

FileMeshes LoadFileMeshes(const std::string& path) {
  const nlohmann::json doc = config::ParseJsonText(config::ReadTextFile(path), path);
  const config::JsonReader root(doc, path);
  const mesh::MeshSet set = mesh::ReadMeshSet(root.Required("meshes"), std::filesystem::path(path).parent_path().string());
  FileMeshes out;
  if (set.driller) out.driller = mesh::LoadPlacedMesh(*set.driller);
  if (set.skin) out.skin = mesh::LoadPlacedMesh(*set.skin);
  for (const auto& b : set.bones) out.bones.push_back(mesh::LoadPlacedMesh(b));
  if (!out.driller && !out.skin && out.bones.empty())
    root.Required("meshes").Fail("names no mesh (expected driller, skin or bones)", false);
  return out;
}

DrawList BuildDrawList(const MirrorSnapshot& s, const HideFlags& hide, const FileMeshIds& files) {
  DrawList d;
  if (!s.scene) return d;
  const client::SceneInfo& scene = *s.scene;
  d.volume = s.surfaces_built;
  d.X_WV = s.X_WV;
  for (int id : files.bones) d.meshes.push_back({id, s.X_W_hand, kPalette.bone, 1.0f});
  if (files.skin >= 0 && !hide.skin) d.meshes.push_back({files.skin, s.X_W_hand, kPalette.skin, kPalette.skin_alpha});
  if (!hide.tool && s.tool) {
    if (files.driller >= 0)
      d.meshes.push_back({files.driller, FromIdl(s.tool->driller_pose), kPalette.driller_body, 1.0f});
    else
      AppendDriller(FromIdl(s.tool->driller_pose), &d.cylinders, &d.boxes);
    if (auto wire = WireInChuck(scene, *s.tool)) d.cylinders.push_back(*wire);
  }
  if (!hide.wires)
    for (const client::WireInfo& w : scene.wires)
      if (w.instance > 0 && w.diameter_m > 0.0)
        d.cylinders.push_back({s.ToCurrentWorld(w.rear_m), s.ToCurrentWorld(w.tip_m), 0.5 * w.diameter_m,
                               kPalette.placed_wire});
  if (!hide.plan) {
    d.plan = true;
    d.entry_W = s.ToCurrentWorld(scene.plan.entry_m);
    d.target_W = s.ToCurrentWorld(scene.plan.target_m);
  }
  return d;
}

}  // namespace kwsim::display
