// kwsim-tracker's core: the camera model (calibrated intrinsics), the marker
// set glued on the hand phantom (ArUco markers with known corners in the
// marker-set frame M), its registration to the virtual hand frame H and the
// camera's pose in world, and the marker-set pose estimator with outlier
// rejection. OpenCV (aruco, calib3d) does detection and PnP.
// Frames: C camera (OpenCV: x right, y down, z forward), M marker set,
// H hand (the server's hand frame), W world. X_AB is the pose of B in A.
// Thread: one estimator per thread. Real-time safe: no (allocates).
#pragma once

#include <array>
#include <opencv2/aruco.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "common/math/spatial.h"

namespace kwsim::tracker {

// An ArUco dictionary by its OpenCV name ("DICT_4X4_50", "DICT_APRILTAG_36h11",
// ...). Throws std::invalid_argument naming the value and the known names.
cv::Ptr<cv::aruco::Dictionary> DictionaryByName(const std::string& name);

// Intrinsics from `kwsim-tracker calibrate` (OpenCV pinhole + distortion).
struct CameraModel {
  cv::Mat K;       // 3x3 CV_64F
  cv::Mat dist;    // 1xN CV_64F (k1 k2 p1 p2 [k3 ...]); may be all zero
  cv::Size image_size;
  double rms_px = 0.0;  // calibration RMS reprojection error
  int views = 0;        // views the calibration used
};
// YAML (cv::FileStorage). Errors name the file and the field.
CameraModel LoadCamera(const std::string& path);
void SaveCamera(const CameraModel& cam, const std::string& path);
// A camera with no distortion (tests, synthetic renders).
CameraModel PinholeCamera(double f_px, double cx_px, double cy_px, cv::Size size);
// Roll, pitch, yaw in degrees as scenarios and markers.json give them: R = Rz Ry Rx.
Quat FromRpyDeg(const Vec3& rpy_deg);

struct Marker {
  int id = 0;
  std::array<Vec3, 4> corners_M;  // metres, OpenCV order: top-left, top-right, bottom-right, bottom-left
  double size_m = 0.0;            // edge length (from the corners)
};

struct MarkerSet {
  std::string name = "hand";  // HandPose.marker_set
  std::string dictionary = "DICT_4X4_50";
  std::vector<Marker> markers;
  Pose X_MH;  // hand frame in the marker-set frame (registration)
  Pose X_WC;  // camera in world
  double registration_rms_m = -1.0;  // paired-point fit RMS (-1: X_MH given directly)
  const Marker* Find(int id) const;
};
// markers.json (see the README's kwsim-tracker section). Errors name the file
// and the JSON path.
MarkerSet LoadMarkerSet(const std::string& path);
MarkerSet ParseMarkerSet(const std::string& json_text, const std::string& source);

// A marker's corners in M from its centre, edge and orientation (the marker's
// own frame: x to the right, y up on the printed image, z out of the paper).
std::array<Vec3, 4> SquareCorners(const Vec3& centre_M, const Quat& q_M_marker, double size_m);

// Rigid transform (no scale) that best maps points a onto points b in the
// least-squares sense (Kabsch/Horn): returns X with b ≈ X.Apply(a); *rms_m
// the fit RMS. Needs ≥ 3 non-collinear pairs; throws otherwise.
Pose FitRigid(const std::vector<Vec3>& a, const std::vector<Vec3>& b, double* rms_m);

// Rodrigues rvec/tvec (OpenCV, object -> camera) <-> Pose.
Pose FromRvecTvec(const cv::Vec3d& rvec, const cv::Vec3d& tvec);
void ToRvecTvec(const Pose& X, cv::Vec3d* rvec, cv::Vec3d* tvec);

struct Detection {
  int id = 0;
  std::array<cv::Point2f, 4> corners;  // pixels, OpenCV order
};

struct EstimatorOptions {
  // A marker whose own RMS reprojection error under the set's pose exceeds
  // this is dropped as an outlier (a mis-detected or peeled-off marker).
  double max_marker_error_px = 2.0;
  // Hypotheses (one per marker, from that marker alone) must explain a
  // marker within this to count it as an inlier.
  double hypothesis_inlier_px = 6.0;
  int min_markers = 1;
  bool subpixel = true;  // corner refinement in the detector
};

struct Estimate {
  bool ok = false;
  Pose X_CM;               // marker set in camera
  double rms_px = 0.0;     // over the markers used
  double residual_m = 0.0; // the same error at the markers' depth, in metres
  int detected = 0;        // markers of the set found in the image
  std::vector<int> used_ids, rejected_ids;
};

class MarkerSetEstimator {
 public:
  MarkerSetEstimator(const MarkerSet& set, const CameraModel& cam, EstimatorOptions options = {});
  // ArUco detection; only ids of the set are returned.
  std::vector<Detection> Detect(const cv::Mat& image) const;
  // Pose of the set from detections (robust to outlier markers).
  Estimate Solve(const std::vector<Detection>& detections) const;
  Estimate Process(const cv::Mat& image) const { return Solve(Detect(image)); }
  const EstimatorOptions& options() const { return options_; }

 private:
  double MarkerErrorPx(const Detection& d, const Pose& X_CM) const;
  const MarkerSet& set_;
  const CameraModel& cam_;
  EstimatorOptions options_;
  cv::Ptr<cv::aruco::Dictionary> dictionary_;
  cv::Ptr<cv::aruco::DetectorParameters> params_;
};

// Angle of the rotation a⁻¹b, radians.
double AngleBetween(const Quat& a, const Quat& b);

}  // namespace kwsim::tracker
