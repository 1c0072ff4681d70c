#include "tests/support/node_mcap.h"

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>

namespace kwsim::test {

bool RunMcapCheck(const std::string& args, nlohmann::json* out) {
  const std::string node = KWSIM_NODE_EXECUTABLE;
  const std::filesystem::path dir = std::filesystem::path(KWSIM_SOURCE_DIR) / "tests" / "node";
  if (node.empty()) {
    ADD_FAILURE() << "node was not found at configure time: install Node.js (Debian: nodejs) and reconfigure";
    return false;
  }
  if (!std::filesystem::exists(dir / "node_modules" / "@mcap" / "core" / "package.json")) {
    ADD_FAILURE() << (dir / "node_modules").string() << " is missing: run `npm ci --prefix tests/node`";
    return false;
  }
  const std::string cmd = node + " " + (dir / "mcap_check.mjs").string() + " " + args;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) {
    ADD_FAILURE() << "popen " << cmd << ": " << std::strerror(errno);
    return false;
  }
  std::string text;
  char buf[65536];
  for (size_t n; (n = std::fread(buf, 1, sizeof buf, p)) > 0;) text.append(buf, n);
  const int status = ::pclose(p);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    ADD_FAILURE() << cmd << " failed (status " << status << "): " << text.substr(0, 4000);
    return false;
  }
  try {
    *out = nlohmann::json::parse(text);
  } catch (const std::exception& e) {
    ADD_FAILURE() << cmd << ": output is not JSON (" << e.what() << "): " << text.substr(0, 4000);
    return false;
  }
  return true;
}

}  // namespace kwsim::test
