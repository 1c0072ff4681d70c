// Reading CT volumes into a Volume by mapping Hounsfield units to density
// and label: MetaImage .mhd/.mha and NRRD .nrrd/.nhdr (raw or gzip NRRD,
// little-endian, element types short/ushort/float/uchar), NIfTI-1/-2 (.nii,
// .nii.gz, .hdr/.img via libnifti2) and DICOM series (a directory or a list
// of files, via GDCM); and writing our own volumes as MetaImage.
// DESIGN section 5.
//
// Thread: any. Real-time safe: no (file I/O, allocation, throws).
//
// HU → density (DensityCalibration): by default the piecewise-linear map DRR
// tools use, ρ = max(min(0.001029·HU + 1.03, 0.0005886·HU + 1.03), 0) g/cc
// (water 0 → 1.03, −1000 → 0.001, 1000 → 1.6186); alternatives: linear
// ρ = 1 + HU/1000 (the map before issue 13 and the inverse of VoxelToHu, so
// our own kHounsfield export reads back exactly with it), or a table of
// (HU, ρ) points, linear between them and held at the ends. Every density is
// clamped to [0, 4.095] g/cc. HU → label (HuMapping defaults): air below
// −200 HU (fat, −120..−50, stays soft tissue), soft tissue [−200, 200),
// cancellous [200, 700), cortical [700, 3000), metal from 3000. Air is
// stored with density 0 (see volume.h). Or labels from a label volume
// beside the CT (LabelVolumeOptions): integer values mapped to tissues,
// sampled by nearest neighbour at each output voxel's centre; unmapped
// values (and points outside the label volume) fall back to the thresholds.
// A file's values become HU as slope·value + intercept: NIfTI's
// scl_slope/scl_inter and DICOM's Rescale Slope/Intercept first (per slice),
// then HuMapping's rescale_slope/rescale_intercept (1, 0 by default; e.g.
// 1, −1024 for an unsigned MetaImage stored with an offset).
//
// World frame: LPS (DICOM patient / ITK / 3D Slicer's files: +x towards the
// patient's left, +y posterior, +z superior), millimetres in the files,
// metres in X_WV. MetaImage is read as LPS, NRRD too unless its "space" is
// right-anterior-superior (then converted; other spaces are refused);
// NIfTI's RAS world is converted (x, y negated), so one object written as NRRD and as NIfTI loads to the
// same X_WV and world positions. NIfTI orientation: the sform when
// sform_code > 0, else the qform when qform_code > 0, else pixdim along the
// axes. DICOM: ImageOrientationPatient's row and column directions, slices
// sorted along their cross product by ImagePositionPatient; the slice
// spacing is the position difference (not SliceThickness) and uneven
// spacing (a missing slice) is refused naming the slices around the gap.
//
// Geometry: a file's origin is the centre of its first voxel; its axis
// directions must be orthonormal (no shear). The Volume's frame V starts at
// that voxel's outer corner, its axes along the file's index axes (direction
// cosines kept, not assumed axis-aligned); a left-handed file has its first
// index axis reversed (data mirrored, same world positions) since X_WV is a
// rotation. Volume voxels are cubes: an anisotropic file needs
// voxel_size_m, and is then resampled over the same physical box (trilinear
// in HU between voxel centres, clamped at the faces; labels from a label
// volume by nearest neighbour). Cropping (CropBox) keeps the source voxels
// whose index range covers a world box in mm (the index bounding box of its
// eight corners, clamped to the grid) or an index box, before resampling.
//
// Bounds (checked from the header before any allocation): each dimension in
// [1, 16384], at most 2^30 source voxels (1 Gi; 4 GiB as float HU), the
// resampled grid at most 16384 per axis and 2^31 voxels; NIfTI: dim[0] 2..7,
// dim[4..] = 1, at most 4 GiB of data, and an uncompressed file must hold
// vox_offset + the data (a .nii.gz is only found short by libnifti's read,
// after it allocated the ≤ 4 GiB claimed); DICOM: at most 4096 slices, each
// file at most 1 GiB, Rows × Columns × BitsAllocated within the file (GDCM
// allocates an element's declared length when it reads it: a malformed
// header inside a ≤ 1 GiB file can still cost up to that much). Peak memory
// of an import: the file's values as float (4 B/voxel) plus the Volume.
//
// Every malformed file (missing field, bad dimension, size mismatch,
// truncated data, unknown or unsupported type/encoding, non-finite or
// non-positive spacing, bad direction matrix, unreadable data file) throws
// std::runtime_error naming the file, the line or field, and the value.
#pragma once

#include <Eigen/Geometry>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "common/volume/volume.h"

namespace kwsim::volume {

struct HuMapping {
  double air_below_hu = -200.0;
  double cancellous_from_hu = 200.0;
  double cortical_from_hu = 700.0;
  double metal_from_hu = 3000.0;
  double rescale_slope = 1.0;
  double rescale_intercept = 0.0;

  // Throws std::invalid_argument unless every value is finite, the
  // thresholds increase and the slope is non-zero.
  void ValidateOrThrow() const;
};

struct DensityCalibration {
  enum class Kind { kDrrPiecewise, kLinear, kTable };
  Kind kind = Kind::kDrrPiecewise;
  // kTable: (HU, ρ g/cc) points, HU strictly increasing, at least 2.
  std::vector<std::pair<double, double>> table;

  double Density_gcc(double hu) const noexcept;
  // Throws std::invalid_argument naming the point for a bad table.
  void ValidateOrThrow() const;
};

// Linear: clamp(1 + HU/1000, 0, 4.095) (DensityCalibration kLinear).
double HuToDensity_gcc(double hu) noexcept;
// The DRR tools' piecewise map, clamped to [0, 4.095] (kDrrPiecewise).
double HuToDensityDrr_gcc(double hu) noexcept;
Tissue HuToTissue(double hu, const HuMapping& map) noexcept;
// Label by thresholds, density by the linear map (the pre-issue-13 voxel).
Voxel HuToVoxel(double hu, const HuMapping& map) noexcept;
Voxel HuToVoxel(double hu, const HuMapping& map, const DensityCalibration& cal) noexcept;
// Inverse density map for export: air → −1000, else (ρ − 1)·1000, rounded.
int VoxelToHu(Voxel v) noexcept;

// A region to keep, in the file's world frame (LPS mm) or in file indices.
struct CropBox {
  enum class Kind { kNone, kWorld, kIndex };
  Kind kind = Kind::kNone;
  Vec3 min_mm = Vec3::Zero(), max_mm = Vec3::Zero();  // kWorld
  // kIndex: first voxel kept and one past the last, per axis, in the file's
  // own index order (before any mirroring of a left-handed file).
  Eigen::Vector3i lo = Eigen::Vector3i::Zero(), hi = Eigen::Vector3i::Zero();
};

struct LabelVolumeOptions {
  std::filesystem::path file;       // empty: labels by HU thresholds
  std::map<int, Tissue> tissue_of;  // label value → tissue
};

// A bone named for the plan: the voxels of one label value of the label
// volume, or the bone (cortical/cancellous) voxels inside a world box.
struct BoneSpec {
  std::string name;
  std::optional<int> label_value;
  std::optional<Eigen::AlignedBox3d> region_mm;  // file world frame (LPS mm)
};

// A named bone's shape, estimated from its voxels in the file's world frame
// (metres): the principal axis of the voxel centres; base and head the
// extreme projections on it (the axis oriented so that its largest
// component is positive: base at the lower end); shaft radius √2 × the RMS
// distance from the axis over the middle third (exact for a solid
// cylinder); cortex thickness r·(1 − √(1 − f)) with f the middle third's
// cortical voxel fraction (exact for a round tube).
struct CtBone {
  std::string name;
  Vec3 base_m = Vec3::Zero(), head_m = Vec3::Zero();
  double shaft_radius_m = 0.0;
  double cortex_thickness_m = 0.0;
  int64_t voxels = 0;
};

struct VolumeReadOptions {
  HuMapping hu;
  DensityCalibration calibration;
  // 0: use the file's spacing, which must be isotropic. > 0: resample to
  // cubes of this size.
  double voxel_size_m = 0.0;
  CropBox crop;
  LabelVolumeOptions labels;
  std::vector<BoneSpec> bones;  // ImportCt only
  // DICOM: the series to read when a directory holds several; empty: the
  // only one (several is an error naming them).
  std::string dicom_series_uid;
};

// By extension: .mhd/.mha → ReadMetaImage, .nrrd/.nhdr → ReadNrrd,
// .nii/.nii.gz/.hdr/.img → ReadNifti, .dcm or a directory → ReadDicomSeries.
Volume ReadVolumeFile(const std::filesystem::path& path, const VolumeReadOptions& options = {});
Volume ReadMetaImage(const std::filesystem::path& path, const VolumeReadOptions& options = {});
Volume ReadNrrd(const std::filesystem::path& path, const VolumeReadOptions& options = {});
Volume ReadNifti(const std::filesystem::path& path, const VolumeReadOptions& options = {});
// A directory (every regular file in it; files GDCM cannot read, without
// pixel data or of an RT modality are skipped) or a list of files.
Volume ReadDicomSeries(const std::vector<std::filesystem::path>& files_or_dir, const VolumeReadOptions& options = {});

// "mha", "nrrd", "nifti", "dicom": the format ReadVolumeFile picks for a path.
std::string VolumeFormatOf(const std::filesystem::path& path);

struct ImportedCt {
  Volume volume;
  std::vector<CtBone> bones;  // in options.bones' order
};
// Reads the file in `format` ("" = by extension, else as VolumeFormatOf)
// and estimates options.bones. Throws std::runtime_error naming the bone
// when it has no voxels.
ImportedCt ImportCt(const std::filesystem::path& path, const std::string& format, const VolumeReadOptions& options);

enum class VolumeFileEncoding {
  // MET_USHORT of our packed voxels, tagged "KwsimVoxelEncoding =
  // Label4Density12": lossless (labels such as tendon survive), read back
  // verbatim by ReadMetaImage.
  kNative,
  // MET_SHORT Hounsfield units (VoxelToHu) for other tools; labels are
  // re-derived from HU when read back.
  kHounsfield,
};

// .mha: one file (ElementDataFile = LOCAL); .mhd: the header plus
// <stem>.raw beside it. Throws std::runtime_error naming the path when a file
// cannot be written, std::invalid_argument for another extension.
void WriteMetaImage(const Volume& volume, const std::filesystem::path& path,
                    VolumeFileEncoding encoding = VolumeFileEncoding::kNative);

}  // namespace kwsim::volume
