#include "common/config/json_reader.h"

#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace kwsim::config {
namespace {

std::string Describe(const nlohmann::json& v) {
  if (v.is_number_float()) {
    const double d = v.get<double>();
    if (std::isnan(d)) return "NaN";
    if (std::isinf(d)) return d > 0 ? "inf" : "-inf";
  }
  std::string s = v.dump();
  return s.size() > 80 ? s.substr(0, 77) + "..." : s;
}

std::string Escape(std::string_view key) {
  std::string out;
  for (char c : key) out += c == '~' ? "~0" : c == '/' ? "~1" : std::string(1, c);
  return out;
}

}  // namespace

nlohmann::json ParseJsonText(const std::string& text, const std::string& source) {
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    // e.byte is 1-based; count lines up to it.
    size_t line = 1, col = 1;
    for (size_t i = 0; i + 1 < e.byte && i < text.size(); ++i) {
      if (text[i] == '\n') {
        ++line;
        col = 1;
      } else {
        ++col;
      }
    }
    std::string what = e.what();
    const auto pos = what.find("syntax error");
    throw std::invalid_argument(source + ":" + std::to_string(line) + ":" + std::to_string(col) + ": invalid JSON (" +
                                (pos == std::string::npos ? what : what.substr(pos)) + ")");
  } catch (const nlohmann::json::exception& e) {
    // A number beyond double's range (1e400) throws out_of_range 406, which carries no position.
    throw std::invalid_argument(source + ": invalid JSON (" + e.what() + ")");
  }
}

std::string ReadTextFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::invalid_argument(path + ": cannot open file for reading");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw std::invalid_argument(path + ": read error");
  return ss.str();
}

void JsonReader::Fail(std::string_view problem, bool show_value) const {
  std::ostringstream msg;
  msg << source_ << ": " << (path_.empty() ? "/" : path_) << ": " << problem;
  if (show_value) msg << ", got " << Describe(v_);
  throw std::invalid_argument(msg.str());
}

void JsonReader::RequireObject() const {
  if (!v_.is_object()) Fail("must be an object");
}

JsonReader JsonReader::Required(const char* key) const {
  RequireObject();
  const auto it = v_.find(key);
  if (it == v_.end()) JsonReader(v_, source_, path_ + "/" + Escape(key)).Fail("missing required field", false);
  return JsonReader(*it, source_, path_ + "/" + Escape(key));
}

std::optional<JsonReader> JsonReader::Optional(const char* key) const {
  RequireObject();
  const auto it = v_.find(key);
  if (it == v_.end() || it->is_null()) return std::nullopt;
  return JsonReader(*it, source_, path_ + "/" + Escape(key));
}

size_t JsonReader::ArraySize() const {
  if (!v_.is_array()) Fail("must be an array");
  return v_.size();
}

JsonReader JsonReader::At(size_t index) const {
  if (index >= ArraySize()) Fail("index " + std::to_string(index) + " out of range");
  return JsonReader(v_[index], source_, path_ + "/" + std::to_string(index));
}

void JsonReader::RejectUnknown(std::initializer_list<std::string_view> known) const {
  RequireObject();
  for (auto it = v_.begin(); it != v_.end(); ++it) {
    bool ok = false;
    for (std::string_view k : known) ok = ok || it.key() == k;
    if (!ok) {
      std::string list;
      for (std::string_view k : known) list += (list.empty() ? "" : ", ") + std::string(k);
      JsonReader(*it, source_, path_ + "/" + Escape(it.key())).Fail("unknown field (expected one of " + list + ")", false);
    }
  }
}

double JsonReader::Number(double lo, double hi) const {
  if (!v_.is_number()) Fail("must be a number");
  const double d = v_.get<double>();
  if (!std::isfinite(d)) Fail("must be a finite number");
  if (d < lo || d > hi) {
    std::ostringstream r;
    r << "out of range [" << lo << ", " << hi << "]";
    Fail(r.str());
  }
  return d;
}

int JsonReader::Integer(int lo, int hi) const {
  if (!v_.is_number_integer()) Fail("must be an integer");
  const long long i = v_.get<long long>();
  if (i < lo || i > hi) Fail("out of range [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
  return static_cast<int>(i);
}

bool JsonReader::Bool() const {
  if (!v_.is_boolean()) Fail("must be true or false");
  return v_.get<bool>();
}

std::string JsonReader::String() const {
  if (!v_.is_string()) Fail("must be a string");
  return v_.get<std::string>();
}

Vec3 JsonReader::Vector3(double lo, double hi, double scale) const {
  if (!v_.is_array() || v_.size() != 3) Fail("must be an array of 3 numbers");
  return Vec3(At(0).Number(lo, hi), At(1).Number(lo, hi), At(2).Number(lo, hi)) * scale;
}

Vec3 JsonReader::Direction() const {
  const Vec3 d = Vector3(-1e6, 1e6);
  if (d.norm() < 1e-9) Fail("must be a non-zero direction");
  return d.normalized();
}

double JsonReader::NumberOr(const char* key, double fallback, double lo, double hi) const {
  const auto r = Optional(key);
  return r ? r->Number(lo, hi) : fallback;
}

bool JsonReader::BoolOr(const char* key, bool fallback) const {
  const auto r = Optional(key);
  return r ? r->Bool() : fallback;
}

}  // namespace kwsim::config
