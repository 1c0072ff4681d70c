#include "client/core/command_client.h"

#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <fstream>

#include <algorithm>

#include "common/dds/discovery.h"
#include "common/dds/endpoint.h"

namespace kwsim::client {
namespace {

using Clock = std::chrono::steady_clock;

template <size_t N>
void CopyText(char (&dst)[N], const std::string& s) {
  std::snprintf(dst, N, "%s", s.c_str());
}

std::string DefaultClientId() {
  std::string prog = "client";
  std::ifstream comm("/proc/self/comm");
  if (comm) std::getline(comm, prog);
  char host[64] = {};
  gethostname(host, sizeof host - 1);
  std::string id = prog + "-" + host + "-" + std::to_string(getpid());
  return id.substr(0, 64);
}

}  // namespace

struct CommandClient::Endpoints {
  explicit Endpoints(const dds::Participant& p) : command_w(p), reply_r(p), directory(p) {}
  dds::Writer<kwsim_Command> command_w;
  dds::Reader<kwsim_CommandReply> reply_r;
  dds::PublicationDirectory directory;
};

namespace {

// How many of `who` have a Command reader matched with `readers`.
int CountIn(const std::vector<dds::ParticipantKey>& who, const std::vector<dds::ParticipantKey>& readers) {
  int n = 0;
  for (const auto& k : who) n += std::find(readers.begin(), readers.end(), k) != readers.end();
  return n;
}

}  // namespace

CommandClient::CommandClient(const dds::Participant& participant, std::string client_id)
    : endpoints_(std::make_unique<Endpoints>(participant)),
      client_id_(client_id.empty() ? DefaultClientId() : client_id.substr(0, 64)) {}

CommandClient::~CommandClient() = default;

// The server is the participant that answers: its CommandReply writer
// matched our reader, and its Command reader our writer. A recorder reads
// Command too; counting any reader would send before the server listens.
bool CommandClient::ServerMatched() const {
  return CountIn(endpoints_->reply_r.MatchedWriterParticipants(), endpoints_->command_w.MatchedReaderParticipants()) > 0;
}

int CommandClient::MatchedCommandReaders() const { return endpoints_->command_w.MatchedReaders(); }

int CommandClient::ActingCommandReaders() const {
  const auto readers = endpoints_->command_w.MatchedReaderParticipants();
  auto& dir = endpoints_->directory;
  std::vector<dds::ParticipantKey> acting = dir.Publishing(dds::TopicTraits<kwsim_CommandReply>::kName);
  for (const auto& k : dir.Publishing(dds::TopicTraits<kwsim_XrayImage>::kName))
    if (std::find(acting.begin(), acting.end(), k) == acting.end()) acting.push_back(k);
  return CountIn(acting, readers);
}

bool CommandClient::WaitForServer(std::chrono::milliseconds timeout) const {
  return dds::PollUntil([&] { return ServerMatched(); }, timeout);
}

uint64_t CommandClient::Post(kwsim_Command command) {
  if (!ServerMatched()) return 0;
  CopyText(command.client_id, client_id_);
  command.command_id = next_id_++;
  sent_[command.command_id] = Clock::now();
  endpoints_->command_w.Write(command);
  return command.command_id;
}

void CommandClient::Drain() {
  endpoints_->reply_r.TakeEach([&](const kwsim_CommandReply& r, const dds::SampleInfo&) {
    if (strnlen(r.client_id, sizeof r.client_id) != client_id_.size() ||
        std::strncmp(r.client_id, client_id_.c_str(), client_id_.size()) != 0)
      return;  // another client's
    CommandReply out;
    out.command_id = r.command_id;
    out.accepted = r.status == kwsim_COMMAND_ACCEPTED;
    out.reason = std::string(r.reason, strnlen(r.reason, sizeof r.reason));
    if (auto it = sent_.find(r.command_id); it != sent_.end()) {
      out.latency_ms = std::chrono::duration<double, std::milli>(Clock::now() - it->second).count();
      sent_.erase(it);
    }
    replies_[r.command_id] = std::move(out);
  });
}

std::optional<CommandReply> CommandClient::TakeReply(uint64_t command_id) {
  Drain();
  auto it = replies_.find(command_id);
  if (it == replies_.end()) return std::nullopt;
  CommandReply r = std::move(it->second);
  replies_.erase(it);
  return r;
}

std::optional<CommandReply> CommandClient::WaitReply(uint64_t command_id, std::chrono::milliseconds timeout) {
  const auto end = Clock::now() + timeout;
  for (;;) {
    if (auto r = TakeReply(command_id)) return r;
    const auto now = Clock::now();
    if (now >= end) return std::nullopt;
    endpoints_->reply_r.Wait(std::min<Clock::duration>(end - now, std::chrono::milliseconds(50)));
  }
}

CommandOutcome CommandClient::Send(kwsim_Command command, std::chrono::milliseconds timeout) {
  const auto start = Clock::now();
  CommandOutcome out;
  if (!WaitForServer(timeout)) {
    out.error = endpoints_->command_w.MatchedReaders() == 0 ? "no server: nothing reads kwsim/Command"
                                                            : "no server: nothing writes kwsim/CommandReply";
    return out;
  }
  const uint64_t id = Post(command);
  const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(timeout - (Clock::now() - start));
  out.reply = WaitReply(id, std::max(left, std::chrono::milliseconds(0)));
  if (!out.reply) out.error = "no reply to command " + std::to_string(id) + " within " + std::to_string(timeout.count()) + " ms";
  return out;
}

kwsim_Command CommandClient::SelectWire(uint16_t wire_id) {
  kwsim_Command c{};
  c.kind = kwsim_COMMAND_SELECT_WIRE;
  c.wire_id = wire_id;
  return c;
}

kwsim_Command CommandClient::AlignWire(uint16_t wire_instance) {
  kwsim_Command c{};
  c.kind = kwsim_COMMAND_ALIGN_WIRE;
  c.wire_instance = wire_instance;
  return c;
}

kwsim_Command CommandClient::XrayShot(kwsim_XrayView view, double primary_rad, double secondary_rad) {
  kwsim_Command c{};
  c.kind = kwsim_COMMAND_XRAY_SHOT;
  c.xray_view = view;
  c.carm_angles_rad[0] = primary_rad;
  c.carm_angles_rad[1] = secondary_rad;
  return c;
}

kwsim_Command CommandClient::FluoroPedal(bool pressed) {
  kwsim_Command c{};
  c.kind = kwsim_COMMAND_FLUORO_PEDAL;
  c.value = pressed ? 1.0 : 0.0;
  return c;
}

kwsim_Command CommandClient::StartSession(const std::string& trainee_id) {
  kwsim_Command c{};
  c.kind = kwsim_COMMAND_START_SESSION;
  std::snprintf(c.text, sizeof c.text, "%s", trainee_id.c_str());
  return c;
}

kwsim_Command CommandClient::Reset() {
  kwsim_Command c{};
  c.kind = kwsim_COMMAND_RESET;
  return c;
}

kwsim_Command CommandClient::LoadScenario(const std::string& path_or_default) {
  kwsim_Command c{};
  c.kind = kwsim_COMMAND_LOAD_SCENARIO;
  CopyText(c.text, path_or_default);
  return c;
}

kwsim_Command CommandClient::SetParameter(const std::string& name, double value_si) {
  kwsim_Command c{};
  c.kind = kwsim_COMMAND_SET_PARAMETER;
  CopyText(c.text, name);
  c.value = value_si;
  return c;
}

}  // namespace kwsim::client
