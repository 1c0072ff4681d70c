#include "common/dds/participant.h"

#include <dds/dds.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <string_view>

#include "common/dds/error.h"

namespace kwsim::dds {

DdsError::DdsError(std::string_view call, std::string_view entity, int retcode)
    : std::runtime_error(std::string(call) + " failed for '" + std::string(entity) + "': " + dds_strretcode(retcode)),
      retcode_(retcode) {}

DdsError::DdsError(std::string_view call, std::string_view entity, std::string_view detail)
    : std::runtime_error(std::string(call) + " failed for '" + std::string(entity) + "': " + std::string(detail)) {}

int Check(int rc, std::string_view call, std::string_view entity) {
  if (rc < 0) throw DdsError(call, entity, rc);
  return rc;
}

namespace {

std::filesystem::path ExecutableDir() {
  std::error_code ec;
  auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::filesystem::current_path() : exe.parent_path();
}

void RequireReadable(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw DdsError("DDS config", path, "file does not exist");
  if (std::filesystem::is_directory(path, ec)) throw DdsError("DDS config", path, "is a directory, not a file");
  std::ifstream in(path);
  if (!in) throw DdsError("DDS config", path, "file cannot be read");
  std::string text(64 * 1024, '\0');
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  text.resize(static_cast<size_t>(in.gcount()));
  if (text.find("<CycloneDDS") == std::string::npos)
    throw DdsError("DDS config", path, "not a Cyclone DDS XML config (no <CycloneDDS> element)");
}

// One domain entity per domain id per process; Cyclone refuses a second
// dds_create_domain for the same id.
struct DomainEntry {
  dds_entity_t domain = 0;
  std::string config_path;
  int users = 0;
};
std::mutex g_domains_mutex;
std::map<uint32_t, DomainEntry> g_domains;

}  // namespace

std::string ResolveConfigPath(const std::string& requested) {
  std::string path = requested;
  if (path.empty()) {
    if (const char* env = std::getenv("KWSIM_DDS_CONFIG"); env && *env) path = env;
  }
  if (path.empty()) {
    const auto exe_dir = ExecutableDir();
    for (const auto& candidate : {exe_dir / "../../deploy/cyclonedds-loopback.xml",
                                  exe_dir / "../share/kwsim/cyclonedds-loopback.xml",
                                  std::filesystem::path("deploy/cyclonedds-loopback.xml")}) {
      std::error_code ec;
      if (std::filesystem::exists(candidate, ec)) {
        path = std::filesystem::weakly_canonical(candidate, ec).string();
        break;
      }
    }
    if (path.empty()) throw DdsError("DDS config", "cyclonedds-loopback.xml", "default loopback profile not found; pass --dds-config");
  }
  if (path.rfind("file://", 0) == 0) path = path.substr(7);
  RequireReadable(path);
  return path;
}

uint32_t DomainFromEnv(uint32_t fallback) {
  const char* env = std::getenv("KWSIM_DOMAIN");
  if (!env || !*env) return fallback;
  char* end = nullptr;
  const long v = std::strtol(env, &end, 10);
  if (*end != '\0' || v < 0 || v > 232)
    throw std::invalid_argument(std::string("KWSIM_DOMAIN: expected an integer domain id 0..232, got '") + env + "'");
  return static_cast<uint32_t>(v);
}

Participant::Participant(const ParticipantOptions& options)
    : domain_id_(options.domain_id),
      config_path_(ResolveConfigPath(options.config_path)),
      naming_(ParseNaming(options.naming, options.name)) {
  if (domain_id_ > 232) throw DdsError("Participant", options.name, "domain id " + std::to_string(domain_id_) + " out of range 0..232");
  {
    std::lock_guard lock(g_domains_mutex);
    auto& entry = g_domains[domain_id_];
    if (entry.users == 0) {
      const std::string uri = "file://" + config_path_;
      const dds_entity_t domain = dds_create_domain(domain_id_, uri.c_str());
      if (domain < 0) {
        g_domains.erase(domain_id_);
        throw DdsError("dds_create_domain", config_path_,
                       std::string(dds_strretcode(domain)) + " (malformed or invalid Cyclone DDS config; Cyclone's own message is on stderr)");
      }
      entry.domain = domain;
      entry.config_path = config_path_;
    } else if (entry.config_path != config_path_) {
      throw DdsError("Participant", config_path_, "domain " + std::to_string(domain_id_) + " already uses config " + entry.config_path);
    }
    ++entry.users;
  }
  participant_ = dds_create_participant(domain_id_, nullptr, nullptr);
  if (participant_ < 0) {
    const int rc = participant_;
    std::lock_guard lock(g_domains_mutex);
    auto& entry = g_domains[domain_id_];
    if (--entry.users == 0) {
      dds_delete(entry.domain);
      g_domains.erase(domain_id_);
    }
    throw DdsError("dds_create_participant", options.name, rc);
  }
}

Participant::~Participant() {
  dds_delete(participant_);
  std::lock_guard lock(g_domains_mutex);
  auto it = g_domains.find(domain_id_);
  if (it != g_domains.end() && --it->second.users == 0) {
    dds_delete(it->second.domain);
    g_domains.erase(it);
  }
}

}  // namespace kwsim::dds
