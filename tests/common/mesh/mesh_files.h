// Test helpers: mesh files written byte by byte (not by assimp or our
// loader), so that what a test expects is known by hand.
// Thread: test only.
#pragma once

#include <array>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <unistd.h>
#include <vector>

namespace kwsim::mesh::testing {

struct Tri {
  float v[3][3];
};

// A fresh folder under the system temp dir, removed with the object.
class TempDir {
 public:
  explicit TempDir(const std::string& tag)
      : path_(std::filesystem::temp_directory_path() / ("kwsim-mesh-" + tag + "-" + std::to_string(::getpid()))) {
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  std::string File(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

inline std::string WriteText(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

inline std::string AsciiStl(const std::vector<Tri>& tris) {
  std::string s = "solid test\n";
  for (const Tri& t : tris) {
    s += "  facet normal 0 0 0\n    outer loop\n";
    for (const auto& v : t.v)
      s += "      vertex " + std::to_string(v[0]) + " " + std::to_string(v[1]) + " " + std::to_string(v[2]) + "\n";
    s += "    endloop\n  endfacet\n";
  }
  return s + "endsolid test\n";
}

// Binary STL: 80-byte header, uint32 count, per triangle normal + 3
// vertices (float32 LE) + uint16 attribute. `claimed` overrides the count.
inline std::string BinaryStl(const std::vector<Tri>& tris, int64_t claimed = -1) {
  std::string s(80, '\0');
  std::memcpy(s.data(), "binary kwsim test", 17);
  const uint32_t n = claimed >= 0 ? static_cast<uint32_t>(claimed) : static_cast<uint32_t>(tris.size());
  s.append(reinterpret_cast<const char*>(&n), 4);
  for (const Tri& t : tris) {
    const float normal[3] = {0, 0, 0};
    s.append(reinterpret_cast<const char*>(normal), 12);
    for (const auto& v : t.v) s.append(reinterpret_cast<const char*>(v), 12);
    s.append(2, '\0');
  }
  return s;
}

// The 12 triangles of the box [lo, hi] (file units), wound counter-clockwise
// seen from outside.
inline std::vector<Tri> BoxTris(const float lo[3], const float hi[3]) {
  auto c = [&](int i) {  // corner i: bit 0 x, bit 1 y, bit 2 z
    return std::array<float, 3>{(i & 1) ? hi[0] : lo[0], (i & 2) ? hi[1] : lo[1], (i & 4) ? hi[2] : lo[2]};
  };
  // Faces as corner quads, counter-clockwise seen from outside.
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  std::vector<Tri> out;
  for (const auto& q : quads)
    for (const auto& t : {std::array<int, 3>{q[0], q[1], q[2]}, std::array<int, 3>{q[0], q[2], q[3]}}) {
      Tri tri;
      for (int k = 0; k < 3; ++k)
        for (int a = 0; a < 3; ++a) tri.v[k][a] = c(t[k])[a];
      out.push_back(tri);
    }
  return out;
}

// The same box as an OBJ of 8 vertices and 6 quads.
inline std::string BoxObj(const float lo[3], const float hi[3]) {
  std::string s = "# box\n";
  for (int i = 0; i < 8; ++i)
    s += "v " + std::to_string((i & 1) ? hi[0] : lo[0]) + " " + std::to_string((i & 2) ? hi[1] : lo[1]) + " " +
         std::to_string((i & 4) ? hi[2] : lo[2]) + "\n";
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : quads)
    s += "f " + std::to_string(q[0] + 1) + " " + std::to_string(q[1] + 1) + " " + std::to_string(q[2] + 1) + " " +
         std::to_string(q[3] + 1) + "\n";
  return s;
}

}  // namespace kwsim::mesh::testing
