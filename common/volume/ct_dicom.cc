// DICOM series through GDCM: headers first (up to Pixel Data, so nothing
// sized by Rows/Columns is allocated before it is checked), one series,
// slices sorted along the slice normal, then the pixels slice by slice.
// Contract in volume_io.h.
#include <gdcmImage.h>
#include <gdcmImageReader.h>
#include <gdcmReader.h>
#include <gdcmStringFilter.h>
#include <gdcmTrace.h>

#include <algorithm>
#include <charconv>
#include <fstream>
#include <iterator>
#include <cmath>
#include <map>
#include <sstream>
#include <stdexcept>

#include "common/volume/ct_source.h"

namespace kwsim::volume::detail {
namespace fs = std::filesystem;
namespace {

constexpr size_t kMaxSlices = 4096;
constexpr uintmax_t kMaxFileBytes = uintmax_t{1} << 30;

std::string Trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r\n\0");
  if (b == std::string::npos) return {};
  const auto e = s.find_last_not_of(" \t\r\n\0");
  return s.substr(b, e - b + 1);
}

// Backslash-separated decimal strings.
std::vector<double> Numbers(const std::string& s) {
  std::vector<double> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, '\\')) {
    item = Trim(item);
    if (!item.empty() && item.front() == '+') item.erase(0, 1);
    double v = 0;
    const auto r = std::from_chars(item.data(), item.data() + item.size(), v);
    if (r.ec != std::errc() || r.ptr != item.data() + item.size() || !std::isfinite(v)) return {};
    out.push_back(v);
  }
  return out;
}

struct Slice {
  fs::path file;
  std::string series;
  Vec3 position_mm = Vec3::Zero();
  std::vector<double> orientation;  // 6
  std::vector<double> pixel_spacing;  // 2: row spacing, column spacing
  int rows = 0, cols = 0, bits = 0, signed_pixels = 0, samples = 1, frames = 1;
  std::string photometric;
  double slope = 1.0, intercept = 0.0;
  bool encapsulated = false;
  uintmax_t size = 0;
  double along = 0.0;  // position on the slice normal
};

std::string Text(const Vec3& v) {
  std::ostringstream s;
  s << v.x() << "\\" << v.y() << "\\" << v.z();
  return s.str();
}

// Returns false for a file to skip (not DICOM, no image, an RT object).
bool ReadHeader(const fs::path& p, Slice* s) {
  std::error_code ec;
  s->file = p;
  s->size = fs::file_size(p, ec);
  if (ec) throw std::runtime_error(p.string() + ": cannot open file");
  if (s->size > kMaxFileBytes) Fail(p, 0, "file size", std::to_string(s->size) + " bytes", "over 1 GiB (the import bound)");
  gdcm::Reader r;
  r.SetFileName(p.c_str());
  if (!r.ReadUpToTag(gdcm::Tag(0x7fe0, 0x0010))) return false;
  gdcm::StringFilter sf;
  sf.SetFile(r.GetFile());
  auto str = [&](uint16_t g, uint16_t e) { return Trim(sf.ToString(gdcm::Tag(g, e))); };
  const std::string modality = str(0x0008, 0x0060);
  if (modality.rfind("RT", 0) == 0) return false;
  const std::string rows = str(0x0028, 0x0010), cols = str(0x0028, 0x0011);
  if (rows.empty() || cols.empty()) return false;  // not an image
  auto integer = [&](const std::string& v, const char* field, int lo, int hi, int dflt) {
    if (v.empty()) return dflt;
    int x = 0;
    const auto res = std::from_chars(v.data(), v.data() + v.size(), x);
    if (res.ec != std::errc() || res.ptr != v.data() + v.size() || x < lo || x > hi) {
      Fail(p, 0, field, v, "must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    }
    return x;
  };
  s->rows = integer(rows, "Rows (0028,0010)", 1, 65535, 0);
  s->cols = integer(cols, "Columns (0028,0011)", 1, 65535, 0);
  s->bits = integer(str(0x0028, 0x0100), "BitsAllocated (0028,0100)", 1, 64, 16);
  if (s->bits != 8 && s->bits != 16) Fail(p, 0, "BitsAllocated (0028,0100)", std::to_string(s->bits), "only 8 or 16 bits are supported");
  s->signed_pixels = integer(str(0x0028, 0x0103), "PixelRepresentation (0028,0103)", 0, 1, 0);
  s->samples = integer(str(0x0028, 0x0002), "SamplesPerPixel (0028,0002)", 1, 4, 1);
  if (s->samples != 1) Fail(p, 0, "SamplesPerPixel (0028,0002)", std::to_string(s->samples), "only monochrome (1 sample) is supported");
  s->frames = integer(str(0x0028, 0x0008), "NumberOfFrames (0028,0008)", 1, 1 << 16, 1);
  if (s->frames != 1) Fail(p, 0, "NumberOfFrames (0028,0008)", std::to_string(s->frames), "multi-frame images are not supported");
  s->photometric = str(0x0028, 0x0004);
  if (!s->photometric.empty() && s->photometric != "MONOCHROME1" && s->photometric != "MONOCHROME2") {
    Fail(p, 0, "PhotometricInterpretation (0028,0004)", s->photometric, "only MONOCHROME1/2 are supported");
  }
  s->series = str(0x0020, 0x000e);
  const std::string ipp = str(0x0020, 0x0032), iop = str(0x0020, 0x0037), ps = str(0x0028, 0x0030);
  const auto pos = Numbers(ipp);
  if (pos.size() != 3) Fail(p, 0, "ImagePositionPatient (0020,0032)", ipp, "needs 3 finite numbers");
  s->position_mm = Vec3(pos[0], pos[1], pos[2]);
  s->orientation = Numbers(iop);
  if (s->orientation.size() != 6) Fail(p, 0, "ImageOrientationPatient (0020,0037)", iop, "needs 6 finite numbers");
  s->pixel_spacing = Numbers(ps);
  if (s->pixel_spacing.size() != 2 || !(s->pixel_spacing[0] > 0) || !(s->pixel_spacing[1] > 0)) {
    Fail(p, 0, "PixelSpacing (0028,0030)", ps, "needs 2 positive numbers");
  }
  const std::string sl = str(0x0028, 0x1053), ic = str(0x0028, 0x1052);
  if (!sl.empty()) {
    const auto v = Numbers(sl);
    if (v.size() != 1 || v[0] == 0.0) Fail(p, 0, "RescaleSlope (0028,1053)", sl, "needs one finite non-zero number");
    s->slope = v[0];
  }
  if (!ic.empty()) {
    const auto v = Numbers(ic);
    if (v.size() != 1) Fail(p, 0, "RescaleIntercept (0028,1052)", ic, "needs one finite number");
    s->intercept = v[0];
  }
  s->encapsulated = r.GetFile().GetHeader().GetDataSetTransferSyntax().IsEncapsulated();
  if (!s->encapsulated) {
    // Uncompressed: the file must be able to hold the pixels the header claims.
    const uintmax_t need = static_cast<uintmax_t>(s->rows) * s->cols * (s->bits / 8);
    if (need > s->size) {
      Fail(p, 0, "Rows x Columns x BitsAllocated", std::to_string(s->rows) + " x " + std::to_string(s->cols) + " x " + std::to_string(s->bits),
           "claims " + std::to_string(need) + " bytes of pixels but the file has " + std::to_string(s->size) + " bytes");
    }
  }
  return true;
}

}  // namespace

SourceImage ReadDicomSource(const std::vector<fs::path>& files_or_dir, const std::string& series_uid) {
  gdcm::Trace::SetWarning(false);
  gdcm::Trace::SetError(false);
  if (files_or_dir.empty()) throw std::runtime_error("DICOM series: no files given");
  std::vector<fs::path> files;
  const fs::path where = files_or_dir.front();
  std::error_code ec;
  if (files_or_dir.size() == 1 && fs::is_directory(where, ec)) {
    for (const auto& e : fs::directory_iterator(where, ec))
      if (e.is_regular_file()) files.push_back(e.path());
    if (ec) throw std::runtime_error(where.string() + ": cannot list directory: " + ec.message());
    std::sort(files.begin(), files.end());
  } else {
    for (const auto& f : files_or_dir) {
      if (!fs::is_regular_file(f, ec)) throw std::runtime_error(f.string() + ": not a regular file");
      files.push_back(f);
    }
  }
  std::map<std::string, std::vector<Slice>> series;
  for (const auto& f : files) {
    Slice s;
    if (!ReadHeader(f, &s)) continue;
    series[s.series].push_back(std::move(s));
  }
  if (series.empty()) throw std::runtime_error(where.string() + ": no DICOM image slices found");
  std::vector<Slice>* chosen = nullptr;
  if (!series_uid.empty()) {
    const auto it = series.find(series_uid);
    if (it == series.end()) {
      Fail(where, 0, "SeriesInstanceUID (0020,000e)", series_uid,
           "no such series here (found " + series.begin()->first + (series.size() > 1 ? ", ..." : "") + ")");
    }
    chosen = &it->second;
  } else if (series.size() > 1) {
    auto a = series.begin(), b = std::next(a);
    Fail(where, 0, "SeriesInstanceUID (0020,000e)", a->first + "' and '" + b->first,
         std::to_string(series.size()) + " series mixed (e.g. " + a->second.front().file.filename().string() + " and " +
             b->second.front().file.filename().string() + "): name one with dicom_series_uid");
  } else {
    chosen = &series.begin()->second;
  }
  std::vector<Slice>& sl = *chosen;
  if (sl.size() > kMaxSlices) Fail(where, 0, "slices", std::to_string(sl.size()), "more than 4096 slices (the import bound)");
  const Slice& s0 = sl.front();
  const Vec3 row(s0.orientation[0], s0.orientation[1], s0.orientation[2]);
  const Vec3 col(s0.orientation[3], s0.orientation[4], s0.orientation[5]);
  const Vec3 normal = row.cross(col);
  if (std::abs(row.norm() - 1) > 1e-3 || std::abs(col.norm() - 1) > 1e-3 || std::abs(row.dot(col)) > 1e-3) {
    std::ostringstream v;
    v << s0.orientation[0] << "\\" << s0.orientation[1] << "\\" << s0.orientation[2] << "\\" << s0.orientation[3] << "\\"
      << s0.orientation[4] << "\\" << s0.orientation[5];
    Fail(s0.file, 0, "ImageOrientationPatient (0020,0037)", v.str(), "row and column directions must be orthonormal");
  }
  for (Slice& s : sl) {
    auto differs = [](const std::vector<double>& a, const std::vector<double>& b, double tol) {
      for (size_t i = 0; i < a.size(); ++i)
        if (std::abs(a[i] - b[i]) > tol) return true;
      return false;
    };
    if (s.rows != s0.rows || s.cols != s0.cols) {
      Fail(s.file, 0, "Rows/Columns", std::to_string(s.rows) + "/" + std::to_string(s.cols),
           "differs from " + s0.file.filename().string() + " (" + std::to_string(s0.rows) + "/" + std::to_string(s0.cols) + ")");
    }
    if (s.bits != s0.bits || s.signed_pixels != s0.signed_pixels) {
      Fail(s.file, 0, "BitsAllocated/PixelRepresentation", std::to_string(s.bits) + "/" + std::to_string(s.signed_pixels),
           "differs from " + s0.file.filename().string());
    }
    if (differs(s.orientation, s0.orientation, 1e-4)) {
      Fail(s.file, 0, "ImageOrientationPatient (0020,0037)", "", "differs from " + s0.file.filename().string());
    }
    if (differs(s.pixel_spacing, s0.pixel_spacing, 1e-4)) {
      Fail(s.file, 0, "PixelSpacing (0028,0030)", "", "differs from " + s0.file.filename().string());
    }
    s.along = normal.dot(s.position_mm);
  }
  std::stable_sort(sl.begin(), sl.end(), [](const Slice& a, const Slice& b) { return a.along < b.along; });
  CheckSourceDims(where, "Columns x Rows x slices", s0.cols, s0.rows, static_cast<int64_t>(sl.size()));
  double dz = 0.0;
  if (sl.size() > 1) {
    std::vector<double> d;
    for (size_t i = 1; i < sl.size(); ++i) d.push_back(sl[i].along - sl[i - 1].along);
    std::vector<double> sorted = d;
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
    const double median = sorted[sorted.size() / 2];
    const double tol = std::max(1e-3, 1e-2 * std::abs(median));
    for (size_t i = 1; i < sl.size(); ++i) {
      const double gap = d[i - 1];
      const std::string pair = sl[i - 1].file.filename().string() + " (" + Text(sl[i - 1].position_mm) + ") and " +
                               sl[i].file.filename().string() + " (" + Text(sl[i].position_mm) + ")";
      if (!(gap > 1e-6)) Fail(where, 0, "ImagePositionPatient (0020,0032)", pair, "two slices at the same position");
      if (std::abs(gap - median) > tol) {
        std::ostringstream why;
        why << "uneven slice spacing: " << gap << " mm between these, " << median
            << " mm elsewhere (a missing slice?)";
        Fail(where, 0, "ImagePositionPatient (0020,0032)", pair, why.str());
      }
      // A sheared stack (gantry tilt) moves the slices sideways.
      const Vec3 side = (sl[i].position_mm - sl[0].position_mm) - normal * (sl[i].along - sl[0].along);
      if (side.norm() > std::max(1e-2, 1e-2 * median)) {
        Fail(sl[i].file, 0, "ImagePositionPatient (0020,0032)", Text(sl[i].position_mm),
             "off the slice normal through the first slice (a tilted or sheared stack is not supported)");
      }
    }
    dz = (sl.back().along - sl.front().along) / static_cast<double>(sl.size() - 1);
  } else {
    dz = s0.pixel_spacing[0];
  }

  SourceImage img;
  img.file = where;
  img.dims = Eigen::Vector3i(s0.cols, s0.rows, static_cast<int>(sl.size()));
  img.spacing_mm = Vec3(s0.pixel_spacing[1], s0.pixel_spacing[0], dz);
  img.spacing_field = "PixelSpacing (0028,0030) / slice positions";
  img.dirs_field = "ImageOrientationPatient (0020,0037)";
  img.origin_mm = sl.front().position_mm;
  img.dirs.col(0) = row;
  img.dirs.col(1) = col;
  img.dirs.col(2) = normal.normalized();
  const size_t per_slice = static_cast<size_t>(s0.rows) * s0.cols;
  img.values.resize(per_slice * sl.size());
  std::vector<char> buf;
  for (size_t k = 0; k < sl.size(); ++k) {
    const Slice& s = sl[k];
    gdcm::ImageReader ir;
    ir.SetFileName(s.file.c_str());
    if (!ir.Read()) throw std::runtime_error(s.file.string() + ": GDCM cannot read the image");
    if (!s.encapsulated) {
      // GDCM reads a short Pixel Data without complaint: the bytes after its
      // (last) tag must hold the pixels.
      std::ifstream in(s.file, std::ios::binary);
      const std::string bytes{std::istreambuf_iterator<char>(in), {}};
      const size_t tag = bytes.rfind(std::string("\xe0\x7f\x10\x00", 4));
      const size_t need = per_slice * static_cast<size_t>(s.bits / 8);
      if (tag == std::string::npos || tag + 8 + need > bytes.size()) {
        Fail(s.file, 0, "Pixel Data (7fe0,0010)", std::to_string(tag == std::string::npos ? 0 : bytes.size() - tag) + " bytes",
             "truncated: Rows x Columns x BitsAllocated needs " + std::to_string(need) + " bytes");
      }
    }
    const gdcm::Image& im = ir.GetImage();
    if (im.GetDimension(0) != static_cast<unsigned>(s.cols) || im.GetDimension(1) != static_cast<unsigned>(s.rows)) {
      Fail(s.file, 0, "Rows/Columns", std::to_string(s.rows) + "/" + std::to_string(s.cols), "do not match the pixel data");
    }
    const gdcm::PixelFormat pf = im.GetPixelFormat();
    const auto type = pf.GetScalarType();
    const int bytes = (type == gdcm::PixelFormat::INT8 || type == gdcm::PixelFormat::UINT8) ? 1
                      : (type == gdcm::PixelFormat::INT16 || type == gdcm::PixelFormat::UINT16) ? 2 : 0;
    if (!bytes) Fail(s.file, 0, "PixelFormat", std::to_string(static_cast<int>(type)), "only 8/16-bit integer pixels are supported");
    const size_t need = per_slice * static_cast<size_t>(bytes);
    if (im.GetBufferLength() != need) {
      Fail(s.file, 0, "Pixel Data (7fe0,0010)", std::to_string(im.GetBufferLength()) + " bytes",
           "expected " + std::to_string(need) + " (Rows x Columns x bytes)");
    }
    buf.resize(need);
    if (!im.GetBuffer(buf.data())) Fail(s.file, 0, "Pixel Data (7fe0,0010)", "", "truncated or cannot be decoded");
    float* out = img.values.data() + k * per_slice;
    const auto* u = reinterpret_cast<const unsigned char*>(buf.data());
    for (size_t i = 0; i < per_slice; ++i) {
      double raw = 0;
      switch (type) {
        case gdcm::PixelFormat::UINT8: raw = u[i]; break;
        case gdcm::PixelFormat::INT8: raw = static_cast<int8_t>(u[i]); break;
        case gdcm::PixelFormat::UINT16: raw = static_cast<uint16_t>(u[2 * i] | (u[2 * i + 1] << 8)); break;
        default: raw = static_cast<int16_t>(static_cast<uint16_t>(u[2 * i] | (u[2 * i + 1] << 8))); break;
      }
      out[i] = static_cast<float>(s.slope * raw + s.intercept);
    }
  }
  return img;
}

}  // namespace kwsim::volume::detail
