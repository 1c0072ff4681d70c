// common/mesh: STL (ASCII, binary), OBJ and PLY files written here by hand
// load with the triangles they hold, in metres, with units and axes applied
// as stated; bad files are refused with the file and the fault named.
#include "common/mesh/mesh_io.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <string>

#include "tests/common/mesh/mesh_files.h"

// assimp 5.2's ASCII STL reader leaks its half-built scene (about 2.4 KiB)
// when it throws on a malformed file (the "garbage.stl" case below): that is
// assimp's, suppressed in deploy/lsan.supp for the ASan run.

namespace kwsim::mesh {
namespace {

using testing::AsciiStl;
using testing::BinaryStl;
using testing::TempDir;
using testing::Tri;
using testing::WriteText;

// One right triangle, legs 10 mm along x and y, at height 5 (file units).
const Tri kTri{{{0, 0, 5}, {10, 0, 5}, {0, 10, 5}}};

void ExpectVertex(const TriangleMesh& m, size_t triangle, int corner, const Vec3& expected_m) {
  const Vec3 v = m.vertices_m[m.indices[3 * triangle + corner]];
  EXPECT_NEAR((v - expected_m).norm(), 0.0, 1e-9) << "triangle " << triangle << " corner " << corner << ": "
                                                  << v.transpose() << " vs " << expected_m.transpose();
}

// Expects LoadMeshFile to throw a message naming the file and containing `what`.
void ExpectRefused(const std::string& path, const std::string& what, const MeshImportOptions& o = {}) {
  try {
    LoadMeshFile(path, o);
    ADD_FAILURE() << path << " loaded; expected an error containing '" << what << "'";
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("mesh file '" + path + "'"), std::string::npos) << msg;
    EXPECT_NE(msg.find(what), std::string::npos) << msg;
  }
}

TEST(MeshIo, AsciiStlInMillimetresByDefault) {
  TempDir dir("ascii");
  const auto path = WriteText(dir.File("tri.stl"), AsciiStl({kTri}));
  const TriangleMesh m = LoadMeshFile(path);
  ASSERT_EQ(m.triangle_count(), 1u);
  ExpectVertex(m, 0, 0, Vec3(0, 0, 0.005));
  ExpectVertex(m, 0, 1, Vec3(0.010, 0, 0.005));
  ExpectVertex(m, 0, 2, Vec3(0, 0.010, 0.005));
  EXPECT_EQ(m.source, path);
  // "facet normal 0 0 0": no trustworthy normals, none kept.
  EXPECT_TRUE(m.normals.empty());
}

TEST(MeshIo, BinaryStlKeepsWindingAndTwoTriangles) {
  TempDir dir("binary");
  const Tri second{{{10, 0, 5}, {10, 10, 5}, {0, 10, 5}}};
  const auto path = WriteText(dir.File("two.STL"), BinaryStl({kTri, second}));
  const TriangleMesh m = LoadMeshFile(path);
  ASSERT_EQ(m.triangle_count(), 2u);
  ExpectVertex(m, 1, 0, Vec3(0.010, 0, 0.005));
  ExpectVertex(m, 1, 1, Vec3(0.010, 0.010, 0.005));
  ExpectVertex(m, 1, 2, Vec3(0, 0.010, 0.005));
  // Wound counter-clockwise seen from +z, as written.
  const Vec3 a = m.vertices_m[m.indices[0]], b = m.vertices_m[m.indices[1]], c = m.vertices_m[m.indices[2]];
  EXPECT_GT((b - a).cross(c - a).z(), 0.0);
}

TEST(MeshIo, UnitsScaleAsStated) {
  TempDir dir("units");
  const auto path = WriteText(dir.File("tri.stl"), AsciiStl({kTri}));
  MeshImportOptions o;
  o.metres_per_unit = MetresPerUnit("m");
  ExpectVertex(LoadMeshFile(path, o), 0, 1, Vec3(10, 0, 5));
  o.metres_per_unit = MetresPerUnit("cm");
  ExpectVertex(LoadMeshFile(path, o), 0, 1, Vec3(0.10, 0, 0.05));
  o.metres_per_unit = MetresPerUnit("in");
  ExpectVertex(LoadMeshFile(path, o), 0, 1, Vec3(0.254, 0, 0.127));
  EXPECT_DOUBLE_EQ(MetresPerUnit("mm"), 1e-3);
  EXPECT_DOUBLE_EQ(MetresPerUnit("um"), 1e-6);
  EXPECT_THROW(MetresPerUnit("furlong"), std::invalid_argument);
}

TEST(MeshIo, ObjQuadIsTwoTrianglesAndYUpTurnsToZUp) {
  TempDir dir("obj");
  // A unit square in the file's x-z plane (Y-up tools: a floor), a quad.
  const auto path = WriteText(dir.File("quad.obj"),
                              "# quad\nv 0 2 0\nv 10 2 0\nv 10 2 -10\nv 0 2 -10\nvn 0 1 0\nf 1//1 2//1 3//1 4//1\n");
  MeshImportOptions o;
  o.R_axes = AxesFromName("y_up");
  const TriangleMesh m = LoadMeshFile(path, o);
  ASSERT_EQ(m.triangle_count(), 2u);
  // y_up: ours = (x, -z, y) of the file's: file (10, 2, -10) mm → (10, 10, 2) mm.
  bool found = false;
  for (const Vec3& v : m.vertices_m) found = found || (v - Vec3(0.010, 0.010, 0.002)).norm() < 1e-9;
  EXPECT_TRUE(found);
  for (const Vec3& v : m.vertices_m) EXPECT_NEAR(v.z(), 0.002, 1e-9);
  // The file normal +y is our +z.
  ASSERT_EQ(m.normals.size(), m.vertices_m.size());
  for (const Vec3& n : m.normals) EXPECT_NEAR((n - Vec3::UnitZ()).norm(), 0.0, 1e-6);
}

TEST(MeshIo, SignedPermutationAndMatrixAxes) {
  const Mat3 R = AxesFromName("y,-x,z");  // ours x = file y, ours y = −file x: 90° about z
  EXPECT_NEAR((R * Vec3(1, 0, 0) - Vec3(0, -1, 0)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((R * Vec3(0, 1, 0) - Vec3(1, 0, 0)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((AxesFromName("y_up") * Vec3(0, 0, 1) - Vec3(0, -1, 0)).norm(), 0.0, 1e-12);
  EXPECT_THROW(AxesFromName("x,y,-z"), std::invalid_argument);  // a mirror
  EXPECT_THROW(AxesFromName("x,x,z"), std::invalid_argument);
  EXPECT_THROW(AxesFromName("x,y"), std::invalid_argument);
  EXPECT_THROW(AxesFromName("up"), std::invalid_argument);
  Mat3 shear = Mat3::Identity();
  shear(0, 1) = 0.1;
  EXPECT_THROW(AxesFromMatrix(shear), std::invalid_argument);
}

TEST(MeshIo, AsciiPly) {
  TempDir dir("ply");
  const auto path = WriteText(dir.File("tri.ply"),
                              "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                              "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                              "0 0 5\n10 0 5\n0 10 5\n3 0 1 2\n");
  const TriangleMesh m = LoadMeshFile(path);
  ASSERT_EQ(m.triangle_count(), 1u);
  ExpectVertex(m, 0, 2, Vec3(0, 0.010, 0.005));
}

TEST(MeshIo, BadFilesAreNamedWithTheirFault) {
  TempDir dir("bad");
  ExpectRefused(dir.File("missing.stl"), "no such file");
  ExpectRefused(WriteText(dir.File("empty.obj"), ""), "empty file");
  ExpectRefused(WriteText(dir.File("mesh.dae"), "<COLLADA/>"), "unsupported extension '.dae'");
  // A binary STL header claiming 2^31 triangles in a 134-byte file: refused
  // on the header, before anything is sized by it.
  ExpectRefused(WriteText(dir.File("huge.stl"), BinaryStl({kTri}, 2147483648LL)),
                "claims 2147483648 triangles, more than the bound of 2000000");
  ExpectRefused(WriteText(dir.File("short.stl"), BinaryStl({kTri}, 2)), "but the file has 134 bytes");
  ExpectRefused(WriteText(dir.File("tiny.stl"), "abc"), "shorter than its 84-byte header");
  ExpectRefused(WriteText(dir.File("huge.ply"),
                          "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                          "property float z\nelement face 1000000000000\nproperty list uchar int vertex_indices\n"
                          "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"),
                "claims 1000000000000 face elements");
  ExpectRefused(WriteText(dir.File("noend.ply"), "ply\nformat ascii 1.0\nelement vertex 3\n"), "without end_header");
  ExpectRefused(WriteText(dir.File("lines.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2\nl 2 3\n"), "no triangles");
  ExpectRefused(WriteText(dir.File("nan.obj"), "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n"), "vertex 1 is not finite");
  ExpectRefused(WriteText(dir.File("garbage.ply"), "this is not a ply file at all\n"), "without end_header");
  ExpectRefused(WriteText(dir.File("garbage.stl"), "solid x\n facet normal 0 0 0\n outer loop\n vertex 0 0 zz\n"),
                "cannot parse");
  // The triangle bound holds for OBJ (counted after the import).
  MeshImportOptions small;
  small.max_triangles = 1;
  ExpectRefused(WriteText(dir.File("quad.obj"), "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n"),
                "2 triangles, more than the bound of 1", small);
  // A binary STL of the right size whose count is over the bound: refused
  // on the header too.
  ExpectRefused(WriteText(dir.File("two.stl"), BinaryStl({kTri, kTri})), "claims 2 triangles, more than the bound of 1",
                small);
  MeshImportOptions tiny_file;
  tiny_file.max_file_bytes = 10;
  ExpectRefused(WriteText(dir.File("big.stl"), AsciiStl({kTri})), "more than the bound of 10", tiny_file);
}

}  // namespace
}  // namespace kwsim::mesh
