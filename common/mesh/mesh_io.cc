#include "common/mesh/mesh_io.h"

#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <algorithm>
#include <array>
#include <assimp/Importer.hpp>
#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace kwsim::mesh {
namespace {

[[noreturn]] void Fail(const std::string& path, const std::string& what) {
  throw std::runtime_error("mesh file '" + path + "': " + what);
}

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// Binary STL: an 80-byte header, a uint32 triangle count, 50 bytes per
// triangle. The count is read here so that a file claiming billions is
// refused before assimp sizes anything by it. A file starting with "solid"
// is ASCII unless its size matches the binary layout exactly (CAD tools
// write binary files whose header starts with "solid"; assimp decides so too).
void CheckStlHeader(const std::string& path, std::ifstream& in, uintmax_t size, const MeshImportOptions& o) {
  std::array<char, 84> head{};
  in.read(head.data(), std::min<std::streamsize>(84, static_cast<std::streamsize>(size)));
  const bool starts_solid = size >= 5 && std::memcmp(head.data(), "solid", 5) == 0;
  if (size < 84) {
    if (!starts_solid) Fail(path, "binary STL shorter than its 84-byte header (" + std::to_string(size) + " bytes)");
    return;
  }
  uint32_t n = 0;
  std::memcpy(&n, head.data() + 80, 4);  // little-endian, as is this machine
  const uintmax_t expected = 84 + 50ull * n;
  if (starts_solid && expected != size) return;  // ASCII
  if (n > o.max_triangles)
    Fail(path, "binary STL header claims " + std::to_string(n) + " triangles, more than the bound of " +
                   std::to_string(o.max_triangles));
  if (expected != size)
    Fail(path, "binary STL header claims " + std::to_string(n) + " triangles (" + std::to_string(expected) +
                   " bytes) but the file has " + std::to_string(size) + " bytes");
}

// PLY: "element vertex N" / "element face N" in a text header that ends at
// "end_header". Only the counts are looked at; assimp parses the rest.
void CheckPlyHeader(const std::string& path, std::ifstream& in, const MeshImportOptions& o) {
  std::string line;
  size_t read = 0;
  while (std::getline(in, line)) {
    read += line.size() + 1;
    if (read > 64 * 1024) Fail(path, "PLY header longer than 64 KiB (no end_header)");
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line == "end_header") return;
    std::istringstream ls(line);
    std::string word, element;
    ls >> word >> element;
    if (word != "element") continue;
    std::string count_text;
    ls >> count_text;
    char* end = nullptr;
    errno = 0;
    const unsigned long long n = std::strtoull(count_text.c_str(), &end, 10);
    if (count_text.empty() || *end != '\0' || errno != 0 || count_text[0] == '-')
      Fail(path, "PLY header: element " + element + " count '" + count_text + "' is not a count");
    const uint64_t bound = element == "vertex" ? 3ull * o.max_triangles : o.max_triangles;
    if ((element == "vertex" || element == "face") && n > bound)
      Fail(path, "PLY header claims " + std::to_string(n) + " " + element + " elements, more than the bound of " +
                     std::to_string(bound));
  }
  Fail(path, "PLY header without end_header");
}

[[noreturn]] void BadAxes(const std::string& name, const std::string& why) {
  throw std::invalid_argument("mesh axes '" + name + "': " + why +
                              " (expected z_up, y_up or a signed permutation such as x,-z,y)");
}

bool Finite(const aiVector3D& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

}  // namespace

void MeshImportOptions::ValidateOrThrow() const {
  if (!(metres_per_unit > 0) || !std::isfinite(metres_per_unit) || metres_per_unit > 10.0)
    throw std::invalid_argument("MeshImportOptions.metres_per_unit: must be in (0, 10], got " +
                                std::to_string(metres_per_unit));
  AxesFromMatrix(R_axes);
  if (max_triangles == 0 || max_triangles > (1u << 30))
    throw std::invalid_argument("MeshImportOptions.max_triangles: must be in [1, 2^30], got " +
                                std::to_string(max_triangles));
  if (max_file_bytes == 0) throw std::invalid_argument("MeshImportOptions.max_file_bytes: must be positive");
}

double MetresPerUnit(const std::string& unit) {
  if (unit == "mm") return 1e-3;
  if (unit == "cm") return 1e-2;
  if (unit == "m") return 1.0;
  if (unit == "um") return 1e-6;
  if (unit == "in") return 0.0254;
  throw std::invalid_argument("mesh units '" + unit + "': expected mm, cm, m, um or in");
}

Mat3 AxesFromMatrix(const Mat3& R) {
  std::ostringstream text;
  text << R.format(Eigen::IOFormat(Eigen::StreamPrecision, Eigen::DontAlignCols, ", ", "; ", "", "", "[", "]"));
  if (!R.allFinite() || (R * R.transpose() - Mat3::Identity()).cwiseAbs().maxCoeff() > 1e-6)
    throw std::invalid_argument("mesh axes " + text.str() + ": not orthonormal");
  if (R.determinant() < 0)
    throw std::invalid_argument("mesh axes " + text.str() + ": a mirror (determinant -1) would turn the mesh inside out");
  return R;
}

Mat3 AxesFromName(const std::string& name) {
  if (name == "z_up") return Mat3::Identity();
  if (name == "y_up") return AxesFromName("x,-z,y");
  // Signed permutation: three comma-separated of [+-]x|y|z.
  Mat3 R = Mat3::Zero();
  std::istringstream in(name);
  std::string part;
  int row = 0;
  auto bad = [&](const std::string& why) { BadAxes(name, why); };
  while (std::getline(in, part, ',')) {
    if (row == 3) bad("more than three axes");
    double sign = 1.0;
    if (!part.empty() && (part[0] == '-' || part[0] == '+')) {
      sign = part[0] == '-' ? -1.0 : 1.0;
      part = part.substr(1);
    }
    if (part.size() != 1 || part[0] < 'x' || part[0] > 'z') bad("'" + part + "' is not x, y or z");
    R(row, part[0] - 'x') = sign;
    ++row;
  }
  if (row != 3) bad("needs three axes");
  if ((R.cwiseAbs().colwise().sum().array() != 1.0).any()) bad("an axis is used twice");
  if (R.determinant() < 0) bad("a mirror (determinant -1) would turn the mesh inside out");
  return R;
}

TriangleMesh LoadMeshFile(const std::string& path, const MeshImportOptions& o) {
  try {
    o.ValidateOrThrow();
  } catch (const std::invalid_argument& e) {
    Fail(path, e.what());
  }
  const std::string ext = Lower(std::filesystem::path(path).extension().string());
  if (ext != ".stl" && ext != ".obj" && ext != ".ply")
    Fail(path, "unsupported extension '" + ext + "' (expected .stl, .obj or .ply)");
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) Fail(path, "no such file");
  const uintmax_t size = std::filesystem::file_size(path, ec);
  if (ec) Fail(path, "cannot read its size: " + ec.message());
  if (size == 0) Fail(path, "empty file");
  if (size > o.max_file_bytes)
    Fail(path, std::to_string(size) + " bytes, more than the bound of " + std::to_string(o.max_file_bytes));
  {
    std::ifstream in(path, std::ios::binary);
    if (!in) Fail(path, "cannot open");
    if (ext == ".stl") CheckStlHeader(path, in, size, o);
    if (ext == ".ply") CheckPlyHeader(path, in, o);
  }

  Assimp::Importer importer;
  // Only meshes matter: no cameras, lights, materials, animations.
  importer.SetPropertyInteger(AI_CONFIG_PP_RVC_FLAGS,
                              aiComponent_CAMERAS | aiComponent_LIGHTS | aiComponent_MATERIALS | aiComponent_TEXTURES |
                                  aiComponent_ANIMATIONS | aiComponent_COLORS | aiComponent_TEXCOORDS);
  const unsigned flags = aiProcess_Triangulate | aiProcess_JoinIdenticalVertices | aiProcess_PreTransformVertices |
                         aiProcess_RemoveComponent | aiProcess_ValidateDataStructure;
  const aiScene* scene = importer.ReadFile(path, flags);
  if (!scene) Fail(path, std::string("cannot parse: ") + importer.GetErrorString());
  if (!scene->HasMeshes()) Fail(path, "no triangles (no mesh in the file)");

  size_t vertices = 0, triangles = 0, skipped = 0;
  bool all_normals = true;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh* mesh = scene->mMeshes[m];
    vertices += mesh->mNumVertices;
    for (unsigned f = 0; f < mesh->mNumFaces; ++f) (mesh->mFaces[f].mNumIndices == 3 ? triangles : skipped) += 1;
    all_normals = all_normals && mesh->HasNormals();
  }
  if (triangles == 0)
    Fail(path, "no triangles (" + std::to_string(skipped) + " point or line primitives: not a surface)");
  if (triangles > o.max_triangles)
    Fail(path, std::to_string(triangles) + " triangles, more than the bound of " + std::to_string(o.max_triangles));
  if (vertices > 3 * o.max_triangles)
    Fail(path, std::to_string(vertices) + " vertices, more than the bound of " + std::to_string(3 * o.max_triangles));

  TriangleMesh out;
  out.source = path;
  out.skipped_primitives = skipped;
  out.vertices_m.reserve(vertices);
  out.indices.reserve(3 * triangles);
  if (all_normals) out.normals.reserve(vertices);
  const Mat3 scale_R = o.metres_per_unit * o.R_axes;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh* mesh = scene->mMeshes[m];
    const auto base = static_cast<uint32_t>(out.vertices_m.size());
    for (unsigned v = 0; v < mesh->mNumVertices; ++v) {
      const aiVector3D& p = mesh->mVertices[v];
      if (!Finite(p)) {
        std::ostringstream s;
        s << "vertex " << (base + v) << " is not finite (" << p.x << ", " << p.y << ", " << p.z << ")";
        Fail(path, s.str());
      }
      out.vertices_m.push_back(scale_R * Vec3(p.x, p.y, p.z));
      if (all_normals) {
        const aiVector3D& n = mesh->mNormals[v];
        const Vec3 n_ours = o.R_axes * Vec3(n.x, n.y, n.z);
        // A zero or non-finite normal (STL writers often leave "facet normal
        // 0 0 0") makes the file's normals untrustworthy: all are dropped.
        if (!Finite(n) || !(n_ours.norm() > 1e-6)) all_normals = false;
        else out.normals.push_back(n_ours.normalized());
      }
    }
    for (unsigned f = 0; f < mesh->mNumFaces; ++f) {
      const aiFace& face = mesh->mFaces[f];
      if (face.mNumIndices != 3) continue;
      for (int k = 0; k < 3; ++k) {
        if (face.mIndices[k] >= mesh->mNumVertices)  // ValidateDataStructure checks it too
          Fail(path, "face " + std::to_string(f) + " refers to vertex " + std::to_string(face.mIndices[k]) + " of " +
                         std::to_string(mesh->mNumVertices));
        out.indices.push_back(base + face.mIndices[k]);
      }
    }
  }
  if (!all_normals) out.normals.clear();
  return out;
}

void Bounds(const TriangleMesh& mesh, Vec3* lo_m, Vec3* hi_m) {
  *lo_m = Vec3::Zero();
  *hi_m = Vec3::Zero();
  if (mesh.vertices_m.empty()) return;
  *lo_m = *hi_m = mesh.vertices_m.front();
  for (const Vec3& v : mesh.vertices_m) {
    *lo_m = lo_m->cwiseMin(v);
    *hi_m = hi_m->cwiseMax(v);
  }
}

}  // namespace kwsim::mesh
