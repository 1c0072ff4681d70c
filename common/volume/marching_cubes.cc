#include "common/volume/marching_cubes.h"

#include <algorithm>
#include <array>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <unordered_map>

namespace kwsim::volume {
namespace {

// ---- Case table, generated -------------------------------------------------
// BuildTable is deterministic and aborts on a broken invariant (an open
// chain, a loop that cannot be fanned); were one to fire it would do so on
// every extraction, so the tests' first mesh proves it does not.
// Corner c of a cell sits at (c&1, c>>1&1, c>>2&1). Edge e = 4·axis + k joins
// the k-th corner (in increasing order) whose `axis` bit is 0 to that corner
// with the bit set.

constexpr int kMaxTriangles = 12;

struct Case {
  int count = 0;  // triangles
  std::array<int8_t, 3 * kMaxTriangles> edges{};
};

struct Edge {
  int c0, c1, axis;
};

std::array<Edge, 12> MakeEdges() {
  std::array<Edge, 12> edges{};
  for (int axis = 0; axis < 3; ++axis) {
    int k = 0;
    for (int c = 0; c < 8; ++c) {
      if (c & (1 << axis)) continue;
      edges[static_cast<size_t>(4 * axis + k)] = {c, c | (1 << axis), axis};
      ++k;
    }
  }
  return edges;
}

int EdgeOf(const std::array<Edge, 12>& edges, int a, int b) {
  for (int e = 0; e < 12; ++e) {
    const Edge& E = edges[static_cast<size_t>(e)];
    if ((E.c0 == a && E.c1 == b) || (E.c0 == b && E.c1 == a)) return e;
  }
  std::abort();  // unreachable: a and b always differ in one bit
}

Vec3 CornerPos(int c) { return Vec3(c & 1, (c >> 1) & 1, (c >> 2) & 1); }

struct CaseTable {
  std::array<Case, 256> cases;
  std::array<Edge, 12> edges;
};

// Faces: (axis, side); corners in cyclic order around the face.
struct Face {
  std::array<int, 4> corners;
  Vec3 normal;  // outward from the cell
};

std::array<Face, 6> MakeFaces() {
  std::array<Face, 6> faces{};
  int f = 0;
  for (int axis = 0; axis < 3; ++axis) {
    const int b = (axis + 1) % 3, c = (axis + 2) % 3;
    for (int side = 0; side < 2; ++side) {
      const int base = side << axis;
      faces[static_cast<size_t>(f)].corners = {base, base | (1 << b), base | (1 << b) | (1 << c), base | (1 << c)};
      Vec3 n = Vec3::Zero();
      n[axis] = side ? 1.0 : -1.0;
      faces[static_cast<size_t>(f)].normal = n;
      ++f;
    }
  }
  return faces;
}

CaseTable BuildTable() {
  CaseTable t;
  t.edges = MakeEdges();
  const std::array<Face, 6> faces = MakeFaces();
  auto mid = [&](int e) -> Vec3 {
    return 0.5 * (CornerPos(t.edges[static_cast<size_t>(e)].c0) + CornerPos(t.edges[static_cast<size_t>(e)].c1));
  };
  // Edges sharing a face (a fan chord between them would lie in the face).
  auto share_face = [&](int e0, int e1) {
    for (const Face& f : faces) {
      bool h0 = false, h1 = false;
      for (int i = 0; i < 4; ++i) {
        const int e = EdgeOf(t.edges, f.corners[static_cast<size_t>(i)], f.corners[static_cast<size_t>((i + 1) % 4)]);
        h0 = h0 || e == e0;
        h1 = h1 || e == e1;
      }
      if (h0 && h1) return true;
    }
    return false;
  };

  for (int m = 0; m < 256; ++m) {
    auto in = [&](int c) { return ((m >> c) & 1) != 0; };
    std::array<int, 12> next;
    next.fill(-1);
    auto add_segment = [&](int e0, int e1, const Vec3& inside_ref, const Vec3& n) {
      // Orient so that n × d points away from the inside corners: chained
      // over the faces this winds each loop counter-clockwise seen from
      // outside the set.
      const Vec3 p = mid(e0), q = mid(e1);
      if (n.cross(q - p).dot(inside_ref - 0.5 * (p + q)) > 0.0) std::swap(e0, e1);
      if (next[static_cast<size_t>(e0)] != -1) std::abort();
      next[static_cast<size_t>(e0)] = e1;
    };
    for (const Face& f : faces) {
      const auto& q = f.corners;
      std::array<int, 4> cut{};
      int ncut = 0;
      for (int i = 0; i < 4; ++i) {
        if (in(q[static_cast<size_t>(i)]) != in(q[static_cast<size_t>((i + 1) % 4)])) {
          cut[static_cast<size_t>(ncut++)] = i;  // edge between corner i and i+1
        }
      }
      auto face_edge = [&](int i) {
        return EdgeOf(t.edges, q[static_cast<size_t>(i % 4)], q[static_cast<size_t>((i + 1) % 4)]);
      };
      if (ncut == 2) {
        Vec3 ref = Vec3::Zero();
        int nin = 0;
        for (int c : q) {
          if (in(c)) {
            ref += CornerPos(c);
            ++nin;
          }
        }
        add_segment(face_edge(cut[0]), face_edge(cut[1]), ref / nin, f.normal);
      } else if (ncut == 4) {
        // Two diagonal inside corners: cut each off on its own.
        for (int i = 0; i < 4; ++i) {
          if (!in(q[static_cast<size_t>(i)])) continue;
          add_segment(face_edge(i + 3), face_edge(i), CornerPos(q[static_cast<size_t>(i)]), f.normal);
        }
      }
    }
    // Chain segments into loops and fan each loop.
    Case& out = t.cases[static_cast<size_t>(m)];
    std::array<bool, 12> used{};
    for (int start = 0; start < 12; ++start) {
      if (next[static_cast<size_t>(start)] == -1 || used[static_cast<size_t>(start)]) continue;
      std::array<int, 12> loop{};
      int n = 0;
      for (int e = start; !used[static_cast<size_t>(e)]; e = next[static_cast<size_t>(e)]) {
        used[static_cast<size_t>(e)] = true;
        loop[static_cast<size_t>(n++)] = e;
        if (next[static_cast<size_t>(e)] == -1) std::abort();  // open chain: the table would leak
      }
      if (n < 3) std::abort();
      // Apex whose chords all run through the cell's interior.
      int apex = -1;
      for (int a = 0; a < n && apex < 0; ++a) {
        bool ok = true;
        for (int j = 2; j < n - 1 && ok; ++j) {
          ok = !share_face(loop[static_cast<size_t>(a)], loop[static_cast<size_t>((a + j) % n)]);
        }
        if (ok) apex = a;
      }
      if (apex < 0) std::abort();
      for (int j = 1; j + 1 < n; ++j) {
        if (out.count == kMaxTriangles) std::abort();
        out.edges[static_cast<size_t>(3 * out.count + 0)] = static_cast<int8_t>(loop[static_cast<size_t>(apex)]);
        out.edges[static_cast<size_t>(3 * out.count + 1)] = static_cast<int8_t>(loop[static_cast<size_t>((apex + j) % n)]);
        out.edges[static_cast<size_t>(3 * out.count + 2)] =
            static_cast<int8_t>(loop[static_cast<size_t>((apex + j + 1) % n)]);
        ++out.count;
      }
    }
  }
  return t;
}

const CaseTable& Table() {
  static const CaseTable t = BuildTable();
  return t;
}

// ---- Extraction -------------------------------------------------------------

constexpr int kIso2 = 65;  // iso level 32.5/64, doubled to stay in integers

struct BrickStates {
  // Per brick: -1 unknown, 0 no voxel in the set, 1 all voxels (inside the
  // grid) in it, 2 mixed.
  std::vector<int8_t> state;
  const Volume* vol;
  TissueMask labels;

  int Get(int32_t id) {
    int8_t& s = state[static_cast<size_t>(id)];
    if (s >= 0) return s;
    if (!vol->BrickStored(id)) {
      // All air. With air in the set call it mixed: a brick on the far faces
      // overhangs the grid, and outside voxels are never in the set.
      s = InMask(labels, Tissue::kAir) ? 2 : 0;
      return s;
    }
    std::array<Voxel, kBrickVoxels> v;
    vol->CopyBrick(id, v);
    const Eigen::Vector3i o = vol->BrickCoords(id) * kBrickEdge;
    bool any_in = false, any_out = false;
    for (int z = 0; z < kBrickEdge; ++z) {
      for (int y = 0; y < kBrickEdge; ++y) {
        for (int x = 0; x < kBrickEdge; ++x) {
          const bool inside_grid = vol->InBounds(o + Eigen::Vector3i(x, y, z));
          const bool in = inside_grid && InMask(labels, LabelOf(v[static_cast<size_t>(BrickVoxelOffset(x, y, z))]));
          any_in = any_in || in;
          any_out = any_out || !in;
        }
      }
    }
    s = static_cast<int8_t>(any_in && any_out ? 2 : (any_in ? 1 : 0));
    return s;
  }
};

// The 3×3×3 Sobel gradient of the indicator at footprint voxel c: the
// derivative counterpart of the 1-2-1 smoothing (weights 1-2-1 across,
// −1 0 +1 along the axis), in indicator units per voxel.
Vec3 SobelGradient(const std::vector<uint8_t>& ind, int V, const Eigen::Vector3i& c) {
  static constexpr int kW[3] = {1, 2, 1};
  auto at = [&](int x, int y, int z) {
    return static_cast<int>(ind[static_cast<size_t>(x + V * (y + V * z))]);
  };
  int gx = 0, gy = 0, gz = 0;
  for (int a = -1; a <= 1; ++a) {
    for (int b = -1; b <= 1; ++b) {
      const int w = kW[a + 1] * kW[b + 1];
      gx += w * (at(c.x() + 1, c.y() + a, c.z() + b) - at(c.x() - 1, c.y() + a, c.z() + b));
      gy += w * (at(c.x() + a, c.y() + 1, c.z() + b) - at(c.x() + a, c.y() - 1, c.z() + b));
      gz += w * (at(c.x() + a, c.y() + b, c.z() + 1) - at(c.x() + a, c.y() + b, c.z() - 1));
    }
  }
  return Vec3(gx, gy, gz);
}

int CeilDiv(int a, int b) {  // b > 0
  return a >= 0 ? (a + b - 1) / b : -((-a) / b);
}

void CheckStride(int stride) {
  if (stride < 1 || stride > 16) {
    throw std::invalid_argument("marching cubes: stride_vox = " + std::to_string(stride) + " is outside [1, 16]");
  }
}

TriangleMesh Extract(const Volume& vol, TissueMask labels, int s, const Eigen::Vector3i& a_lo,
                     const Eigen::Vector3i& a_hi, bool with_normals) {
  const CaseTable& table = Table();
  const Eigen::Vector3i dims = vol.dims_vox();
  const double h = vol.voxel_size_m();
  TriangleMesh mesh;
  std::unordered_map<uint64_t, uint32_t> vertex_of;
  BrickStates states{std::vector<int8_t>(static_cast<size_t>(vol.brick_count()), -1), &vol, labels};

  const int B = std::max(2, 16 / s);  // cells per block edge
  const int P = B + 1;                // lattice points per block edge
  const int V = B * s + 3;            // voxels per block edge (footprint)
  std::vector<uint8_t> ind(static_cast<size_t>(V) * V * V);
  std::vector<int> field(static_cast<size_t>(P) * P * P);

  for (int bz = a_lo.z(); bz <= a_hi.z(); bz += B) {
    for (int by = a_lo.y(); by <= a_hi.y(); by += B) {
      for (int bx = a_lo.x(); bx <= a_hi.x(); bx += B) {
        const Eigen::Vector3i a0(bx, by, bz);
        const Eigen::Vector3i nc = (a_hi - a0).array().min(B - 1) + 1;  // cells in this block
        const Eigen::Vector3i v0 = a0 * s - Eigen::Vector3i::Ones();    // footprint start (voxels)
        const Eigen::Vector3i v1 = (a0 + nc) * s + Eigen::Vector3i::Ones();

        // Cull on brick states: a surface needs in and out in the footprint.
        bool has_in = false, has_out = false;
        if ((v0.array() < 0).any() || (v1.array() >= dims.array()).any()) has_out = true;
        const Eigen::Vector3i lo_v = v0.cwiseMax(0), hi_v = v1.cwiseMin(dims - Eigen::Vector3i::Ones());
        if ((lo_v.array() <= hi_v.array()).all()) {
          const Eigen::Vector3i b_lo = lo_v / kBrickEdge, b_hi = hi_v / kBrickEdge;
          for (int z = b_lo.z(); z <= b_hi.z() && !(has_in && has_out); ++z) {
            for (int y = b_lo.y(); y <= b_hi.y() && !(has_in && has_out); ++y) {
              for (int x = b_lo.x(); x <= b_hi.x() && !(has_in && has_out); ++x) {
                const int st = states.Get(vol.BrickId({x, y, z}));
                has_in = has_in || st >= 1;
                has_out = has_out || st == 0 || st == 2;
              }
            }
          }
        }
        if (!(has_in && has_out)) continue;

        // Indicator over the footprint, then the 1-2-1 field at the lattice.
        // Only the footprint of this block's cells (a partial block at the
        // end of a region reads less than V voxels per edge).
        const Eigen::Vector3i ext = nc * s + Eigen::Vector3i::Constant(3);
        for (int z = 0; z < ext.z(); ++z) {
          for (int y = 0; y < ext.y(); ++y) {
            for (int x = 0; x < ext.x(); ++x) {
              const Eigen::Vector3i g = v0 + Eigen::Vector3i(x, y, z);
              const bool in = vol.InBounds(g) && InMask(labels, LabelOf(vol.Get(g)));
              ind[static_cast<size_t>(x + V * (y + V * z))] = in ? 1 : 0;
            }
          }
        }
        static constexpr int kW[3] = {1, 2, 1};
        for (int pz = 0; pz <= nc.z(); ++pz) {
          for (int py = 0; py <= nc.y(); ++py) {
            for (int px = 0; px <= nc.x(); ++px) {
              // Lattice point voxel = a·s; in the footprint: p·s + 1.
              const int cx = px * s + 1, cy = py * s + 1, cz = pz * s + 1;
              int f = 0;
              for (int dz = -1; dz <= 1; ++dz) {
                for (int dy = -1; dy <= 1; ++dy) {
                  const size_t row = static_cast<size_t>(V * ((cy + dy) + V * (cz + dz)));
                  const int w = kW[dz + 1] * kW[dy + 1];
                  f += w * (ind[row + static_cast<size_t>(cx - 1)] + 2 * ind[row + static_cast<size_t>(cx)] +
                            ind[row + static_cast<size_t>(cx + 1)]);
                }
              }
              field[static_cast<size_t>(px + P * (py + P * pz))] = f;
            }
          }
        }

        for (int cz = 0; cz < nc.z(); ++cz) {
          for (int cy = 0; cy < nc.y(); ++cy) {
            for (int cx = 0; cx < nc.x(); ++cx) {
              std::array<int, 8> f;
              int index = 0;
              for (int c = 0; c < 8; ++c) {
                f[static_cast<size_t>(c)] =
                    field[static_cast<size_t>((cx + (c & 1)) + P * ((cy + ((c >> 1) & 1)) + P * (cz + ((c >> 2) & 1))))];
                if (2 * f[static_cast<size_t>(c)] > kIso2) index |= 1 << c;
              }
              const Case& cs = table.cases[static_cast<size_t>(index)];
              if (cs.count == 0) continue;
              const Eigen::Vector3i a = a0 + Eigen::Vector3i(cx, cy, cz);
              std::array<uint32_t, 12> vid;
              vid.fill(UINT32_MAX);
              for (int i = 0; i < 3 * cs.count; ++i) {
                const int e = cs.edges[static_cast<size_t>(i)];
                if (vid[static_cast<size_t>(e)] == UINT32_MAX) {
                  const Edge& E = table.edges[static_cast<size_t>(e)];
                  const Eigen::Vector3i p0 = a + Eigen::Vector3i(E.c0 & 1, (E.c0 >> 1) & 1, (E.c0 >> 2) & 1);
                  const uint64_t key = static_cast<uint64_t>(p0.x() + 1) | (static_cast<uint64_t>(p0.y() + 1) << 20) |
                                       (static_cast<uint64_t>(p0.z() + 1) << 40) |
                                       (static_cast<uint64_t>(E.axis) << 60);
                  auto [it, fresh] = vertex_of.try_emplace(key, static_cast<uint32_t>(mesh.vertices_m.size()));
                  if (fresh) {
                    const double f0 = f[static_cast<size_t>(E.c0)], f1 = f[static_cast<size_t>(E.c1)];
                    const double t = (0.5 * kIso2 - f0) / (f1 - f0);
                    Vec3 q = (p0.cast<double>() * s).array() + 0.5;
                    q[E.axis] += t * s;
                    mesh.vertices_m.push_back(q * h);
                    if (with_normals) {
                      // −∇ of the 1-2-1 field at both lattice ends (a 3×3×3
                      // Sobel of the indicator: the same voxels the field
                      // reads), interpolated like the position.
                      const Eigen::Vector3i l0 = (p0 - a0) * s + Eigen::Vector3i::Ones();
                      Eigen::Vector3i l1 = l0;
                      l1[E.axis] += s;
                      const Vec3 g = (1.0 - t) * SobelGradient(ind, V, l0) + t * SobelGradient(ind, V, l1);
                      const double n = g.norm();
                      mesh.normals.push_back(n > 0.0 ? Vec3(-g / n) : Vec3::Zero());
                    }
                  }
                  vid[static_cast<size_t>(e)] = it->second;
                }
                mesh.indices.push_back(vid[static_cast<size_t>(e)]);
              }
            }
          }
        }
      }
    }
  }
  return mesh;
}

// Number of lattice steps covering the grid: s·A >= dims.
Eigen::Vector3i LatticeEnd(const Volume& vol, int s) {
  const Eigen::Vector3i d = vol.dims_vox();
  return {CeilDiv(d.x(), s), CeilDiv(d.y(), s), CeilDiv(d.z(), s)};
}

}  // namespace

TriangleMesh ExtractSurface(const Volume& volume, TissueMask labels, int stride_vox, bool with_normals) {
  CheckStride(stride_vox);
  return Extract(volume, labels, stride_vox, Eigen::Vector3i::Constant(-1),
                 LatticeEnd(volume, stride_vox) - Eigen::Vector3i::Ones(), with_normals);
}

TriangleMesh ExtractSurfaceInBricks(const Volume& volume, TissueMask labels, int stride_vox,
                                    const Eigen::Vector3i& brick_min, const Eigen::Vector3i& brick_max,
                                    bool with_normals) {
  CheckStride(stride_vox);
  const Eigen::Vector3i nb = volume.brick_dims();
  if ((brick_min.array() < 0).any() || (brick_max.array() >= nb.array()).any() ||
      (brick_min.array() > brick_max.array()).any()) {
    throw std::invalid_argument("ExtractSurfaceInBricks: brick box [(" + std::to_string(brick_min.x()) + ", " +
                                std::to_string(brick_min.y()) + ", " + std::to_string(brick_min.z()) + ") .. (" +
                                std::to_string(brick_max.x()) + ", " + std::to_string(brick_max.y()) + ", " +
                                std::to_string(brick_max.z()) + ")] is empty or outside the brick grid");
  }
  const int s = stride_vox;
  const Eigen::Vector3i end = LatticeEnd(volume, s);
  Eigen::Vector3i lo, hi;
  for (int d = 0; d < 3; ++d) {
    // Cell a belongs to brick floor(max(a·s, 0) / edge).
    lo[d] = brick_min[d] == 0 ? -1 : CeilDiv(kBrickEdge * brick_min[d], s);
    hi[d] = std::min(end[d] - 1, CeilDiv(kBrickEdge * (brick_max[d] + 1), s) - 1);
  }
  if ((lo.array() > hi.array()).any()) return {};
  return Extract(volume, labels, s, lo, hi, with_normals);
}

BrickBox BricksReading(const Volume& volume, int stride_vox, const Eigen::Vector3i& brick) {
  CheckStride(stride_vox);
  // Cells of brick B read voxels up to 8B + 7 + stride + 1, so bricks down
  // to B − 1 − stride/8 can read brick B; cells read at most one voxel
  // below their brick, so only B + 1 above.
  const int below = 1 + stride_vox / kBrickEdge;
  const Eigen::Vector3i last = volume.brick_dims() - Eigen::Vector3i::Ones();
  return {(brick.array() - below).max(0).matrix(), (brick.array() + 1).min(last.array()).matrix()};
}

double MeshArea_m2(const TriangleMesh& mesh) {
  double a = 0.0;
  for (size_t i = 0; i + 2 < mesh.indices.size(); i += 3) {
    const Vec3& p = mesh.vertices_m[mesh.indices[i]];
    const Vec3& q = mesh.vertices_m[mesh.indices[i + 1]];
    const Vec3& r = mesh.vertices_m[mesh.indices[i + 2]];
    a += 0.5 * (q - p).cross(r - p).norm();
  }
  return a;
}

double MeshVolume_m3(const TriangleMesh& mesh) {
  double v = 0.0;
  for (size_t i = 0; i + 2 < mesh.indices.size(); i += 3) {
    const Vec3& p = mesh.vertices_m[mesh.indices[i]];
    const Vec3& q = mesh.vertices_m[mesh.indices[i + 1]];
    const Vec3& r = mesh.vertices_m[mesh.indices[i + 2]];
    v += p.dot(q.cross(r)) / 6.0;
  }
  return v;
}

TriangleMesh Transformed(const TriangleMesh& mesh, const Pose& X) {
  TriangleMesh out;
  out.indices = mesh.indices;
  out.vertices_m.reserve(mesh.vertices_m.size());
  for (const Vec3& p : mesh.vertices_m) out.vertices_m.push_back(X.Apply(p));
  out.normals.reserve(mesh.normals.size());
  for (const Vec3& n : mesh.normals) out.normals.push_back(X.q * n);
  return out;
}

}  // namespace kwsim::volume
