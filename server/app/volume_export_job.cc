#include "server/app/volume_export_job.h"

#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ctime>

namespace kwsim::server {
namespace fs = std::filesystem;

std::optional<std::string> CheckExportDir(const fs::path& dir) {
  std::error_code ec;
  const fs::file_status st = fs::status(dir, ec);
  if (ec || !fs::exists(st)) return "export directory '" + dir.string() + "' does not exist";
  if (!fs::is_directory(st)) return "export directory '" + dir.string() + "' is not a directory";
  if (::access(dir.c_str(), W_OK | X_OK) != 0)
    return "export directory '" + dir.string() + "' is not writable: " + std::strerror(errno);
  return std::nullopt;
}

std::optional<std::string> ResolveExportPath(const std::string& text, const std::string& export_dir,
                                             const std::string& default_stem, fs::path* out) {
  if (text.empty()) {
    if (export_dir.empty())
      return std::string("no export path given and the server has no --export-dir: give a file or directory");
    if (auto err = CheckExportDir(export_dir)) return err;
    *out = fs::path(export_dir) / (default_stem + ".nrrd");
    return std::nullopt;
  }
  const fs::path p(text);
  std::error_code ec;
  if (fs::is_directory(p, ec)) {
    if (auto err = CheckExportDir(p)) return err;
    *out = p / (default_stem + ".nrrd");
    return std::nullopt;
  }
  std::string ext = p.extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (ext != ".nrrd" && ext != ".nhdr" && ext != ".mha" && ext != ".mhd")
    return "export path '" + text + "': neither an existing directory nor a file ending in .nrrd, .nhdr, .mha or .mhd";
  if (p.stem().empty()) return "export path '" + text + "' has no file name";
  const fs::path parent = p.parent_path().empty() ? fs::path(".") : p.parent_path();
  if (auto err = CheckExportDir(parent)) return err;
  *out = p;
  return std::nullopt;
}

std::string DefaultExportStem(const std::string& scenario_name, const std::string& tag) {
  std::string name;
  for (char c : scenario_name) name += (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_') ? c : '_';
  if (name.empty()) name = "scenario";
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  char stamp[32];
  std::strftime(stamp, sizeof stamp, "%Y%m%dT%H%M%SZ", &utc);
  return "kwsim-" + name + "-" + stamp + "-" + tag;
}

std::vector<volume::ExportWire> WiresInBone(const sim::Scenario& scenario,
                                            const std::array<sim::PlacedWire, sim::kMaxPlacedWires>& wires,
                                            int active_bore, int mounted_wire_id, double free_length_m,
                                            const Pose& X_W_hand) {
  std::vector<volume::ExportWire> out;
  for (int i = 0; i < sim::kMaxPlacedWires; ++i) {
    const sim::PlacedWire& b = wires[static_cast<size_t>(i)];
    if (!b.in_use || b.catalogue_id <= 0) continue;
    const Vec3 axis_W = X_W_hand.q * b.axis_H;
    const Vec3 tip_W = X_W_hand.Apply(b.entry_H_m + b.axis_H * b.tip_depth_m);
    if (i == active_bore) {
      // The mounted wire, in its bore: tip back to the chuck.
      const sim::WireSpec* spec = scenario.FindWire(mounted_wire_id);
      if (!spec || !(free_length_m > 0.0)) continue;
      out.push_back({tip_W - axis_W * free_length_m, tip_W, 0.5 * spec->diameter_m});
      continue;
    }
    // Left in the bone (#5), as the Scene's WIRE_DISCARDED: the whole wire.
    if (!(b.bore_depth_m > 0.0)) continue;
    const sim::WireSpec* spec = scenario.FindWire(b.catalogue_id);
    if (!spec) continue;
    out.push_back({tip_W - axis_W * spec->length_m, tip_W, 0.5 * spec->diameter_m});
  }
  return out;
}

volume::ExportOptions ExportOptionsForValue(double value) {
  const int v = static_cast<int>(value);
  volume::ExportOptions o;
  o.quantity = (v & 1) ? volume::ExportQuantity::kDensity : volume::ExportQuantity::kHounsfield;
  o.compress = (v & 2) == 0;
  return o;
}

std::string DescribeExport(const volume::ExportResult& r, size_t max_chars) {
  if (r.files.empty()) return "wrote nothing";
  std::string s = "wrote " + r.files.front().string();
  std::string rest;
  for (size_t i = 1; i < r.files.size(); ++i) {
    if (!rest.empty()) rest += ", ";
    rest += r.files[i].filename().string();
  }
  if (!rest.empty()) s += " (+ " + rest + ")";
  if (r.metal_voxels > 0) s += "; " + std::to_string(r.metal_voxels) + " wire voxels";
  if (s.size() <= max_chars) return s;
  // The first file's path matters most: keep its end.
  const std::string head = "wrote ...";
  const std::string first = r.files.front().string();
  const size_t keep = max_chars > head.size() ? max_chars - head.size() : 0;
  return head + first.substr(first.size() > keep ? first.size() - keep : 0);
}

}  // namespace kwsim::server
