#include "common/volume/volume_export.h"

#include <zlib.h>

#include <algorithm>
#include <array>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <string_view>

namespace kwsim::volume {
namespace fs = std::filesystem;
namespace {

enum class Elem { kShort, kFloat, kUchar };
enum class Format { kNrrd, kNhdr, kMha, kMhd };

size_t ElemBytes(Elem e) { return e == Elem::kShort ? 2 : e == Elem::kFloat ? 4 : 1; }

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

// Shortest text that reads back to the same double.
std::string Num(double v) {
  if (v == 0.0) return "0";  // also −0
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

Format FormatOf(const fs::path& path) {
  const std::string ext = Lower(path.extension().string());
  if (ext == ".nrrd") return Format::kNrrd;
  if (ext == ".nhdr") return Format::kNhdr;
  if (ext == ".mha") return Format::kMha;
  if (ext == ".mhd") return Format::kMhd;
  throw std::invalid_argument("ExportVolume: " + path.string() + ": extension '" + path.extension().string() +
                              "' is not .nrrd, .nhdr, .mha or .mhd");
}

// A file written under "<path>.part" and renamed onto `path` by Commit().
class PartFile {
 public:
  explicit PartFile(fs::path path) : path_(std::move(path)), part_(path_.string() + ".part") {
    out_.open(part_, std::ios::binary | std::ios::trunc);
    if (!out_) throw std::runtime_error("ExportVolume: cannot create " + part_.string() + ": " + std::strerror(errno));
  }
  ~PartFile() {
    if (!committed_) {
      out_.close();
      std::error_code ec;
      fs::remove(part_, ec);
    }
  }
  PartFile(const PartFile&) = delete;
  PartFile& operator=(const PartFile&) = delete;

  void Write(const void* data, size_t n) {
    out_.write(static_cast<const char*>(data), static_cast<std::streamsize>(n));
    bytes_ += n;
    if (!out_) throw std::runtime_error("ExportVolume: cannot write " + part_.string() + " (disk full?)");
  }
  void Write(std::string_view s) { Write(s.data(), s.size()); }
  uint64_t bytes() const { return bytes_; }
  // Closes the part file (a later error leaves no file under the final name).
  void Close() {
    out_.close();
    if (!out_) throw std::runtime_error("ExportVolume: cannot write " + part_.string());
  }
  void Commit() {
    if (out_.is_open()) Close();
    std::error_code ec;
    fs::rename(part_, path_, ec);
    if (ec) throw std::runtime_error("ExportVolume: cannot rename " + part_.string() + " to " + path_.string() + ": " + ec.message());
    committed_ = true;
  }

 private:
  fs::path path_, part_;
  std::ofstream out_;
  uint64_t bytes_ = 0;
  bool committed_ = false;
};

// zlib deflate into a callback: gzip framing (NRRD "encoding: gzip") or
// zlib framing (MetaImage "CompressedData = True", as ITK writes it).
class Deflater {
 public:
  enum class Framing { kGzip, kZlib };
  Deflater(Framing framing, std::function<void(const char*, size_t)> sink) : sink_(std::move(sink)) {
    // Level 1: drilled volumes are mostly runs of air; higher levels cost
    // time for a few percent.
    const int window_bits = framing == Framing::kGzip ? 15 + 16 : 15;
    if (deflateInit2(&z_, 1, Z_DEFLATED, window_bits, 8, Z_DEFAULT_STRATEGY) != Z_OK)
      throw std::runtime_error("ExportVolume: zlib deflateInit2 failed");
  }
  ~Deflater() { deflateEnd(&z_); }
  Deflater(const Deflater&) = delete;
  Deflater& operator=(const Deflater&) = delete;

  void Feed(const char* data, size_t n) { Run(data, n, Z_NO_FLUSH); }
  void Finish() { Run(nullptr, 0, Z_FINISH); }

 private:
  void Run(const char* data, size_t n, int flush) {
    z_.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(data));
    z_.avail_in = static_cast<uInt>(n);  // callers feed slices well below 4 GiB
    int rc = Z_OK;
    do {
      z_.next_out = reinterpret_cast<Bytef*>(buf_.data());
      z_.avail_out = static_cast<uInt>(buf_.size());
      rc = deflate(&z_, flush);
      if (rc == Z_STREAM_ERROR) throw std::runtime_error("ExportVolume: zlib deflate failed");
      const size_t have = buf_.size() - z_.avail_out;
      if (have > 0) sink_(buf_.data(), have);
    } while (z_.avail_out == 0 || (flush == Z_FINISH && rc != Z_STREAM_END));
  }

  z_stream z_{};
  std::array<char, 1 << 16> buf_{};
  std::function<void(const char*, size_t)> sink_;
};

// Linear voxel indices (x + nx·(y + ny·z)) whose centres lie inside a wire.
std::vector<int64_t> MetalVoxels(const Volume& v, const std::vector<ExportWire>& wires) {
  std::vector<int64_t> out;
  const Eigen::Vector3i n = v.dims_vox();
  const double h = v.voxel_size_m();
  for (const ExportWire& w : wires) {
    const Vec3 a = v.ToVolume(w.rear_W), b = v.ToVolume(w.tip_W);
    const double len = (b - a).norm();
    if (!(len > 0.0)) continue;
    const Vec3 u = (b - a) / len;
    const double r2 = w.radius_m * w.radius_m;
    Eigen::Vector3i lo, hi;
    for (int d = 0; d < 3; ++d) {
      // Voxel i's centre is (i + 0.5)·h.
      const double mn = std::min(a[d], b[d]) - w.radius_m, mx = std::max(a[d], b[d]) + w.radius_m;
      lo[d] = static_cast<int>(std::max(0.0, std::ceil(mn / h - 0.5)));
      hi[d] = static_cast<int>(std::min<double>(n[d] - 1, std::floor(mx / h - 0.5)));
    }
    for (int z = lo.z(); z <= hi.z(); ++z)
      for (int y = lo.y(); y <= hi.y(); ++y)
        for (int x = lo.x(); x <= hi.x(); ++x) {
          const Vec3 c = v.VoxelCentre_V({x, y, z}) - a;
          const double t = c.dot(u);
          if (t < 0.0 || t > len || (c - t * u).squaredNorm() > r2) continue;
          out.push_back(x + static_cast<int64_t>(n.x()) * (y + static_cast<int64_t>(n.y()) * z));
        }
  }
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

template <class T>
void PutLE(char* dst, T value) {
  if constexpr (std::endian::native == std::endian::big) {
    std::array<char, sizeof(T)> b;
    std::memcpy(b.data(), &value, sizeof(T));
    std::reverse(b.begin(), b.end());
    std::memcpy(dst, b.data(), sizeof(T));
  } else {
    std::memcpy(dst, &value, sizeof(T));
  }
}

// The element values of one file, produced one z slice at a time.
struct BodySpec {
  Elem elem;
  // Per voxel value: from the 16-bit voxel through tables; metal overrides.
  std::array<int16_t, 4096> hu{};  // by density (mg/cc) for non-air voxels
  int16_t hu_air = -1000;
  int16_t hu_metal = 0;
  float metal_density = 0.0f;
};

void EmitBody(const Volume& v, const BodySpec& spec, const std::vector<int64_t>& metal,
              const std::function<void(const char*, size_t)>& emit) {
  const Eigen::Vector3i n = v.dims_vox();
  const size_t eb = ElemBytes(spec.elem);
  const size_t slice_voxels = static_cast<size_t>(n.x()) * static_cast<size_t>(n.y());
  std::vector<char> slice(slice_voxels * eb);
  auto put = [&](size_t i, Voxel vox) {
    char* d = slice.data() + i * eb;
    switch (spec.elem) {
      case Elem::kShort: PutLE<int16_t>(d, vox == 0 ? spec.hu_air : spec.hu[DensityOf_mgcc(vox)]); break;
      case Elem::kFloat: PutLE<float>(d, static_cast<float>(DensityOf_mgcc(vox) * 1e-3)); break;
      case Elem::kUchar: *d = static_cast<char>(static_cast<uint8_t>(LabelOf(vox))); break;
    }
  };
  auto put_metal = [&](size_t i) {
    char* d = slice.data() + i * eb;
    switch (spec.elem) {
      case Elem::kShort: PutLE<int16_t>(d, spec.hu_metal); break;
      case Elem::kFloat: PutLE<float>(d, spec.metal_density); break;
      case Elem::kUchar: *d = static_cast<char>(static_cast<uint8_t>(Tissue::kMetal)); break;
    }
  };
  auto metal_it = metal.begin();
  for (int z = 0; z < n.z(); ++z) {
    const int bz = z / kBrickEdge, lz = z % kBrickEdge;
    size_t i = 0;
    for (int y = 0; y < n.y(); ++y) {
      const int by = y / kBrickEdge, ly = y % kBrickEdge;
      for (int bx = 0; bx < v.brick_dims().x(); ++bx) {
        const Voxel* brick = v.BrickData(v.BrickId({bx, by, bz}));
        const int x_end = std::min(kBrickEdge, n.x() - bx * kBrickEdge);
        for (int lx = 0; lx < x_end; ++lx) put(i++, brick ? brick[BrickVoxelOffset(lx, ly, lz)] : Voxel{0});
      }
    }
    const int64_t slice_start = static_cast<int64_t>(z) * static_cast<int64_t>(slice_voxels);
    const int64_t slice_end = slice_start + static_cast<int64_t>(slice_voxels);
    for (; metal_it != metal.end() && *metal_it < slice_end; ++metal_it)
      put_metal(static_cast<size_t>(*metal_it - slice_start));
    emit(slice.data(), slice.size());
  }
}

const char* NrrdType(Elem e) { return e == Elem::kShort ? "short" : e == Elem::kFloat ? "float" : "uchar"; }
const char* MetType(Elem e) { return e == Elem::kShort ? "MET_SHORT" : e == Elem::kFloat ? "MET_FLOAT" : "MET_UCHAR"; }

struct Geometry {
  Eigen::Vector3i n;
  double h_mm;
  Mat3 R;
  Vec3 origin_mm;  // centre of voxel (0,0,0), world
};

Geometry GeometryOf(const Volume& v) {
  Geometry g;
  g.n = v.dims_vox();
  g.h_mm = v.voxel_size_m() * 1e3;
  g.R = v.X_WV().q.normalized().toRotationMatrix();
  g.origin_mm = v.ToWorld(Vec3::Constant(0.5 * v.voxel_size_m())) * 1e3;
  return g;
}

std::string OneLine(std::string s) {
  std::replace_if(s.begin(), s.end(), [](char c) { return c == '\n' || c == '\r'; }, ' ');
  return s;
}

std::string NrrdHeader(const Geometry& g, Elem elem, bool gzip, const std::string& content,
                       const std::vector<std::pair<std::string, std::string>>& keys, const std::string& data_file) {
  std::string s = "NRRD0004\n# Complete NRRD file format specification at:\n# http://teem.sourceforge.net/nrrd/format.html\n";
  s += "type: " + std::string(NrrdType(elem)) + "\ndimension: 3\nspace: left-posterior-superior\n";
  s += "sizes: " + std::to_string(g.n.x()) + " " + std::to_string(g.n.y()) + " " + std::to_string(g.n.z()) + "\n";
  s += "space directions:";
  for (int c = 0; c < 3; ++c) {
    const Vec3 d = g.R.col(c) * g.h_mm;
    s += " (";
    s += Num(d.x()) + "," + Num(d.y()) + "," + Num(d.z()) + ")";
  }
  s += "\nkinds: domain domain domain\n";
  if (ElemBytes(elem) > 1) s += "endian: little\n";
  s += std::string("encoding: ") + (gzip ? "gzip" : "raw") + "\n";
  s += "space units: \"mm\" \"mm\" \"mm\"\n";
  s += "space origin: (" + Num(g.origin_mm.x()) + "," + Num(g.origin_mm.y()) + "," + Num(g.origin_mm.z()) + ")\n";
  if (!content.empty()) s += "content: " + OneLine(content) + "\n";
  for (const auto& [k, v] : keys) s += k + ":=" + OneLine(v) + "\n";
  if (!data_file.empty()) s += "data file: " + data_file + "\n";
  return s;
}

std::string MetaHeader(const Geometry& g, Elem elem, bool compressed, uint64_t compressed_size,
                       const std::string& comment, const std::string& data_file) {
  std::string s;
  if (!comment.empty()) s += "Comment = " + OneLine(comment) + "\n";
  s += "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = False\n";
  s += std::string("CompressedData = ") + (compressed ? "True" : "False") + "\n";
  if (compressed) s += "CompressedDataSize = " + std::to_string(compressed_size) + "\n";
  // Each group of three is one index axis's direction (as ITK reads it).
  s += "TransformMatrix =";
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < 3; ++r) {
      s += ' ';
      s += Num(g.R(r, c));
    }
  s += "\nOffset = " + Num(g.origin_mm.x()) + " " + Num(g.origin_mm.y()) + " " + Num(g.origin_mm.z()) + "\n";
  s += "CenterOfRotation = 0 0 0\n";
  // MetaIO's name for ITK's LPS convention.
  s += "AnatomicalOrientation = RAI\n";
  s += "ElementSpacing = " + Num(g.h_mm) + " " + Num(g.h_mm) + " " + Num(g.h_mm) + "\n";
  s += "DimSize = " + std::to_string(g.n.x()) + " " + std::to_string(g.n.y()) + " " + std::to_string(g.n.z()) + "\n";
  s += "ElementType = " + std::string(MetType(elem)) + "\n";
  s += "ElementDataFile = " + data_file + "\n";
  return s;
}

// Writes one image (values or labels) in `format` at `path`; appends the
// files written to `result`.
void WriteImage(const Volume& v, const fs::path& path, Format format, const BodySpec& spec,
                const std::vector<int64_t>& metal, bool compress, const std::string& content,
                const std::vector<std::pair<std::string, std::string>>& keys, ExportResult* result) {
  const Geometry g = GeometryOf(v);
  auto stream_into = [&](PartFile& file) {
    if (compress) {
      Deflater z(format == Format::kNrrd || format == Format::kNhdr ? Deflater::Framing::kGzip : Deflater::Framing::kZlib,
                 [&](const char* d, size_t n) { file.Write(d, n); });
      EmitBody(v, spec, metal, [&](const char* d, size_t n) { z.Feed(d, n); });
      z.Finish();
    } else {
      EmitBody(v, spec, metal, [&](const char* d, size_t n) { file.Write(d, n); });
    }
  };
  // Header and data apart: the data first (a MetaImage header states its
  // compressed size), then the header naming it; both renamed into place.
  auto write_detached = [&](const char* data_ext, const auto& header_for) {
    const fs::path data = fs::path(path).replace_extension(data_ext);
    PartFile d(data);
    stream_into(d);
    d.Close();
    PartFile f(path);
    f.Write(header_for(data.filename().string(), d.bytes()));
    d.Commit();
    f.Commit();
    result->files.push_back(path);
    result->files.push_back(data);
    result->bytes += f.bytes() + d.bytes();
  };
  switch (format) {
    case Format::kNrrd: {
      PartFile f(path);
      f.Write(NrrdHeader(g, spec.elem, compress, content, keys, "") + "\n");
      stream_into(f);
      f.Commit();
      result->files.push_back(path);
      result->bytes += f.bytes();
      return;
    }
    case Format::kNhdr:
      // Relative: the data file is found beside the header wherever both move.
      write_detached(compress ? ".raw.gz" : ".raw", [&](const std::string& data_name, uint64_t) {
        return NrrdHeader(g, spec.elem, compress, content, keys, data_name);
      });
      return;
    case Format::kMha: {
      PartFile f(path);
      if (compress) {
        // CompressedDataSize precedes the data: compress into memory first
        // (drilled volumes are mostly air and shrink tens of times).
        std::string body;
        Deflater z(Deflater::Framing::kZlib, [&](const char* d, size_t n) { body.append(d, n); });
        EmitBody(v, spec, metal, [&](const char* d, size_t n) { z.Feed(d, n); });
        z.Finish();
        f.Write(MetaHeader(g, spec.elem, true, body.size(), content, "LOCAL"));
        f.Write(body);
      } else {
        f.Write(MetaHeader(g, spec.elem, false, 0, content, "LOCAL"));
        stream_into(f);
      }
      f.Commit();
      result->files.push_back(path);
      result->bytes += f.bytes();
      return;
    }
    case Format::kMhd:
      write_detached(compress ? ".zraw" : ".raw", [&](const std::string& data_name, uint64_t data_bytes) {
        return MetaHeader(g, spec.elem, compress, data_bytes, content, data_name);
      });
      return;
  }
}

int16_t ClampShort(double hu) {
  if (!std::isfinite(hu)) return -1000;
  return static_cast<int16_t>(std::clamp(std::lround(hu), -32768L, 32767L));
}

}  // namespace

void ExportOptions::ValidateOrThrow() const {
  if (!(std::isfinite(wire_density_gcc) && wire_density_gcc > 0.0 && wire_density_gcc < 30.0))
    throw std::invalid_argument("ExportOptions.wire_density_gcc = " + Num(wire_density_gcc) + ": expected (0, 30) g/cc");
  for (size_t i = 0; i < wires.size(); ++i) {
    const ExportWire& w = wires[i];
    if (!w.rear_W.allFinite() || !w.tip_W.allFinite())
      throw std::invalid_argument("ExportOptions.wires[" + std::to_string(i) + "]: end points not finite");
    if (!(std::isfinite(w.radius_m) && w.radius_m > 0.0 && w.radius_m < 0.05))
      throw std::invalid_argument("ExportOptions.wires[" + std::to_string(i) + "].radius_m = " + Num(w.radius_m) +
                                  ": expected (0, 0.05) m");
  }
}

LabelColour LabelColourOf(Tissue t) {
  switch (t) {
    case Tissue::kAir: return {0, 0, 0, 0};
    case Tissue::kSoftTissue: return {221, 130, 101, 255};
    case Tissue::kCancellous: return {230, 210, 160, 255};
    case Tissue::kCortical: return {241, 241, 230, 255};
    case Tissue::kTendon: return {200, 200, 235, 255};
    case Tissue::kNerve: return {244, 214, 49, 255};
    case Tissue::kVessel: return {216, 101, 79, 255};
    case Tissue::kMetal: return {120, 160, 210, 255};
  }
  return {255, 0, 255, 255};
}

fs::path LabelsPathFor(const fs::path& image_path) {
  fs::path p = image_path;
  p.replace_filename(image_path.stem().string() + "-labels" + image_path.extension().string());
  return p;
}

ExportResult ExportVolume(const Volume& volume, const fs::path& path, const ExportOptions& options) {
  const Format format = FormatOf(path);
  options.ValidateOrThrow();
  if (path.filename().empty() || path.stem().empty())
    throw std::invalid_argument("ExportVolume: '" + path.string() + "' has no file name");
  ExportResult result;
  const std::vector<int64_t> metal = MetalVoxels(volume, options.wires);
  result.metal_voxels = static_cast<int64_t>(metal.size());

  BodySpec values;
  const bool hu = options.quantity == ExportQuantity::kHounsfield;
  values.elem = hu ? Elem::kShort : Elem::kFloat;
  auto hu_of = [&](double rho) { return options.hu_of_density ? options.hu_of_density(rho) : (rho - 1.0) * 1000.0; };
  for (int mg = 0; mg < 4096; ++mg) values.hu[static_cast<size_t>(mg)] = ClampShort(hu_of(mg * 1e-3));
  values.hu_metal = ClampShort(hu_of(options.wire_density_gcc));
  values.metal_density = static_cast<float>(options.wire_density_gcc);

  const std::string content = options.description.empty() ? "kwsim drilled volume" : options.description;
  std::vector<std::pair<std::string, std::string>> keys = {
      {"kwsim_quantity", hu ? "HU" : "density_g_per_cc"},
      {"kwsim_hu_map", hu ? (options.hu_of_density ? "custom calibration; air -1000" : "(density_gcc - 1) * 1000; air -1000")
                          : "none"},
      {"kwsim_metal_voxels", std::to_string(metal.size())},
      {"kwsim_labels_file", options.labels ? LabelsPathFor(path).filename().string() : ""},
  };
  WriteImage(volume, path, format, values, metal, options.compress,
             content + (hu ? " (HU)" : " (density, g/cc)"), keys, &result);
  if (!options.labels) return result;

  BodySpec labels;
  labels.elem = Elem::kUchar;
  std::vector<std::pair<std::string, std::string>> label_keys = {{"kwsim_quantity", "tissue_label"}};
  for (int t = 0; t < kTissueCount; ++t)
    label_keys.emplace_back("kwsim_label_" + std::to_string(t), TissueName(static_cast<Tissue>(t)));
  const fs::path labels_path = LabelsPathFor(path);
  WriteImage(volume, labels_path, format, labels, metal, options.compress, content + " (tissue labels)", label_keys,
             &result);

  // 3D Slicer colour table: "value name R G B A".
  const fs::path legend = fs::path(path).replace_filename(path.stem().string() + "-labels.txt");
  PartFile f(legend);
  std::string text = "# kwsim tissue labels of " + labels_path.filename().string() +
                     " (3D Slicer colour table: value name R G B A)\n";
  for (int t = 0; t < kTissueCount; ++t) {
    const LabelColour c = LabelColourOf(static_cast<Tissue>(t));
    text += std::to_string(t) + " " + TissueName(static_cast<Tissue>(t)) + " " + std::to_string(c.r) + " " +
            std::to_string(c.g) + " " + std::to_string(c.b) + " " + std::to_string(c.a) + "\n";
  }
  f.Write(text);
  f.Commit();
  result.files.push_back(legend);
  result.bytes += f.bytes();
  return result;
}

}  // namespace kwsim::volume
