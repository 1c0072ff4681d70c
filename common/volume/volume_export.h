// Writing a (drilled) Volume for other tools: NRRD (.nrrd attached, .nhdr
// with its data file beside it) and MetaImage (.mha attached, .mhd with its
// data file), in Hounsfield units or density, with a label volume and a
// legend beside it, at the volume's place and orientation, so that a
// session's result opens in 3D Slicer or ITK-SNAP where the simulation had it.
// DESIGN section 5; README "Exporting the drilled volume".
//
// Thread: any. Real-time safe: no (file I/O, allocation, throws). The server
// calls it on a copy of its comm thread's mirror, on a worker thread.
//
// Geometry: the world frame W is written as the file's LPS space
// ("space: left-posterior-superior"), in mm, unchanged: the convention
// ReadNrrd/ReadMetaImage use, so an exported volume re-imports at the same
// place. The file's origin is the centre of voxel (0,0,0), X_WV·(h/2)(1,1,1),
// while V starts at that voxel's outer corner (volume_io.h); the axis
// directions are X_WV's rotation columns times h (oblique poses kept).
//
// Values (one voxel in the file per voxel of the volume, x fastest):
// - kHounsfield: short; air −1000 HU, any other voxel HU(ρ), by default
//   VoxelToHu's (ρ − 1)·1000 (the inverse of volume_io's reading map, so a
//   re-import gives the same density), or ExportOptions::hu_of_density
//   (e.g. the inverse of a CT calibration); rounded, clamped to a short.
// - kDensity: float g/cc as stored (0.001 g/cc steps), air 0.
// Labels: uchar, the Tissue ordinals (0 air … 7 metal), in
// <stem>-labels.<ext>; the NRRD headers name each label in key/value pairs
// (kwsim_label_N:=name) and <stem>-labels.txt is a 3D Slicer colour table
// ("N name R G B A" per line) naming and colouring them.
// Wires: each ExportWire cylinder (axis rear→tip, radius) turns every voxel
// whose centre lies inside it into metal (label 7, wire_density_gcc, or its
// HU), clipped to the grid: in CT a wire shows where it is, also where it
// sticks out of the bone.
//
// Files are written as "<name>.part" and renamed when complete: a reader
// never sees half a file under the final name. Throws std::invalid_argument
// for an unknown extension or bad options (naming the field and value) and
// std::runtime_error naming the path when a file cannot be written.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "common/volume/volume.h"

namespace kwsim::volume {

enum class ExportQuantity { kHounsfield, kDensity };

// A wire in the volume, burnt in as metal voxels.
struct ExportWire {
  Vec3 rear_W = Vec3::Zero();  // axis end points, world, m
  Vec3 tip_W = Vec3::Zero();
  double radius_m = 0.0;
};

struct ExportOptions {
  ExportQuantity quantity = ExportQuantity::kHounsfield;
  // NRRD "encoding: gzip" / MetaImage "CompressedData = True" (zlib);
  // false: raw.
  bool compress = true;
  bool labels = true;  // the label volume and legend beside the image
  std::vector<ExportWire> wires;
  // Stainless steel (K-wires: AISI 316L, 7.9–8.0 g/cc).
  double wire_density_gcc = 7.9;
  // HU written for a non-air voxel of density ρ (g/cc); empty: (ρ − 1)·1000.
  std::function<double(double density_gcc)> hu_of_density;
  // Free text for the header ("content" in NRRD, a comment in MetaImage).
  std::string description;

  // Throws std::invalid_argument naming the field and value.
  void ValidateOrThrow() const;
};

struct ExportResult {
  // Every file written, the image's header first (its data file next when
  // detached), then the labels' (same order), then the legend.
  std::vector<std::filesystem::path> files;
  int64_t metal_voxels = 0;  // voxels the wires turned into metal
  uint64_t bytes = 0;        // written in all
};

// The label volume's path for an image path: <stem>-labels<ext>.
std::filesystem::path LabelsPathFor(const std::filesystem::path& image_path);

// By extension: .nrrd (attached), .nhdr (+ <stem>.raw or .raw.gz), .mha
// (attached), .mhd (+ <stem>.raw or .zraw).
ExportResult ExportVolume(const Volume& volume, const std::filesystem::path& path, const ExportOptions& options = {});

// Tissue → Slicer colour table line colours (also used by the legend).
struct LabelColour {
  uint8_t r, g, b, a;
};
LabelColour LabelColourOf(Tissue t);

}  // namespace kwsim::volume
