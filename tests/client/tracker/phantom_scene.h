// The tracker tests' scene, written out by hand: a camera with known
// intrinsics, a marker set glued on a phantom (a plate and a raised block,
// so not all markers are coplanar), its registration and the camera's pose
// in world, as the files kwsim-tracker reads. Test-only.
#pragma once

#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <string>

#include "client/tracker/tracker.h"

namespace kwsim::test {

constexpr double kDegT = M_PI / 180.0;

// 640x480, f = 800 px, centre off the middle by a few pixels.
inline tracker::CameraModel TestCamera(double scale = 1.0) {
  return tracker::PinholeCamera(800.0 * scale, 323.5 * scale, 236.5 * scale,
                                cv::Size(static_cast<int>(640 * scale), static_cast<int>(480 * scale)));
}

// markers.json: six 20 mm markers, the hand frame 40 mm below the plate's
// centre and turned 90° about z; the camera 0.5 m above the world origin
// looking down (-z of world), its image x along world x.
inline std::string MarkersJson() {
  return R"({
  "marker_set": "phantom",
  "dictionary": "DICT_4X4_50",
  "markers": [
    { "id": 0, "size_mm": 20, "centre_mm": [-25, 15, 0] },
    { "id": 1, "size_mm": 20, "centre_mm": [25, 15, 0] },
    { "id": 2, "size_mm": 20, "centre_mm": [-25, -15, 0] },
    { "id": 3, "size_mm": 20, "centre_mm": [25, -15, 0] },
    { "id": 4, "size_mm": 18, "centre_mm": [0, 0, 12], "rpy_deg": [20, 0, 0] },
    { "id": 5, "corners_mm": [[-8, 48, 6], [8, 48, 6], [8, 35.2, -3.6], [-8, 35.2, -3.6]] }
  ],
  "hand_in_markers": { "position_mm": [0, 0, -40], "rpy_deg": [0, 0, 90] },
  "camera_in_world": { "position_mm": [0, 0, 500], "rpy_deg": [180, 0, 0] }
})";
}

// The same frames as MarkersJson() says, written out again for the truth.
inline Pose TruthX_MH() { return {Vec3(0, 0, -0.040), Quat(Eigen::AngleAxisd(M_PI / 2, Vec3::UnitZ()))}; }
inline Pose TruthX_WC() { return {Vec3(0, 0, 0.5), Quat(Eigen::AngleAxisd(M_PI, Vec3::UnitX()))}; }

// The marker set facing the camera (its +z towards the lens) at distance
// z_m, shifted by (x, y) and tilted by (rx, ry, rz) degrees.
inline Pose PhantomInCamera(double x_m, double y_m, double z_m, double rx_deg, double ry_deg, double rz_deg) {
  const Quat face(Eigen::AngleAxisd(M_PI, Vec3::UnitX()));
  const Quat tilt = Quat(Eigen::AngleAxisd(rz_deg * kDegT, Vec3::UnitZ())) *
                    Quat(Eigen::AngleAxisd(ry_deg * kDegT, Vec3::UnitY())) *
                    Quat(Eigen::AngleAxisd(rx_deg * kDegT, Vec3::UnitX()));
  return {Vec3(x_m, y_m, z_m), (face * tilt).normalized()};
}

// camera.yaml as OpenCV's FileStorage writes it (written here directly, not
// by the tracker's SaveCamera).
inline void WriteCameraYaml(const tracker::CameraModel& c, const std::string& path) {
  cv::FileStorage fs(path, cv::FileStorage::WRITE);
  fs << "image_width" << c.image_size.width << "image_height" << c.image_size.height << "camera_matrix" << c.K
     << "distortion_coefficients" << c.dist << "rms_reprojection_error_px" << 0.1 << "views" << 20;
}

inline void WriteText(const std::filesystem::path& p, const std::string& text) { std::ofstream(p) << text; }

}  // namespace kwsim::test
