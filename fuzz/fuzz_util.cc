#include "fuzz/fuzz_util.h"

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <system_error>

namespace kwsim::fuzz {

void Die(const char* target, const char* what) {
  std::fprintf(stderr, "kwsim fuzz %s: invariant failed: %s\n", target, what);
  std::fflush(stderr);
  std::abort();
}

void NoteRejection(const char* target, const std::string& why) {
  static const bool verbose = std::getenv("KWSIM_FUZZ_VERBOSE") != nullptr;
  if (verbose) std::fprintf(stderr, "kwsim fuzz %s: refused: %s\n", target, why.c_str());
}

const std::filesystem::path& ScratchDir() {
  static const std::filesystem::path dir = [] {
    const char* tmp = std::getenv("TMPDIR");
    std::string tmpl = std::string(tmp && *tmp ? tmp : "/tmp") + "/kwsim-fuzz-XXXXXX";
    if (::mkdtemp(tmpl.data()) == nullptr) Die("scratch", "mkdtemp");
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(ScratchDir(), ec);
    });
    return std::filesystem::path(tmpl);
  }();
  return dir;
}

void WriteScratchFile(const std::filesystem::path& path, std::span<const uint8_t> bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  out.close();
  if (!out) Die("scratch", ("cannot write " + path.string()).c_str());
}

}  // namespace kwsim::fuzz
