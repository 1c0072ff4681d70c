// ChArUco camera calibration: collect the board's interpolated chessboard
// corners view by view, then cv::aruco::calibrateCameraCharuco.
// Thread: any (one collector per thread). Real-time safe: no.
#pragma once

#include <opencv2/aruco/charuco.hpp>
#include <string>
#include <vector>

#include "client/tracker/tracker.h"

namespace kwsim::tracker {

struct BoardSpec {
  int squares_x = 7, squares_y = 5;
  double square_m = 0.030, marker_m = 0.018;
  std::string dictionary = "DICT_4X4_50";
};
// "WxH" (squares), e.g. "7x5". Throws naming the value.
void ParseBoardSize(const std::string& text, BoardSpec* spec);
cv::Ptr<cv::aruco::CharucoBoard> MakeBoard(const BoardSpec& spec);

struct CharucoView {
  std::vector<cv::Point2f> corners;
  std::vector<int> ids;
};

class CharucoCollector {
 public:
  explicit CharucoCollector(const BoardSpec& spec, int min_corners = 8);
  // Detects the board; keeps the view when it shows at least min_corners
  // chessboard corners. Returns whether it was kept. All images must share
  // one size.
  bool Add(const cv::Mat& image);
  const std::vector<CharucoView>& views() const { return views_; }
  cv::Size image_size() const { return size_; }
  int frames_seen() const { return frames_; }
  const cv::Ptr<cv::aruco::CharucoBoard>& board() const { return board_; }

 private:
  cv::Ptr<cv::aruco::CharucoBoard> board_;
  cv::Ptr<cv::aruco::DetectorParameters> params_;
  int min_corners_;
  int frames_ = 0;
  cv::Size size_;
  std::vector<CharucoView> views_;
};

struct CalibrationOptions {
  int min_views = 8;
  bool fix_k3 = true;         // most webcams: k1, k2 (and tangential) are enough
  bool zero_tangential = false;
  bool no_distortion = false; // fit the pinhole only (all distortion 0)
};

// Throws std::runtime_error naming the number of usable views when there
// are fewer than min_views.
CameraModel CalibrateCharuco(const CharucoCollector& views, const CalibrationOptions& options);

}  // namespace kwsim::tracker
