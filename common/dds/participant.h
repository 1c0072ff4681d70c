// DDS participant on one domain with an explicit Cyclone config file.
// Thread: construct and destroy on a non-real-time thread; the handle may be
// used by any thread (Cyclone entities are thread-safe). Real-time safe: no.
#pragma once

#include <cstdint>
#include <string>

#include "common/dds/naming.h"

namespace kwsim::dds {

struct ParticipantOptions {
  uint32_t domain_id = 0;
  // Cyclone XML config file. Empty: $KWSIM_DDS_CONFIG, else the loopback
  // profile deploy/cyclonedds-loopback.xml next to the source tree or the
  // installed share folder (ResolveConfigPath).
  std::string config_path;
  std::string name = "kwsim";  // for error messages
  // Topic and type names on the wire: "kwsim" or "ros2" (naming.h). Empty:
  // $KWSIM_DDS_NAMING, else "kwsim".
  std::string naming = {};  // "= {}": callers that brace-initialise the first three fields do not warn
};

// Returns the config file to use: `requested` if given (must exist and be
// readable), else $KWSIM_DDS_CONFIG, else the loopback profile. Throws
// DdsError naming the file when it is missing or unreadable.
std::string ResolveConfigPath(const std::string& requested);

// Domain id from $KWSIM_DOMAIN (0..232), else `fallback`. Throws on a bad value.
uint32_t DomainFromEnv(uint32_t fallback = 0);

class Participant {
 public:
  explicit Participant(const ParticipantOptions& options = {});
  ~Participant();
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;

  int32_t handle() const { return participant_; }
  uint32_t domain_id() const { return domain_id_; }
  const std::string& config_path() const { return config_path_; }
  Naming naming() const { return naming_; }

 private:
  uint32_t domain_id_;
  std::string config_path_;
  Naming naming_;
  int32_t participant_ = 0;
};

}  // namespace kwsim::dds
