// Typed topic, writer and reader over Cyclone's C API.
// Thread: Writer::Write may be called from several threads at once (Cyclone's
// dds_write is thread-safe; kwsim-server's reply writer is shared by three);
// a Reader from one thread at a time. Never from the 1 kHz servo tick — DDS
// calls are not real-time safe. Construction/destruction: non-real-time.
#pragma once

#include <dds/dds.h>

#include <array>
#include <chrono>
#include <cstdint>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "common/dds/error.h"
#include "common/dds/naming.h"
#include "common/dds/participant.h"
#include "common/dds/qos.h"
#include "common/dds/topics.h"

namespace kwsim::dds {

// Owns a Cyclone entity handle; deletes it on destruction.
class Entity {
 public:
  Entity() = default;
  explicit Entity(dds_entity_t e) : e_(e) {}
  ~Entity() { Reset(); }
  Entity(Entity&& o) noexcept : e_(o.e_) { o.e_ = 0; }
  Entity& operator=(Entity&& o) noexcept {
    if (this != &o) { Reset(); e_ = o.e_; o.e_ = 0; }
    return *this;
  }
  Entity(const Entity&) = delete;
  Entity& operator=(const Entity&) = delete;
  dds_entity_t get() const { return e_; }
  void Reset() { if (e_ > 0) dds_delete(e_); e_ = 0; }

 private:
  dds_entity_t e_ = 0;
};

// Polls `done` every 5 ms until it holds (true) or the timeout passes.
template <typename Pred>
bool PollUntil(Pred&& done, std::chrono::milliseconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (!done()) {
    if (std::chrono::steady_clock::now() > end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return true;
}

// A participant's GUID prefix: which process (participant) an endpoint is in.
using ParticipantKey = std::array<uint8_t, 16>;

namespace detail {
// The participants of the endpoints matched with `entity` (a writer's
// readers when `subscriptions`, else a reader's writers).
inline std::vector<ParticipantKey> MatchedParticipants(dds_entity_t entity, bool subscriptions, const std::string& name) {
  dds_instance_handle_t handles[64];
  const dds_return_t n = subscriptions ? dds_get_matched_subscriptions(entity, handles, 64)
                                       : dds_get_matched_publications(entity, handles, 64);
  Check(n, subscriptions ? "dds_get_matched_subscriptions" : "dds_get_matched_publications", name);
  std::vector<ParticipantKey> keys;
  for (int i = 0; i < n && i < 64; ++i) {
    dds_builtintopic_endpoint_t* e = subscriptions ? dds_get_matched_subscription_data(entity, handles[i])
                                                   : dds_get_matched_publication_data(entity, handles[i]);
    if (e == nullptr) continue;  // unmatched meanwhile
    ParticipantKey k;
    std::memcpy(k.data(), e->participant_key.v, k.size());
    keys.push_back(k);
    dds_builtintopic_free_endpoint(e);
  }
  return keys;
}
}  // namespace detail

struct SampleInfo {
  int64_t source_timestamp_ns = 0;
  bool alive = true;  // false: the writer disposed or left (instance state)
};

template <typename T>
class Topic {
 public:
  explicit Topic(const Participant& p, const char* name = TopicTraits<T>::kName)
      : name_(name),
        topic_(Check(dds_create_topic(p.handle(), WireDescriptor(*TopicTraits<T>::Descriptor(), p.naming()),
                                      WireTopicName(name, p.naming()).c_str(), nullptr, nullptr),
                     "dds_create_topic", name)) {}
  dds_entity_t handle() const { return topic_.get(); }
  const std::string& name() const { return name_; }

 private:
  std::string name_;
  Entity topic_;
};

template <typename T>
class Writer {
 public:
  explicit Writer(const Participant& p, QosProfile profile = TopicTraits<T>::kProfile,
                  const char* topic_name = TopicTraits<T>::kName, const QosOverrides& overrides = {})
      : topic_(p, topic_name) {
    Qos qos(profile, overrides);
    writer_ = Entity(Check(dds_create_writer(p.handle(), topic_.handle(), qos.get(), nullptr),
                           "dds_create_writer", topic_.name()));
  }

  void Write(const T& sample) { Check(dds_write(writer_.get(), &sample), "dds_write", topic_.name()); }
  // Disposes the instance with the sample's key (keyed topics).
  void Dispose(const T& sample) { Check(dds_dispose(writer_.get(), &sample), "dds_dispose", topic_.name()); }

  int MatchedReaders() const {
    dds_publication_matched_status_t st{};
    Check(dds_get_publication_matched_status(writer_.get(), &st), "dds_get_publication_matched_status", topic_.name());
    return static_cast<int>(st.current_count);
  }
  // The participants whose readers matched this writer.
  std::vector<ParticipantKey> MatchedReaderParticipants() const {
    return detail::MatchedParticipants(writer_.get(), true, topic_.name());
  }
  // Polls until at least n readers match (discovery), false on timeout.
  bool WaitForReaders(int n, std::chrono::milliseconds timeout) const {
    return PollUntil([&] { return MatchedReaders() >= n; }, timeout);
  }
  // Blocks until every reliable reader acknowledged all written samples.
  bool WaitForAcks(std::chrono::milliseconds timeout) const {
    const dds_return_t rc = dds_wait_for_acks(writer_.get(), DDS_MSECS(timeout.count()));
    if (rc == DDS_RETCODE_TIMEOUT) return false;
    Check(rc, "dds_wait_for_acks", topic_.name());
    return true;
  }
  const std::string& topic_name() const { return topic_.name(); }

 private:
  Topic<T> topic_;
  Entity writer_;
};

template <typename T>
class Reader {
 public:
  explicit Reader(const Participant& p, QosProfile profile = TopicTraits<T>::kProfile,
                  const char* topic_name = TopicTraits<T>::kName, const QosOverrides& overrides = {})
      : topic_(p, topic_name) {
    Qos qos(profile, overrides);
    reader_ = Entity(Check(dds_create_reader(p.handle(), topic_.handle(), qos.get(), nullptr),
                           "dds_create_reader", topic_.name()));
    condition_ = Entity(Check(dds_create_readcondition(reader_.get(), DDS_ANY_STATE),
                              "dds_create_readcondition", topic_.name()));
    waitset_ = Entity(Check(dds_create_waitset(p.handle()), "dds_create_waitset", topic_.name()));
    Check(dds_waitset_attach(waitset_.get(), condition_.get(), 0), "dds_waitset_attach", topic_.name());
  }

  // Takes up to `max` samples on loan and calls fn(const T&, const SampleInfo&)
  // for each one with valid data; returns how many it passed to fn.
  template <typename Fn>
  size_t TakeEach(Fn&& fn, uint32_t max = kBatch) {
    size_t delivered = 0;
    uint32_t remaining = max;
    while (remaining > 0) {
      void* buf[kBatch] = {nullptr};
      dds_sample_info_t info[kBatch];
      const uint32_t want = remaining < kBatch ? remaining : kBatch;
      const dds_return_t n = dds_take(reader_.get(), buf, info, want, want);
      Check(n, "dds_take", topic_.name());
      for (int i = 0; i < n; ++i) {
        if (!info[i].valid_data) continue;
        SampleInfo si;
        si.source_timestamp_ns = info[i].source_timestamp;
        si.alive = info[i].instance_state == DDS_IST_ALIVE;
        fn(*static_cast<const T*>(buf[i]), si);
        ++delivered;
      }
      if (n > 0) dds_return_loan(reader_.get(), buf, n);
      if (static_cast<uint32_t>(n) < want) break;
      remaining -= static_cast<uint32_t>(n);
    }
    return delivered;
  }

  // Waits up to `timeout` for data; true when some is available.
  bool Wait(std::chrono::nanoseconds timeout) {
    const dds_return_t rc = dds_waitset_wait(waitset_.get(), nullptr, 0, timeout.count());
    Check(rc, "dds_waitset_wait", topic_.name());
    return rc > 0;
  }

  template <typename Fn>
  size_t WaitTakeEach(Fn&& fn, std::chrono::nanoseconds timeout, uint32_t max = kBatch) {
    if (!Wait(timeout)) return 0;
    return TakeEach(std::forward<Fn>(fn), max);
  }

  int MatchedWriters() const {
    dds_subscription_matched_status_t st{};
    Check(dds_get_subscription_matched_status(reader_.get(), &st), "dds_get_subscription_matched_status", topic_.name());
    return static_cast<int>(st.current_count);
  }
  // The participants whose writers matched this reader.
  std::vector<ParticipantKey> MatchedWriterParticipants() const {
    return detail::MatchedParticipants(reader_.get(), false, topic_.name());
  }
  bool WaitForWriters(int n, std::chrono::milliseconds timeout) const {
    return PollUntil([&] { return MatchedWriters() >= n; }, timeout);
  }
  // Matched writers whose liveliness holds (a writer with a lease that a
  // killed process stopped renewing drops out of this count at lease expiry).
  int AliveWriters() const {
    dds_liveliness_changed_status_t st{};
    Check(dds_get_liveliness_changed_status(reader_.get(), &st), "dds_get_liveliness_changed_status", topic_.name());
    return static_cast<int>(st.alive_count);
  }
  // Samples the middleware reports lost (a reliable writer gave up on them:
  // a GAP) and rejected (resource limits) for this reader, since creation.
  uint64_t SamplesLost() const {
    dds_sample_lost_status_t st{};
    Check(dds_get_sample_lost_status(reader_.get(), &st), "dds_get_sample_lost_status", topic_.name());
    return st.total_count;
  }
  uint64_t SamplesRejected() const {
    dds_sample_rejected_status_t st{};
    Check(dds_get_sample_rejected_status(reader_.get(), &st), "dds_get_sample_rejected_status", topic_.name());
    return st.total_count;
  }
  const std::string& topic_name() const { return topic_.name(); }
  // The waitset's trigger condition, to attach to a shared waitset.
  dds_entity_t condition() const { return condition_.get(); }

 private:
  static constexpr uint32_t kBatch = 64;
  Topic<T> topic_;
  Entity reader_;
  Entity condition_;
  Entity waitset_;
};

// One waitset over several readers and a guard condition, so one thread can
// sleep until any of them has data (or another thread calls Wake).
class WaitSet {
 public:
  explicit WaitSet(const Participant& p)
      : waitset_(Check(dds_create_waitset(p.handle()), "dds_create_waitset", "WaitSet")),
        guard_(Check(dds_create_guardcondition(p.handle()), "dds_create_guardcondition", "WaitSet")) {
    Check(dds_waitset_attach(waitset_.get(), guard_.get(), 0), "dds_waitset_attach", "WaitSet guard");
  }
  template <typename R>
  void Attach(const R& reader) {
    Check(dds_waitset_attach(waitset_.get(), reader.condition(), 0), "dds_waitset_attach", reader.topic_name());
  }
  // Sleeps until a reader has data, Wake() was called, or the timeout passed.
  void Wait(std::chrono::nanoseconds timeout) {
    Check(dds_waitset_wait(waitset_.get(), nullptr, 0, timeout.count()), "dds_waitset_wait", "WaitSet");
    bool woken = false;
    dds_take_guardcondition(guard_.get(), &woken);
  }
  template <typename R>
  void Detach(const R& reader) {
    Check(dds_waitset_detach(waitset_.get(), reader.condition()), "dds_waitset_detach", reader.topic_name());
  }
  // Any thread: makes the current or next Wait return.
  void Wake() { dds_set_guardcondition(guard_.get(), true); }

 private:
  Entity waitset_;
  Entity guard_;
};

}  // namespace kwsim::dds
