// kwsim-replay's engine: reads an MCAP recording made by kwsim-record and
// publishes its messages on DDS with the original spacing of their log
// times divided by a speed factor, so displays, the X-ray client and the
// report see a past session as if live. Only the server's outputs are
// replayed by default (ToolState, FsmTransition, Scene, VolumeChunk,
// VoxelEdit, XrayImage, ServerStatus, Assessment): commands, device input,
// hand poses and the wrench to a device would drive a live server or a real
// haptic arm on the same domain. Every ServerStatus goes out marked
// replay = true with the speed, so no client takes the session for live.
//
// Seek: the latched topics before the target (Scene, every VolumeChunk,
// VoxelEdits, transitions, the last ServerStatus and images) go out at
// once, streams are skipped, then timing resumes. A seek backwards or a
// loop restarts the writers (their transient-local histories start over).
// Thread: Run on one thread; Pause/Resume/Seek/SetSpeed/Stop from any.
#pragma once

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "client/mcap/mcap.h"
#include "common/dds/participant.h"

namespace kwsim::replay {

struct PlayerOptions {
  double speed = 1.0;              // 10: ten times faster than recorded
  double start_s = 0.0;            // seek to this offset from the first message first
  bool loop = false;
  bool paused = false;             // start paused (Resume to go)
  std::vector<std::string> topics; // DDS topic names to publish; empty: the server's outputs
  void ValidateOrThrow() const;
};

// The topics replayed when none are named.
std::vector<std::string> DefaultReplayTopics();

struct PlayerCounts {
  uint64_t published = 0;       // messages written to DDS
  uint64_t skipped_topics = 0;  // messages of topics not replayed
  uint64_t decode_errors = 0;   // messages whose bytes did not decode (named on stderr once per topic)
  uint64_t late_over_5ms = 0;   // messages written more than 5 ms after their due time
  uint64_t loops = 0;
};

class Player {
 public:
  Player(const dds::Participant& participant, const std::filesystem::path& file, PlayerOptions options);
  ~Player();

  // Plays to the end (or forever with loop) unless stopped. Returns when done.
  void Run();
  void Stop();
  void Pause();
  void Resume();
  void Seek(double offset_s);  // from the first message
  void SetSpeed(double speed);

  double duration_s() const;   // first to last message
  double position_s() const;   // offset of the last message published
  bool paused() const { return paused_; }
  PlayerCounts counts() const;
  const std::vector<std::string>& replayed_topics() const { return replayed_; }
  // Messages in the file per replayed topic.
  const std::map<std::string, uint64_t>& file_counts() const { return file_counts_; }

 private:
  struct Publishers;
  void MakePublishers();
  bool PlayFrom(uint64_t from_log_ns);  // false: stopped or seek requested
  bool Publish(const std::string& topic, std::span<const uint8_t> bytes);

  const dds::Participant& participant_;
  mcap::Reader reader_;
  PlayerOptions options_;
  std::vector<std::string> replayed_;
  std::map<uint16_t, std::string> topic_of_channel_;
  std::map<std::string, uint64_t> file_counts_;
  std::set<std::string> decode_error_named_;
  uint64_t first_ns_ = 0, last_ns_ = 0;
  std::unique_ptr<Publishers> pub_;
  std::atomic<bool> stop_{false}, paused_{false};
  std::atomic<double> speed_{1.0};
  std::mutex seek_mutex_;
  std::optional<double> seek_to_s_;
  std::atomic<uint64_t> position_ns_{0};
  mutable std::mutex counts_mutex_;
  PlayerCounts counts_;
};

}  // namespace kwsim::replay
