// kwsim-record's engine: one serialized-sample reader per topic, every
// sample written to MCAP as received (Cyclone's CDR bytes, encapsulation
// header included) with the receive time as log time and the writer's
// source timestamp as publish time. Schemas are omgidl (the text of
// idl/kwsim.idl), channels cdr under the DDS topic names.
//
// Losing nothing: the open chunk is flushed to the OS at least every
// flush_interval_s (a SIGKILL loses at most that much plus one poll);
// missed samples are counted from the samples' own sequence numbers and the
// readers' DDS sample-lost status. Rotation closes the file (summary and
// all) and opens the next, which starts with the latched state (Scene,
// every VolumeChunk, ServerStatus, the session's FsmTransitions, the last
// XrayImage, Assessments) so each file stands alone.
// Thread: one (the caller's). Real-time safe: no.
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "client/mcap/mcap.h"
#include "client/record/seq_gaps.h"
#include "common/dds/participant.h"
#include "common/dds/raw_reader.h"

namespace kwsim::record {

extern const std::string_view kIdlText;  // idl/kwsim.idl (generated idl_text.cc)

struct RecorderOptions {
  std::string output = "session.mcap";  // with rotation: <stem>-0001.mcap, -0002, ...
  uint64_t split_bytes = 0;             // rotate when a file reaches this size (0: never)
  double split_s = 0.0;                 // rotate after this long (0: never)
  double flush_interval_s = 0.5;
  std::string compression = "zstd";     // or "none"
  std::string trainee_id;               // overrides ServerStatus.trainee_id in the metadata
  std::vector<std::string> topics;      // DDS topic names; empty: every topic
  void ValidateOrThrow() const;
};

struct TopicCounts {
  std::string topic;
  uint64_t messages = 0;
  uint64_t bytes = 0;
  uint64_t missed = 0;    // sequence gaps in the samples received
  uint64_t lost = 0;      // DDS sample-lost status of the reader
  uint64_t rejected = 0;  // DDS sample-rejected status (resource limits)
  uint64_t restarts = 0;  // sequences that began again (a restarted server or device)
  uint64_t decode_errors = 0;  // samples whose sequence number could not be read (still recorded)
};

class Recorder {
 public:
  Recorder(const dds::Participant& participant, RecorderOptions options);
  ~Recorder();
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  // Waits up to `wait` for data, writes what arrived, flushes and rotates
  // when due. Throws std::runtime_error on a write failure (disk full).
  void Poll(std::chrono::milliseconds wait);
  // Takes what is left, writes the recorder's metadata and closes the file.
  void Close();

  std::vector<TopicCounts> counts() const;
  uint64_t total_messages() const;
  uint64_t total_missed() const;  // missed + lost over all topics
  // The server's ServerStatus writer holds its liveliness lease: false once
  // it stopped or was killed (within the lease), true while one is up.
  bool server_alive() const;
  const std::vector<std::string>& files() const { return files_; }
  // Per file, the bytes of the latched state re-written at its start (0 for
  // the first file): what --split-size-mb does not count.
  const std::vector<uint64_t>& files_latched_bytes() const { return files_latched_bytes_; }
  uint64_t bytes_written() const;  // all files
  // The server's phase as last seen (ServerStatus.phase; -1: none yet).
  int server_phase() const { return server_phase_; }
  bool server_stopping() const { return server_stopping_; }
  int matched_writers() const;

 private:
  struct Topic;
  struct Cached {
    uint64_t log_ns = 0, publish_ns = 0;
    std::vector<uint8_t> bytes;
  };
  void OpenFile();
  void CloseFile();
  void OnSample(Topic& t, std::span<const uint8_t> bytes, int64_t source_ns);
  void Track(Topic& t, std::span<const uint8_t> bytes, uint64_t log_ns, uint64_t publish_ns);
  void WriteSessionMetadata();
  std::map<std::string, std::string> RecorderMetadata() const;
  std::string FilePath(int index) const;

  RecorderOptions options_;
  std::vector<std::unique_ptr<Topic>> topics_;
  std::unique_ptr<dds::WaitSet> waitset_;
  std::unique_ptr<mcap::Writer> writer_;
  std::vector<std::string> files_;
  uint64_t bytes_closed_files_ = 0;
  std::chrono::steady_clock::time_point file_opened_, last_flush_;
  uint64_t flushes_ = 0;
  std::optional<std::chrono::steady_clock::time_point> file_first_sample_;  // this file's first new sample
  std::vector<uint64_t> files_latched_bytes_;
  uint64_t first_log_ns_ = 0, last_log_ns_ = 0;

  // The session as the samples tell it (for the metadata).
  std::string scenario_, device_name_, server_device_, trainee_;
  uint64_t session_id_ = 0;
  uint32_t attempt_id_ = 0;
  std::string metadata_written_for_;  // what the last kwsim.session record said
  uint64_t toolstate_step_ = 0;       // ServerStatus.toolstate_every_ticks (0: unknown yet)
  int server_phase_ = -1;
  bool server_stopping_ = false;

  // Latched state, re-written at the start of a rotated file.
  Cached scene_, status_, xray_;
  std::map<uint32_t, Cached> chunks_;                 // VolumeChunk by brick id
  std::vector<Cached> transitions_;                   // this server session's FsmTransitions
  std::map<std::pair<uint64_t, uint32_t>, Cached> assessments_;
};

}  // namespace kwsim::record
