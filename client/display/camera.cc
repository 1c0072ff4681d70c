#include "client/display/camera.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

#include <Eigen/Geometry>

namespace kwsim::display {

double Camera::near_m() const { return std::clamp(0.02 * distance_m(), 1e-3, 0.1); }
double Camera::far_m() const { return 20.0 * distance_m() + 1.0; }

bool Camera::Valid() const {
  if (!eye_W.allFinite() || !target_W.allFinite() || !up_W.allFinite() || !std::isfinite(fovy_rad)) return false;
  if (!(fovy_rad > 1e-3 && fovy_rad < M_PI - 1e-3)) return false;
  const Vec3 d = target_W - eye_W;
  if (d.norm() < 1e-6 || up_W.norm() < 1e-9) return false;
  return d.normalized().cross(up_W.normalized()).norm() > 1e-6;
}

CameraPreset ParseCameraPreset(std::string_view text) {
  if (text == "surgeon") return CameraPreset::kSurgeon;
  if (text == "ap") return CameraPreset::kAp;
  if (text == "lateral") return CameraPreset::kLateral;
  if (text == "plan-axis") return CameraPreset::kPlanAxis;
  throw std::invalid_argument("--camera '" + std::string(text) + "': expected surgeon, ap, lateral or plan-axis");
}

const char* ToString(CameraPreset p) {
  switch (p) {
    case CameraPreset::kSurgeon: return "surgeon";
    case CameraPreset::kAp: return "ap";
    case CameraPreset::kLateral: return "lateral";
    case CameraPreset::kPlanAxis: return "plan-axis";
  }
  return "?";
}

Camera PresetCamera(CameraPreset preset, const PresetFrame& f, double fovy_rad) {
  const Vec3 x_H = f.X_W_hand.q * Vec3::UnitX(), y_H = f.X_W_hand.q * Vec3::UnitY(), z_H = f.X_W_hand.q * Vec3::UnitZ();
  const Vec3 d = f.direction_W.norm() > 1e-9 ? f.direction_W.normalized() : Vec3(-x_H);
  Camera c;
  c.fovy_rad = fovy_rad;
  switch (preset) {
    case CameraPreset::kAp:
      c.target_W = f.target_W;
      c.eye_W = f.target_W + 0.30 * z_H;
      c.up_W = y_H;
      break;
    case CameraPreset::kLateral:
      c.target_W = f.target_W;
      c.eye_W = f.target_W + 0.30 * x_H;
      c.up_W = y_H;
      break;
    case CameraPreset::kSurgeon: {
      const Vec3 d_across = d - d.dot(z_H) * z_H;
      c.target_W = f.entry_W;
      c.eye_W = f.entry_W + 0.25 * (z_H - 0.7 * d_across - 0.4 * y_H).normalized();
      c.up_W = y_H;
      break;
    }
    case CameraPreset::kPlanAxis:
      c.target_W = f.target_W;
      c.eye_W = f.entry_W - 0.15 * d;
      c.up_W = std::abs(d.dot(z_H)) > 0.9 ? y_H : z_H;
      break;
  }
  return c;
}

Mat4 LookAt(const Vec3& eye, const Vec3& target, const Vec3& up) {
  const Vec3 f = (target - eye).normalized();
  const Vec3 r = f.cross(up).normalized();
  const Vec3 u = r.cross(f);
  Mat4 m = Mat4::Identity();
  m.block<1, 3>(0, 0) = r.transpose();
  m.block<1, 3>(1, 0) = u.transpose();
  m.block<1, 3>(2, 0) = -f.transpose();
  m(0, 3) = -r.dot(eye);
  m(1, 3) = -u.dot(eye);
  m(2, 3) = f.dot(eye);
  return m;
}

Mat4 Frustum(double l, double r, double b, double t, double n, double f) {
  Mat4 m = Mat4::Zero();
  m(0, 0) = 2 * n / (r - l);
  m(0, 2) = (r + l) / (r - l);
  m(1, 1) = 2 * n / (t - b);
  m(1, 2) = (t + b) / (t - b);
  m(2, 2) = -(f + n) / (f - n);
  m(2, 3) = -2 * f * n / (f - n);
  m(3, 2) = -1;
  return m;
}

EyeView MakeEyeView(const Camera& camera, double offset_m, double convergence_m, int width_px, int height_px) {
  if (!camera.Valid()) throw std::invalid_argument("camera: eye, target and up do not define a view");
  if (width_px <= 0 || height_px <= 0) throw std::invalid_argument("eye viewport is empty");
  if (!(convergence_m > 0.0) || !std::isfinite(convergence_m))
    throw std::invalid_argument("convergence distance " + std::to_string(convergence_m) + " m is not positive");
  EyeView e;
  e.offset_m = offset_m;
  e.convergence_m = convergence_m;
  e.width_px = width_px;
  e.height_px = height_px;
  const Vec3 f = camera.forward(), r = camera.right(), u = camera.up();
  e.position_W = camera.eye_W + offset_m * r;
  e.forward_W = f;
  e.view = LookAt(e.position_W, e.position_W + f, u);
  const double n = camera.near_m(), far = camera.far_m();
  const double t = std::tan(0.5 * camera.fovy_rad);
  const double aspect = static_cast<double>(width_px) / height_px;
  // The window [−t·aspect, t·aspect] × [−t, t] (per unit depth) of the mono
  // camera, seen from the shifted eye on the plane at c: shifted by −δ/c.
  const double shift = -offset_m * n / convergence_m;
  e.projection = Frustum(-n * t * aspect + shift, n * t * aspect + shift, -n * t, n * t, n, far);
  return e;
}

std::optional<Eigen::Vector2d> EyeView::ToPixel(const Vec3& p_W, double* depth_m) const {
  const Eigen::Vector4d clip = projection * view * Eigen::Vector4d(p_W.x(), p_W.y(), p_W.z(), 1.0);
  if (depth_m) *depth_m = clip.w();
  if (!(clip.w() > 0.0)) return std::nullopt;
  const double nx = clip.x() / clip.w(), ny = clip.y() / clip.w();
  return Eigen::Vector2d(0.5 * (nx + 1.0) * width_px, 0.5 * (1.0 - ny) * height_px);
}

void Orbit(Camera* c, double yaw_rad, double pitch_rad) {
  const Vec3 up = c->up(), right = c->right();
  Vec3 offset = c->eye_W - c->target_W;
  offset = Eigen::AngleAxisd(-yaw_rad, up) * offset;
  // Pitch about right, kept between 2° from either pole of the up vector.
  const double elevation = std::asin(std::clamp(offset.normalized().dot(up), -1.0, 1.0));
  const double limit = 0.5 * M_PI - 2.0 * M_PI / 180.0;
  const double pitch = std::clamp(elevation + pitch_rad, -limit, limit) - elevation;
  const Vec3 new_right = Eigen::AngleAxisd(-yaw_rad, up) * right;
  offset = Eigen::AngleAxisd(-pitch, new_right) * offset;
  c->eye_W = c->target_W + offset;
  c->up_W = up;
}

void Pan(Camera* c, double dx_px, double dy_px, int viewport_height_px) {
  // At the target's depth one pixel is 2·d·t / H metres.
  const double m_per_px = 2.0 * c->distance_m() * std::tan(0.5 * c->fovy_rad) / std::max(1, viewport_height_px);
  const Vec3 shift = (-dx_px * c->right() + dy_px * c->up()) * m_per_px;
  c->eye_W += shift;
  c->target_W += shift;
}

void Zoom(Camera* c, double factor) {
  const double d = std::clamp(c->distance_m() * factor, 0.02, 5.0);
  c->eye_W = c->target_W - d * c->forward();
}

Vec3 ParseVec3(std::string_view text, std::string_view option) {
  const std::string s(text);
  double x, y, z;
  char tail;
  if (std::sscanf(s.c_str(), "%lf,%lf,%lf%c", &x, &y, &z, &tail) != 3 || !std::isfinite(x) || !std::isfinite(y) ||
      !std::isfinite(z))
    throw std::invalid_argument(std::string(option) + " '" + s + "': expected three numbers x,y,z");
  return {x, y, z};
}

}  // namespace kwsim::display
