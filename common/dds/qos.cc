#include "common/dds/qos.h"

#include <dds/dds.h>

namespace kwsim::dds {

const char* ToString(QosProfile profile) {
  switch (profile) {
    case QosProfile::kStateStream: return "state-stream";
    case QosProfile::kEventLog: return "event-log";
    case QosProfile::kLatched: return "latched";
    case QosProfile::kCommand: return "command";
    case QosProfile::kRecentImages: return "recent-images";
  }
  return "?";
}

Qos::Qos(QosProfile profile) : profile_(profile), qos_(dds_create_qos()) {
  switch (profile) {
    case QosProfile::kStateStream:
      dds_qset_reliability(qos_, DDS_RELIABILITY_BEST_EFFORT, 0);
      dds_qset_history(qos_, DDS_HISTORY_KEEP_LAST, 1);
      dds_qset_durability(qos_, DDS_DURABILITY_VOLATILE);
      break;
    case QosProfile::kEventLog:
      dds_qset_reliability(qos_, DDS_RELIABILITY_RELIABLE, DDS_SECS(10));
      dds_qset_history(qos_, DDS_HISTORY_KEEP_ALL, 0);
      dds_qset_durability(qos_, DDS_DURABILITY_TRANSIENT_LOCAL);
      // What Cyclone keeps for late joiners is the durability-service
      // history (default keep-last 1), not the writer's history: keep all.
      dds_qset_durability_service(qos_, 0, DDS_HISTORY_KEEP_ALL, 0, DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED,
                                  DDS_LENGTH_UNLIMITED);
      break;
    case QosProfile::kLatched:
      dds_qset_reliability(qos_, DDS_RELIABILITY_RELIABLE, DDS_SECS(10));
      dds_qset_history(qos_, DDS_HISTORY_KEEP_LAST, 1);
      dds_qset_durability(qos_, DDS_DURABILITY_TRANSIENT_LOCAL);
      break;
    case QosProfile::kCommand:
      dds_qset_reliability(qos_, DDS_RELIABILITY_RELIABLE, DDS_SECS(10));
      dds_qset_history(qos_, DDS_HISTORY_KEEP_ALL, 0);
      dds_qset_durability(qos_, DDS_DURABILITY_VOLATILE);
      break;
    case QosProfile::kRecentImages:
      dds_qset_reliability(qos_, DDS_RELIABILITY_RELIABLE, DDS_SECS(10));
      dds_qset_history(qos_, DDS_HISTORY_KEEP_LAST, 4);
      dds_qset_durability(qos_, DDS_DURABILITY_TRANSIENT_LOCAL);
      dds_qset_durability_service(qos_, 0, DDS_HISTORY_KEEP_LAST, 4, DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED,
                                  DDS_LENGTH_UNLIMITED);
      break;
  }
}

Qos::Qos(QosProfile profile, const QosOverrides& o) : Qos(profile) {
  if (o.history_depth > 0) dds_qset_history(qos_, DDS_HISTORY_KEEP_LAST, o.history_depth);
  if (o.liveliness_lease_ns > 0) dds_qset_liveliness(qos_, DDS_LIVELINESS_AUTOMATIC, o.liveliness_lease_ns);
}

Qos::~Qos() { dds_delete_qos(qos_); }

}  // namespace kwsim::dds
