// Runs tests/node/mcap_check.mjs — the MCAP reference readers for Node
// (@mcap/core, @mcap/nodejs) and Foxglove's OMG IDL decoder — on a file and
// returns its JSON. Fails the test (never skips) when node or the packages
// are missing: the suite's set-up installs them (npm ci --prefix tests/node).
#pragma once

#include <nlohmann/json.hpp>
#include <string>

namespace kwsim::test {

// `args`: "FILE", "FILE --stream" or "--parse-idl IDL". False (with a test
// failure naming the reason) when the check could not run or printed no JSON.
bool RunMcapCheck(const std::string& args, nlohmann::json* out);

}  // namespace kwsim::test
