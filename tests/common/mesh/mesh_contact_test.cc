// Meshes read from STL (ASCII and binary), OBJ and PLY collide in the
// server's Bullet contact world where their triangles are: a K-wire probe
// whose collision end stops 0.1 mm short of a known triangle does not
// touch; pressed 1 mm past it, it touches, with the contact point on the
// triangle where the probe's axis meets it and the triangle's normal;
// beside the triangle (outside its edges) nothing is touched. Units and an
// axis swap move the triangle as stated.
//
// Probe: a 60 mm wire of 0.8 mm diameter, tip exclusion 1 mm, so its
// collision shape ends Lc = 59 mm from the control point along the wire
// (tests/server/contact/world_test.cc uses the same geometry). Frictionless,
// coupling stiffness K = 2000 N/m (ContactModel default): pressed δ = 1 mm
// past the surface, the coupling pushes back K·δ = 2 N along the normal.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "common/mesh/mesh_io.h"
#include "server/contact/contact_world.h"
#include "tests/common/mesh/mesh_files.h"

namespace kwsim::mesh {
namespace {

using contact::ContactModel;
using contact::ContactOutput;
using contact::ContactWorld;
using testing::TempDir;
using testing::Tri;
using testing::WriteText;

constexpr double kL = 0.06, kD = 0.8e-3, kDt = 1e-3;

// Legs 20 (file units) along x and y at height 5, counter-clockwise seen
// from +z: in mm, the triangle (0,0,5) (20,0,5) (0,20,5) mm, normal +z.
const Tri kTri{{{0, 0, 5}, {20, 0, 5}, {0, 20, 5}}};

std::string PlyText() {
  return "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
         "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 5\n20 0 5\n0 20 5\n3 0 1 2\n";
}

struct ProbeResult {
  ContactOutput short_of, pressed;
};

// The wire along `dir` (unit) with its collision end on the line through
// p_target_m: from 5 mm short, to 0.1 mm short (held), to 1 mm past (held).
ProbeResult Probe(const TriangleMesh& mesh, const Vec3& p_target_m, const Vec3& dir) {
  ContactModel m;
  m.friction = 0.0;
  ContactWorld w(m, kL, kD);
  w.AddMesh(contact::TriangleMeshView{mesh.vertices_m.data(), mesh.vertices_m.size(), mesh.indices.data(),
                                      mesh.indices.size()},
            Pose{}, mesh.source);
  const double Lc = kL - m.tip_exclusion_m;
  const Quat q = Quat::FromTwoVectors(Vec3::UnitZ(), dir);
  auto at = [&](double gap_m) { return Pose{p_target_m - dir * (Lc + gap_m), q}; };
  auto drive = [&](const Pose& from, const Pose& to, int ticks) {
    ContactOutput out;
    for (int k = 1; k <= ticks; ++k) out = w.Step(contact::InterpolatePose(from, to, double(k) / ticks), Twist{}, kDt);
    for (int k = 0; k < 100; ++k) out = w.Step(to, Twist{}, kDt);
    return out;
  };
  w.Reset(at(5e-3));
  ProbeResult r;
  r.short_of = drive(at(5e-3), at(0.1e-3), 50);
  r.pressed = drive(at(0.1e-3), at(-1e-3), 50);
  return r;
}

void ExpectTouchAt(const ProbeResult& r, const Vec3& p_expected_m, const Vec3& n_expected) {
  EXPECT_FALSE(r.short_of.in_contact);
  EXPECT_EQ(r.short_of.coupling_wrench.force_N, Vec3::Zero());
  ASSERT_TRUE(r.pressed.in_contact);
  EXPECT_NEAR((r.pressed.p_W_contact_m - p_expected_m).norm(), 0.0, 0.05e-3)
      << "contact at " << r.pressed.p_W_contact_m.transpose() * 1e3 << " mm, expected " << p_expected_m.transpose() * 1e3;
  EXPECT_GT(r.pressed.n_W_contact.dot(n_expected), 0.999) << r.pressed.n_W_contact.transpose();
  // K δ = 2000 N/m × 1 mm along the normal.
  EXPECT_NEAR(r.pressed.coupling_wrench.force_N.dot(n_expected), 2.0, 0.02);
  EXPECT_NEAR((r.pressed.coupling_wrench.force_N - 2.0 * n_expected).norm(), 0.0, 0.02);
}

class MeshFileContact : public ::testing::TestWithParam<std::string> {};

TEST_P(MeshFileContact, CollidesWhereItsTriangleIs) {
  TempDir dir("contact");
  const std::string format = GetParam();
  std::string path;
  if (format == "ascii_stl") path = WriteText(dir.File("tri.stl"), testing::AsciiStl({kTri}));
  if (format == "binary_stl") path = WriteText(dir.File("tri.stl"), testing::BinaryStl({kTri}));
  if (format == "obj") path = WriteText(dir.File("tri.obj"), "v 0 0 5\nv 20 0 5\nv 0 20 5\nf 1 2 3\n");
  if (format == "ply") path = WriteText(dir.File("tri.ply"), PlyText());
  const TriangleMesh mesh = LoadMeshFile(path);  // mm, z up
  ASSERT_EQ(mesh.triangle_count(), 1u);
  // Straight down onto (5, 5) mm: inside the triangle (5 + 5 < 20).
  ExpectTouchAt(Probe(mesh, Vec3(5e-3, 5e-3, 5e-3), -Vec3::UnitZ()), Vec3(5e-3, 5e-3, 5e-3), Vec3::UnitZ());
  // Beside it, over (15, 15) mm (15 + 15 > 20, past the hypotenuse), pressed
  // to the same depth: nothing there.
  const ProbeResult beside = Probe(mesh, Vec3(15e-3, 15e-3, 5e-3), -Vec3::UnitZ());
  EXPECT_FALSE(beside.short_of.in_contact);
  EXPECT_FALSE(beside.pressed.in_contact);
  EXPECT_EQ(beside.pressed.coupling_wrench.force_N, Vec3::Zero());
}

INSTANTIATE_TEST_SUITE_P(Formats, MeshFileContact, ::testing::Values("ascii_stl", "binary_stl", "obj", "ply"));

TEST(MeshFileContact, CentimetresPutTheTriangleTenTimesFarther) {
  TempDir dir("units");
  const auto path = WriteText(dir.File("tri.stl"), testing::AsciiStl({kTri}));
  MeshImportOptions cm;
  cm.metres_per_unit = MetresPerUnit("cm");
  // In cm the triangle is (0,0,50) (200,0,50) (0,200,50) mm: the probe over
  // (50, 50) mm meets it at z = 50 mm ...
  ExpectTouchAt(Probe(LoadMeshFile(path, cm), Vec3(0.05, 0.05, 0.05), -Vec3::UnitZ()), Vec3(0.05, 0.05, 0.05),
                Vec3::UnitZ());
  // ... where the same file read in mm has nothing (50 + 50 > 20).
  const ProbeResult mm = Probe(LoadMeshFile(path), Vec3(0.05, 0.05, 0.05), -Vec3::UnitZ());
  EXPECT_FALSE(mm.pressed.in_contact);
}

TEST(MeshFileContact, YUpAxesStandTheTriangleUp) {
  TempDir dir("axes");
  const auto path = WriteText(dir.File("tri.obj"), "v 0 0 5\nv 20 0 5\nv 0 20 5\nf 1 2 3\n");
  MeshImportOptions y_up;
  y_up.R_axes = AxesFromName("y_up");
  const TriangleMesh mesh = LoadMeshFile(path, y_up);
  // ours = (x, −z, y) of the file's: (0,−5,0) (20,−5,0) (0,−5,20) mm, in the
  // plane y = −5 mm, its normal (file +z) now −y. A wire coming along +y
  // at x = 5, z = 5 mm meets it at (5, −5, 5) mm ...
  ExpectTouchAt(Probe(mesh, Vec3(5e-3, -5e-3, 5e-3), Vec3::UnitY()), Vec3(5e-3, -5e-3, 5e-3), -Vec3::UnitY());
  // ... and the z-up place of the triangle is empty.
  EXPECT_FALSE(Probe(mesh, Vec3(5e-3, 5e-3, 5e-3), -Vec3::UnitZ()).pressed.in_contact);
}

}  // namespace
}  // namespace kwsim::mesh
