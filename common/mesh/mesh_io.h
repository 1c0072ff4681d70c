// Triangle meshes from files (issue 13 item 2): STL (ASCII and binary), OBJ
// and PLY, read with assimp (Debian's libassimp-dev) into a plain struct in
// metres. Units and axes are applied once here, at load; placing the mesh
// (a pose) is the caller's business.
//
// Limits, checked before assimp allocates where the format says what is
// coming: the file size (MeshImportOptions::max_file_bytes), the binary STL
// header's triangle count and the PLY header's vertex and face counts
// (max_triangles, 3 × max_triangles vertices); after the import, the
// triangle and vertex counts again (OBJ and ASCII STL are bounded by the
// file size only until then).
//
// Thread: any. Not real-time safe (reads files, allocates, throws).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "common/math/spatial.h"

namespace kwsim::mesh {

// What a mesh file became. Faces of more than three corners are split into
// triangles (assimp's fan triangulation); point and line primitives are
// skipped and counted (a file with only those is an error).
struct TriangleMesh {
  std::string source;              // the file
  std::vector<Vec3> vertices_m;    // units and axes applied
  std::vector<uint32_t> indices;   // 3 per triangle, as wound in the file
  // Per vertex, unit, axes applied; empty when the file has none or any is
  // zero or non-finite (STL writers often leave "facet normal 0 0 0").
  std::vector<Vec3> normals;
  size_t skipped_primitives = 0;   // points and lines
  size_t triangle_count() const { return indices.size() / 3; }
};

struct MeshImportOptions {
  // Metres per file unit (MetresPerUnit): 1e-3 for millimetres, the default
  // because STL from CAD and segmentation tools is in mm more often than not.
  double metres_per_unit = 1e-3;
  // Our axes in the file's: p_ours = R_axes · p_file (a proper rotation;
  // AxesFromName, AxesFromMatrix).
  Mat3 R_axes = Mat3::Identity();
  // Bounds: a file over them is refused before it is read in full.
  uintmax_t max_file_bytes = 256ull << 20;  // 256 MiB: a 5 M-triangle binary STL
  size_t max_triangles = 2'000'000;         // and 3 × this vertices
  void ValidateOrThrow() const;             // std::invalid_argument naming the field
};

// "mm", "cm", "m", "um", "in" → metres per unit; std::invalid_argument for
// anything else (naming it and the choices).
double MetresPerUnit(const std::string& unit);
// Named axis conventions, p_ours = R · p_file, ours being z up:
//  "z_up" (identity), "y_up" (file +y is our +z, file +z our −y: the usual
//  export of Y-up tools such as Blender's OBJ default, and glTF),
//  or a signed permutation "x,-z,y": our x, y, z in terms of the file's.
// std::invalid_argument for anything else, or one that mirrors.
Mat3 AxesFromName(const std::string& name);
// A 3×3 given row by row (our axis i = row i · file axes): must be a proper
// rotation within 1e-6 (orthonormal, determinant +1; a mirror would turn
// every triangle inside out).
Mat3 AxesFromMatrix(const Mat3& R);

// Loads `path` (.stl, .obj or .ply, case-insensitive). Throws
// std::runtime_error "mesh file '<path>': <what>" for a missing, unreadable,
// empty or oversized file, a header claiming more than the bounds, a parse
// error (assimp's message), no triangles, a non-finite coordinate (its
// vertex index), or an unsupported extension.
TriangleMesh LoadMeshFile(const std::string& path, const MeshImportOptions& options = {});

// Axis-aligned bounds of the vertices (zero box for an empty mesh).
void Bounds(const TriangleMesh& mesh, Vec3* lo_m, Vec3* hi_m);

}  // namespace kwsim::mesh
