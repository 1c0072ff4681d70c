// kwsim-report's JSON: the same numbers as the HTML report, SI units in the
// key names (docs/metrics.md defines each field).
// Thread: any. Real-time safe: no.
#pragma once

#include <nlohmann/json.hpp>
#include <vector>

#include "client/report/analyzer.h"

namespace kwsim::report {

nlohmann::json MetricsJson(const Metrics& m);
// One attempt: {"metrics": {...}, "transitions": [...], "series_points": n}.
nlohmann::json AttemptJson(const AttemptReport& a);
// {"attempts": [...]} over every attempt given.
nlohmann::json ReportJson(const std::vector<const AttemptReport*>& attempts);

// "0x" and 16 lowercase hex digits (as the server writes session ids and hashes).
std::string HexId(uint64_t v);

}  // namespace kwsim::report
