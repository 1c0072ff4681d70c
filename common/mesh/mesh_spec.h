// The "meshes" block of a scenario file (issue 13 item 2), read the same way
// by the server (server/sim/scenario.h) and by kwsim-display (--meshes):
//
//   "meshes": {
//     "driller": { "file": "drill.stl", "units": "mm", "axes": "z_up",
//                  "pose": { "position_mm": [0, 0, 0], "rpy_deg": [0, 0, 0] } },
//     "skin":    { "file": "hand.obj", "units": "m", "axes": "y_up" },
//     "bones":   [ { "file": "mc5.ply", "axes": [[1,0,0],[0,0,-1],[0,1,0]] } ]
//   }
//
// Every key but "file" is optional: units mm, axes z_up (MetresPerUnit,
// AxesFromName, or a 3×3 matrix row by row: AxesFromMatrix), pose identity
// (position_mm within ±2000, rpy_deg applied as in the scenario: R = Rz·Ry·Rx).
// The pose places the mesh (after units and axes) in its parent frame: the
// hand frame H for the skin and bones, the chuck frame C (origin at the
// chuck, +z along the wire toward its tip) for the driller.
//
// Thread: any. Not real-time (allocates, throws).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "common/config/json_reader.h"
#include "common/math/spatial.h"
#include "common/mesh/mesh_io.h"

namespace kwsim::mesh {

struct MeshFileSpec {
  std::string file;                // relative paths: relative to the document's folder
  std::string units = "mm";        // as written (messages)
  double metres_per_unit = 1e-3;
  Mat3 R_axes = Mat3::Identity();  // p_ours = R_axes · p_file
  Pose X_parent_mesh;
};

struct MeshSet {
  std::optional<MeshFileSpec> driller;
  std::optional<MeshFileSpec> skin;
  std::vector<MeshFileSpec> bones;
  bool empty() const { return !driller && !skin && bones.empty(); }
};

// Reads a "meshes" object at `r` (errors name the source and JSON path, as
// JsonReader does). Relative files are made relative to `base_dir` (empty:
// left as written).
MeshSet ReadMeshSet(const config::JsonReader& r, const std::string& base_dir);
MeshFileSpec ReadMeshFileSpec(const config::JsonReader& r, const std::string& base_dir);

// LoadMeshFile with the spec's units and axes, then X_parent_mesh applied to
// the vertices (and rotated normals): the mesh in its parent frame. Throws
// like LoadMeshFile.
TriangleMesh LoadPlacedMesh(const MeshFileSpec& spec, MeshImportOptions bounds = {});

}  // namespace kwsim::mesh
