// C-arm geometry for the X-ray client (issue: kwsim-xray; paper sections 1
// and 2.1): a point source and a flat detector about an isocentre, posed by
// two angles as a C-arm is, and the projection of world points to pixels.
//
// Frames. The hand frame H (common/volume/phantom.h): fingers along +y_H,
// dorsum +z_H, x_H radial → ulnar. At zero angles ("ap", for the hand the
// dorsopalmar view a hand radiograph is) the source lies on +z_H above the
// dorsum and the beam runs along −z_H; image columns run along +x_H and rows
// down the image along −y_H (fingers up). The C-arm is turned by
//   R = Rot(y_H, primary) · Rot(x_H, secondary),
// primary positive = "LAO" (a right-hand turn about the hand's long axis),
// negative = "RAO"; secondary positive = "CRAN", negative = "CAUD". So
// (u, v, d) = R · (x_H, −y_H, z_H), d pointing from the isocentre to the
// source. "lateral" is LAO90 (the source on the ulnar side), "oblique" LAO45.
//
// Pixels: (column i, row j), 0-based; pixel (i, j) covers detector
// coordinates [i, i+1) × [j, j+1) in pixel units, its centre at (i + 0.5,
// j + 0.5); the detector's centre is at (columns / 2, rows / 2) and lies on
// the line from the source through the isocentre.
//
// Thread: any; plain values. Not real-time (ParsePose may throw).
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <string_view>

#include "common/math/spatial.h"

namespace kwsim::xray {

struct PoseAngles {
  double primary_deg = 0.0;    // LAO + / RAO −
  double secondary_deg = 0.0;  // CRAN + / CAUD −
};

// "ap", "pa" (the same view for a hand on the table), "lateral", "oblique",
// or comma-separated LAO<deg>, RAO<deg>, CRAN<deg>, CAUD<deg> in any order
// (case-insensitive), e.g. "LAO30,CRAN10". Throws std::invalid_argument
// naming the text and what is wrong; angles within ±180°.
PoseAngles ParsePose(std::string_view text);
// "LAO30.0,CRAN10.0", the inverse of ParsePose for any angles.
std::string FormatPose(const PoseAngles& a);

struct CArmGeometry {
  double source_detector_m = 1.0;    // SDD
  double source_isocentre_m = 0.75;  // SOD / SID to the isocentre
  double detector_width_m = 0.2;
  double detector_height_m = 0.2;
  int columns = 512;
  int rows = 512;
  PoseAngles angles;
  Vec3 isocentre_W = Vec3::Zero();
  // Throws std::invalid_argument naming the field and value: distances
  // finite and positive, isocentre between source and detector, 16–4096
  // pixels a side (the range is up to 1024), detector 1 mm–1 m.
  void ValidateOrThrow() const;
  double magnification() const { return source_detector_m / source_isocentre_m; }
};

// The geometry made concrete in world coordinates.
struct Projector {
  Vec3 source_W = Vec3::Zero();
  Vec3 detector_centre_W = Vec3::Zero();
  Vec3 u_W = Vec3::UnitX();  // columns
  Vec3 v_W = Vec3::UnitY();  // rows
  Vec3 d_W = Vec3::UnitZ();  // isocentre → source (the detector's normal)
  double pixel_u_m = 0.0, pixel_v_m = 0.0;
  int columns = 0, rows = 0;

  // World position of a detector point in pixel coordinates (see above).
  Vec3 DetectorPoint_W(double i, double j) const {
    return detector_centre_W + (i - 0.5 * columns) * pixel_u_m * u_W + (j - 0.5 * rows) * pixel_v_m * v_W;
  }
  // Pixel coordinates where the ray from the source through p_W meets the
  // detector; empty for a point not between the source's plane and beyond
  // (behind the source).
  std::optional<Eigen::Vector2d> Project(const Vec3& p_W) const;
};

// X_WH: the hand frame in world (Scene.hand_pose).
Projector MakeProjector(const CArmGeometry& geometry, const Pose& X_WH);

}  // namespace kwsim::xray
