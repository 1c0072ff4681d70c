// Fuzz target: the scenario parser (server/sim/scenario.h ParseScenario).
// Bad input must throw a std::exception whose message starts with the source
// name (the documented "<source>: <json path>: <problem>" or
// "<source>:<line>:<column>: ..."); a parsed scenario must hold what
// ValidateOrThrow promises.
#include <cmath>
#include <exception>
#include <string>

#include "fuzz/fuzz_util.h"
#include "server/sim/scenario.h"

namespace kwsim::fuzz {

Outcome FuzzScenario(std::span<const uint8_t> data) {
  static constexpr const char* kTarget = "scenario";
  static const std::string kSource = "<fuzz>";
  const std::string text(reinterpret_cast<const char*>(data.data()), data.size());
  sim::Scenario s;
  try {
    s = sim::ParseScenario(text, kSource);
  } catch (const std::exception& e) {
    const std::string what = e.what();
    NoteRejection(kTarget, what);
    KWSIM_FUZZ_CHECK(kTarget, what.rfind(kSource, 0) == 0);  // the error names its source
    return Outcome::kRejected;
  }
  KWSIM_FUZZ_CHECK(kTarget, !s.wires.empty());
  KWSIM_FUZZ_CHECK(kTarget, s.FindWire(s.initial_wire_id) != nullptr);
  KWSIM_FUZZ_CHECK(kTarget, std::abs(s.plan.direction_H.norm() - 1.0) < 1e-9);
  KWSIM_FUZZ_CHECK(kTarget, AllFinite(s.X_W_plan()));
  KWSIM_FUZZ_CHECK(kTarget, AllFinite(s.device_start_X_W_cp));
  KWSIM_FUZZ_CHECK(kTarget, std::isfinite(s.duration_s) && s.duration_s > 0);
  s.ValidateOrThrow();  // parsing validated it; a second look must agree (throws → crash)
  return Outcome::kAccepted;
}

}  // namespace kwsim::fuzz

KWSIM_FUZZ_ENTRY(kwsim::fuzz::FuzzScenario)
