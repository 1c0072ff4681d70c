// NIfTI-1 / NIfTI-2 (.nii, .nii.gz, .hdr/.img) through libnifti2, after our
// own check of the header's dimensions and data size (libnifti would
// allocate whatever dim[] claims). Contract in volume_io.h.
#include <zlib.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <memory>
#include <sstream>
#include <stdexcept>

#define HAVE_ZLIB 1  // znzlib.h's struct layout must match the library's
extern "C" {
#include <nifti2_io.h>
}

#include "common/volume/ct_source.h"

namespace kwsim::volume::detail {
namespace fs = std::filesystem;
namespace {

constexpr uint64_t kMaxDataBytes = uint64_t{4} << 30;

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

bool EndsWith(const std::string& s, std::string_view e) {
  return s.size() >= e.size() && s.compare(s.size() - e.size(), e.size(), e) == 0;
}

// The file that holds the header: x.img → x.hdr (also .img.gz → .hdr.gz).
fs::path HeaderFile(const fs::path& p) {
  const std::string name = Lower(p.filename().string());
  std::string s = p.string();
  if (EndsWith(name, ".img")) return s.substr(0, s.size() - 4) + ".hdr";
  if (EndsWith(name, ".img.gz")) return s.substr(0, s.size() - 7) + ".hdr.gz";
  return p;
}

template <class T>
T Get(const unsigned char* b, size_t off, bool swap) {
  std::array<unsigned char, sizeof(T)> x{};
  std::memcpy(x.data(), b + off, sizeof(T));
  if (swap) std::reverse(x.begin(), x.end());
  T v;
  std::memcpy(&v, x.data(), sizeof(T));
  return v;
}

int BytesOf(int datatype) {
  switch (datatype) {
    case DT_UINT8:
    case DT_INT8: return 1;
    case DT_INT16:
    case DT_UINT16: return 2;
    case DT_INT32:
    case DT_UINT32:
    case DT_FLOAT32: return 4;
    case DT_FLOAT64: return 8;
    default: return 0;
  }
}

// Reads and checks the raw header (either version, either byte order).
void PrecheckHeader(const fs::path& data_path) {
  const fs::path hdr = HeaderFile(data_path);
  std::error_code ec;
  if (!fs::is_regular_file(hdr, ec)) throw std::runtime_error(hdr.string() + ": cannot open file (not a regular file)");
  std::array<unsigned char, 540> b{};
  int got = 0;
  {
    gzFile gz = gzopen(hdr.c_str(), "rb");  // plain files read through unchanged
    if (!gz) throw std::runtime_error(hdr.string() + ": cannot open file");
    got = gzread(gz, b.data(), static_cast<unsigned>(b.size()));
    gzclose(gz);
  }
  if (got < 348) Fail(hdr, 0, "header", std::to_string(std::max(got, 0)) + " bytes", "truncated (a NIfTI-1 header is 348 bytes)");
  const int32_t raw = Get<int32_t>(b.data(), 0, false);
  bool swap = false;
  int version = 0;
  for (const bool s : {false, true}) {
    const int32_t v = Get<int32_t>(b.data(), 0, s);
    if (v == 348) version = 1, swap = s;
    if (v == 540) version = 2, swap = s;
    if (version) break;
  }
  if (!version) Fail(hdr, 0, "sizeof_hdr", std::to_string(raw), "not a NIfTI-1 (348) or NIfTI-2 (540) header");
  if (version == 2 && got < 540) Fail(hdr, 0, "header", std::to_string(got) + " bytes", "truncated (a NIfTI-2 header is 540 bytes)");
  std::array<int64_t, 8> dim{};
  int datatype = 0;
  double vox_offset = 0;
  if (version == 1) {
    for (size_t i = 0; i < 8; ++i) dim[i] = Get<int16_t>(b.data(), 40 + 2 * i, swap);
    datatype = Get<int16_t>(b.data(), 70, swap);
    vox_offset = Get<float>(b.data(), 108, swap);
  } else {
    datatype = Get<int16_t>(b.data(), 12, swap);
    for (size_t i = 0; i < 8; ++i) dim[i] = Get<int64_t>(b.data(), 16 + 8 * i, swap);
    vox_offset = static_cast<double>(Get<int64_t>(b.data(), 168, swap));
  }
  std::ostringstream dims;
  for (size_t i = 0; i < 8; ++i) dims << (i ? " " : "") << dim[i];
  if (dim[0] < 2 || dim[0] > 7) Fail(hdr, 0, "dim[0]", std::to_string(dim[0]), "must be 2..7 (a 2-D or 3-D image)");
  for (int64_t i = 1; i <= dim[0]; ++i) {
    if (dim[static_cast<size_t>(i)] < 1) Fail(hdr, 0, "dim", dims.str(), "dim[" + std::to_string(i) + "] must be positive");
  }
  for (int64_t i = 4; i <= dim[0]; ++i) {
    if (dim[static_cast<size_t>(i)] != 1) {
      Fail(hdr, 0, "dim", dims.str(), "dim[" + std::to_string(i) + "] must be 1 (one 3-D volume only)");
    }
  }
  const int64_t nz = dim[0] >= 3 ? dim[3] : 1;
  CheckSourceDims(hdr, "dim[1..3]", dim[1], dim[2], nz);
  const int bytes = BytesOf(datatype);
  if (!bytes) {
    Fail(hdr, 0, "datatype", std::to_string(datatype),
         "unsupported (uint8, int8, int16, uint16, int32, uint32, float32, float64)");
  }
  const uint64_t data_bytes = static_cast<uint64_t>(dim[1] * dim[2] * nz) * static_cast<uint64_t>(bytes);
  if (data_bytes > kMaxDataBytes) Fail(hdr, 0, "dim/datatype", dims.str(), "data over 4 GiB (the import bound)");
  const std::string name = Lower(data_path.filename().string());
  const bool single = EndsWith(name, ".nii");
  const bool pair_plain = EndsWith(name, ".hdr") || EndsWith(name, ".img");
  if (single || pair_plain) {  // uncompressed: the file must hold the data the header claims
    const fs::path img = single ? data_path : fs::path(hdr).replace_extension(".img");
    const double off = single ? vox_offset : 0.0;
    const uintmax_t size = fs::file_size(img, ec);
    if (ec) throw std::runtime_error(img.string() + ": cannot open data file");
    if (!std::isfinite(off) || off < 0 || static_cast<double>(size) < off + static_cast<double>(data_bytes)) {
      std::ostringstream why;
      why << "truncated: vox_offset " << off << " + " << data_bytes << " bytes of data (dim " << dims.str()
          << ") but the file has " << size << " bytes";
      Fail(img, 0, "dim/vox_offset", dims.str(), why.str());
    }
  }
}

struct NiftiFree {
  void operator()(nifti_image* n) const { nifti_image_free(n); }
};

}  // namespace

SourceImage ReadNiftiSource(const fs::path& path) {
  PrecheckHeader(path);
  nifti_set_debug_level(0);
  std::unique_ptr<nifti_image, NiftiFree> nim(nifti_image_read(path.c_str(), 1));
  if (!nim || !nim->data) {
    throw std::runtime_error(path.string() + ": libnifti could not read the header or its data (truncated or malformed)");
  }
  SourceImage img;
  img.file = path;
  CheckSourceDims(path, "dim[1..3]", nim->nx, nim->ny, nim->nz);
  img.dims = Eigen::Vector3i(static_cast<int>(nim->nx), static_cast<int>(nim->ny), static_cast<int>(nim->nz));
  // Index → RAS mm; we keep LPS (x and y negated).
  Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
  if (nim->sform_code > 0) {
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) M(r, c) = nim->sto_xyz.m[r][c];
    img.dirs_field = img.spacing_field = "sform (srow_x, srow_y, srow_z)";
  } else if (nim->qform_code > 0) {
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) M(r, c) = nim->qto_xyz.m[r][c];
    img.dirs_field = "qform (quatern_b/c/d, qfac)";
    img.spacing_field = "pixdim";
  } else {
    M.diagonal().head<3>() = Vec3(nim->dx, nim->dy, nim->dz);
    img.dirs_field = "(no sform or qform)";
    img.spacing_field = "pixdim";
  }
  const Mat3 ras_to_lps = Vec3(-1, -1, 1).asDiagonal();
  const Mat3 A = ras_to_lps * M.topLeftCorner<3, 3>();
  img.origin_mm = ras_to_lps * M.topRightCorner<3, 1>();
  for (int d = 0; d < 3; ++d) {
    const double len = A.col(d).norm();
    if (!std::isfinite(len) || !(len > 0.0)) {
      std::ostringstream v;
      v << A.col(d).transpose();
      Fail(path, 0, img.spacing_field, v.str(), "axis " + std::to_string(d) + " has no length (zero or non-finite spacing)");
    }
    img.spacing_mm[d] = len;
    img.dirs.col(d) = A.col(d) / len;
  }
  double slope = nim->scl_slope, inter = nim->scl_inter;
  if (!std::isfinite(slope) || slope == 0.0) slope = 1.0, inter = 0.0;  // NIfTI: slope 0 = unscaled
  if (!std::isfinite(inter)) inter = 0.0;
  const size_t n = static_cast<size_t>(nim->nvox);
  if (n != static_cast<size_t>(img.dims.x()) * img.dims.y() * img.dims.z()) {
    Fail(path, 0, "dim", std::to_string(nim->nvox) + " voxels", "more than one 3-D volume");
  }
  img.values.resize(n);
  const void* d = nim->data;
  auto put = [&](auto* p) {
    for (size_t i = 0; i < n; ++i) img.values[i] = static_cast<float>(slope * static_cast<double>(p[i]) + inter);
  };
  switch (nim->datatype) {
    case DT_UINT8: put(static_cast<const uint8_t*>(d)); break;
    case DT_INT8: put(static_cast<const int8_t*>(d)); break;
    case DT_INT16: put(static_cast<const int16_t*>(d)); break;
    case DT_UINT16: put(static_cast<const uint16_t*>(d)); break;
    case DT_INT32: put(static_cast<const int32_t*>(d)); break;
    case DT_UINT32: put(static_cast<const uint32_t*>(d)); break;
    case DT_FLOAT32: put(static_cast<const float*>(d)); break;
    case DT_FLOAT64: put(static_cast<const double*>(d)); break;
    default: Fail(path, 0, "datatype", std::to_string(nim->datatype), "unsupported");
  }
  return img;
}

}  // namespace kwsim::volume::detail
