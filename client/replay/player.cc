#include "client/replay/player.h"

#include <time.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <functional>
#include <stdexcept>
#include <thread>

#include "common/dds/cdr.h"
#include "common/dds/endpoint.h"
#include "common/dds/topics.h"

namespace kwsim::replay {
namespace {

int64_t MonoNs() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

// Sleeps until `deadline_ns` (CLOCK_MONOTONIC) or at most 20 ms, so the
// caller can look at stop, pause and seek requests in between.
bool SleepTowards(int64_t deadline_ns) {
  const int64_t now = MonoNs();
  if (now >= deadline_ns) return true;
  const int64_t until = std::min(deadline_ns, now + 20000000);
  timespec ts{static_cast<time_t>(until / 1000000000), static_cast<long>(until % 1000000000)};
  clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);
  return MonoNs() >= deadline_ns;
}

// What a late joiner needs: published at once while seeking.
bool IsLatched(const std::string& topic) {
  return topic == dds::TopicTraits<kwsim_Scene>::kName || topic == dds::TopicTraits<kwsim_VolumeChunk>::kName ||
         topic == dds::TopicTraits<kwsim_VoxelEdit>::kName || topic == dds::TopicTraits<kwsim_FsmTransition>::kName ||
         topic == dds::TopicTraits<kwsim_ServerStatus>::kName || topic == dds::TopicTraits<kwsim_XrayImage>::kName ||
         topic == dds::TopicTraits<kwsim_Assessment>::kName;
}

}  // namespace

std::vector<std::string> DefaultReplayTopics() {
  return {dds::TopicTraits<kwsim_ToolState>::kName,  dds::TopicTraits<kwsim_FsmTransition>::kName,
          dds::TopicTraits<kwsim_Scene>::kName,      dds::TopicTraits<kwsim_VolumeChunk>::kName,
          dds::TopicTraits<kwsim_VoxelEdit>::kName,  dds::TopicTraits<kwsim_XrayImage>::kName,
          dds::TopicTraits<kwsim_ServerStatus>::kName, dds::TopicTraits<kwsim_Assessment>::kName};
}

void PlayerOptions::ValidateOrThrow() const {
  if (!(speed >= 0.01 && speed <= 1000.0))
    throw std::runtime_error("--speed " + std::to_string(speed) + ": must be in [0.01, 1000]");
  if (!(start_s >= 0.0)) throw std::runtime_error("--start-s " + std::to_string(start_s) + ": must be >= 0");
}

// One typed writer per replayed topic; a sample is decoded from the
// recorded CDR and written as the server wrote it.
struct Player::Publishers {
  std::map<std::string, std::function<std::string(std::span<const uint8_t>, double speed)>> write;
  std::vector<std::shared_ptr<void>> writers;
};

void Player::MakePublishers() {
  pub_.reset();  // the old writers go first: their histories end with them
  auto p = std::make_unique<Publishers>();
  dds::ForEachTopicType([&]<typename T>() {
    const std::string name = dds::TopicTraits<T>::kName;
    if (std::find(replayed_.begin(), replayed_.end(), name) == replayed_.end()) return;
    auto w = std::make_shared<dds::Writer<T>>(participant_);
    p->writers.push_back(w);
    p->write[name] = [w](std::span<const uint8_t> bytes, double speed) -> std::string {
      dds::DecodedSample<T> s;
      if (std::string e = s.Decode(bytes); !e.empty()) return e;
      if constexpr (std::is_same_v<T, kwsim_ServerStatus>) {
        s.mutable_get()->replay = true;
        s.mutable_get()->replay_speed = speed;
      }
      w->Write(s.get());
      return {};
    };
  });
  pub_ = std::move(p);
}

Player::Player(const dds::Participant& participant, const std::filesystem::path& file, PlayerOptions options)
    : participant_(participant), reader_(mcap::Reader::Open(file)), options_(std::move(options)) {
  options_.ValidateOrThrow();
  speed_ = options_.speed;
  paused_ = options_.paused;
  replayed_ = options_.topics.empty() ? DefaultReplayTopics() : options_.topics;
  std::vector<std::string> all;
  dds::ForEachTopicType([&]<typename T>() { all.push_back(dds::TopicTraits<T>::kName); });
  for (const auto& t : replayed_)
    if (std::find(all.begin(), all.end(), t) == all.end())
      throw std::runtime_error("--topics: '" + t + "' is not a kwsim topic");
  std::map<uint16_t, const mcap::Schema*> schemas;
  for (const auto& s : reader_.schemas()) schemas[s.id] = &s;
  for (const auto& c : reader_.channels()) {
    if (std::find(all.begin(), all.end(), c.topic) == all.end()) {
      std::fprintf(stderr, "kwsim-replay: %s: channel %u '%s' is not a kwsim topic: skipped\n", file.c_str(), c.id,
                   c.topic.c_str());
      continue;
    }
    if (c.message_encoding != "cdr") {
      std::fprintf(stderr, "kwsim-replay: %s: channel '%s' has message encoding '%s', not cdr: skipped\n", file.c_str(),
                   c.topic.c_str(), c.message_encoding.c_str());
      continue;
    }
    topic_of_channel_[c.id] = c.topic;
    if (std::find(replayed_.begin(), replayed_.end(), c.topic) != replayed_.end()) {
      const auto n = reader_.statistics().channel_message_counts.find(c.id);
      file_counts_[c.topic] += n == reader_.statistics().channel_message_counts.end() ? 0 : n->second;
    }
  }
  first_ns_ = reader_.statistics().message_start_time_ns;
  last_ns_ = reader_.statistics().message_end_time_ns;
  if (reader_.statistics().message_count == 0) throw std::runtime_error(file.string() + ": no messages to replay");
  if (options_.start_s > duration_s())
    throw std::runtime_error("--start-s " + std::to_string(options_.start_s) + " is past the recording's end (" +
                             std::to_string(duration_s()) + " s)");
}

Player::~Player() = default;

double Player::duration_s() const { return static_cast<double>(last_ns_ - first_ns_) * 1e-9; }
double Player::position_s() const {
  const uint64_t p = position_ns_.load();
  return p > first_ns_ ? static_cast<double>(p - first_ns_) * 1e-9 : 0.0;
}
void Player::Stop() { stop_ = true; }
void Player::Pause() { paused_ = true; }
void Player::Resume() { paused_ = false; }
void Player::SetSpeed(double speed) {
  if (speed >= 0.01 && speed <= 1000.0) speed_ = speed;
}
void Player::Seek(double offset_s) {
  std::lock_guard lock(seek_mutex_);
  seek_to_s_ = std::clamp(offset_s, 0.0, duration_s());
}
PlayerCounts Player::counts() const {
  std::lock_guard lock(counts_mutex_);
  return counts_;
}

bool Player::Publish(const std::string& topic, std::span<const uint8_t> bytes) {
  const auto it = pub_->write.find(topic);
  if (it == pub_->write.end()) return false;
  const std::string error = it->second(bytes, speed_.load());
  std::lock_guard lock(counts_mutex_);
  if (!error.empty()) {
    ++counts_.decode_errors;
    if (decode_error_named_.insert(topic).second)
      std::fprintf(stderr, "kwsim-replay: a %s message does not decode: %s (further ones counted)\n", topic.c_str(),
                   error.c_str());
    return false;
  }
  ++counts_.published;
  return true;
}

void Player::Run() {
  MakePublishers();
  uint64_t skip_before = first_ns_;  // messages before this were published already
  while (!stop_) {
    const bool reached_end = PlayFrom(skip_before);
    if (stop_) return;
    std::optional<double> seek;
    {
      std::lock_guard lock(seek_mutex_);
      seek.swap(seek_to_s_);
    }
    if (seek) {
      const uint64_t target = first_ns_ + static_cast<uint64_t>(*seek * 1e9);
      if (target < position_ns_.load()) {
        MakePublishers();  // back in time: the volume and the history start over
        skip_before = first_ns_;
      } else {
        skip_before = position_ns_.load() + 1;
      }
      options_.start_s = *seek;
      continue;
    }
    if (!reached_end || !options_.loop) return;
    {
      std::lock_guard lock(counts_mutex_);
      ++counts_.loops;
    }
    MakePublishers();
    skip_before = first_ns_;
    options_.start_s = 0;
  }
}

bool Player::PlayFrom(uint64_t skip_before) {
  const uint64_t play_from = first_ns_ + static_cast<uint64_t>(options_.start_s * 1e9);
  int64_t anchor_wall = MonoNs();
  uint64_t anchor_log = std::max(play_from, first_ns_);
  double anchor_speed = speed_.load();
  bool interrupted = false;
  reader_.ReadMessages(skip_before, UINT64_MAX, [&](const mcap::MessageView& m) {
    const auto t = topic_of_channel_.find(m.channel_id);
    if (t == topic_of_channel_.end() || !pub_->write.count(t->second)) {
      std::lock_guard lock(counts_mutex_);
      ++counts_.skipped_topics;
      return true;
    }
    if (m.log_time_ns < play_from) {  // seeking: the state a late joiner needs, at once
      if (IsLatched(t->second)) Publish(t->second, m.data);
      position_ns_ = m.log_time_ns;
      return true;
    }
    for (;;) {
      if (stop_) {
        interrupted = true;
        return false;
      }
      {
        std::lock_guard lock(seek_mutex_);
        if (seek_to_s_) {
          interrupted = true;
          return false;
        }
      }
      if (paused_) {
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
        anchor_wall = MonoNs();  // resume where it stopped, not all at once
        anchor_log = m.log_time_ns;
        continue;
      }
      if (speed_.load() != anchor_speed) {
        anchor_speed = speed_.load();
        anchor_wall = MonoNs();
        anchor_log = m.log_time_ns;
      }
      const int64_t due = anchor_wall + static_cast<int64_t>(static_cast<double>(m.log_time_ns - anchor_log) / anchor_speed);
      if (SleepTowards(due)) {
        Publish(t->second, m.data);
        position_ns_ = m.log_time_ns;
        if (MonoNs() - due > 5000000) {
          std::lock_guard lock(counts_mutex_);
          ++counts_.late_over_5ms;
        }
        return true;
      }
    }
  });
  return !interrupted;
}

}  // namespace kwsim::replay
