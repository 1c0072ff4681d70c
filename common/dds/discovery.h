// Who publishes what, from DDS discovery (the DCPSPublication built-in
// topic): lets a client tell a server's or an X-ray client's Command reader
// from a recorder's, which reads every topic too.
// Thread: one at a time. Real-time safe: no.
#pragma once

#include <string>
#include <vector>

#include "common/dds/endpoint.h"

namespace kwsim::dds {

class PublicationDirectory {
 public:
  explicit PublicationDirectory(const Participant& p);
  // The participants with a live writer on `topic` (its kwsim name; matched
  // under the participant's naming), as discovered so far.
  std::vector<ParticipantKey> Publishing(const std::string& topic);

 private:
  Entity reader_;
  Naming naming_;
};

}  // namespace kwsim::dds
