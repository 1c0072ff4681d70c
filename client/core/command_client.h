// The client library's command client (docs/protocol.md, "Commands"): waits
// until the server's Command reader and CommandReply writer have matched
// (Command is volatile: a command written before that is lost), sends each
// command with this client's id and an increasing command id, and returns
// the server's reply or a timeout that says what was missing.
//
// Thread: one thread at a time. Not real-time.
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>

#include "common/dds/participant.h"
#include "kwsim.h"

namespace kwsim::client {

struct CommandReply {
  uint64_t command_id = 0;
  bool accepted = false;
  std::string reason;   // empty when accepted
  double latency_ms = 0.0;  // written → reply taken
};

struct CommandOutcome {
  std::optional<CommandReply> reply;  // empty: timed out
  std::string error;                  // why there is no reply
  bool ok() const { return reply && reply->accepted; }
};

class CommandClient {
 public:
  // `client_id` empty: "<program>-<host>-<pid>" (at most 64 characters).
  CommandClient(const dds::Participant& participant, std::string client_id = {});
  ~CommandClient();
  CommandClient(const CommandClient&) = delete;
  CommandClient& operator=(const CommandClient&) = delete;

  const std::string& client_id() const { return client_id_; }
  // True once a server's Command reader and CommandReply writer are matched.
  bool ServerMatched() const;
  bool WaitForServer(std::chrono::milliseconds timeout) const;
  // Command readers matched, every one (the server's, X-ray clients', a
  // recorder's, a test's).
  int MatchedCommandReaders() const;
  // Those of them in participants that act on commands (that publish
  // CommandReply: the server; or XrayImage: X-ray clients), not a
  // recorder's: a command is volatile, so a client that needs an X-ray
  // client to act waits for its reader.
  int ActingCommandReaders() const;

  // Sends `command` (client_id and command_id are filled here) and waits for
  // its reply. Waits for the match first, within the same timeout.
  CommandOutcome Send(kwsim_Command command, std::chrono::milliseconds timeout);
  // Sends without waiting; returns the command id (0 when not matched).
  uint64_t Post(kwsim_Command command);
  // Replies to this client that have arrived (Post's, or Send's late ones).
  std::optional<CommandReply> TakeReply(uint64_t command_id);
  // Waits up to `timeout` for the reply to `command_id`.
  std::optional<CommandReply> WaitReply(uint64_t command_id, std::chrono::milliseconds timeout);

  // Command samples by kind (SI values; text within its bound).
  static kwsim_Command SelectWire(uint16_t wire_id);
  static kwsim_Command AlignWire(uint16_t wire_instance = 0);  // 0: the last discarded wire
  // XRAY_CUSTOM: primary (LAO +, RAO -) and secondary (CRAN +, CAUD -) angles.
  static kwsim_Command XrayShot(kwsim_XrayView view, double primary_rad = 0.0, double secondary_rad = 0.0);
  // Pressed: repeat at least every second while held (an X-ray client
  // releases a pedal it has not heard of for 1 s: a dead GUI stops the beam).
  static kwsim_Command FluoroPedal(bool pressed);
  // Starts the servo of a server run with --wait-for-start; the trainee id
  // (at most 64 characters, may be empty) goes into ServerStatus.trainee_id.
  static kwsim_Command StartSession(const std::string& trainee_id);
  static kwsim_Command Reset();
  static kwsim_Command LoadScenario(const std::string& path_or_default);
  static kwsim_Command SetParameter(const std::string& name, double value_si);

 private:
  void Drain();
  struct Endpoints;
  std::unique_ptr<Endpoints> endpoints_;
  std::string client_id_;
  uint64_t next_id_ = 1;
  std::map<uint64_t, std::chrono::steady_clock::time_point> sent_;
  std::map<uint64_t, CommandReply> replies_;
};

}  // namespace kwsim::client
