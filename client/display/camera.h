// The display's camera and stereo geometry (issue: kwsim-display), pure
// maths with no GL, so tests and other renderers can use the definitions.
//
// Camera (world frame W, metres): eye, target, up and a vertical field of
// view fovy. Right-handed look-at:
//   f = (target − eye) / |target − eye|      (the view axis)
//   r = (f × up) / |f × up|                  (image right)
//   u = r × f                                (image up)
// A point p has eye coordinates x = r·(p − eye), y = u·(p − eye) and depth
// z = f·(p − eye) along the view axis (GL's eye z is −z).
//
// Pixels: a viewport of W × H pixels, aspect = W / H, column i from the
// left and row j from the top; pixel (i, j) covers [i, i+1) × [j, j+1), its
// centre at (i + 0.5, j + 0.5). With t = tan(fovy / 2) the mono camera puts p at
//   px = W/2 + (x / z) · H / (2t),   py = H/2 − (y / z) · H / (2t).
// Clip planes: near = clamp(0.02 · |target − eye|, 1 mm, 100 mm),
// far = 20 · |target − eye| + 1 m (nothing of the hand is clipped for any
// camera farther than 50 mm from it).
//
// Stereo: two eyes with parallel view axes (f, u shared), at
//   eye_k = eye + δ_k · r,  δ_left = −e/2, δ_right = +e/2   (e: eye separation),
// each with an asymmetric (off-axis) frustum whose window is the mono
// camera's window on the zero-parallax plane at distance c (convergence)
// along f. Eye k then puts p at
//   px_k = W/2 + ((x − δ_k) / z + δ_k / c) · H / (2t),   py as mono,
// so a point at depth z has the disparity
//   px_right − px_left = e · (1 − c / z) · H / (2 · c · t)  pixels,
// positive (uncrossed) beyond the zero-parallax plane, negative before it,
// zero on it; W, H are the eye's viewport (half the output for side-by-side
// or top-bottom). c defaults to |target − eye|.
//
// Presets (chosen from the Scene: the hand frame H now — x_H radial →
// ulnar, y_H along the fingers, z_H dorsal — and the plan's entry E, target
// T and unit direction d, moved with the hand like the mirror moves them):
//   ap:        target T, eye T + 0.30 m · z_H, up y_H (the X-ray AP view,
//              client/xray/carm.h: beam along −z_H, columns +x_H, rows −y_H)
//   lateral:   target T, eye T + 0.30 m · x_H, up y_H (the C-arm's lateral,
//              LAO90: the source on the ulnar side, columns along −z_H)
//   surgeon:   target E, eye E + 0.25 m · normalize(z_H − 0.7 · d⊥ − 0.4 · y_H)
//              with d⊥ the part of d across z_H (over the hand, on the side
//              the wire comes from, a little proximal), up y_H
//   plan-axis: target T, eye E − 0.15 m · d (on the planned axis behind the
//              entry, looking along it), up z_H (y_H when |d · z_H| > 0.9)
//
// Thread: any; plain values. Not real-time (the parsers throw).
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <string_view>

#include "common/math/spatial.h"

namespace kwsim::display {

using Mat4 = Eigen::Matrix4d;

struct Camera {
  Vec3 eye_W = Vec3(0, 0, 0.3);
  Vec3 target_W = Vec3::Zero();
  Vec3 up_W = Vec3::UnitY();
  double fovy_rad = 35.0 * M_PI / 180.0;

  double distance_m() const { return (target_W - eye_W).norm(); }
  double near_m() const;
  double far_m() const;
  // f, r, u as above. Requires eye ≠ target and up not along f (Valid()).
  Vec3 forward() const { return (target_W - eye_W).normalized(); }
  Vec3 right() const { return forward().cross(up_W).normalized(); }
  Vec3 up() const { return right().cross(forward()); }
  bool Valid() const;
};

enum class CameraPreset { kSurgeon, kAp, kLateral, kPlanAxis };
// "surgeon", "ap", "lateral", "plan-axis"; throws std::invalid_argument
// naming the text and the known names.
CameraPreset ParseCameraPreset(std::string_view text);
const char* ToString(CameraPreset p);

// What the presets are built from (world, now).
struct PresetFrame {
  Pose X_W_hand;
  Vec3 entry_W = Vec3::Zero();
  Vec3 target_W = Vec3::Zero();
  Vec3 direction_W = Vec3::UnitZ();  // unit, into the bone
};
Camera PresetCamera(CameraPreset preset, const PresetFrame& frame, double fovy_rad);

// One eye as rendered: δ along the camera's right vector, the viewport,
// the zero-parallax distance, and its GL matrices (view: world → eye,
// projection: the off-axis frustum).
struct EyeView {
  double offset_m = 0.0;       // δ: 0 mono, −e/2 left, +e/2 right
  double convergence_m = 0.0;  // c
  int width_px = 0, height_px = 0;
  Vec3 position_W = Vec3::Zero();
  Vec3 forward_W = Vec3::UnitZ();
  Mat4 view = Mat4::Identity();
  Mat4 projection = Mat4::Identity();
  // Pixel position (px, py) of p by the formula above, and the depth z
  // (> 0 in front of the eye); empty for z <= 0.
  std::optional<Eigen::Vector2d> ToPixel(const Vec3& p_W, double* depth_m = nullptr) const;
};
// Requires camera.Valid(), a positive viewport and convergence_m > 0.
EyeView MakeEyeView(const Camera& camera, double offset_m, double convergence_m, int width_px, int height_px);

// GL-convention helpers (column vectors, right-handed eye space looking down −z).
Mat4 LookAt(const Vec3& eye, const Vec3& target, const Vec3& up);
Mat4 Frustum(double left, double right, double bottom, double top, double near, double far);

// Mouse navigation about the target: orbit turns the eye about the target
// (yaw about the camera's up, pitch about its right, keeping the pitch off
// the poles), pan moves eye and target across the view by screen pixels
// (at the target's depth, so the target point follows the mouse), zoom
// scales the distance (factor < 1: closer), kept within [20 mm, 5 m].
void Orbit(Camera* camera, double yaw_rad, double pitch_rad);
void Pan(Camera* camera, double dx_px, double dy_px, int viewport_height_px);
void Zoom(Camera* camera, double factor);

// "x,y,z" (three finite numbers) for --camera-eye-mm and friends; throws
// std::invalid_argument naming `option` and the text.
Vec3 ParseVec3(std::string_view text, std::string_view option);

}  // namespace kwsim::display
