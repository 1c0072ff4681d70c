#include "common/volume/volume_io.h"

#include <zlib.h>

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iomanip>
#include <map>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "common/volume/ct_source.h"

namespace kwsim::volume {
namespace fs = std::filesystem;

namespace detail {

void Fail(const fs::path& file, int line, std::string_view field, std::string_view value, std::string_view why) {
  std::string msg = file.string();
  if (line > 0) msg += ":" + std::to_string(line);
  msg += ": " + std::string(field);
  msg += " = '" + std::string(value) + "': " + std::string(why);
  throw std::runtime_error(msg);
}

void CheckSourceDims(const fs::path& file, std::string_view field, int64_t nx, int64_t ny, int64_t nz) {
  const std::string v = std::to_string(nx) + " " + std::to_string(ny) + " " + std::to_string(nz);
  for (const int64_t n : {nx, ny, nz})
    if (n < 1 || n > kMaxDim) Fail(file, 0, field, v, "each size must be in [1, 16384]");
  if (nx * ny * nz > kMaxSourceVoxels) Fail(file, 0, field, v, "more than 2^30 voxels (the import bound)");
}

}  // namespace detail

namespace {

using detail::Fail;
using detail::kMaxDim;
constexpr const char* kNativeTag = "Label4Density12";

enum class Elem { kInt16, kUint16, kFloat32, kUint8 };
size_t ElemSize(Elem e) {
  switch (e) {
    case Elem::kInt16:
    case Elem::kUint16: return 2;
    case Elem::kFloat32: return 4;
    case Elem::kUint8: return 1;
  }
  return 1;
}

// Everything a reader learns from a header, in the file's units (mm).
struct Header {
  fs::path file;
  Eigen::Vector3i dims = Eigen::Vector3i::Zero();
  Vec3 spacing_mm = Vec3::Ones();
  Vec3 origin_mm = Vec3::Zero();
  Mat3 dirs = Mat3::Identity();  // columns: index axis directions
  std::string dirs_field = "directions";
  int dirs_line = 0;
  std::string spacing_field = "spacing";
  int spacing_line = 0;
  Elem elem = Elem::kUint8;
  bool native = false;
  fs::path data_file;          // empty: data follows the header in `file`
  size_t attached_offset = 0;  // where attached data starts
  int64_t byte_skip = 0;       // detached: bytes to skip, −1 = data ends the file
  int64_t line_skip = 0;       // detached (NRRD): lines to skip first
  std::string data_field;      // for size errors
  bool gzip = false;           // NRRD encoding: gzip
  int encoding_line = 0;
};

std::string_view Trim(std::string_view s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string_view::npos) return {};
  const auto e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

std::string Lower(std::string_view s) {
  std::string out(s);
  std::transform(out.begin(), out.end(), out.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return out;
}

std::vector<std::string_view> Tokens(std::string_view s, std::string_view seps = " \t") {
  std::vector<std::string_view> out;
  size_t i = 0;
  while (i < s.size()) {
    const size_t b = s.find_first_not_of(seps, i);
    if (b == std::string_view::npos) break;
    size_t e = s.find_first_of(seps, b);
    if (e == std::string_view::npos) e = s.size();
    out.push_back(s.substr(b, e - b));
    i = e;
  }
  return out;
}

bool ParseDouble(std::string_view s, double* out) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto r = std::from_chars(s.data(), s.data() + s.size(), *out);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

bool ParseInt(std::string_view s, int64_t* out) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto r = std::from_chars(s.data(), s.data() + s.size(), *out);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

std::string ReadAll(const fs::path& path, const fs::path& referenced_by, std::string_view field) {
  // A device or FIFO (/dev/zero, /dev/stdin) would be read without end, or block.
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (!ec && fs::exists(st) && !fs::is_regular_file(st)) {
    if (referenced_by.empty()) throw std::runtime_error(path.string() + ": not a regular file");
    Fail(referenced_by, 0, field, path.string(), "data file is not a regular file");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    if (referenced_by.empty()) throw std::runtime_error(path.string() + ": cannot open file");
    Fail(referenced_by, 0, field, path.string(), "cannot open data file");
  }
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// A field value with its line, as read.
struct Field {
  std::string value;
  int line = 0;
};
using Fields = std::map<std::string, Field>;  // lower-case keys

const Field* Find(const Fields& f, std::initializer_list<const char*> keys, std::string* which = nullptr) {
  for (const char* k : keys) {
    const auto it = f.find(k);
    if (it != f.end()) {
      if (which) *which = k;
      return &it->second;
    }
  }
  return nullptr;
}

Eigen::Vector3i ParseDims(const Header& h, const Field& f, std::string_view name) {
  const auto t = Tokens(f.value);
  if (t.size() != 3) Fail(h.file, f.line, name, f.value, "needs 3 sizes (3-D volumes only)");
  Eigen::Vector3i d;
  for (int i = 0; i < 3; ++i) {
    int64_t v = 0;
    if (!ParseInt(t[static_cast<size_t>(i)], &v) || v < 1 || v > kMaxDim) {
      Fail(h.file, f.line, name, f.value, "each size must be an integer in [1, 16384]");
    }
    d[i] = static_cast<int>(v);
  }
  return d;
}

Vec3 ParseSpacing(const Header& h, const Field& f, std::string_view name) {
  const auto t = Tokens(f.value);
  if (t.size() != 3) Fail(h.file, f.line, name, f.value, "needs 3 spacings");
  Vec3 s;
  for (int i = 0; i < 3; ++i) {
    double v = 0;
    if (!ParseDouble(t[static_cast<size_t>(i)], &v)) Fail(h.file, f.line, name, f.value, "not a number");
    if (!std::isfinite(v) || v <= 0.0) Fail(h.file, f.line, name, f.value, "spacing must be finite and positive");
    s[i] = v;
  }
  return s;
}

template <size_t N>
std::array<double, N> ParseFinite(const Header& h, const Field& f, std::string_view name, std::string_view seps) {
  const auto t = Tokens(f.value, seps);
  if (t.size() != N) Fail(h.file, f.line, name, f.value, "needs " + std::to_string(N) + " numbers");
  std::array<double, N> out{};
  for (size_t i = 0; i < N; ++i) {
    if (!ParseDouble(t[i], &out[i]) || !std::isfinite(out[i])) {
      Fail(h.file, f.line, name, f.value, "needs finite numbers");
    }
  }
  return out;
}

// ---- MetaImage ---------------------------------------------------------------

Header ParseMetaImage(const fs::path& path, const std::string& text) {
  Header h;
  h.file = path;
  Fields f;
  size_t pos = 0;
  int line_no = 0;
  bool have_data = false;
  while (pos < text.size()) {
    size_t eol = text.find('\n', pos);
    if (eol == std::string::npos) eol = text.size();
    const std::string_view line = Trim(std::string_view(text).substr(pos, eol - pos));
    ++line_no;
    pos = std::min(text.size(), eol + 1);
    if (line.empty()) continue;
    const size_t eq = line.find('=');
    if (eq == std::string_view::npos) Fail(path, line_no, "line", line, "expected 'Key = Value'");
    const std::string key = Lower(Trim(line.substr(0, eq)));
    f[key] = {std::string(Trim(line.substr(eq + 1))), line_no};
    if (key == "elementdatafile") {
      have_data = true;
      h.attached_offset = pos;
      break;  // the data file field ends the header
    }
  }
  auto need = [&](const char* key, const char* name) -> const Field& {
    const Field* x = Find(f, {key});
    if (!x) Fail(path, 0, name, "", "missing field");
    return *x;
  };
  if (const Field* x = Find(f, {"objecttype"}); x && Lower(x->value) != "image") {
    Fail(path, x->line, "ObjectType", x->value, "only Image is supported");
  }
  const Field& nd = need("ndims", "NDims");
  if (nd.value != "3") Fail(path, nd.line, "NDims", nd.value, "only 3-D volumes are supported");
  h.dims = ParseDims(h, need("dimsize", "DimSize"), "DimSize");
  std::string which;
  if (const Field* x = Find(f, {"elementspacing", "elementsize"}, &which)) {
    h.spacing_field = which == "elementspacing" ? "ElementSpacing" : "ElementSize";
    h.spacing_line = x->line;
    h.spacing_mm = ParseSpacing(h, *x, h.spacing_field);
  }
  if (const Field* x = Find(f, {"offset", "position", "origin"}, &which)) {
    const auto o = ParseFinite<3>(h, *x, which, " \t");
    h.origin_mm = Vec3(o[0], o[1], o[2]);
  }
  if (const Field* x = Find(f, {"transformmatrix", "rotation", "orientation"}, &which)) {
    const auto m = ParseFinite<9>(h, *x, which, " \t");
    for (int c = 0; c < 3; ++c) h.dirs.col(c) = Vec3(m[static_cast<size_t>(3 * c)], m[static_cast<size_t>(3 * c + 1)], m[static_cast<size_t>(3 * c + 2)]);
    h.dirs_field = which == "transformmatrix" ? "TransformMatrix" : (which == "rotation" ? "Rotation" : "Orientation");
    h.dirs_line = x->line;
  }
  const Field& et = need("elementtype", "ElementType");
  if (et.value == "MET_SHORT") {
    h.elem = Elem::kInt16;
  } else if (et.value == "MET_USHORT") {
    h.elem = Elem::kUint16;
  } else if (et.value == "MET_FLOAT") {
    h.elem = Elem::kFloat32;
  } else if (et.value == "MET_UCHAR") {
    h.elem = Elem::kUint8;
  } else {
    Fail(path, et.line, "ElementType", et.value, "unsupported element type (MET_SHORT, MET_USHORT, MET_FLOAT, MET_UCHAR)");
  }
  if (const Field* x = Find(f, {"elementnumberofchannels"}); x && x->value != "1") {
    Fail(path, x->line, "ElementNumberOfChannels", x->value, "only 1 channel is supported");
  }
  if (const Field* x = Find(f, {"binarydata"}); x && Lower(x->value) != "true") {
    Fail(path, x->line, "BinaryData", x->value, "only binary data is supported");
  }
  if (const Field* x = Find(f, {"compresseddata"}); x && Lower(x->value) != "false") {
    Fail(path, x->line, "CompressedData", x->value, "compressed data is not supported");
  }
  for (const char* k : {"binarydatabyteordermsb", "elementbyteordermsb"}) {
    if (const Field* x = Find(f, {k}); x && Lower(x->value) != "false" && ElemSize(h.elem) > 1) {
      Fail(path, x->line, k == std::string("binarydatabyteordermsb") ? "BinaryDataByteOrderMSB" : "ElementByteOrderMSB",
           x->value, "big-endian data is not supported");
    }
  }
  if (const Field* x = Find(f, {"kwsimvoxelencoding"})) {
    if (x->value != kNativeTag || h.elem != Elem::kUint16) {
      Fail(path, x->line, "KwsimVoxelEncoding", x->value,
           std::string("only ") + kNativeTag + " with ElementType MET_USHORT is known");
    }
    h.native = true;
  }
  if (!have_data) Fail(path, 0, "ElementDataFile", "", "missing field (it must end the header)");
  const Field& df = f["elementdatafile"];
  h.data_field = "ElementDataFile";
  if (Lower(df.value) == "local") {
    h.data_file.clear();
  } else if (df.value.empty() || Lower(df.value) == "list" || df.value.find('%') != std::string::npos ||
             Tokens(df.value).size() != 1) {
    Fail(path, df.line, "ElementDataFile", df.value, "only LOCAL or a single file name is supported");
  } else {
    h.data_file = path.parent_path() / df.value;
  }
  if (const Field* x = Find(f, {"headersize"})) {
    int64_t v = 0;
    if (!ParseInt(x->value, &v) || v < -1) Fail(path, x->line, "HeaderSize", x->value, "must be an integer >= -1");
    h.byte_skip = v;
  }
  return h;
}

// ---- NRRD --------------------------------------------------------------------

Vec3 ParseNrrdVector(const Header& h, const Field& f, std::string_view field, std::string_view token) {
  if (token.size() < 2 || token.front() != '(' || token.back() != ')') {
    Fail(h.file, f.line, field, f.value, "expected a vector like (1,0,0)");
  }
  const Field inner{std::string(token.substr(1, token.size() - 2)), f.line};
  const auto v = ParseFinite<3>(h, inner, field, ", \t");
  return Vec3(v[0], v[1], v[2]);
}

Header ParseNrrd(const fs::path& path, const std::string& text) {
  Header h;
  h.file = path;
  Fields f;
  size_t pos = 0;
  int line_no = 0;
  bool blank = false;
  while (pos < text.size()) {
    size_t eol = text.find('\n', pos);
    if (eol == std::string::npos) eol = text.size();
    std::string_view raw = std::string_view(text).substr(pos, eol - pos);
    if (!raw.empty() && raw.back() == '\r') raw.remove_suffix(1);
    ++line_no;
    pos = std::min(text.size(), eol + 1);
    if (line_no == 1) {
      if (raw.substr(0, 7) != "NRRD000") {
        Fail(path, 1, "magic", raw.substr(0, 16), "not a NRRD file (expected NRRD0001 .. NRRD0005)");
      }
      continue;
    }
    if (raw.empty()) {
      blank = true;
      break;  // attached data follows
    }
    if (raw.front() == '#') continue;
    if (raw.find(":=") != std::string_view::npos) continue;  // key/value pairs carry nothing we need
    const size_t colon = raw.find(": ");
    if (colon == std::string_view::npos) Fail(path, line_no, "line", raw, "expected 'field: value'");
    f[Lower(Trim(raw.substr(0, colon)))] = {std::string(Trim(raw.substr(colon + 2))), line_no};
  }
  if (line_no == 0) Fail(path, 1, "magic", "", "empty file");
  h.attached_offset = pos;
  auto need = [&](const char* key) -> const Field& {
    const Field* x = Find(f, {key});
    if (!x) Fail(path, 0, key, "", "missing field");
    return *x;
  };
  const Field& dim = need("dimension");
  if (dim.value != "3") Fail(path, dim.line, "dimension", dim.value, "only 3-D volumes are supported");
  if (const Field* x = Find(f, {"space dimension"}); x && x->value != "3") {
    Fail(path, x->line, "space dimension", x->value, "only 3-D space is supported");
  }
  h.dims = ParseDims(h, need("sizes"), "sizes");
  const Field& type = need("type");
  const std::string t = Lower(type.value);
  if (t == "short" || t == "short int" || t == "signed short" || t == "signed short int" || t == "int16" ||
      t == "int16_t") {
    h.elem = Elem::kInt16;
  } else if (t == "ushort" || t == "unsigned short" || t == "unsigned short int" || t == "uint16" || t == "uint16_t") {
    h.elem = Elem::kUint16;
  } else if (t == "float") {
    h.elem = Elem::kFloat32;
  } else if (t == "uchar" || t == "unsigned char" || t == "uint8" || t == "uint8_t") {
    h.elem = Elem::kUint8;
  } else {
    Fail(path, type.line, "type", type.value, "unsupported type (short, ushort, float, uchar)");
  }
  const Field& enc = need("encoding");
  const std::string e = Lower(enc.value);
  if (e == "gzip" || e == "gz") {
    h.gzip = true;
    h.encoding_line = enc.line;
  } else if (e != "raw") {
    Fail(path, enc.line, "encoding", enc.value, "only raw and gzip encodings are supported");
  }
  // Our world is LPS; a RAS file's x and y are negated below.
  bool ras = false;
  if (const Field* x = Find(f, {"space"})) {
    const std::string sp = Lower(x->value);
    if (sp == "right-anterior-superior" || sp == "ras") {
      ras = true;
    } else if (sp != "left-posterior-superior" && sp != "lps") {
      Fail(path, x->line, "space", x->value, "only left-posterior-superior or right-anterior-superior are supported");
    }
  }
  if (ElemSize(h.elem) > 1) {
    const Field& en = need("endian");
    if (Lower(en.value) != "little") Fail(path, en.line, "endian", en.value, "only little-endian data is supported");
  }
  if (const Field* x = Find(f, {"space directions"})) {
    const auto toks = Tokens(x->value);
    if (toks.size() != 3) Fail(path, x->line, "space directions", x->value, "needs 3 vectors");
    for (int i = 0; i < 3; ++i) {
      const Vec3 v = ParseNrrdVector(h, *x, "space directions", toks[static_cast<size_t>(i)]);
      const double n = v.norm();
      if (!(n > 0.0)) Fail(path, x->line, "space directions", x->value, "a zero vector gives no spacing");
      h.spacing_mm[i] = n;
      h.dirs.col(i) = v / n;
    }
    h.dirs_field = h.spacing_field = "space directions";
    h.dirs_line = h.spacing_line = x->line;
  } else if (const Field* s = Find(f, {"spacings"})) {
    h.spacing_mm = ParseSpacing(h, *s, "spacings");
    h.spacing_field = "spacings";
    h.spacing_line = s->line;
  }
  if (const Field* x = Find(f, {"space origin"})) {
    h.origin_mm = ParseNrrdVector(h, *x, "space origin", Trim(x->value));
  }
  if (ras) {
    const Mat3 flip = Vec3(-1, -1, 1).asDiagonal();
    h.origin_mm = flip * h.origin_mm;
    h.dirs = flip * h.dirs;
  }
  if (const Field* x = Find(f, {"space units"})) {
    const auto toks = Tokens(x->value);
    bool ok = toks.size() == 3;
    for (auto u : toks) ok = ok && (u == "\"mm\"" || u == "mm");
    if (!ok) Fail(path, x->line, "space units", x->value, "only millimetres (\"mm\" \"mm\" \"mm\") are supported");
  }
  std::string which;
  if (const Field* x = Find(f, {"data file", "datafile"}, &which)) {
    h.data_field = which;
    if (x->value.empty() || Tokens(x->value).size() != 1 || x->value.find('%') != std::string::npos ||
        Lower(x->value) == "list") {
      Fail(path, x->line, which, x->value, "only a single data file name is supported");
    }
    h.data_file = path.parent_path() / x->value;
  } else {
    h.data_field = "data";
    if (!blank) Fail(path, 0, "data file", "", "missing: no detached data file and no blank line before attached data");
  }
  if (const Field* x = Find(f, {"byte skip"})) {
    int64_t v = 0;
    if (!ParseInt(x->value, &v) || v < -1) Fail(path, x->line, "byte skip", x->value, "must be an integer >= -1");
    if (h.gzip && v != 0) Fail(path, x->line, "byte skip", x->value, "not supported with gzip encoding");
    h.byte_skip = v;
  }
  if (const Field* x = Find(f, {"line skip"})) {
    int64_t v = 0;
    if (!ParseInt(x->value, &v) || v < 0) Fail(path, x->line, "line skip", x->value, "must be an integer >= 0");
    h.line_skip = v;
  }
  return h;
}

// ---- Data and conversion -------------------------------------------------------

// gzip (or zlib) stream → exactly `expected` bytes. The output grows with
// what is really inflated (doubling from 1 MiB), never to what a header
// merely claims: a few bytes claiming a gigabyte cost about 1 MiB.
std::string Inflate(const Header& h, std::string_view in, size_t expected, const std::string& where) {
  constexpr size_t kStep = size_t{64} << 20;
  std::string out;
  z_stream z{};
  if (inflateInit2(&z, 15 + 32) != Z_OK) Fail(h.file, h.encoding_line, "encoding", "gzip", "zlib init failed");
  size_t in_used = 0, produced = 0;
  int rc = Z_OK;
  unsigned char extra = 0;
  bool more = false;
  while (true) {
    if (z.avail_in == 0 && in_used < in.size()) {
      const size_t n = std::min(kStep, in.size() - in_used);
      z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(in.data() + in_used));
      z.avail_in = static_cast<uInt>(n);
      in_used += n;
    }
    const size_t before = produced;
    if (produced < expected) {
      if (out.size() == produced) out.resize(std::min(expected, std::max(size_t{1} << 20, 2 * produced)));
      const size_t n = out.size() - produced;
      z.next_out = reinterpret_cast<Bytef*>(out.data() + produced);
      z.avail_out = static_cast<uInt>(n);
      rc = inflate(&z, Z_NO_FLUSH);
      produced += n - z.avail_out;
    } else {
      // Everything expected is here: one more byte means the stream is longer.
      z.next_out = &extra;
      z.avail_out = 1;
      rc = inflate(&z, Z_NO_FLUSH);
      if (z.avail_out == 0) more = true;
    }
    if (rc == Z_STREAM_END || more) break;
    if (rc != Z_OK) {
      if (rc == Z_BUF_ERROR && produced == before && z.avail_in == 0 && in_used == in.size()) break;  // input ends
      inflateEnd(&z);
      Fail(h.file, h.encoding_line, "encoding", "gzip",
           "gzip data (" + where + ") cannot be inflated: zlib error " + std::to_string(rc));
    }
  }
  inflateEnd(&z);
  if (produced < expected || more) {
    Fail(h.file, 0, h.data_field, where,
         "size mismatch: expected " + std::to_string(expected) + " bytes of inflated data, found " +
             (more ? std::string("more") : std::to_string(produced) + " (truncated)"));
  }
  return out;
}

std::string LoadData(const Header& h, std::string&& header_text) {
  const size_t expected = static_cast<size_t>(h.dims.x()) * h.dims.y() * h.dims.z() * ElemSize(h.elem);
  std::string data;
  std::string_view body;
  std::string where;
  // Where the (maybe compressed) data starts: after the header of an attached
  // file, or in the data file past its skipped lines.
  if (h.data_file.empty()) {
    data = std::move(header_text);
    body = std::string_view(data).substr(std::min(h.attached_offset, data.size()));
    where = "LOCAL";
  } else {
    data = ReadAll(h.data_file, h.file, h.data_field);
    body = data;
    where = h.data_file.string();
    for (int64_t i = 0; i < h.line_skip; ++i) {
      const size_t nl = body.find('\n');
      if (nl == std::string_view::npos) Fail(h.file, 0, "line skip", std::to_string(h.line_skip), "data file has fewer lines");
      body.remove_prefix(nl + 1);
    }
  }
  if (h.gzip) return Inflate(h, body, expected, where);
  if (!h.data_file.empty()) {
    if (h.byte_skip == -1) {
      if (body.size() < expected) {
        Fail(h.file, 0, h.data_field, where,
             "size mismatch: expected " + std::to_string(expected) + " bytes of data, found " + std::to_string(body.size()));
      }
      body = body.substr(body.size() - expected);
    } else {
      if (static_cast<size_t>(h.byte_skip) > body.size()) {
        Fail(h.file, 0, h.data_field, where, "byte skip " + std::to_string(h.byte_skip) + " is past the end of the data");
      }
      body.remove_prefix(static_cast<size_t>(h.byte_skip));
    }
  }
  if (body.size() != expected) {
    Fail(h.file, 0, h.data_field, where,
         "size mismatch: expected " + std::to_string(expected) + " bytes of data (" + std::to_string(h.dims.x()) + "x" +
             std::to_string(h.dims.y()) + "x" + std::to_string(h.dims.z()) + " x " + std::to_string(ElemSize(h.elem)) +
             " B), found " + std::to_string(body.size()));
  }
  return std::string(body);
}

double ElementAt(const std::string& d, Elem e, size_t i) {
  const auto* b = reinterpret_cast<const unsigned char*>(d.data());
  switch (e) {
    case Elem::kUint8: return b[i];
    case Elem::kInt16: return static_cast<int16_t>(static_cast<uint16_t>(b[2 * i] | (b[2 * i + 1] << 8)));
    case Elem::kUint16: return static_cast<uint16_t>(b[2 * i] | (b[2 * i + 1] << 8));
    case Elem::kFloat32: {
      const uint32_t u = static_cast<uint32_t>(b[4 * i]) | (static_cast<uint32_t>(b[4 * i + 1]) << 8) |
                         (static_cast<uint32_t>(b[4 * i + 2]) << 16) | (static_cast<uint32_t>(b[4 * i + 3]) << 24);
      float f;
      std::memcpy(&f, &u, sizeof f);
      return f;
    }
  }
  return 0.0;
}

detail::SourceImage ToSource(const Header& h, const std::string& data) {
  detail::SourceImage img;
  img.file = h.file;
  img.dims = h.dims;
  img.spacing_mm = h.spacing_mm;
  img.origin_mm = h.origin_mm;
  img.dirs = h.dirs;
  img.dirs_field = h.dirs_field;
  img.dirs_line = h.dirs_line;
  img.spacing_field = h.spacing_field;
  img.spacing_line = h.spacing_line;
  const size_t n = static_cast<size_t>(h.dims.x()) * h.dims.y() * h.dims.z();
  img.values.resize(n);
  for (size_t i = 0; i < n; ++i) img.values[i] = static_cast<float>(ElementAt(data, h.elem, i));
  return img;
}

// Our own lossless encoding: voxels verbatim, no calibration, resampling or crop.
Volume NativeToVolume(const Header& h, const std::string& data, const VolumeReadOptions& opt) {
  std::ostringstream dir_text;
  dir_text << h.dirs.col(0).transpose() << " | " << h.dirs.col(1).transpose() << " | " << h.dirs.col(2).transpose();
  if (!((h.dirs.transpose() * h.dirs - Mat3::Identity()).cwiseAbs().maxCoeff() < 1e-4) || !(h.dirs.determinant() > 0.0)) {
    Fail(h.file, h.dirs_line, h.dirs_field, dir_text.str(), "axis directions must form a rotation (orthonormal, right-handed)");
  }
  const Quat q(h.dirs);
  const Vec3 spacing_m = h.spacing_mm * 1e-3;
  std::ostringstream sp;
  sp << h.spacing_mm.x() << " " << h.spacing_mm.y() << " " << h.spacing_mm.z();
  const bool isotropic = spacing_m.maxCoeff() - spacing_m.minCoeff() <= 1e-6 * spacing_m.maxCoeff();
  const bool resample =
      opt.voxel_size_m > 0.0 && !(isotropic && std::abs(opt.voxel_size_m - spacing_m.x()) <= 1e-9 * spacing_m.x());
  if (resample || !isotropic) Fail(h.file, h.spacing_line, h.spacing_field, sp.str(), "native kwsim voxels cannot be resampled");
  if (opt.crop.kind != CropBox::Kind::kNone || !opt.labels.file.empty()) {
    Fail(h.file, 0, "KwsimVoxelEncoding", kNativeTag, "native kwsim voxels take no crop or label volume");
  }
  const double vox = spacing_m.x();
  if (vox < 1e-6 || vox > 1.0) Fail(h.file, h.spacing_line, h.spacing_field, sp.str(), "voxel size outside [1 µm, 1 m]");
  const Pose X_WV{h.origin_mm * 1e-3 - q * (0.5 * spacing_m), q};
  const Eigen::Vector3i n = h.dims;
  Volume v(n, vox, X_WV);
  for (int z = 0; z < n.z(); ++z) {
    for (int y = 0; y < n.y(); ++y) {
      for (int x = 0; x < n.x(); ++x) {
        const size_t i = static_cast<size_t>(x) + static_cast<size_t>(n.x()) * (static_cast<size_t>(y) + static_cast<size_t>(n.y()) * z);
        const Voxel out = static_cast<Voxel>(ElementAt(data, h.elem, i));
        if (!IsValidVoxel(out)) {
          Fail(h.file, 0, "voxel (" + std::to_string(x) + ", " + std::to_string(y) + ", " + std::to_string(z) + ")",
               std::to_string(out), "not a valid kwsim voxel (label 0..7, air with density 0)");
        }
        if (out != 0) v.Set({x, y, z}, out);
      }
    }
  }
  return v;
}

Volume ToVolume(const Header& h, const std::string& data, const VolumeReadOptions& opt) {
  opt.hu.ValidateOrThrow();
  if (!std::isfinite(opt.voxel_size_m) || opt.voxel_size_m < 0.0) {
    throw std::invalid_argument("VolumeReadOptions.voxel_size_m = " + std::to_string(opt.voxel_size_m) +
                                " must be 0 (file spacing) or positive");
  }
  if (h.native) return NativeToVolume(h, data, opt);
  return detail::BuildVolume(ToSource(h, data), opt).volume;
}

std::string Num(double v) {
  std::ostringstream s;
  s << std::setprecision(17) << v;
  return s.str();
}

}  // namespace

void HuMapping::ValidateOrThrow() const {
  const std::pair<const char*, double> all[] = {{"air_below_hu", air_below_hu},
                                                {"cancellous_from_hu", cancellous_from_hu},
                                                {"cortical_from_hu", cortical_from_hu},
                                                {"metal_from_hu", metal_from_hu},
                                                {"rescale_slope", rescale_slope},
                                                {"rescale_intercept", rescale_intercept}};
  for (const auto& [name, v] : all) {
    if (!std::isfinite(v)) throw std::invalid_argument(std::string("HuMapping.") + name + " = " + Num(v) + " is not finite");
  }
  if (!(air_below_hu < cancellous_from_hu && cancellous_from_hu < cortical_from_hu && cortical_from_hu < metal_from_hu)) {
    throw std::invalid_argument("HuMapping thresholds must increase: air_below_hu " + Num(air_below_hu) +
                                " < cancellous_from_hu " + Num(cancellous_from_hu) + " < cortical_from_hu " +
                                Num(cortical_from_hu) + " < metal_from_hu " + Num(metal_from_hu));
  }
  if (rescale_slope == 0.0) throw std::invalid_argument("HuMapping.rescale_slope = 0 maps every value to one HU");
}

double HuToDensity_gcc(double hu) noexcept {
  if (!std::isfinite(hu)) return 0.0;
  return std::clamp(1.0 + hu / 1000.0, 0.0, kMaxDensity_mgcc * 1e-3);
}

double HuToDensityDrr_gcc(double hu) noexcept {
  if (!std::isfinite(hu)) return 0.0;
  const double rho = std::max(std::min(0.001029 * hu + 1.03, 0.0005886 * hu + 1.03), 0.0);
  return std::min(rho, kMaxDensity_mgcc * 1e-3);
}

double DensityCalibration::Density_gcc(double hu) const noexcept {
  switch (kind) {
    case Kind::kDrrPiecewise: return HuToDensityDrr_gcc(hu);
    case Kind::kLinear: return HuToDensity_gcc(hu);
    case Kind::kTable: break;
  }
  if (!std::isfinite(hu) || table.empty()) return 0.0;
  double rho = table.back().second;
  if (hu <= table.front().first) {
    rho = table.front().second;
  } else {
    for (size_t i = 1; i < table.size(); ++i) {
      if (hu <= table[i].first) {
        const auto& [h0, r0] = table[i - 1];
        const auto& [h1, r1] = table[i];
        rho = r0 + (r1 - r0) * (hu - h0) / (h1 - h0);
        break;
      }
    }
  }
  return std::clamp(rho, 0.0, kMaxDensity_mgcc * 1e-3);
}

void DensityCalibration::ValidateOrThrow() const {
  if (kind != Kind::kTable) return;
  if (table.size() < 2) throw std::invalid_argument("DensityCalibration table: needs at least 2 (HU, density) points, got " + std::to_string(table.size()));
  for (size_t i = 0; i < table.size(); ++i) {
    const auto& [hu, rho] = table[i];
    const std::string at = "DensityCalibration table point " + std::to_string(i) + " (" + Num(hu) + " HU, " + Num(rho) + " g/cc)";
    if (!std::isfinite(hu) || !std::isfinite(rho)) throw std::invalid_argument(at + ": not finite");
    if (rho < 0.0 || rho > kMaxDensity_mgcc * 1e-3) throw std::invalid_argument(at + ": density outside [0, 4.095] g/cc");
    if (i > 0 && !(hu > table[i - 1].first)) throw std::invalid_argument(at + ": HU must increase");
  }
}

Tissue HuToTissue(double hu, const HuMapping& map) noexcept {
  if (!(hu >= map.air_below_hu)) return Tissue::kAir;  // also NaN
  if (hu < map.cancellous_from_hu) return Tissue::kSoftTissue;
  if (hu < map.cortical_from_hu) return Tissue::kCancellous;
  if (hu < map.metal_from_hu) return Tissue::kCortical;
  return Tissue::kMetal;
}

Voxel HuToVoxel(double hu, const HuMapping& map) noexcept { return MakeVoxel(HuToTissue(hu, map), HuToDensity_gcc(hu)); }

Voxel HuToVoxel(double hu, const HuMapping& map, const DensityCalibration& cal) noexcept {
  return MakeVoxel(HuToTissue(hu, map), cal.Density_gcc(hu));
}

int VoxelToHu(Voxel v) noexcept {
  if (LabelOf(v) == Tissue::kAir) return -1000;
  return static_cast<int>(DensityOf_mgcc(v)) - 1000;
}

Volume ReadMetaImage(const fs::path& path, const VolumeReadOptions& options) {
  std::string text = ReadAll(path, {}, {});
  const Header h = ParseMetaImage(path, text);
  const std::string data = LoadData(h, std::move(text));
  return ToVolume(h, data, options);
}

Volume ReadNrrd(const fs::path& path, const VolumeReadOptions& options) {
  std::string text = ReadAll(path, {}, {});
  const Header h = ParseNrrd(path, text);
  const std::string data = LoadData(h, std::move(text));
  return ToVolume(h, data, options);
}

namespace detail {

SourceImage ReadMetaNrrdSource(const fs::path& path) {
  std::string text = ReadAll(path, {}, {});
  const bool nrrd = VolumeFormatOf(path) == "nrrd";
  const Header h = nrrd ? ParseNrrd(path, text) : ParseMetaImage(path, text);
  if (h.native) Fail(path, 0, "KwsimVoxelEncoding", kNativeTag, "native kwsim voxels hold no values to map");
  const std::string data = LoadData(h, std::move(text));
  return ToSource(h, data);
}

SourceImage ReadSource(const fs::path& path, const std::string& format, const std::string& series_uid) {
  const std::string f = format.empty() ? VolumeFormatOf(path) : format;
  if (f == "mha" || f == "nrrd") return ReadMetaNrrdSource(path);
  if (f == "nifti") return ReadNiftiSource(path);
  if (f == "dicom") return ReadDicomSource({path}, series_uid);
  throw std::runtime_error(path.string() + ": unknown volume format '" + f + "' (mha, nrrd, nifti, dicom)");
}

}  // namespace detail

std::string VolumeFormatOf(const fs::path& path) {
  const std::string name = Lower(path.filename().string());
  auto ends = [&](std::string_view e) { return name.size() >= e.size() && name.compare(name.size() - e.size(), e.size(), e) == 0; };
  if (ends(".mhd") || ends(".mha")) return "mha";
  if (ends(".nrrd") || ends(".nhdr")) return "nrrd";
  if (ends(".nii") || ends(".nii.gz") || ends(".hdr") || ends(".img") || ends(".hdr.gz") || ends(".img.gz")) return "nifti";
  if (ends(".dcm")) return "dicom";
  std::error_code ec;
  if (fs::is_directory(path, ec)) return "dicom";
  throw std::runtime_error(path.string() + ": unknown volume file extension '" + path.extension().string() +
                           "' (.mhd, .mha, .nrrd, .nhdr, .nii, .nii.gz, .hdr/.img, .dcm or a DICOM directory)");
}

Volume ReadVolumeFile(const fs::path& path, const VolumeReadOptions& options) {
  const std::string f = VolumeFormatOf(path);
  if (f == "mha") return ReadMetaImage(path, options);
  if (f == "nrrd") return ReadNrrd(path, options);
  if (f == "nifti") return ReadNifti(path, options);
  return ReadDicomSeries({path}, options);
}

Volume ReadNifti(const fs::path& path, const VolumeReadOptions& options) {
  return detail::BuildVolume(detail::ReadNiftiSource(path), options).volume;
}

Volume ReadDicomSeries(const std::vector<fs::path>& files_or_dir, const VolumeReadOptions& options) {
  return detail::BuildVolume(detail::ReadDicomSource(files_or_dir, options.dicom_series_uid), options).volume;
}

ImportedCt ImportCt(const fs::path& path, const std::string& format, const VolumeReadOptions& options) {
  const std::string f = format.empty() ? VolumeFormatOf(path) : format;
  if (f == "mha" || f == "nrrd") {
    // A native kwsim file keeps its voxels (no bones from label values).
    std::string text = ReadAll(path, {}, {});
    const Header h = f == "nrrd" ? ParseNrrd(path, text) : ParseMetaImage(path, text);
    if (h.native && options.bones.empty()) {
      const std::string data = LoadData(h, std::move(text));
      return {ToVolume(h, data, options), {}};
    }
  }
  options.hu.ValidateOrThrow();
  return detail::BuildVolume(detail::ReadSource(path, f, options.dicom_series_uid), options);
}

void WriteMetaImage(const Volume& volume, const fs::path& path, VolumeFileEncoding encoding) {
  const std::string ext = Lower(path.extension().string());
  if (ext != ".mha" && ext != ".mhd") {
    throw std::invalid_argument("WriteMetaImage: " + path.string() + " must end in .mha or .mhd");
  }
  const bool local = ext == ".mha";
  const bool native = encoding == VolumeFileEncoding::kNative;
  const Eigen::Vector3i n = volume.dims_vox();
  const double h_mm = volume.voxel_size_m() * 1e3;
  const Pose& X = volume.X_WV();
  const Mat3 R = X.q.toRotationMatrix();
  const Vec3 first_centre_mm = X.Apply(Vec3::Constant(0.5 * volume.voxel_size_m())) * 1e3;

  std::ostringstream hdr;
  hdr << "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = False\nCompressedData = False\n";
  hdr << "TransformMatrix =";
  for (int c = 0; c < 3; ++c) {
    for (int r = 0; r < 3; ++r) hdr << " " << Num(R(r, c));
  }
  hdr << "\nOffset = " << Num(first_centre_mm.x()) << " " << Num(first_centre_mm.y()) << " " << Num(first_centre_mm.z())
      << "\nCenterOfRotation = 0 0 0\nElementSpacing = " << Num(h_mm) << " " << Num(h_mm) << " " << Num(h_mm)
      << "\nDimSize = " << n.x() << " " << n.y() << " " << n.z() << "\n";
  if (native) hdr << "KwsimVoxelEncoding = " << kNativeTag << "\n";
  hdr << "ElementType = " << (native ? "MET_USHORT" : "MET_SHORT") << "\n";
  const fs::path raw_path = fs::path(path).replace_extension(".raw");
  hdr << "ElementDataFile = " << (local ? std::string("LOCAL") : raw_path.filename().string()) << "\n";

  std::string body(static_cast<size_t>(n.x()) * n.y() * n.z() * 2, '\0');
  size_t i = 0;
  for (int z = 0; z < n.z(); ++z) {
    for (int y = 0; y < n.y(); ++y) {
      for (int x = 0; x < n.x(); ++x) {
        const Voxel v = volume.Get({x, y, z});
        const uint16_t w = native ? v : static_cast<uint16_t>(static_cast<int16_t>(VoxelToHu(v)));
        body[i++] = static_cast<char>(w & 0xFF);
        body[i++] = static_cast<char>(w >> 8);
      }
    }
  }
  auto write = [](const fs::path& p, const std::string& a, const std::string* b) {
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out.write(a.data(), static_cast<std::streamsize>(a.size()));
    if (b) out.write(b->data(), static_cast<std::streamsize>(b->size()));
    out.close();
    if (!out) throw std::runtime_error("WriteMetaImage: cannot write " + p.string());
  };
  if (local) {
    write(path, hdr.str(), &body);
  } else {
    write(raw_path, body, nullptr);
    write(path, hdr.str(), nullptr);
  }
}

}  // namespace kwsim::volume
