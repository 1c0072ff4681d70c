#include "client/report/json.h"

#include <cstdio>

namespace kwsim::report {

std::string HexId(uint64_t v) {
  char buf[24];
  std::snprintf(buf, sizeof buf, "0x%016llx", static_cast<unsigned long long>(v));
  return buf;
}

nlohmann::json MetricsJson(const Metrics& m) {
  nlohmann::json time_in_state = nlohmann::json::object();
  for (int s = 0; s < 6; ++s) time_in_state[StateName(s)] = m.time_in_state_s[s];
  nlohmann::json counts = nlohmann::json::object();
  for (int n = 1; n <= 12; ++n) counts[std::to_string(n)] = m.transition_counts[n];
  nlohmann::json risks = nlohmann::json::array();
  for (const auto& r : m.risk_structures)
    risks.push_back({{"name", r.name},
                     {"label", static_cast<int>(r.label)},
                     {"min_distance_m", r.min_distance_m},
                     {"touched", r.min_distance_m <= 0.0},
                     {"at_sim_time_s", r.at_sim_time_s}});
  return {{"session_id", HexId(m.session_id)},
          {"attempt_id", m.attempt_id},
          {"trainee_id", m.trainee_id},
          {"scenario_name", m.scenario_name},
          {"replayed", m.replayed},
          {"complete", m.complete},
          {"duration_s", m.duration_s},
          {"time_in_state_s", time_in_state},
          {"transitions", m.transitions},
          {"transition_counts", counts},
          {"entries", m.entries},
          {"slips", m.slips},
          {"wires_placed", m.wires_placed},
          {"xray_shots", m.xray_shots},
          {"fluoro_frames", m.fluoro_frames},
          {"exposure_time_s", m.exposure_time_s},
          {"entry_measured", m.entry_measured},
          {"entry_error_m", m.entry_error_m},
          {"angle_error_rad", m.angle_error_rad},
          {"far_cortex_overshoot_m", m.far_cortex_overshoot_m},
          {"max_force_N", m.max_force_N},
          {"max_torque_Nm", m.max_torque_Nm},
          {"max_axial_force_N", m.max_axial_force_N},
          {"max_continuous_load", m.max_continuous_load},
          {"bone_removed_m3", m.bone_removed_m3},
          {"risk_margin_m", m.risk_margin_m},
          {"risk_structures", risks}};
}

nlohmann::json AttemptJson(const AttemptReport& a) {
  nlohmann::json tr = nlohmann::json::array();
  for (const auto& t : a.transitions)
    tr.push_back({{"seq", t.seq},
                  {"number", t.number},
                  {"from", StateName(t.from_state)},
                  {"to", StateName(t.to_state)},
                  {"sim_time_s", t.sim_time_s},
                  {"depth_m", t.depth_m},
                  {"incidence_angle_rad", t.incidence_angle_rad}});
  return {{"metrics", MetricsJson(a.metrics)}, {"transitions", tr}, {"series_points", a.series.size()}};
}

nlohmann::json ReportJson(const std::vector<const AttemptReport*>& attempts) {
  nlohmann::json all = nlohmann::json::array();
  for (const auto* a : attempts) all.push_back(AttemptJson(*a));
  return {{"attempts", all}};
}

}  // namespace kwsim::report
