#include "client/record/recorder.h"

#include <time.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <stdexcept>

#include "common/dds/cdr.h"
#include "common/dds/qos.h"
#include "common/dds/topics.h"

namespace kwsim::record {
namespace {

uint64_t RealtimeNs() {
  timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<uint64_t>(ts.tv_sec) * 1000000000ull + static_cast<uint64_t>(ts.tv_nsec);
}

std::string Bounded(const char* text, size_t capacity) { return std::string(text, strnlen(text, capacity)); }

enum class Kind { kOther, kToolState, kFsmTransition, kScene, kVolumeChunk, kVoxelEdit, kDeviceInput, kXrayImage,
                  kServerStatus, kAssessment };

}  // namespace

struct Recorder::Topic {
  std::string name;
  std::string type_name;  // "kwsim::ToolState": the schema name
  const dds_topic_descriptor_t* type = nullptr;
  dds::QosProfile profile{};
  Kind kind = Kind::kOther;
  std::unique_ptr<dds::RawReader> reader;
  uint16_t channel = 0;
  uint32_t sequence = 0;  // MCAP Message.sequence, per channel, over all files
  TopicCounts counts;
  SeqGaps gaps;
};

void RecorderOptions::ValidateOrThrow() const {
  if (output.empty()) throw std::runtime_error("--output: empty path");
  if (!(flush_interval_s > 0.0 && flush_interval_s <= 1.0))
    throw std::runtime_error("--flush-interval-s " + std::to_string(flush_interval_s) +
                             ": must be in (0, 1] (a SIGKILL loses at most this much)");
  if (!(split_s >= 0.0)) throw std::runtime_error("--split-duration-s " + std::to_string(split_s) + ": must be >= 0");
  if (compression != "zstd" && compression != "none")
    throw std::runtime_error("--compression '" + compression + "': expected zstd or none");
}

Recorder::Recorder(const dds::Participant& participant, RecorderOptions options) : options_(std::move(options)) {
  options_.ValidateOrThrow();
  waitset_ = std::make_unique<dds::WaitSet>(participant);
  std::vector<std::string> known;
  dds::ForEachTopicType([&]<typename T>() {
    const std::string name = dds::TopicTraits<T>::kName;
    known.push_back(name);
    if (!options_.topics.empty() && std::find(options_.topics.begin(), options_.topics.end(), name) == options_.topics.end())
      return;
    auto t = std::make_unique<Topic>();
    t->name = name;
    t->type = dds::TopicTraits<T>::Descriptor();
    t->type_name = t->type->m_typename;
    t->profile = dds::TopicTraits<T>::kProfile;
    t->counts.topic = name;
    if constexpr (std::is_same_v<T, kwsim_ToolState>) t->kind = Kind::kToolState;
    if constexpr (std::is_same_v<T, kwsim_FsmTransition>) t->kind = Kind::kFsmTransition;
    if constexpr (std::is_same_v<T, kwsim_Scene>) t->kind = Kind::kScene;
    if constexpr (std::is_same_v<T, kwsim_VolumeChunk>) t->kind = Kind::kVolumeChunk;
    if constexpr (std::is_same_v<T, kwsim_VoxelEdit>) t->kind = Kind::kVoxelEdit;
    if constexpr (std::is_same_v<T, kwsim_DeviceInput>) t->kind = Kind::kDeviceInput;
    if constexpr (std::is_same_v<T, kwsim_XrayImage>) t->kind = Kind::kXrayImage;
    if constexpr (std::is_same_v<T, kwsim_ServerStatus>) t->kind = Kind::kServerStatus;
    if constexpr (std::is_same_v<T, kwsim_Assessment>) t->kind = Kind::kAssessment;
    // Best-effort streams: a deep reader history, so a poll that comes late
    // finds every sample still there instead of the newest one.
    dds::QosOverrides o;
    if (t->profile == dds::QosProfile::kStateStream) o.history_depth = 4096;
    t->reader = std::make_unique<dds::RawReader>(participant, *t->type, name, t->profile, o);
    waitset_->Attach(*t->reader);
    topics_.push_back(std::move(t));
  });
  for (const std::string& want : options_.topics)
    if (std::find(known.begin(), known.end(), want) == known.end()) {
      std::string list;
      for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
      throw std::runtime_error("--topics: '" + want + "' is not a kwsim topic (" + list + ")");
    }
  OpenFile();
}

Recorder::~Recorder() {
  try {
    Close();
  } catch (...) {
  }
}

std::string Recorder::FilePath(int index) const {
  if (options_.split_bytes == 0 && options_.split_s <= 0.0) return options_.output;
  const std::filesystem::path p(options_.output);
  char suffix[16];
  std::snprintf(suffix, sizeof suffix, "-%04d", index);
  return (p.parent_path() / (p.stem().string() + suffix + p.extension().string())).string();
}

void Recorder::OpenFile() {
  mcap::WriterOptions wo;
  wo.compression = options_.compression == "none" ? "" : options_.compression;
  wo.profile = "";  // no ROS profile: plain DDS topics with omgidl schemas
  wo.library = std::string("kwsim-record ") + KWSIM_VERSION;
  wo.chunk_max_age_ns = static_cast<uint64_t>(options_.flush_interval_s * 1e9);
  const std::string path = FilePath(static_cast<int>(files_.size()) + 1);
  if (const auto dir = std::filesystem::path(path).parent_path(); !dir.empty()) std::filesystem::create_directories(dir);
  writer_ = std::make_unique<mcap::Writer>(mcap::Writer::Open(path, wo));
  files_.push_back(path);
  std::map<std::string, uint16_t> schema_of;
  for (auto& t : topics_) {
    auto [it, fresh] = schema_of.try_emplace(t->type_name, 0);
    if (fresh) it->second = writer_->AddSchema(t->type_name, "omgidl", kIdlText);
    t->channel = writer_->AddChannel(it->second, t->name, "cdr",
                                     {{"dds_qos", dds::ToString(t->profile)}, {"dds_type", t->type_name}});
  }
  file_opened_ = last_flush_ = std::chrono::steady_clock::now();
  file_first_sample_.reset();
  metadata_written_for_.clear();
  if (files_.size() > 1) {
    // A rotated file starts with the latched state it needs to stand alone.
    auto rewrite = [&](Kind kind, const Cached& c) {
      if (c.bytes.empty()) return;
      for (auto& t : topics_)
        if (t->kind == kind) writer_->Write(t->channel, ++t->sequence, c.log_ns, c.publish_ns, c.bytes);
    };
    rewrite(Kind::kScene, scene_);
    for (const auto& [id, c] : chunks_) rewrite(Kind::kVolumeChunk, c);
    rewrite(Kind::kServerStatus, status_);
    for (const auto& c : transitions_) rewrite(Kind::kFsmTransition, c);
    rewrite(Kind::kXrayImage, xray_);
    for (const auto& [key, c] : assessments_) rewrite(Kind::kAssessment, c);
    WriteSessionMetadata();
    writer_->Flush();
  }
  files_latched_bytes_.push_back(writer_->bytes_written());
}

void Recorder::CloseFile() {
  if (!writer_) return;
  writer_->AddMetadata("kwsim.recorder", RecorderMetadata());
  writer_->Close();
  bytes_closed_files_ += writer_->bytes_written();
  writer_.reset();
}

void Recorder::Poll(std::chrono::milliseconds wait) {
  if (!writer_) return;
  waitset_->Wait(wait);
  for (auto& t : topics_) {
    t->reader->TakeEach([&](std::span<const uint8_t> bytes, const dds::RawSampleInfo& info) {
      OnSample(*t, bytes, info.source_timestamp_ns);
    });
  }
  const auto now = std::chrono::steady_clock::now();
  if (now - last_flush_ >= std::chrono::duration<double>(options_.flush_interval_s)) {
    writer_->Flush();
    ++flushes_;
    last_flush_ = now;
  }
  // Size counts what the file holds beyond the latched state re-written at
  // its start: a volume bigger than the limit gives one file per limit of
  // new data, not a new file at every poll.
  const bool too_big = options_.split_bytes > 0 && file_first_sample_ &&
                       writer_->bytes_written() - files_latched_bytes_.back() >= options_.split_bytes;
  // Age from the file's first new sample: no run of empty files (or of
  // files with only the latched state) while nothing publishes.
  const bool too_old = options_.split_s > 0.0 && file_first_sample_ &&
                       now - *file_first_sample_ >= std::chrono::duration<double>(options_.split_s);
  if (too_big || too_old) {
    CloseFile();
    OpenFile();
  }
}

void Recorder::OnSample(Topic& t, std::span<const uint8_t> bytes, int64_t source_ns) {
  const uint64_t log_ns = RealtimeNs();
  const uint64_t publish_ns = source_ns > 0 ? static_cast<uint64_t>(source_ns) : log_ns;
  writer_->Write(t.channel, ++t.sequence, log_ns, publish_ns, bytes);
  if (!file_first_sample_) file_first_sample_ = std::chrono::steady_clock::now();
  ++t.counts.messages;
  t.counts.bytes += bytes.size();
  if (first_log_ns_ == 0) first_log_ns_ = log_ns;
  last_log_ns_ = log_ns;
  Track(t, bytes, log_ns, publish_ns);
}

void Recorder::Track(Topic& t, std::span<const uint8_t> bytes, uint64_t log_ns, uint64_t publish_ns) {
  auto cache = [&](Cached* c) {
    c->log_ns = log_ns;
    c->publish_ns = publish_ns;
    c->bytes.assign(bytes.begin(), bytes.end());
  };
  auto decode = [&]<typename T>(dds::DecodedSample<T>& d) {
    if (d.Decode(bytes).empty()) return true;
    ++t.counts.decode_errors;
    return false;
  };
  switch (t.kind) {
    case Kind::kToolState: {
      dds::DecodedSample<kwsim_ToolState> d;
      // Until the ServerStatus says every how many ticks ToolState comes, its seq cannot tell a gap.
      if (decode(d) && toolstate_step_ > 0) t.gaps.See("tool", d.get().seq, toolstate_step_);
      break;
    }
    case Kind::kFsmTransition: {
      dds::DecodedSample<kwsim_FsmTransition> d;
      if (!decode(d)) break;
      const uint64_t restarts = t.gaps.restarts();
      t.gaps.See("session", d.get().seq);
      if (t.gaps.restarts() != restarts || d.get().seq == 1) transitions_.clear();  // a new server session
      transitions_.emplace_back();
      cache(&transitions_.back());
      break;
    }
    case Kind::kVoxelEdit: {
      dds::DecodedSample<kwsim_VoxelEdit> d;
      if (decode(d)) t.gaps.See("attempt " + std::to_string(d.get().attempt_id), d.get().seq);
      break;
    }
    case Kind::kDeviceInput: {
      dds::DecodedSample<kwsim_DeviceInput> d;
      if (decode(d)) t.gaps.See(Bounded(d.get().device_id, sizeof d.get().device_id), d.get().seq);
      break;
    }
    case Kind::kXrayImage: {
      dds::DecodedSample<kwsim_XrayImage> d;
      if (decode(d)) t.gaps.See(Bounded(d.get().source_id, sizeof d.get().source_id), d.get().image_seq);
      cache(&xray_);
      break;
    }
    case Kind::kScene: {
      dds::DecodedSample<kwsim_Scene> d;
      if (!decode(d)) break;
      const kwsim_Scene& s = d.get();
      scenario_ = Bounded(s.scenario_name, sizeof s.scenario_name);
      device_name_ = Bounded(s.device_name, sizeof s.device_name);
      if (s.session_id != session_id_ || s.attempt_id != attempt_id_) {
        // A new volume: the bricks of the old one no longer stand.
        chunks_.clear();
      }
      session_id_ = s.session_id;
      attempt_id_ = s.attempt_id;
      cache(&scene_);
      WriteSessionMetadata();
      break;
    }
    case Kind::kVolumeChunk: {
      dds::DecodedSample<kwsim_VolumeChunk> d;
      if (decode(d)) cache(&chunks_[d.get().brick_id]);
      break;
    }
    case Kind::kServerStatus: {
      dds::DecodedSample<kwsim_ServerStatus> d;
      if (!decode(d)) break;
      const kwsim_ServerStatus& s = d.get();
      toolstate_step_ = s.toolstate_every_ticks;
      trainee_ = Bounded(s.trainee_id, sizeof s.trainee_id);
      server_device_ = Bounded(s.device_name, sizeof s.device_name);
      server_phase_ = static_cast<int>(s.phase);
      server_stopping_ = s.stopping;
      cache(&status_);
      WriteSessionMetadata();
      break;
    }
    case Kind::kAssessment: {
      dds::DecodedSample<kwsim_Assessment> d;
      if (decode(d)) cache(&assessments_[{d.get().session_id, d.get().attempt_id}]);
      break;
    }
    case Kind::kOther:
      break;
  }
  t.counts.missed = t.gaps.missed();
  t.counts.restarts = t.gaps.restarts();
}

void Recorder::WriteSessionMetadata() {
  if (!writer_ || scenario_.empty()) return;
  const std::string trainee = options_.trainee_id.empty() ? trainee_ : options_.trainee_id;
  std::map<std::string, std::string> m{
      {"scenario", scenario_},
      {"session_id", std::to_string(session_id_)},
      {"attempt_id", std::to_string(attempt_id_)},
      {"trainee_id", trainee},
      {"device_profile", device_name_},
      {"device_backend", server_device_},
      {"software_version", std::string("kwsim ") + KWSIM_VERSION},
  };
  std::string key;
  for (const auto& [k, v] : m) key += k + "=" + v + ";";
  if (key == metadata_written_for_) return;
  metadata_written_for_ = key;
  char host[256] = {};
  gethostname(host, sizeof host - 1);
  m["recorder_host"] = host;
  writer_->AddMetadata("kwsim.session", m);
}

std::map<std::string, std::string> Recorder::RecorderMetadata() const {
  std::map<std::string, std::string> m;
  uint64_t messages = 0, missed = 0;
  for (const auto& t : topics_) {
    const uint64_t lost = t->reader->LostSamples();
    m["messages." + t->name] = std::to_string(t->counts.messages);
    m["missed." + t->name] = std::to_string(t->counts.missed + lost);
    messages += t->counts.messages;
    missed += t->counts.missed + lost;
  }
  m["messages_total"] = std::to_string(messages);
  m["missed_total"] = std::to_string(missed);
  m["file_index"] = std::to_string(files_.size());
  m["flush_interval_s"] = std::to_string(options_.flush_interval_s);
  // Written only as a file is closed: a file without it was cut off (the
  // recorder killed), which the reader's truncation scan also tells.
  m["closed_cleanly"] = "true";
  m["software_version"] = std::string("kwsim ") + KWSIM_VERSION;
  return m;
}

void Recorder::Close() {
  if (!writer_) return;
  for (auto& t : topics_)
    t->reader->TakeEach([&](std::span<const uint8_t> bytes, const dds::RawSampleInfo& info) {
      OnSample(*t, bytes, info.source_timestamp_ns);
    });
  CloseFile();
}

bool Recorder::server_alive() const {
  for (const auto& t : topics_)
    if (t->kind == Kind::kServerStatus) return t->reader->AliveWriters() > 0;
  return false;
}

std::vector<TopicCounts> Recorder::counts() const {
  std::vector<TopicCounts> out;
  for (const auto& t : topics_) {
    TopicCounts c = t->counts;
    c.lost = t->reader->LostSamples();
    c.rejected = t->reader->RejectedSamples();
    out.push_back(c);
  }
  return out;
}

uint64_t Recorder::total_messages() const {
  uint64_t n = 0;
  for (const auto& t : topics_) n += t->counts.messages;
  return n;
}

uint64_t Recorder::total_missed() const {
  uint64_t n = 0;
  for (const auto& t : topics_) n += t->counts.missed + t->reader->LostSamples();
  return n;
}

uint64_t Recorder::bytes_written() const { return bytes_closed_files_ + (writer_ ? writer_->bytes_written() : 0); }

int Recorder::matched_writers() const {
  int n = 0;
  for (const auto& t : topics_) n += t->reader->MatchedWriters();
  return n;
}

}  // namespace kwsim::record
