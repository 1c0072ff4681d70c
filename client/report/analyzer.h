// kwsim-report's analysis: one session's samples (IDL C structs from kwsim.h,
// in log-time order) in, one AttemptReport per (session_id, attempt_id) out:
// the training metrics of the IDL Assessment (docs/metrics.md defines each),
// the FSM transitions and bounded, down-sampled time series for the plots.
//
// Pure computation: no DDS, no I/O. Every Add copies what it needs; no
// pointer into a sample is kept (the caller frees the samples).
// Memory is bounded whatever the input: at most max_attempts attempts,
// max_transitions transitions and series_max_points plot points each, at
// most 256 risk structures per Scene (the IDL bound).
//
// Thread: one thread at a time. Real-time safe: no (allocates).
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "common/math/segment.h"
#include "common/math/spatial.h"
#include "kwsim.h"

namespace kwsim::report {

struct AnalyzerOptions {
  double risk_margin_m = 1e-3;        // risk structures within this distance are listed
  double series_min_dt_s = 2e-3;      // plot series: at most one point per this sim time ...
  size_t series_max_points = 16384;   // ... and at most this many (then every other point is dropped and the step doubled)
  size_t max_transitions = 4096;      // transitions kept per attempt (counts go on beyond it)
  size_t max_attempts = 1024;         // attempts kept per analyzer (later ones are counted in dropped_attempts())
  size_t max_risk_listed = 16;        // the IDL bound of Assessment.risk_structures
};

// How near the wire came to one risk structure (IDL RiskApproach).
struct RiskApproach {
  std::string name;
  kwsim_TissueLabel label = kwsim_TISSUE_NERVE;
  double min_distance_m = 0.0;  // wire shaft surface to tube surface (<= 0: touched)
  double at_sim_time_s = 0.0;   // when
};

// The IDL Assessment as C++ values; docs/metrics.md is the reference.
struct Metrics {
  uint64_t session_id = 0;
  uint32_t attempt_id = 0;
  std::string trainee_id;              // ServerStatus.trainee_id (latest non-empty)
  std::string scenario_name;           // Scene.scenario_name
  bool replayed = false;               // a ServerStatus of the attempt said replay
  bool complete = false;               // a later attempt/session began, Finish(), or SERVO_FINISHED
  double duration_s = 0.0;             // sim time from the first ToolState to the last
  double time_in_state_s[6] = {};      // sim-time deltas between ToolStates, credited to the earlier state
  uint32_t transitions = 0;            // FsmTransitions of the attempt
  uint32_t transition_counts[13] = {}; // by number (index 0 unused)
  uint32_t entries = 0;                // #1 count
  uint32_t slips = 0;                  // #12 count
  uint32_t wires_placed = 0;           // #5 count
  uint32_t xray_shots = 0;             // last XrayImage.shots_total of the attempt
  uint32_t fluoro_frames = 0;          // last XrayImage.fluoro_frames_total
  double exposure_time_s = 0.0;        // last XrayImage.exposure_time_s
  bool entry_measured = false;         // a #1 happened
  double entry_error_m = 0.0;          // tip at the drilling's #1 (else the first #1) vs plan.entry_m
  double angle_error_rad = 0.0;        // wire axis at that drilling's #2 (else at the #1) vs plan.direction
  double far_cortex_overshoot_m = 0.0; // deepest tip past where the drilled axis leaves the planned bone
  double max_force_N = 0.0;            // max |ToolState.force_N|
  double max_torque_Nm = 0.0;          // max |ToolState.torque_Nm|
  double max_axial_force_N = 0.0;      // max |force_N . wire_axis| (paper Fig. 6)
  double max_continuous_load = 0.0;    // max ToolState.continuous_load
  double bone_removed_m3 = 0.0;        // sum of VoxelEdit.removed_bone_m3
  double risk_margin_m = 1e-3;         // AnalyzerOptions.risk_margin_m
  std::vector<RiskApproach> risk_structures;  // minimum <= risk_margin_m, closest first, at most 16
};

struct TransitionRecord {
  uint64_t seq = 0;
  int number = 0;  // 1..12
  kwsim_DrillState from_state = kwsim_DRILL_FREE;
  kwsim_DrillState to_state = kwsim_DRILL_FREE;
  kwsim_TransitionCause cause = kwsim_CAUSE_CONDITION;
  double sim_time_s = 0.0;
  double depth_m = 0.0;
  Vec3 wire_tip_m = Vec3::Zero();  // world
  double incidence_angle_rad = 0.0;
};

// Down-sampled ToolState series for the plots, all vectors the same length.
struct Series {
  std::vector<double> sim_time_s;
  std::vector<double> axial_force_N;  // -force_N . wire_axis: positive when the device pushes the tool back (Fig. 6)
  std::vector<double> force_N;        // |force_N|
  std::vector<double> torque_Nm;      // |torque_Nm|
  std::vector<double> feed_rate_mps;
  std::vector<double> thrust_N;
  std::vector<double> depth_m;
  std::vector<double> continuous_load;
  std::vector<double> force_limit_N;
  std::vector<int> state;             // kwsim_DrillState ordinal
  double min_dt_s = 0.0;              // the current spacing bound (doubles when the series is halved)
  size_t size() const { return sim_time_s.size(); }
};

struct AttemptReport {
  Metrics metrics;
  std::vector<TransitionRecord> transitions;  // in arrival order, at most max_transitions
  Series series;
};

// Fills the IDL struct from a report; out.risk_structures points into
// `storage` (resized here), which must outlive `out`'s use.
kwsim_Assessment ToAssessment(const AttemptReport& report, std::vector<kwsim_RiskApproach>& storage);

// Geometry helpers (public for the tests and for the docs' definitions).
// Distance between segments [p0,p1] and [q0,q1] (either may be a point):
// common/math/segment.h, the same closest points the server's contact uses.
using kwsim::SegmentSegmentDistance;
// Line p(s) = origin + s*dir (dir unit) against the infinite cylinder of
// `radius` about the line through a,b: the larger s where the line leaves it;
// false when the line misses it or runs parallel to its axis.
bool LineCylinderExit(const Vec3& origin, const Vec3& dir, const Vec3& a, const Vec3& b, double radius, double* s_exit);

const char* StateName(int drill_state);  // "Free", "Point locked", ... ("?" out of range)

class SessionAnalyzer {
 public:
  explicit SessionAnalyzer(AnalyzerOptions options = {});
  ~SessionAnalyzer();
  SessionAnalyzer(SessionAnalyzer&&) noexcept;
  SessionAnalyzer& operator=(SessionAnalyzer&&) noexcept;

  void Add(const kwsim_Scene& scene);
  void Add(const kwsim_ToolState& tool);
  void Add(const kwsim_FsmTransition& transition);
  void Add(const kwsim_VoxelEdit& edit);
  void Add(const kwsim_XrayImage& image);
  void Add(const kwsim_ServerStatus& status);
  // End of the session: every attempt complete.
  void Finish();

  const std::vector<AttemptReport>& attempts() const { return reports_; }
  // Attempts beyond max_attempts, and ToolStates that came before any
  // Scene/ServerStatus (no attempt to credit them to): ignored, counted.
  uint64_t dropped_attempts() const { return dropped_attempts_; }
  uint64_t orphan_tool_states() const { return orphan_tool_states_; }
  const AnalyzerOptions& options() const { return options_; }

  struct AttemptState;  // per-attempt working state (analyzer.cc)

 private:
  // Index of the attempt, created if new (-1: over max_attempts).
  int Attempt(uint64_t session_id, uint32_t attempt_id);
  // Makes (session, attempt) current if it is newer; completes the older one.
  void SetCurrent(uint64_t session_id, uint32_t attempt_id);
  void Refresh(size_t index);  // recomputes the derived metrics of one attempt

  AnalyzerOptions options_;
  std::vector<AttemptReport> reports_;
  std::vector<AttemptState> states_;
  std::map<std::pair<uint64_t, uint32_t>, size_t> index_;
  bool has_current_ = false;
  uint64_t current_session_ = 0;
  uint32_t current_attempt_ = 0;
  uint64_t dropped_attempts_ = 0;
  uint64_t orphan_tool_states_ = 0;
  // Held (bounded) until the first Scene/ServerStatus names the session.
  std::vector<kwsim_FsmTransition> pending_transitions_;
  std::vector<std::pair<uint32_t, double>> pending_edits_;  // attempt_id, removed_bone_m3
};

}  // namespace kwsim::report
