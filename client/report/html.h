// kwsim-report's HTML page: one self-contained file (inline CSS, the PNG
// plots embedded as base64 data URIs, no network): per attempt the session
// header, the metrics table, the plots and the transition list; with several
// attempts also a side-by-side comparison table and an overlaid axial-force
// plot. Thread: any. Real-time safe: no.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "client/report/analyzer.h"
#include "client/report/plots.h"

namespace kwsim::report {

struct HtmlAttempt {
  const AttemptReport* report = nullptr;
  std::string source;            // the input it came from (file name, "live")
  std::vector<NamedPng> plots;   // RenderPlots
};

// overlay_png: PlotForceOverlay's PNG (used when attempts.size() > 1; may be empty).
std::string RenderHtml(const std::vector<HtmlAttempt>& attempts, const std::vector<uint8_t>& overlay_png);

std::string Base64(const std::vector<uint8_t>& bytes);
std::string HtmlEscape(const std::string& s);
// "session-attempt" label of an attempt, as in file names: 0x...-N.
std::string AttemptLabel(const Metrics& m);

}  // namespace kwsim::report
