// Fuzz target: the CT volume loaders (common/volume/volume_io.h). They take
// paths, so each input is written to a scratch file first: NRRD when it
// starts with "NRRD", MetaImage otherwise. Everything after a line
// "KWSIM-FUZZ-DATA-FILE" becomes data.raw beside it (detached data; the
// header names it), the rest is the header file (.nhdr / .mhd); without the
// marker the file is .nrrd / .mha (attached or LOCAL data). An input that
// starts like a NIfTI header (sizeof_hdr 348 or 540) is written as in.nii.
// Bad input must throw std::runtime_error naming the file; a volume read
// must survive WriteMetaImage (native encoding) and ReadMetaImage unchanged.
#include <cmath>
#include <array>
#include <cstdio>
#include <exception>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>

#include "common/volume/volume_io.h"
#include "fuzz/fuzz_util.h"

namespace kwsim::fuzz {
namespace {

constexpr const char* kTarget = "volume";
constexpr std::string_view kDataMarker = "\nKWSIM-FUZZ-DATA-FILE\n";

void CheckRoundTrip(const volume::Volume& v) {
  const auto rt_path = ScratchDir() / "roundtrip.mha";
  std::optional<volume::Volume> read_back;
  try {
    volume::WriteMetaImage(v, rt_path, volume::VolumeFileEncoding::kNative);
    read_back.emplace(volume::ReadMetaImage(rt_path));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "round trip: %s\n", e.what());
    Die(kTarget, "WriteMetaImage/ReadMetaImage round trip of a volume that was read");
  }
  const volume::Volume& back = *read_back;
  KWSIM_FUZZ_CHECK(kTarget, back.dims_vox() == v.dims_vox());
  KWSIM_FUZZ_CHECK(kTarget, std::abs(back.voxel_size_m() - v.voxel_size_m()) <= 1e-12 * v.voxel_size_m());
  const double scale = 1.0 + v.X_WV().p_m.norm();
  KWSIM_FUZZ_CHECK(kTarget, (back.X_WV().p_m - v.X_WV().p_m).norm() <= 1e-9 * scale);
  KWSIM_FUZZ_CHECK(kTarget, back.X_WV().q.angularDistance(v.X_WV().q) <= 1e-6);
  std::array<volume::Voxel, volume::kBrickVoxels> a{}, b{};
  for (int32_t id = 0; id < v.brick_count(); ++id) {
    v.CopyBrick(id, a);
    back.CopyBrick(id, b);
    KWSIM_FUZZ_CHECK(kTarget, a == b);
    for (const volume::Voxel x : a) KWSIM_FUZZ_CHECK(kTarget, volume::IsValidVoxel(x));
  }
}

}  // namespace

Outcome FuzzVolume(std::span<const uint8_t> data) {
  const std::string_view in(reinterpret_cast<const char*>(data.data()), data.size());
  const size_t marker = in.find(kDataMarker);
  const bool detached = marker != std::string_view::npos;
  const std::string_view header = detached ? in.substr(0, marker + 1) : in;
  const bool nrrd = in.substr(0, 4) == "NRRD";
  // NIfTI-1/-2 (sizeof_hdr 348 or 540, little-endian): one .nii file.
  const bool nifti = in.substr(0, 4) == std::string_view("\x5c\x01\0\0", 4) || in.substr(0, 4) == std::string_view("\x1c\x02\0\0", 4);
  const auto& dir = ScratchDir();
  const auto path = dir / (nifti ? "in.nii" : nrrd ? (detached ? "in.nhdr" : "in.nrrd") : (detached ? "in.mhd" : "in.mha"));
  std::error_code ec;
  std::filesystem::remove(dir / "data.raw", ec);  // nothing left over from the last input
  WriteScratchFile(path, header);
  if (detached) WriteScratchFile(dir / "data.raw", in.substr(marker + kDataMarker.size()));

  Outcome outcome = Outcome::kRejected;
  try {
    const volume::Volume v = volume::ReadVolumeFile(path);
    CheckRoundTrip(v);
    outcome = Outcome::kAccepted;
  } catch (const std::runtime_error& e) {
    NoteRejection(kTarget, e.what());
    // Documented: a malformed file throws std::runtime_error naming the file.
    KWSIM_FUZZ_CHECK(kTarget, std::string_view(e.what()).substr(0, path.string().size()) == path.string());
  }
  std::filesystem::remove(path, ec);
  return outcome;
}

}  // namespace kwsim::fuzz

KWSIM_FUZZ_ENTRY(kwsim::fuzz::FuzzVolume)
