// QoS profiles named by intent (DESIGN section 2). Thread: any.
// Real-time safe: no (creates and frees dds_qos_t).
#pragma once

#include <cstdint>
#include <memory>

struct dds_qos;  // Cyclone's opaque dds_qos_t

namespace kwsim::dds {

enum class QosProfile {
  kStateStream,  // best-effort, keep-last 1, volatile: ToolState, DeviceInput, HandPose
  kEventLog,     // reliable, keep-all, transient-local: FsmTransition
  kLatched,      // reliable, transient-local, keep-last 1 per key: Scene, VolumeChunk, ServerStatus, Assessment
  kCommand,      // reliable, keep-all, volatile: Command, CommandReply, VoxelEdit
  kRecentImages, // reliable, keep-last 4, transient-local: XrayImage
};

const char* ToString(QosProfile profile);

// Per-endpoint changes to a profile that do not break matching: a reader's
// history depth (not request/offered), a writer's liveliness lease.
struct QosOverrides {
  int32_t history_depth = 0;        // > 0: keep-last this many (per instance)
  int64_t liveliness_lease_ns = 0;  // > 0: AUTOMATIC liveliness with this lease
};

// Owns a dds_qos_t built for a profile.
class Qos {
 public:
  explicit Qos(QosProfile profile);
  Qos(QosProfile profile, const QosOverrides& overrides);
  ~Qos();
  Qos(const Qos&) = delete;
  Qos& operator=(const Qos&) = delete;
  const dds_qos* get() const { return qos_; }
  QosProfile profile() const { return profile_; }

 private:
  QosProfile profile_;
  dds_qos* qos_;
};

}  // namespace kwsim::dds
