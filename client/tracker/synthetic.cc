#include "client/tracker/synthetic.h"

#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace kwsim::tracker {
namespace {

// A supersampled canvas: pixel (i, j) of the output covers s×s canvas pixels,
// so the canvas camera has f·s and c·s + (s − 1)/2 (pixel centres at integers).
class Canvas {
 public:
  Canvas(const CameraModel& cam, const RenderOptions& o) : o_(o), s_(std::max(1, o.supersample)) {
    img_ = cv::Mat(o.size.height * s_, o.size.width * s_, CV_8U, cv::Scalar(o.background));
    fx_ = cam.K.at<double>(0, 0) * s_;
    fy_ = cam.K.at<double>(1, 1) * s_;
    cx_ = cam.K.at<double>(0, 2) * s_ + 0.5 * (s_ - 1);
    cy_ = cam.K.at<double>(1, 2) * s_ + 0.5 * (s_ - 1);
  }

  // Pastes a flat image whose outer corners (top-left, top-right,
  // bottom-right, bottom-left) lie at corners_C in the camera frame.
  void Paste(const cv::Mat& flat, const std::array<Vec3, 4>& corners_C) {
    // n points into the paper (right × down as printed): the print faces the
    // camera when n points away from it.
    const Vec3 n = (corners_C[1] - corners_C[0]).cross(corners_C[3] - corners_C[0]);
    if ((corners_C[0] + corners_C[2]).dot(n) <= 0) return;  // seen from behind (or edge-on)
    std::vector<cv::Point2f> dst, src;
    for (const auto& p : corners_C) {
      if (p.z() <= 1e-3) return;  // behind the camera
      dst.emplace_back(static_cast<float>(fx_ * p.x() / p.z() + cx_), static_cast<float>(fy_ * p.y() / p.z() + cy_));
    }
    const float w = static_cast<float>(flat.cols), h = static_cast<float>(flat.rows);
    src = {{-0.5f, -0.5f}, {w - 0.5f, -0.5f}, {w - 0.5f, h - 0.5f}, {-0.5f, h - 0.5f}};
    cv::Rect box = cv::boundingRect(dst);
    box.x -= 2, box.y -= 2, box.width += 4, box.height += 4;
    box &= cv::Rect(0, 0, img_.cols, img_.rows);
    if (box.area() == 0) return;
    for (auto& p : dst) p -= cv::Point2f(static_cast<float>(box.x), static_cast<float>(box.y));
    const cv::Mat H = cv::getPerspectiveTransform(src, dst);
    cv::Mat roi = img_(box);
    cv::warpPerspective(flat, roi, H, roi.size(), cv::INTER_LINEAR, cv::BORDER_TRANSPARENT);
  }

  cv::Mat Finish() const {
    cv::Mat out;
    cv::resize(img_, out, o_.size, 0, 0, cv::INTER_AREA);
    cv::Mat f;
    out.convertTo(f, CV_32F);
    if (o_.blur_sigma_px > 0) cv::GaussianBlur(f, f, cv::Size(0, 0), o_.blur_sigma_px);
    if (o_.noise_sigma > 0) {
      cv::Mat noise(f.size(), CV_32F);
      cv::RNG rng(o_.seed);
      rng.fill(noise, cv::RNG::NORMAL, 0.0, o_.noise_sigma);
      f += noise;
    }
    f.convertTo(out, CV_8U);  // saturates
    return out;
  }

 private:
  RenderOptions o_;
  int s_;
  cv::Mat img_;
  double fx_, fy_, cx_, cy_;
};

}  // namespace

cv::Mat RenderMarkerSet(const MarkerSet& set, const CameraModel& cam, const Pose& X_CM, const RenderOptions& o,
                        const std::vector<std::pair<int, Pose>>& moved) {
  Canvas canvas(cam, o);
  const auto dict = DictionaryByName(set.dictionary);
  const int cells = dict->markerSize + 2;  // bits + the black border
  constexpr int kCellPx = 40;
  // Far markers first, so a near one covers a far one.
  std::vector<const Marker*> order;
  for (const auto& m : set.markers) order.push_back(&m);
  auto depth = [&](const Marker* m) { return X_CM.Apply(0.5 * (m->corners_M[0] + m->corners_M[2])).z(); };
  std::sort(order.begin(), order.end(), [&](const Marker* a, const Marker* b) { return depth(a) > depth(b); });
  for (const Marker* m : order) {
    cv::Mat code;
    cv::aruco::drawMarker(dict, m->id, cells * kCellPx, code, 1);
    cv::Mat flat(code.rows + 2 * kCellPx, code.cols + 2 * kCellPx, CV_8U, cv::Scalar(255));
    code.copyTo(flat(cv::Rect(kCellPx, kCellPx, code.cols, code.rows)));
    Pose X_move;
    for (const auto& [id, X] : moved)
      if (id == m->id) X_move = X;
    const Vec3 c = 0.25 * (m->corners_M[0] + m->corners_M[1] + m->corners_M[2] + m->corners_M[3]);
    const double grow = static_cast<double>(flat.cols) / code.cols;  // quiet zone around the black square
    std::array<Vec3, 4> corners_C;
    for (size_t k = 0; k < 4; ++k) corners_C[k] = X_CM.Apply(X_move.Apply(c + grow * (m->corners_M[k] - c)));
    canvas.Paste(flat, corners_C);
  }
  return canvas.Finish();
}

cv::Mat RenderCharuco(const cv::Ptr<cv::aruco::CharucoBoard>& board, const CameraModel& cam, const Pose& X_CB,
                      const RenderOptions& o) {
  constexpr int kSquarePx = 80;
  const cv::Size squares = board->getChessboardSize();
  cv::Mat flat;
  board->draw(cv::Size(squares.width * kSquarePx, squares.height * kSquarePx), flat, 0, 1);
  // Where the drawing sits in the board frame: read back from the drawing
  // itself (marker corners found in the flat image vs the board's object
  // points), so no assumption about OpenCV's axis conventions is needed.
  std::vector<std::vector<cv::Point2f>> mc;
  std::vector<int> ids;
  cv::aruco::detectMarkers(flat, board->dictionary, mc, ids);
  std::vector<cv::Point2f> obj_xy, img_xy;
  for (size_t i = 0; i < ids.size(); ++i) {
    const auto it = std::find(board->ids.begin(), board->ids.end(), ids[i]);
    if (it == board->ids.end()) continue;
    const auto& op = board->objPoints[static_cast<size_t>(it - board->ids.begin())];
    for (size_t k = 0; k < 4; ++k) obj_xy.emplace_back(op[k].x, op[k].y), img_xy.push_back(mc[i][k]);
  }
  if (obj_xy.size() < 8) throw std::runtime_error("RenderCharuco: the drawn board's markers were not found");
  // The drawing spans the board's squares exactly (no margin); the markers
  // found only decide whether the board's y runs down the drawing or up it.
  const double W = squares.width * board->getSquareLength(), Hm = squares.height * board->getSquareLength();
  const double px_m = board->getSquareLength() / kSquarePx;
  double err_down = 0, err_up = 0;
  for (size_t k = 0; k < obj_xy.size(); ++k) {
    const double x = (img_xy[k].x + 0.5) * px_m, y = (img_xy[k].y + 0.5) * px_m;
    err_down += std::hypot(x - obj_xy[k].x, y - obj_xy[k].y);
    err_up += std::hypot(x - obj_xy[k].x, (Hm - y) - obj_xy[k].y);
  }
  const bool y_down = err_down < err_up;
  const std::array<Vec3, 4> corners_B = y_down ? std::array<Vec3, 4>{Vec3(0, 0, 0), Vec3(W, 0, 0), Vec3(W, Hm, 0), Vec3(0, Hm, 0)}
                                               : std::array<Vec3, 4>{Vec3(0, Hm, 0), Vec3(W, Hm, 0), Vec3(W, 0, 0), Vec3(0, 0, 0)};
  std::array<Vec3, 4> corners_C;
  for (size_t k = 0; k < 4; ++k) corners_C[k] = X_CB.Apply(corners_B[k]);
  Canvas canvas(cam, o);
  canvas.Paste(flat, corners_C);  // blank when the board shows its back
  return canvas.Finish();
}

Vec3 CharucoFrontNormal(const cv::Ptr<cv::aruco::CharucoBoard>& board) {
  // The first marker's corners run clockwise as printed (top-left, top-right,
  // bottom-right): their winding in the board's xy says which side is the print.
  const auto& c = board->objPoints.at(0);
  const double z = (c[1].x - c[0].x) * (c[2].y - c[1].y) - (c[1].y - c[0].y) * (c[2].x - c[1].x);
  return z > 0 ? Vec3(-Vec3::UnitZ()) : Vec3(Vec3::UnitZ());
}

}  // namespace kwsim::tracker
