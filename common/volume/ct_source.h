// Internal to kwsim_volume: a source image as every reader hands it on (file
// values on the file's grid, LPS geometry in mm) and the one conversion to a
// Volume (calibration, labels, crop, resampling, bones) that all formats share.
// See volume_io.h for the contract.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "common/volume/volume_io.h"

namespace kwsim::volume::detail {

// Header-checked before any allocation (volume_io.h states them).
inline constexpr int kMaxDim = 16384;
inline constexpr int64_t kMaxSourceVoxels = int64_t{1} << 30;
inline constexpr int64_t kMaxOutputVoxels = int64_t{1} << 31;

struct SourceImage {
  std::filesystem::path file;  // for errors
  Eigen::Vector3i dims = Eigen::Vector3i::Zero();
  Vec3 spacing_mm = Vec3::Ones();
  Vec3 origin_mm = Vec3::Zero();  // first voxel's centre, LPS
  Mat3 dirs = Mat3::Identity();   // columns: index axis directions, LPS
  std::string dirs_field = "directions";
  int dirs_line = 0;
  std::string spacing_field = "spacing";
  int spacing_line = 0;
  // x fastest; the file's own rescale (NIfTI scl_*, DICOM Rescale) applied.
  std::vector<float> values;
};

[[noreturn]] void Fail(const std::filesystem::path& file, int line, std::string_view field, std::string_view value,
                       std::string_view why);
// Refuses dims outside [1, kMaxDim] or a product above kMaxSourceVoxels.
void CheckSourceDims(const std::filesystem::path& file, std::string_view field, int64_t nx, int64_t ny, int64_t nz);

SourceImage ReadNiftiSource(const std::filesystem::path& path);
SourceImage ReadDicomSource(const std::vector<std::filesystem::path>& files_or_dir, const std::string& series_uid);
// MetaImage/NRRD as values (a native kwsim file is refused: it holds no HU).
SourceImage ReadMetaNrrdSource(const std::filesystem::path& path);
// Any format by name ("" = by extension).
SourceImage ReadSource(const std::filesystem::path& path, const std::string& format, const std::string& series_uid);

ImportedCt BuildVolume(const SourceImage& img, const VolumeReadOptions& opt);

}  // namespace kwsim::volume::detail
