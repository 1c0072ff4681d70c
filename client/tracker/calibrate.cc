#include "client/tracker/calibrate.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace kwsim::tracker {

void ParseBoardSize(const std::string& text, BoardSpec* spec) {
  int w = 0, h = 0;
  char x = 0, rest = 0;
  if (std::sscanf(text.c_str(), "%d%c%d%c", &w, &x, &h, &rest) != 3 || (x != 'x' && x != 'X') || w < 3 || h < 3 ||
      w > 100 || h > 100)
    throw std::invalid_argument("--board '" + text + "': expected WxH squares, each 3..100 (e.g. 7x5)");
  spec->squares_x = w;
  spec->squares_y = h;
}

cv::Ptr<cv::aruco::CharucoBoard> MakeBoard(const BoardSpec& s) {
  if (!(s.marker_m > 0 && s.marker_m < s.square_m))
    throw std::invalid_argument("ChArUco board: the marker (" + std::to_string(s.marker_m * 1e3) +
                                " mm) must be smaller than the square (" + std::to_string(s.square_m * 1e3) + " mm)");
  auto dict = DictionaryByName(s.dictionary);
  const int markers = s.squares_x * s.squares_y / 2;
  if (markers > dict->bytesList.rows)
    throw std::invalid_argument("ChArUco board " + std::to_string(s.squares_x) + "x" + std::to_string(s.squares_y) +
                                " needs " + std::to_string(markers) + " markers; " + s.dictionary + " has " +
                                std::to_string(dict->bytesList.rows));
  return cv::aruco::CharucoBoard::create(s.squares_x, s.squares_y, static_cast<float>(s.square_m),
                                         static_cast<float>(s.marker_m), dict);
}

CharucoCollector::CharucoCollector(const BoardSpec& spec, int min_corners)
    : board_(MakeBoard(spec)), params_(cv::aruco::DetectorParameters::create()), min_corners_(min_corners) {
  params_->cornerRefinementMethod = cv::aruco::CORNER_REFINE_NONE;  // the ChArUco corners are refined themselves
}

bool CharucoCollector::Add(const cv::Mat& image) {
  ++frames_;
  if (size_.area() == 0) size_ = image.size();
  if (image.size() != size_)
    throw std::invalid_argument("calibration frame " + std::to_string(frames_) + " is " + std::to_string(image.cols) +
                                "x" + std::to_string(image.rows) + ", the first was " + std::to_string(size_.width) +
                                "x" + std::to_string(size_.height));
  cv::Mat gray;
  if (image.channels() == 3) cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY); else gray = image;
  std::vector<std::vector<cv::Point2f>> mc;
  std::vector<int> mids;
  cv::aruco::detectMarkers(gray, board_->dictionary, mc, mids, params_);
  if (mids.size() < 2) return false;
  CharucoView v;
  cv::aruco::interpolateCornersCharuco(mc, mids, gray, board_, v.corners, v.ids);
  if (static_cast<int>(v.ids.size()) < min_corners_) return false;
  views_.push_back(std::move(v));
  return true;
}

CameraModel CalibrateCharuco(const CharucoCollector& c, const CalibrationOptions& o) {
  const int n = static_cast<int>(c.views().size());
  if (n < o.min_views)
    throw std::runtime_error("calibration: " + std::to_string(n) + " usable view(s) of the board in " +
                             std::to_string(c.frames_seen()) + " frame(s); at least " + std::to_string(o.min_views) +
                             " are needed (show the board at several angles and distances)");
  std::vector<cv::Mat> corners, ids;
  for (const auto& v : c.views()) corners.push_back(cv::Mat(v.corners).clone()), ids.push_back(cv::Mat(v.ids).clone());
  CameraModel cam;
  cam.K = cv::Mat::eye(3, 3, CV_64F);
  cam.dist = cv::Mat::zeros(1, 5, CV_64F);
  int flags = 0;
  if (o.fix_k3) flags |= cv::CALIB_FIX_K3;
  if (o.zero_tangential) flags |= cv::CALIB_ZERO_TANGENT_DIST;
  if (o.no_distortion) flags |= cv::CALIB_FIX_K1 | cv::CALIB_FIX_K2 | cv::CALIB_FIX_K3 | cv::CALIB_ZERO_TANGENT_DIST;
  cam.rms_px = cv::aruco::calibrateCameraCharuco(corners, ids, c.board(), c.image_size(), cam.K, cam.dist,
                                                 cv::noArray(), cv::noArray(), flags);
  cam.dist = cam.dist.reshape(1, 1);
  cam.image_size = c.image_size();
  cam.views = n;
  return cam;
}

}  // namespace kwsim::tracker
