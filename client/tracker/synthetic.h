// Synthetic camera images for the tracker's tests and bench: printed marker
// images (and a ChArUco board) placed in 3D at a known pose, projected by a
// known pinhole camera (supersampled and area-averaged, so edges are
// antialiased), then blurred and given sensor noise. The truth is the pose
// rendered; nothing here estimates anything.
// Thread: any. Real-time safe: no.
#pragma once

#include <opencv2/aruco/charuco.hpp>
#include <opencv2/core.hpp>
#include <utility>
#include <vector>

#include "client/tracker/tracker.h"

namespace kwsim::tracker {

struct RenderOptions {
  cv::Size size{640, 480};
  double noise_sigma = 2.0;   // grey levels, Gaussian
  double blur_sigma_px = 0.6; // optics; 0: none
  int supersample = 4;
  int background = 140;       // grey level
  uint64_t seed = 1;
};

// A grey image of the set's markers at X_CM (each with its white quiet zone
// of one cell). `moved`: markers drawn at another pose of theirs in M than
// the set says (a peeled-off or misplaced marker), by id.
cv::Mat RenderMarkerSet(const MarkerSet& set, const CameraModel& cam, const Pose& X_CM, const RenderOptions& o,
                        const std::vector<std::pair<int, Pose>>& moved = {});

// A grey image of the ChArUco board with the board frame (OpenCV's object
// points) at X_CB; blank where the board shows its back to the camera.
cv::Mat RenderCharuco(const cv::Ptr<cv::aruco::CharucoBoard>& board, const CameraModel& cam, const Pose& X_CB,
                      const RenderOptions& o);

// The unit normal, in the board frame, of the board's printed side.
Vec3 CharucoFrontNormal(const cv::Ptr<cv::aruco::CharucoBoard>& board);

}  // namespace kwsim::tracker
