#include "client/tracker/tracker.h"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <opencv2/calib3d.hpp>
#include <stdexcept>
#include <utility>

#include "common/config/json_reader.h"

namespace kwsim::tracker {
namespace {

constexpr double kMm = 1e-3;
constexpr double kDeg = M_PI / 180.0;

const std::vector<std::pair<const char*, int>>& DictionaryNames() {
  namespace a = cv::aruco;
  static const std::vector<std::pair<const char*, int>> names = {
      {"DICT_4X4_50", a::DICT_4X4_50},         {"DICT_4X4_100", a::DICT_4X4_100},
      {"DICT_4X4_250", a::DICT_4X4_250},       {"DICT_4X4_1000", a::DICT_4X4_1000},
      {"DICT_5X5_50", a::DICT_5X5_50},         {"DICT_5X5_100", a::DICT_5X5_100},
      {"DICT_5X5_250", a::DICT_5X5_250},       {"DICT_5X5_1000", a::DICT_5X5_1000},
      {"DICT_6X6_50", a::DICT_6X6_50},         {"DICT_6X6_100", a::DICT_6X6_100},
      {"DICT_6X6_250", a::DICT_6X6_250},       {"DICT_6X6_1000", a::DICT_6X6_1000},
      {"DICT_7X7_50", a::DICT_7X7_50},         {"DICT_7X7_100", a::DICT_7X7_100},
      {"DICT_7X7_250", a::DICT_7X7_250},       {"DICT_7X7_1000", a::DICT_7X7_1000},
      {"DICT_ARUCO_ORIGINAL", a::DICT_ARUCO_ORIGINAL},
      {"DICT_APRILTAG_16h5", a::DICT_APRILTAG_16h5}, {"DICT_APRILTAG_25h9", a::DICT_APRILTAG_25h9},
      {"DICT_APRILTAG_36h10", a::DICT_APRILTAG_36h10}, {"DICT_APRILTAG_36h11", a::DICT_APRILTAG_36h11},
  };
  return names;
}

// {"position_mm": [x, y, z], "rpy_deg": [r, p, y]} (rpy optional), or
// {"position_mm": [...], "wxyz": [w, x, y, z]}.
Pose ReadPose(const config::JsonReader& r) {
  r.RejectUnknown({"position_mm", "rpy_deg", "wxyz"});
  Pose X;
  X.p_m = r.Required("position_mm").Vector3(-10000, 10000, kMm);
  if (auto rpy = r.Optional("rpy_deg")) X.q = FromRpyDeg(rpy->Vector3(-360, 360));
  if (auto q = r.Optional("wxyz")) {
    if (r.Has("rpy_deg")) q->Fail("give rpy_deg or wxyz, not both", false);
    if (q->ArraySize() != 4) q->Fail("must be [w, x, y, z]");
    Quat v(q->At(0).Number(-1, 1), q->At(1).Number(-1, 1), q->At(2).Number(-1, 1), q->At(3).Number(-1, 1));
    if (std::abs(v.norm() - 1.0) > 1e-3) q->Fail("not a unit quaternion");
    X.q = v.normalized();
  }
  return X;
}

std::vector<Vec3> ReadPoints(const config::JsonReader& r) {
  std::vector<Vec3> pts;
  for (size_t i = 0; i < r.ArraySize(); ++i) pts.push_back(r.At(i).Vector3(-10000, 10000, kMm));
  return pts;
}

cv::Point3d ToCv(const Vec3& v) { return {v.x(), v.y(), v.z()}; }

}  // namespace

Quat FromRpyDeg(const Vec3& rpy_deg) {
  // The scenario's convention (server/sim/scenario.cc): R = Rz(yaw) Ry(pitch) Rx(roll).
  const Vec3 r = rpy_deg * kDeg;
  return Quat(Eigen::AngleAxisd(r.z(), Vec3::UnitZ()) * Eigen::AngleAxisd(r.y(), Vec3::UnitY()) *
              Eigen::AngleAxisd(r.x(), Vec3::UnitX()))
      .normalized();
}


cv::Ptr<cv::aruco::Dictionary> DictionaryByName(const std::string& name) {
  std::string known;
  for (const auto& [n, id] : DictionaryNames()) {
    if (name == n) return cv::aruco::getPredefinedDictionary(id);
    known += (known.empty() ? "" : ", ") + std::string(n);
  }
  throw std::invalid_argument("ArUco dictionary '" + name + "': unknown (known: " + known + ")");
}

CameraModel PinholeCamera(double f_px, double cx_px, double cy_px, cv::Size size) {
  CameraModel c;
  c.K = (cv::Mat_<double>(3, 3) << f_px, 0, cx_px, 0, f_px, cy_px, 0, 0, 1);
  c.dist = cv::Mat::zeros(1, 5, CV_64F);
  c.image_size = size;
  return c;
}

CameraModel LoadCamera(const std::string& path) {
  if (!std::filesystem::is_regular_file(path)) throw std::invalid_argument(path + ": camera file not found");
  cv::FileStorage fs;
  try {
    fs.open(path, cv::FileStorage::READ);
  } catch (const cv::Exception& e) {
    throw std::invalid_argument(path + ": not a camera YAML file (" + e.msg + ")");
  }
  if (!fs.isOpened()) throw std::invalid_argument(path + ": cannot be read as YAML");
  CameraModel c;
  auto need = [&](const char* key) {
    cv::FileNode n = fs[key];
    if (n.empty()) throw std::invalid_argument(path + ": " + key + ": missing");
    return n;
  };
  need("camera_matrix") >> c.K;
  need("distortion_coefficients") >> c.dist;
  c.image_size.width = static_cast<int>(need("image_width"));
  c.image_size.height = static_cast<int>(need("image_height"));
  if (!fs["rms_reprojection_error_px"].empty()) c.rms_px = static_cast<double>(fs["rms_reprojection_error_px"]);
  if (!fs["views"].empty()) c.views = static_cast<int>(fs["views"]);
  if (c.K.rows != 3 || c.K.cols != 3) throw std::invalid_argument(path + ": camera_matrix: not 3x3");
  c.K.convertTo(c.K, CV_64F);
  c.dist.convertTo(c.dist, CV_64F);
  c.dist = c.dist.reshape(1, 1);
  const int nd = c.dist.cols;
  if (nd != 4 && nd != 5 && nd != 8 && nd != 12 && nd != 14)
    throw std::invalid_argument(path + ": distortion_coefficients: " + std::to_string(nd) + " values (4, 5, 8, 12 or 14)");
  const double fx = c.K.at<double>(0, 0), fy = c.K.at<double>(1, 1);
  if (!(fx > 0 && fy > 0 && std::isfinite(fx) && std::isfinite(fy)))
    throw std::invalid_argument(path + ": camera_matrix: focal length " + std::to_string(fx) + ", " + std::to_string(fy) +
                                " px is not positive");
  if (c.image_size.width <= 0 || c.image_size.height <= 0 || c.image_size.width > 20000 || c.image_size.height > 20000)
    throw std::invalid_argument(path + ": image_width/height: " + std::to_string(c.image_size.width) + "x" +
                                std::to_string(c.image_size.height) + " out of range");
  return c;
}

void SaveCamera(const CameraModel& cam, const std::string& path) {
  cv::FileStorage fs(path, cv::FileStorage::WRITE);
  if (!fs.isOpened()) throw std::runtime_error(path + ": cannot write");
  fs << "image_width" << cam.image_size.width << "image_height" << cam.image_size.height;
  fs << "camera_matrix" << cam.K << "distortion_coefficients" << cam.dist;
  fs << "rms_reprojection_error_px" << cam.rms_px << "views" << cam.views;
}

const Marker* MarkerSet::Find(int id) const {
  for (const auto& m : markers)
    if (m.id == id) return &m;
  return nullptr;
}

std::array<Vec3, 4> SquareCorners(const Vec3& centre_M, const Quat& q_M_marker, double size_m) {
  const double h = 0.5 * size_m;
  const std::array<Vec3, 4> local = {Vec3(-h, h, 0), Vec3(h, h, 0), Vec3(h, -h, 0), Vec3(-h, -h, 0)};
  std::array<Vec3, 4> out;
  for (int i = 0; i < 4; ++i) out[static_cast<size_t>(i)] = centre_M + q_M_marker * local[static_cast<size_t>(i)];
  return out;
}

Pose FitRigid(const std::vector<Vec3>& a, const std::vector<Vec3>& b, double* rms_m) {
  if (a.size() != b.size() || a.size() < 3)
    throw std::invalid_argument("rigid fit: needs at least 3 point pairs (got " + std::to_string(a.size()) + " and " +
                                std::to_string(b.size()) + ")");
  Vec3 ca = Vec3::Zero(), cb = Vec3::Zero();
  for (size_t i = 0; i < a.size(); ++i) ca += a[i], cb += b[i];
  ca /= static_cast<double>(a.size());
  cb /= static_cast<double>(b.size());
  Mat3 S = Mat3::Zero();
  for (size_t i = 0; i < a.size(); ++i) S += (a[i] - ca) * (b[i] - cb).transpose();
  Eigen::JacobiSVD<Mat3> svd(S, Eigen::ComputeFullU | Eigen::ComputeFullV);
  // Collinear or coincident points leave a rotation about their line free.
  if (svd.singularValues()(1) < 1e-12 * std::max(1.0, svd.singularValues()(0)))
    throw std::invalid_argument("rigid fit: the points are collinear");
  Mat3 D = Mat3::Identity();
  D(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1.0 : 1.0;  // no reflection
  const Mat3 R = svd.matrixV() * D * svd.matrixU().transpose();
  Pose X{cb - R * ca, Quat(R).normalized()};
  if (rms_m) {
    double s = 0;
    for (size_t i = 0; i < a.size(); ++i) s += (X.Apply(a[i]) - b[i]).squaredNorm();
    *rms_m = std::sqrt(s / static_cast<double>(a.size()));
  }
  return X;
}

MarkerSet ParseMarkerSet(const std::string& json_text, const std::string& source) {
  const nlohmann::json doc = config::ParseJsonText(json_text, source);
  config::JsonReader r(doc, source);
  r.RequireObject();
  r.RejectUnknown({"marker_set", "dictionary", "markers", "hand_in_markers", "registration", "camera_in_world"});
  MarkerSet s;
  if (auto n = r.Optional("marker_set")) {
    s.name = n->String();
    if (s.name.empty() || s.name.size() > 31) n->Fail("must be 1 to 31 characters (HandPose.marker_set)");
  }
  if (auto d = r.Optional("dictionary")) {
    s.dictionary = d->String();
    try {
      DictionaryByName(s.dictionary);
    } catch (const std::exception& e) {
      d->Fail(e.what(), false);
    }
  }
  const auto ms = r.Required("markers");
  if (ms.ArraySize() == 0) ms.Fail("needs at least one marker", false);
  for (size_t i = 0; i < ms.ArraySize(); ++i) {
    const auto m = ms.At(i);
    m.RejectUnknown({"id", "size_mm", "centre_mm", "rpy_deg", "corners_mm"});
    Marker mk;
    mk.id = m.Required("id").Integer(0, 999);
    if (s.Find(mk.id)) m.Required("id").Fail("duplicate marker id");
    if (auto c = m.Optional("corners_mm")) {
      if (m.Has("centre_mm") || m.Has("size_mm")) c->Fail("give corners_mm or centre_mm + size_mm, not both", false);
      if (c->ArraySize() != 4) c->Fail("must list 4 corners (top-left, top-right, bottom-right, bottom-left)", false);
      for (size_t k = 0; k < 4; ++k) mk.corners_M[k] = c->At(k).Vector3(-10000, 10000, kMm);
      const double e01 = (mk.corners_M[1] - mk.corners_M[0]).norm(), e12 = (mk.corners_M[2] - mk.corners_M[1]).norm();
      const double e23 = (mk.corners_M[3] - mk.corners_M[2]).norm(), e30 = (mk.corners_M[0] - mk.corners_M[3]).norm();
      mk.size_m = 0.25 * (e01 + e12 + e23 + e30);
      const double spread = std::max({e01, e12, e23, e30}) - std::min({e01, e12, e23, e30});
      if (mk.size_m < 1e-3 || spread > 0.05 * mk.size_m) c->Fail("the corners are not a square of at least 1 mm", false);
    } else {
      mk.size_m = m.Required("size_mm").Number(1.0, 1000.0) * kMm;
      const Vec3 centre = m.Required("centre_mm").Vector3(-10000, 10000, kMm);
      const Quat q = m.Has("rpy_deg") ? FromRpyDeg(m.Required("rpy_deg").Vector3(-360, 360)) : Quat::Identity();
      mk.corners_M = SquareCorners(centre, q, mk.size_m);
    }
    s.markers.push_back(mk);
  }
  if (auto h = r.Optional("hand_in_markers")) {
    if (r.Has("registration")) h->Fail("give hand_in_markers or registration, not both", false);
    s.X_MH = ReadPose(*h);
  }
  if (auto reg = r.Optional("registration")) {
    // Paired points: the same landmarks (e.g. touched with a pointer or read
    // off the phantom's CAD) in M and in H.
    reg->RejectUnknown({"points_markers_mm", "points_hand_mm"});
    const auto pm = ReadPoints(reg->Required("points_markers_mm"));
    const auto ph = ReadPoints(reg->Required("points_hand_mm"));
    if (pm.size() != ph.size() || pm.size() < 3)
      reg->Fail("points_markers_mm and points_hand_mm must pair at least 3 points (got " + std::to_string(pm.size()) +
                    " and " + std::to_string(ph.size()) + ")",
                false);
    try {
      // X_HM maps M points onto H points; the set's X_MH is its inverse.
      s.X_MH = FitRigid(pm, ph, &s.registration_rms_m).Inverse();
    } catch (const std::exception& e) {
      reg->Fail(e.what(), false);
    }
  }
  if (auto c = r.Optional("camera_in_world")) s.X_WC = ReadPose(*c);
  return s;
}

MarkerSet LoadMarkerSet(const std::string& path) { return ParseMarkerSet(config::ReadTextFile(path), path); }

Pose FromRvecTvec(const cv::Vec3d& rvec, const cv::Vec3d& tvec) {
  const Vec3 r(rvec[0], rvec[1], rvec[2]);
  const double angle = r.norm();
  Pose X;
  X.p_m = Vec3(tvec[0], tvec[1], tvec[2]);
  X.q = angle > 0 ? Quat(Eigen::AngleAxisd(angle, r / angle)) : Quat::Identity();
  return X;
}

void ToRvecTvec(const Pose& X, cv::Vec3d* rvec, cv::Vec3d* tvec) {
  const Eigen::AngleAxisd aa(X.q.normalized());
  const Vec3 r = aa.axis() * aa.angle();
  *rvec = cv::Vec3d(r.x(), r.y(), r.z());
  *tvec = cv::Vec3d(X.p_m.x(), X.p_m.y(), X.p_m.z());
}

double AngleBetween(const Quat& a, const Quat& b) {
  return 2.0 * std::asin(std::min(1.0, (a.conjugate() * b).vec().norm()));
}

MarkerSetEstimator::MarkerSetEstimator(const MarkerSet& set, const CameraModel& cam, EstimatorOptions options)
    : set_(set), cam_(cam), options_(options), dictionary_(DictionaryByName(set.dictionary)),
      params_(cv::aruco::DetectorParameters::create()) {
  if (options_.subpixel) params_->cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;
}

std::vector<Detection> MarkerSetEstimator::Detect(const cv::Mat& image) const {
  std::vector<std::vector<cv::Point2f>> corners;
  std::vector<int> ids;
  cv::aruco::detectMarkers(image, dictionary_, corners, ids, params_);
  std::vector<Detection> out;
  for (size_t i = 0; i < ids.size(); ++i) {
    if (!set_.Find(ids[i]) || corners[i].size() != 4) continue;
    Detection d;
    d.id = ids[i];
    for (size_t k = 0; k < 4; ++k) d.corners[k] = corners[i][k];
    out.push_back(d);
  }
  return out;
}

double MarkerSetEstimator::MarkerErrorPx(const Detection& d, const Pose& X_CM) const {
  const Marker* m = set_.Find(d.id);
  std::vector<cv::Point3d> obj;
  for (const auto& c : m->corners_M) obj.push_back(ToCv(c));
  cv::Vec3d rvec, tvec;
  ToRvecTvec(X_CM, &rvec, &tvec);
  std::vector<cv::Point2d> proj;
  cv::projectPoints(obj, rvec, tvec, cam_.K, cam_.dist, proj);
  double s = 0;
  for (size_t k = 0; k < 4; ++k) {
    const double dx = proj[k].x - d.corners[k].x, dy = proj[k].y - d.corners[k].y;
    s += dx * dx + dy * dy;
  }
  return std::sqrt(s / 4.0);
}

Estimate MarkerSetEstimator::Solve(const std::vector<Detection>& detections) const {
  Estimate e;
  e.detected = static_cast<int>(detections.size());
  if (detections.empty() || e.detected < options_.min_markers) return e;

  // 1. Hypotheses: each marker alone (IPPE for a square, both of its
  // solutions: a single square's pose is ambiguous under flips).
  Pose best;
  int best_inliers = -1;
  double best_err = 1e300;
  for (const auto& d : detections) {
    const Marker* m = set_.Find(d.id);
    const double h = 0.5 * m->size_m;
    const std::vector<cv::Point3d> square = {{-h, h, 0}, {h, h, 0}, {h, -h, 0}, {-h, -h, 0}};
    const std::vector<cv::Point2d> img(d.corners.begin(), d.corners.end());
    std::vector<cv::Mat> rvecs, tvecs;
    cv::solvePnPGeneric(square, img, cam_.K, cam_.dist, rvecs, tvecs, false, cv::SOLVEPNP_IPPE_SQUARE);
    // The marker's own frame L in M, from its corners (centre, x to the right, y up).
    const Vec3 c = 0.25 * (m->corners_M[0] + m->corners_M[1] + m->corners_M[2] + m->corners_M[3]);
    Vec3 x = (m->corners_M[1] - m->corners_M[0]) + (m->corners_M[2] - m->corners_M[3]);
    Vec3 y = (m->corners_M[0] - m->corners_M[3]) + (m->corners_M[1] - m->corners_M[2]);
    x.normalize();
    y = (y - y.dot(x) * x).normalized();
    Mat3 R;
    R << x, y, x.cross(y);
    const Pose X_ML{c, Quat(R).normalized()};
    for (size_t k = 0; k < rvecs.size(); ++k) {
      const Pose X_CL = FromRvecTvec(cv::Vec3d(rvecs[k]), cv::Vec3d(tvecs[k]));
      const Pose X_CM = X_CL * X_ML.Inverse();
      int inliers = 0;
      double err = 0;
      for (const auto& o : detections) {
        const double px = MarkerErrorPx(o, X_CM);
        if (px < options_.hypothesis_inlier_px) ++inliers, err += px;
      }
      if (inliers > best_inliers || (inliers == best_inliers && err < best_err)) {
        best_inliers = inliers, best_err = err, best = X_CM;
      }
    }
  }

  // 2. Refine on the inliers of the best hypothesis, then drop the worst
  // marker while it is beyond the threshold (iterative reweighting by removal).
  std::vector<const Detection*> used;
  for (const auto& d : detections) {
    if (MarkerErrorPx(d, best) < options_.hypothesis_inlier_px) {
      used.push_back(&d);
    } else {
      e.rejected_ids.push_back(d.id);
    }
  }
  Pose X = best;
  for (;;) {
    if (static_cast<int>(used.size()) < options_.min_markers || used.empty()) return e;
    std::vector<cv::Point3d> obj;
    std::vector<cv::Point2d> img;
    for (const Detection* d : used) {
      const Marker* m = set_.Find(d->id);
      for (size_t k = 0; k < 4; ++k) obj.push_back(ToCv(m->corners_M[k])), img.emplace_back(d->corners[k]);
    }
    cv::Vec3d rvec, tvec;
    ToRvecTvec(X, &rvec, &tvec);
    cv::solvePnP(obj, img, cam_.K, cam_.dist, rvec, tvec, true, cv::SOLVEPNP_ITERATIVE);
    X = FromRvecTvec(rvec, tvec);
    size_t worst = 0;
    double worst_px = -1;
    for (size_t i = 0; i < used.size(); ++i) {
      const double px = MarkerErrorPx(*used[i], X);
      if (px > worst_px) worst_px = px, worst = i;
    }
    if (worst_px <= options_.max_marker_error_px || used.size() == 1) break;
    e.rejected_ids.push_back(used[worst]->id);
    used.erase(used.begin() + static_cast<long>(worst));
  }
  if (MarkerErrorPx(*used.front(), X) > options_.max_marker_error_px && used.size() == 1) {
    e.rejected_ids.push_back(used.front()->id);
    return e;
  }

  // 3. Residual: the reprojection RMS, and the same at each corner's depth
  // in metres (err_px · z / f): what the fit's misfit is on the phantom.
  const double f = 0.5 * (cam_.K.at<double>(0, 0) + cam_.K.at<double>(1, 1));
  double s_px = 0, s_m = 0;
  int n = 0;
  cv::Vec3d rvec, tvec;
  ToRvecTvec(X, &rvec, &tvec);
  for (const Detection* d : used) {
    const Marker* m = set_.Find(d->id);
    std::vector<cv::Point3d> obj;
    for (const auto& c : m->corners_M) obj.push_back(ToCv(c));
    std::vector<cv::Point2d> proj;
    cv::projectPoints(obj, rvec, tvec, cam_.K, cam_.dist, proj);
    for (size_t k = 0; k < 4; ++k) {
      const double dx = proj[k].x - d->corners[k].x, dy = proj[k].y - d->corners[k].y;
      const double z = X.Apply(m->corners_M[k]).z();
      s_px += dx * dx + dy * dy;
      s_m += (dx * dx + dy * dy) * (z / f) * (z / f);
      ++n;
    }
    e.used_ids.push_back(d->id);
  }
  e.ok = true;
  e.X_CM = X;
  e.rms_px = std::sqrt(s_px / n);
  e.residual_m = std::sqrt(s_m / n);
  return e;
}

}  // namespace kwsim::tracker
