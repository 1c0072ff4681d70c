// The server's side of the drilled-volume export (COMMAND_EXPORT_VOLUME and
// --export-dir; docs/protocol.md "Volume export", README "Exporting the
// drilled volume"): where a request writes, which wires are in the bone, and
// the reply text. The writing itself is volume::ExportVolume, run on a copy
// of the volume off the servo thread (comm.cc's export worker, or the main
// thread once the servo has stopped).
//
// Thread: any. Real-time safe: no (file system calls, allocation).
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "common/volume/volume_export.h"
#include "server/sim/sim.h"

namespace kwsim::server {

// Empty when `dir` is an existing directory this process may write into;
// else the reason, naming it.
std::optional<std::string> CheckExportDir(const std::filesystem::path& dir);

// The file a request writes. `text` (Command.text): a file ending in .nrrd,
// .nhdr, .mha or .mhd whose directory exists and is writable, or an existing
// directory (then <dir>/<default_stem>.nrrd), or empty (the same in
// `export_dir`; refused when the server has none). Relative paths are the
// server's working directory's. Empty optional: *out is set; else the reason.
std::optional<std::string> ResolveExportPath(const std::string& text, const std::string& export_dir,
                                             const std::string& default_stem, std::filesystem::path* out);

// "kwsim-<scenario>-<UTC yyyymmddThhmmssZ>-<tag>" (scenario name reduced to
// letters, digits, '-' and '_').
std::string DefaultExportStem(const std::string& scenario_name, const std::string& tag);

// The wires in the bone as cylinders to burn in: every wire left in the bone
// (placed, not the active bore, a catalogue wire in it, drilled), over its
// whole length as the Scene shows it, and the mounted wire while it is in a
// bore (active_bore ≥ 0), from its tip back to the chuck (free length).
std::vector<volume::ExportWire> WiresInBone(const sim::Scenario& scenario,
                                            const std::array<sim::PlacedWire, sim::kMaxPlacedWires>& wires,
                                            int active_bore, int mounted_wire_id, double free_length_m,
                                            const Pose& X_W_hand);

// Command.value → options: 0 HU, 1 density, +2 uncompressed.
volume::ExportOptions ExportOptionsForValue(double value);

// The reply's reason: "wrote <first file> (+ <other names>)", cut to fit
// `max_chars` (CommandReply.reason holds 255).
std::string DescribeExport(const volume::ExportResult& result, size_t max_chars = 255);

}  // namespace kwsim::server
