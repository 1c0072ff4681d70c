// kwsim-display's OpenGL 3.3 renderer: the surface chunks in VBOs (one
// buffer pair per chunk and surface, replaced when SurfaceStore rebuilds
// it), one eye of the scene per call into the bound framebuffer, and the
// composition of the eye images into the output (stereo.h).
//
// Per eye, in this order: clear to the background; opaque surfaces (bone,
// then tendon, nerve, vessel unless risk is hidden) and the tool and wires,
// Blinn-Phong lit (a headlight along the view axis plus a fill light from
// the upper left, two-sided so the bore's walls are lit); the translucent
// skin (alpha kPalette.skin_alpha, depth test on, depth writes off, back
// faces then front faces); then, without depth test and unlit, the planned
// axis entry → target as a line and the entry marker as a disc
// (kPalette.entry_marker, radius kPalette.entry_marker_radius_px) centred
// on the entry's pixel (camera.h's formula).
//
// Thread: the thread that owns the GL context (main). Not real-time.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <vector>

#include "client/display/camera.h"
#include "client/display/scene.h"
#include "client/display/stereo.h"
#include "client/display/surface_store.h"
#include "client/gl/window.h"

namespace kwsim::display {

class Renderer {
 public:
  // Requires a current GL 3.3 core context; throws std::runtime_error when a
  // shader does not compile.
  Renderer();
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // Drops every chunk (a new session or attempt).
  void ClearChunks();
  // Replaces the buffers of (chunk_id, surface) with `chunk`'s arrays; an
  // empty chunk removes them.
  void Upload(const ChunkMesh& chunk);
  uint64_t chunks_uploaded() const { return uploads_; }
  size_t chunks_held() const;
  std::array<size_t, kSurfaceCount> triangles() const;  // per Surface, as held now
  // Uploads a mesh from a file (FileMeshes) for DrawList::meshes; returns
  // its id. Vertex normals are the file's, else area-weighted face normals.
  int AddMesh(const mesh::TriangleMesh& mesh);

  // One eye into the bound framebuffer (its viewport already set to the
  // eye's size). Without a camera (nothing to look at yet) it only clears.
  void DrawEye(const EyeView* eye, const DrawList& list, const HideFlags& hide);
  // Writes `out` from the eye images (`right` null for one-eye modes).
  void Compose(StereoMode mode, int interleave_phase, const gl::Framebuffer& left, const gl::Framebuffer* right,
               const gl::Framebuffer& out);

 private:
  struct GpuMesh {
    GLuint vao = 0, vbo = 0, ibo = 0;
    GLsizei index_count = 0;
    size_t triangles = 0;
  };
  static GpuMesh MakeMesh(const float* vertices, size_t vertex_floats, const uint32_t* indices, size_t index_count);
  static void FreeMesh(GpuMesh* m);
  void DrawMesh(const GpuMesh& m, const Eigen::Matrix4f& model, const Eigen::Matrix3f& normal_model, const Rgb& colour,
                float alpha);
  void DrawSurface(Surface s, const Rgb& colour, float alpha, const Eigen::Matrix4f& model, const Eigen::Matrix3f& normal);
  void DrawFlatNdc(const std::vector<float>& ndc_xy, const Rgb& colour);

  GLuint lit_ = 0, flat_ = 0, compose_ = 0;
  struct {
    GLint model, normal_model, view_projection, colour, alpha, eye, head_dir, fill_dir;
  } lit_u_{};
  struct {
    GLint colour;
  } flat_u_{};
  struct {
    GLint left, right, mode, phase, out_size, split;
  } compose_u_{};
  GLuint empty_vao_ = 0;
  GLuint flat_vao_ = 0, flat_vbo_ = 0;
  GpuMesh cylinder_, box_;
  std::vector<GpuMesh> file_meshes_;
  std::array<std::map<int32_t, GpuMesh>, kSurfaceCount> chunks_;
  uint64_t uploads_ = 0;
};

}  // namespace kwsim::display
