#include "client/display/renderer.h"

#include <cmath>
#include <stdexcept>

#include <Eigen/Geometry>

namespace kwsim::display {
namespace {

const char* kLitVertex = R"glsl(#version 330 core
layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_normal;
uniform mat4 u_model;
uniform mat3 u_normal_model;
uniform mat4 u_view_projection;
out vec3 v_position_W;
out vec3 v_normal_W;
void main() {
  vec4 p = u_model * vec4(a_position, 1.0);
  v_position_W = p.xyz;
  v_normal_W = u_normal_model * a_normal;
  gl_Position = u_view_projection * p;
}
)glsl";

// Blinn-Phong, two-sided: a headlight along the view axis and a fill light.
const char* kLitFragment = R"glsl(#version 330 core
in vec3 v_position_W;
in vec3 v_normal_W;
uniform vec3 u_colour;
uniform float u_alpha;
uniform vec3 u_eye_W;
uniform vec3 u_head_dir_W;
uniform vec3 u_fill_dir_W;
out vec4 o_colour;
void main() {
  vec3 v = normalize(u_eye_W - v_position_W);
  float len = length(v_normal_W);
  vec3 n = len > 1e-6 ? v_normal_W / len : v;
  if (!gl_FrontFacing) n = -n;
  vec3 l1 = -u_head_dir_W;
  vec3 l2 = -u_fill_dir_W;
  // At most 1 in all (no washed-out white where both lights meet).
  float diffuse = 0.12 + 0.62 * max(dot(n, l1), 0.0) + 0.26 * max(dot(n, l2), 0.0);
  float specular = 0.15 * pow(max(dot(n, normalize(l1 + v)), 0.0), 32.0);
  o_colour = vec4(min(u_colour * diffuse + vec3(specular), vec3(1.0)), u_alpha);
}
)glsl";

const char* kFlatVertex = R"glsl(#version 330 core
layout(location = 0) in vec2 a_ndc;
void main() { gl_Position = vec4(a_ndc, 0.0, 1.0); }
)glsl";

const char* kFlatFragment = R"glsl(#version 330 core
uniform vec3 u_colour;
out vec4 o_colour;
void main() { o_colour = vec4(u_colour, 1.0); }
)glsl";

// A triangle covering the viewport; texelFetch copies texels exactly.
const char* kComposeVertex = R"glsl(#version 330 core
void main() {
  vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
  gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
)glsl";

// Modes as StereoMode's ordinals. GL's y counts from the bottom; `row` is
// the output row from the top (stereo.h).
const char* kComposeFragment = R"glsl(#version 330 core
uniform sampler2D u_left;
uniform sampler2D u_right;
uniform int u_mode;
uniform int u_phase;
uniform ivec2 u_out_size;
uniform ivec2 u_split;
out vec4 o_colour;
void main() {
  ivec2 p = ivec2(gl_FragCoord.xy);
  int row = u_out_size.y - 1 - p.y;
  vec4 c;
  if (u_mode == 3) {
    c = p.x < u_split.x ? texelFetch(u_left, p, 0) : texelFetch(u_right, ivec2(p.x - u_split.x, p.y), 0);
  } else if (u_mode == 4) {
    int bottom = u_out_size.y - u_split.y;
    c = p.y >= bottom ? texelFetch(u_left, ivec2(p.x, p.y - bottom), 0) : texelFetch(u_right, p, 0);
  } else if (u_mode == 5) {
    c = vec4(texelFetch(u_left, p, 0).r, texelFetch(u_right, p, 0).gb, 1.0);
  } else if (u_mode == 6) {
    c = (p.x + u_phase) % 2 == 0 ? texelFetch(u_left, p, 0) : texelFetch(u_right, p, 0);
  } else if (u_mode == 7) {
    c = (row + u_phase) % 2 == 0 ? texelFetch(u_left, p, 0) : texelFetch(u_right, p, 0);
  } else {
    c = texelFetch(u_left, p, 0);
  }
  o_colour = vec4(c.rgb, 1.0);
}
)glsl";

static_assert(static_cast<int>(StereoMode::kSideBySide) == 3 && static_cast<int>(StereoMode::kTopBottom) == 4 &&
                  static_cast<int>(StereoMode::kAnaglyph) == 5 && static_cast<int>(StereoMode::kColumns) == 6 &&
                  static_cast<int>(StereoMode::kRows) == 7,
              "the composition shader numbers the modes as StereoMode");

// Unit cylinder: radius 1 about z, z ∈ [0, 1], with caps; x y z nx ny nz.
void UnitCylinder(std::vector<float>* v, std::vector<uint32_t>* idx) {
  constexpr int kSegments = 24;
  auto vertex = [&](float x, float y, float z, float nx, float ny, float nz) {
    v->insert(v->end(), {x, y, z, nx, ny, nz});
    return static_cast<uint32_t>(v->size() / 6 - 1);
  };
  for (int i = 0; i < kSegments; ++i) {
    const double a0 = 2 * M_PI * i / kSegments, a1 = 2 * M_PI * (i + 1) / kSegments;
    const float c0 = static_cast<float>(std::cos(a0)), s0 = static_cast<float>(std::sin(a0));
    const float c1 = static_cast<float>(std::cos(a1)), s1 = static_cast<float>(std::sin(a1));
    const uint32_t b0 = vertex(c0, s0, 0, c0, s0, 0), b1 = vertex(c1, s1, 0, c1, s1, 0);
    const uint32_t t0 = vertex(c0, s0, 1, c0, s0, 0), t1 = vertex(c1, s1, 1, c1, s1, 0);
    idx->insert(idx->end(), {b0, b1, t1, b0, t1, t0});
    const uint32_t cb = vertex(0, 0, 0, 0, 0, -1), cb0 = vertex(c0, s0, 0, 0, 0, -1), cb1 = vertex(c1, s1, 0, 0, 0, -1);
    idx->insert(idx->end(), {cb, cb1, cb0});
    const uint32_t ct = vertex(0, 0, 1, 0, 0, 1), ct0 = vertex(c0, s0, 1, 0, 0, 1), ct1 = vertex(c1, s1, 1, 0, 0, 1);
    idx->insert(idx->end(), {ct, ct0, ct1});
  }
}

// Unit box [−1, 1]³ with face normals.
void UnitBox(std::vector<float>* v, std::vector<uint32_t>* idx) {
  for (int axis = 0; axis < 3; ++axis)
    for (int sign = -1; sign <= 1; sign += 2) {
      Eigen::Vector3f n = Eigen::Vector3f::Zero();
      n[axis] = static_cast<float>(sign);
      const Eigen::Vector3f a = Eigen::Vector3f::Unit((axis + 1) % 3), b = Eigen::Vector3f::Unit((axis + 2) % 3);
      const uint32_t base = static_cast<uint32_t>(v->size() / 6);
      for (const auto& [s, t] : {std::pair{-1.f, -1.f}, {1.f, -1.f}, {1.f, 1.f}, {-1.f, 1.f}}) {
        const Eigen::Vector3f p = n + s * a + t * b;
        v->insert(v->end(), {p.x(), p.y(), p.z(), n.x(), n.y(), n.z()});
      }
      if (sign > 0) idx->insert(idx->end(), {base, base + 1, base + 2, base, base + 2, base + 3});
      else idx->insert(idx->end(), {base, base + 2, base + 1, base, base + 3, base + 2});
    }
}

Eigen::Matrix4f ToFloat(const Mat4& m) { return m.cast<float>(); }

Eigen::Matrix4f PoseMatrix(const Pose& X, const Vec3& scale) {
  Mat4 m = Mat4::Identity();
  m.block<3, 3>(0, 0) = X.q.toRotationMatrix() * scale.asDiagonal();
  m.block<3, 1>(0, 3) = X.p_m;
  return m.cast<float>();
}
Eigen::Matrix3f NormalMatrix(const Pose& X, const Vec3& scale) {
  return (X.q.toRotationMatrix() * scale.cwiseInverse().asDiagonal()).cast<float>();
}

}  // namespace

Renderer::Renderer() {
  lit_ = gl::CompileProgram(kLitVertex, kLitFragment, "display lit program");
  flat_ = gl::CompileProgram(kFlatVertex, kFlatFragment, "display flat program");
  compose_ = gl::CompileProgram(kComposeVertex, kComposeFragment, "display composition program");
  lit_u_ = {glGetUniformLocation(lit_, "u_model"),     glGetUniformLocation(lit_, "u_normal_model"),
            glGetUniformLocation(lit_, "u_view_projection"), glGetUniformLocation(lit_, "u_colour"),
            glGetUniformLocation(lit_, "u_alpha"),     glGetUniformLocation(lit_, "u_eye_W"),
            glGetUniformLocation(lit_, "u_head_dir_W"), glGetUniformLocation(lit_, "u_fill_dir_W")};
  flat_u_ = {glGetUniformLocation(flat_, "u_colour")};
  compose_u_ = {glGetUniformLocation(compose_, "u_left"),     glGetUniformLocation(compose_, "u_right"),
                glGetUniformLocation(compose_, "u_mode"),     glGetUniformLocation(compose_, "u_phase"),
                glGetUniformLocation(compose_, "u_out_size"), glGetUniformLocation(compose_, "u_split")};
  glGenVertexArrays(1, &empty_vao_);
  glGenVertexArrays(1, &flat_vao_);
  glGenBuffers(1, &flat_vbo_);
  glBindVertexArray(flat_vao_);
  glBindBuffer(GL_ARRAY_BUFFER, flat_vbo_);
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 2, GL_FLOAT, GL_FALSE, 2 * sizeof(float), nullptr);
  glBindVertexArray(0);
  std::vector<float> v;
  std::vector<uint32_t> idx;
  UnitCylinder(&v, &idx);
  cylinder_ = MakeMesh(v.data(), v.size(), idx.data(), idx.size());
  v.clear();
  idx.clear();
  UnitBox(&v, &idx);
  box_ = MakeMesh(v.data(), v.size(), idx.data(), idx.size());
}

Renderer::~Renderer() {
  ClearChunks();
  FreeMesh(&cylinder_);
  FreeMesh(&box_);
  for (GpuMesh& m : file_meshes_) FreeMesh(&m);
  glDeleteBuffers(1, &flat_vbo_);
  glDeleteVertexArrays(1, &flat_vao_);
  glDeleteVertexArrays(1, &empty_vao_);
  glDeleteProgram(lit_);
  glDeleteProgram(flat_);
  glDeleteProgram(compose_);
}

Renderer::GpuMesh Renderer::MakeMesh(const float* vertices, size_t vertex_floats, const uint32_t* indices,
                                     size_t index_count) {
  GpuMesh m;
  glGenVertexArrays(1, &m.vao);
  glGenBuffers(1, &m.vbo);
  glGenBuffers(1, &m.ibo);
  glBindVertexArray(m.vao);
  glBindBuffer(GL_ARRAY_BUFFER, m.vbo);
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(vertex_floats * sizeof(float)), vertices, GL_STATIC_DRAW);
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, m.ibo);
  glBufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(index_count * sizeof(uint32_t)), indices, GL_STATIC_DRAW);
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float), nullptr);
  glEnableVertexAttribArray(1);
  glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float), reinterpret_cast<const void*>(3 * sizeof(float)));
  glBindVertexArray(0);
  m.index_count = static_cast<GLsizei>(index_count);
  m.triangles = index_count / 3;
  return m;
}

void Renderer::FreeMesh(GpuMesh* m) {
  if (m->ibo) glDeleteBuffers(1, &m->ibo);
  if (m->vbo) glDeleteBuffers(1, &m->vbo);
  if (m->vao) glDeleteVertexArrays(1, &m->vao);
  *m = {};
}

int Renderer::AddMesh(const mesh::TriangleMesh& mesh) {
  const size_t n = mesh.vertices_m.size();
  std::vector<Vec3> normals = mesh.normals;
  if (normals.size() != n) {
    normals.assign(n, Vec3::Zero());
    for (size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
      const uint32_t a = mesh.indices[t], b = mesh.indices[t + 1], c = mesh.indices[t + 2];
      const Vec3 face = (mesh.vertices_m[b] - mesh.vertices_m[a]).cross(mesh.vertices_m[c] - mesh.vertices_m[a]);
      for (uint32_t i : {a, b, c}) normals[i] += face;  // |face| = twice the area: area-weighted
    }
  }
  std::vector<float> v;
  v.reserve(6 * n);
  for (size_t i = 0; i < n; ++i) {
    const Vec3 nrm = normals[i].norm() > 0 ? Vec3(normals[i].normalized()) : Vec3::UnitZ();
    for (int k = 0; k < 3; ++k) v.push_back(static_cast<float>(mesh.vertices_m[i][k]));
    for (int k = 0; k < 3; ++k) v.push_back(static_cast<float>(nrm[k]));
  }
  file_meshes_.push_back(MakeMesh(v.data(), v.size(), mesh.indices.data(), mesh.indices.size()));
  return static_cast<int>(file_meshes_.size()) - 1;
}

void Renderer::ClearChunks() {
  for (auto& surface : chunks_) {
    for (auto& [id, mesh] : surface) FreeMesh(&mesh);
    surface.clear();
  }
}

void Renderer::Upload(const ChunkMesh& chunk) {
  auto& surface = chunks_[static_cast<size_t>(chunk.surface)];
  ++uploads_;
  auto it = surface.find(chunk.chunk_id);
  if (it != surface.end()) {
    FreeMesh(&it->second);
    surface.erase(it);
  }
  if (chunk.vertices.empty() || chunk.indices.empty()) return;
  surface[chunk.chunk_id] = MakeMesh(chunk.vertices.data(), chunk.vertices.size(), chunk.indices.data(), chunk.indices.size());
}

size_t Renderer::chunks_held() const {
  size_t n = 0;
  for (const auto& s : chunks_) n += s.size();
  return n;
}

std::array<size_t, kSurfaceCount> Renderer::triangles() const {
  std::array<size_t, kSurfaceCount> t{};
  for (int s = 0; s < kSurfaceCount; ++s)
    for (const auto& [id, m] : chunks_[static_cast<size_t>(s)]) t[static_cast<size_t>(s)] += m.triangles;
  return t;
}

void Renderer::DrawMesh(const GpuMesh& m, const Eigen::Matrix4f& model, const Eigen::Matrix3f& normal_model,
                        const Rgb& colour, float alpha) {
  glUniformMatrix4fv(lit_u_.model, 1, GL_FALSE, model.data());
  glUniformMatrix3fv(lit_u_.normal_model, 1, GL_FALSE, normal_model.data());
  glUniform3f(lit_u_.colour, colour.r, colour.g, colour.b);
  glUniform1f(lit_u_.alpha, alpha);
  glBindVertexArray(m.vao);
  glDrawElements(GL_TRIANGLES, m.index_count, GL_UNSIGNED_INT, nullptr);
}

void Renderer::DrawSurface(Surface s, const Rgb& colour, float alpha, const Eigen::Matrix4f& model,
                           const Eigen::Matrix3f& normal) {
  for (const auto& [id, m] : chunks_[static_cast<size_t>(s)]) DrawMesh(m, model, normal, colour, alpha);
}

void Renderer::DrawFlatNdc(const std::vector<float>& ndc_xy, const Rgb& colour) {
  if (ndc_xy.empty()) return;
  glUseProgram(flat_);
  glUniform3f(flat_u_.colour, colour.r, colour.g, colour.b);
  glBindVertexArray(flat_vao_);
  glBindBuffer(GL_ARRAY_BUFFER, flat_vbo_);
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(ndc_xy.size() * sizeof(float)), ndc_xy.data(), GL_STREAM_DRAW);
  glDrawArrays(GL_TRIANGLES, 0, static_cast<GLsizei>(ndc_xy.size() / 2));
}

void Renderer::DrawEye(const EyeView* eye, const DrawList& list, const HideFlags& hide) {
  const Rgb bg = kPalette.background;
  glDisable(GL_SCISSOR_TEST);
  glDisable(GL_BLEND);
  glDepthMask(GL_TRUE);
  glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
  glClearColor(bg.r, bg.g, bg.b, 1.0f);
  glClearDepth(1.0);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  if (!eye) return;

  const Eigen::Matrix4f vp = ToFloat(eye->projection * eye->view);
  // Lights in world, fixed to the camera: the headlight along the view axis,
  // the fill from the upper left (view rows of `view` are r, u, −f).
  const Vec3 r = eye->view.block<1, 3>(0, 0).transpose(), u = eye->view.block<1, 3>(1, 0).transpose();
  const Vec3 f = eye->forward_W;
  const Vec3 fill = (f + 0.6 * r - 0.8 * u).normalized();
  glUseProgram(lit_);
  glUniformMatrix4fv(lit_u_.view_projection, 1, GL_FALSE, vp.data());
  glUniform3f(lit_u_.eye, static_cast<float>(eye->position_W.x()), static_cast<float>(eye->position_W.y()),
              static_cast<float>(eye->position_W.z()));
  glUniform3f(lit_u_.head_dir, static_cast<float>(f.x()), static_cast<float>(f.y()), static_cast<float>(f.z()));
  glUniform3f(lit_u_.fill_dir, static_cast<float>(fill.x()), static_cast<float>(fill.y()), static_cast<float>(fill.z()));

  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  glDisable(GL_CULL_FACE);
  glFrontFace(GL_CCW);
  const Eigen::Matrix4f volume_model = PoseMatrix(list.X_WV, Vec3::Ones());
  const Eigen::Matrix3f volume_normal = NormalMatrix(list.X_WV, Vec3::Ones());
  if (list.volume) {
    DrawSurface(Surface::kBone, kPalette.bone, 1.0f, volume_model, volume_normal);
    if (!hide.risk) {
      DrawSurface(Surface::kTendon, kPalette.tendon, 1.0f, volume_model, volume_normal);
      DrawSurface(Surface::kNerve, kPalette.nerve, 1.0f, volume_model, volume_normal);
      DrawSurface(Surface::kVessel, kPalette.vessel, 1.0f, volume_model, volume_normal);
    }
  }
  for (const Cylinder& c : list.cylinders) {
    const Vec3 axis = c.b_W - c.a_W;
    const double length = axis.norm();
    if (!(length > 1e-9) || !(c.radius_m > 0.0)) continue;
    const Pose X{c.a_W, Quat::FromTwoVectors(Vec3::UnitZ(), axis / length)};
    const Vec3 scale(c.radius_m, c.radius_m, length);
    DrawMesh(cylinder_, PoseMatrix(X, scale), NormalMatrix(X, scale), c.colour, 1.0f);
  }
  for (const Box& b : list.boxes) DrawMesh(box_, PoseMatrix(b.X_W, b.half_extents_m), NormalMatrix(b.X_W, b.half_extents_m), b.colour, 1.0f);
  auto draw_file_meshes = [&](bool translucent) {
    for (const MeshPlacement& m : list.meshes)
      if (m.id >= 0 && static_cast<size_t>(m.id) < file_meshes_.size() && (m.alpha < 1.0f) == translucent)
        DrawMesh(file_meshes_[static_cast<size_t>(m.id)], PoseMatrix(m.X_W, Vec3::Ones()), NormalMatrix(m.X_W, Vec3::Ones()),
                 m.colour, m.alpha);
  };
  draw_file_meshes(false);

  if (list.volume && !hide.skin) {
    glEnable(GL_BLEND);
    glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
    glDepthMask(GL_FALSE);
    glEnable(GL_CULL_FACE);
    glCullFace(GL_FRONT);  // the far side of the hand first
    DrawSurface(Surface::kSkin, kPalette.skin, kPalette.skin_alpha, volume_model, volume_normal);
    glCullFace(GL_BACK);
    DrawSurface(Surface::kSkin, kPalette.skin, kPalette.skin_alpha, volume_model, volume_normal);
    glDisable(GL_CULL_FACE);
    glDepthMask(GL_TRUE);
    glDisable(GL_BLEND);
  }
  // Translucent file meshes (a skin from --meshes), as the skin: far side first.
  glEnable(GL_BLEND);
  glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
  glDepthMask(GL_FALSE);
  glEnable(GL_CULL_FACE);
  glCullFace(GL_FRONT);
  draw_file_meshes(true);
  glCullFace(GL_BACK);
  draw_file_meshes(true);
  glDisable(GL_CULL_FACE);
  glDepthMask(GL_TRUE);
  glDisable(GL_BLEND);

  if (list.plan) {
    glDisable(GL_DEPTH_TEST);
    const double w = eye->width_px, h = eye->height_px;
    auto ndc = [&](const Eigen::Vector2d& px, std::vector<float>* out) {
      out->push_back(static_cast<float>(2.0 * px.x() / w - 1.0));
      out->push_back(static_cast<float>(1.0 - 2.0 * px.y() / h));
    };
    // The axis, clipped to the near plane when an end lies behind it.
    const double near = 1.01 * eye->projection(2, 3) / (eye->projection(2, 2) - 1.0);
    Vec3 a = list.entry_W, b = list.target_W;
    const double za = (a - eye->position_W).dot(f), zb = (b - eye->position_W).dot(f);
    std::vector<float> tris;
    if (za > near || zb > near) {
      if (za < near) a = a + (b - a) * (near - za) / (zb - za);
      if (zb < near) b = b + (a - b) * (near - zb) / (za - zb);
      const auto pa = eye->ToPixel(a), pb = eye->ToPixel(b);
      if (pa && pb && (*pb - *pa).norm() > 1e-6) {
        const Eigen::Vector2d d = (*pb - *pa).normalized();
        const Eigen::Vector2d n = Eigen::Vector2d(-d.y(), d.x()) * (0.5 * kPalette.plan_axis_width_px);
        const Eigen::Vector2d a0 = *pa - n, a1 = *pa + n, b0 = *pb - n, b1 = *pb + n;
        for (const Eigen::Vector2d* q : {&a0, &a1, &b1, &a0, &b1, &b0}) ndc(*q, &tris);
      }
    }
    DrawFlatNdc(tris, kPalette.plan_axis);
    tris.clear();
    if (const auto pe = eye->ToPixel(list.entry_W); pe && (list.entry_W - eye->position_W).dot(f) > near) {
      constexpr int kSides = 24;
      const double rad = kPalette.entry_marker_radius_px;
      for (int i = 0; i < kSides; ++i) {
        const double a0 = 2 * M_PI * i / kSides, a1 = 2 * M_PI * (i + 1) / kSides;
        ndc(*pe, &tris);
        ndc(*pe + rad * Eigen::Vector2d(std::cos(a0), std::sin(a0)), &tris);
        ndc(*pe + rad * Eigen::Vector2d(std::cos(a1), std::sin(a1)), &tris);
      }
    }
    DrawFlatNdc(tris, kPalette.entry_marker);
    glEnable(GL_DEPTH_TEST);
  }
  glBindVertexArray(0);
}

void Renderer::Compose(StereoMode mode, int phase, const gl::Framebuffer& left, const gl::Framebuffer* right,
                       const gl::Framebuffer& out) {
  out.Bind();
  glDisable(GL_DEPTH_TEST);
  glDisable(GL_BLEND);
  glDisable(GL_CULL_FACE);
  glUseProgram(compose_);
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_2D, left.texture());
  glActiveTexture(GL_TEXTURE1);
  glBindTexture(GL_TEXTURE_2D, right ? right->texture() : left.texture());
  glUniform1i(compose_u_.left, 0);
  glUniform1i(compose_u_.right, 1);
  glUniform1i(compose_u_.mode, right ? static_cast<int>(mode) : 0);
  glUniform1i(compose_u_.phase, phase);
  glUniform2i(compose_u_.out_size, out.width_px(), out.height_px());
  glUniform2i(compose_u_.split, left.width_px(), left.height_px());
  glBindVertexArray(empty_vao_);
  glDrawArrays(GL_TRIANGLES, 0, 3);
  glBindVertexArray(0);
  glActiveTexture(GL_TEXTURE0);
  glEnable(GL_DEPTH_TEST);
}

}  // namespace kwsim::display
