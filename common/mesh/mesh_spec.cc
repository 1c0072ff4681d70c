#include "common/mesh/mesh_spec.h"

#include <cmath>
#include <filesystem>
#include <stdexcept>

namespace kwsim::mesh {
namespace {

constexpr double kMm = 1e-3;
constexpr double kDeg = M_PI / 180.0;

// As the scenario's poses: R = Rz(yaw) · Ry(pitch) · Rx(roll).
Pose ReadPose(const config::JsonReader& r) {
  r.RejectUnknown({"position_mm", "rpy_deg"});
  Pose X;
  if (auto p = r.Optional("position_mm")) X.p_m = p->Vector3(-2000, 2000, kMm);
  if (auto rpy = r.Optional("rpy_deg")) {
    const Vec3 a = rpy->Vector3(-360, 360) * kDeg;
    X.q = (Eigen::AngleAxisd(a.z(), Vec3::UnitZ()) * Eigen::AngleAxisd(a.y(), Vec3::UnitY()) *
           Eigen::AngleAxisd(a.x(), Vec3::UnitX()))
              .normalized();
  }
  return X;
}

}  // namespace

MeshFileSpec ReadMeshFileSpec(const config::JsonReader& r, const std::string& base_dir) {
  r.RejectUnknown({"file", "units", "axes", "pose"});
  MeshFileSpec m;
  const config::JsonReader f = r.Required("file");
  m.file = f.String();
  if (m.file.empty()) f.Fail("must name a mesh file (.stl, .obj or .ply)");
  if (std::filesystem::path(m.file).is_relative() && !base_dir.empty())
    m.file = (std::filesystem::path(base_dir) / m.file).string();
  if (auto u = r.Optional("units")) {
    m.units = u->String();
    try {
      m.metres_per_unit = MetresPerUnit(m.units);
    } catch (const std::invalid_argument& e) {
      u->Fail(e.what());
    }
  }
  if (auto a = r.Optional("axes")) {
    try {
      if (a->value().is_string()) {
        m.R_axes = AxesFromName(a->String());
      } else {
        // Row i: our axis i in the file's axes.
        if (a->ArraySize() != 3) a->Fail("a 3x3 matrix has 3 rows");
        Mat3 R;
        for (size_t i = 0; i < 3; ++i) R.row(static_cast<Eigen::Index>(i)) = a->At(i).Vector3(-1, 1).transpose();
        m.R_axes = AxesFromMatrix(R);
      }
    } catch (const std::invalid_argument& e) {
      const std::string what = e.what();
      if (what.rfind(r.source(), 0) == 0) throw;  // already names the place
      a->Fail(what);
    }
  }
  if (auto pose = r.Optional("pose")) m.X_parent_mesh = ReadPose(*pose);
  return m;
}

MeshSet ReadMeshSet(const config::JsonReader& r, const std::string& base_dir) {
  r.RejectUnknown({"driller", "skin", "bones"});
  MeshSet s;
  if (auto d = r.Optional("driller")) s.driller = ReadMeshFileSpec(*d, base_dir);
  if (auto k = r.Optional("skin")) s.skin = ReadMeshFileSpec(*k, base_dir);
  if (auto b = r.Optional("bones"))
    for (size_t i = 0; i < b->ArraySize(); ++i) s.bones.push_back(ReadMeshFileSpec(b->At(i), base_dir));
  return s;
}

TriangleMesh LoadPlacedMesh(const MeshFileSpec& spec, MeshImportOptions bounds) {
  bounds.metres_per_unit = spec.metres_per_unit;
  bounds.R_axes = spec.R_axes;
  TriangleMesh m = LoadMeshFile(spec.file, bounds);
  for (Vec3& v : m.vertices_m) v = spec.X_parent_mesh.Apply(v);
  for (Vec3& n : m.normals) n = spec.X_parent_mesh.q * n;
  return m;
}

}  // namespace kwsim::mesh
