#include "client/xray/carm.h"

#include <Eigen/Geometry>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

namespace kwsim::xray {
namespace {

constexpr double kDegToRad = M_PI / 180.0;

[[noreturn]] void Bad(std::string_view text, const std::string& why) {
  throw std::invalid_argument("X-ray pose '" + std::string(text) + "': " + why +
                              " (expected ap, pa, lateral, oblique, or LAO/RAO/CRAN/CAUD<degrees> joined by commas, "
                              "e.g. LAO30,CRAN10)");
}

void RequireRange(const char* field, double v, double lo, double hi) {
  if (!std::isfinite(v) || v < lo || v > hi)
    throw std::invalid_argument("CArmGeometry: " + std::string(field) + " = " + std::to_string(v) + " is outside [" +
                                std::to_string(lo) + ", " + std::to_string(hi) + "]");
}

}  // namespace

PoseAngles ParsePose(std::string_view text) {
  std::string t;
  for (char c : text) t.push_back(static_cast<char>(std::tolower(static_cast<unsigned char>(c))));
  if (t == "ap" || t == "pa") return {};
  if (t == "lateral") return {90.0, 0.0};
  if (t == "oblique") return {45.0, 0.0};
  if (t.empty()) Bad(text, "empty");
  PoseAngles a;
  bool primary = false, secondary = false;
  size_t start = 0;
  while (start <= t.size()) {
    const size_t comma = t.find(',', start);
    const std::string part = t.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    start = comma == std::string::npos ? t.size() + 1 : comma + 1;
    size_t name_len = 0;
    while (name_len < part.size() && std::isalpha(static_cast<unsigned char>(part[name_len]))) ++name_len;
    const std::string name = part.substr(0, name_len), number = part.substr(name_len);
    if (number.empty()) Bad(text, "'" + part + "' has no angle");
    size_t used = 0;
    double deg = 0.0;
    try {
      deg = std::stod(number, &used);
    } catch (const std::exception&) {
      Bad(text, "'" + number + "' is not a number");
    }
    if (used != number.size()) Bad(text, "'" + number + "' is not a number");
    if (!std::isfinite(deg) || deg < 0.0 || deg > 180.0) Bad(text, "'" + part + "': the angle must be in [0, 180]");
    if (name == "lao" || name == "rao") {
      if (primary) Bad(text, "two LAO/RAO angles");
      primary = true;
      a.primary_deg = name == "lao" ? deg : -deg;
    } else if (name == "cran" || name == "caud") {
      if (secondary) Bad(text, "two CRAN/CAUD angles");
      secondary = true;
      a.secondary_deg = name == "cran" ? deg : -deg;
    } else {
      Bad(text, "'" + name + "' is not LAO, RAO, CRAN or CAUD");
    }
  }
  return a;
}

std::string FormatPose(const PoseAngles& a) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%s%.1f,%s%.1f", a.primary_deg < 0 ? "RAO" : "LAO", std::abs(a.primary_deg),
                a.secondary_deg < 0 ? "CAUD" : "CRAN", std::abs(a.secondary_deg));
  return buf;
}

void CArmGeometry::ValidateOrThrow() const {
  RequireRange("source_detector_m", source_detector_m, 0.05, 10.0);
  RequireRange("source_isocentre_m", source_isocentre_m, 0.01, source_detector_m * 0.999);
  RequireRange("detector_width_m", detector_width_m, 1e-3, 1.0);
  RequireRange("detector_height_m", detector_height_m, 1e-3, 1.0);
  RequireRange("columns", columns, 16, 4096);
  RequireRange("rows", rows, 16, 4096);
  RequireRange("angles.primary_deg", angles.primary_deg, -180.0, 180.0);
  RequireRange("angles.secondary_deg", angles.secondary_deg, -180.0, 180.0);
  if (!isocentre_W.allFinite()) throw std::invalid_argument("CArmGeometry: isocentre_W is not finite");
}

std::optional<Eigen::Vector2d> Projector::Project(const Vec3& p_W) const {
  // Ray s + t (p − s) meets the detector plane (x − c)·d = 0 at
  // t = (c − s)·d / (p − s)·d; the point must lie on the source's detector side.
  const double denom = (p_W - source_W).dot(d_W);
  if (!(denom < 0.0)) return std::nullopt;
  const double t = (detector_centre_W - source_W).dot(d_W) / denom;
  const Vec3 q = source_W + t * (p_W - source_W) - detector_centre_W;
  return Eigen::Vector2d(q.dot(u_W) / pixel_u_m + 0.5 * columns, q.dot(v_W) / pixel_v_m + 0.5 * rows);
}

Projector MakeProjector(const CArmGeometry& g, const Pose& X_WH) {
  g.ValidateOrThrow();
  const Quat R_H = Quat(Eigen::AngleAxisd(g.angles.primary_deg * kDegToRad, Vec3::UnitY())) *
                   Quat(Eigen::AngleAxisd(g.angles.secondary_deg * kDegToRad, Vec3::UnitX()));
  const Quat R_W = X_WH.q * R_H;
  Projector p;
  p.u_W = R_W * Vec3::UnitX();
  p.v_W = R_W * (-Vec3::UnitY());
  p.d_W = R_W * Vec3::UnitZ();
  p.source_W = g.isocentre_W + g.source_isocentre_m * p.d_W;
  p.detector_centre_W = g.isocentre_W - (g.source_detector_m - g.source_isocentre_m) * p.d_W;
  p.columns = g.columns;
  p.rows = g.rows;
  p.pixel_u_m = g.detector_width_m / g.columns;
  p.pixel_v_m = g.detector_height_m / g.rows;
  return p;
}

}  // namespace kwsim::xray
