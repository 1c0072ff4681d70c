#include "client/report/analyzer.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <deque>
#include <limits>

namespace kwsim::report {
namespace {

// ToolStates kept (current attempt only, 56 B each) so that a transition
// recorded after later ToolStates (the virtual clock outruns the
// publishers: up to ~5000 samples seen) still finds the samples after it.
constexpr size_t kRecentTools = 16384;
constexpr size_t kMaxPending = 4096;      // transitions / edits held until the first Scene or ServerStatus
constexpr size_t kMaxRiskNames = 1024;    // distinct risk structure names tracked per attempt
constexpr double kInf = std::numeric_limits<double>::infinity();

Vec3 V(const kwsim_Vec3& v) { return {v.x, v.y, v.z}; }
Pose ToPose(const kwsim_Pose& p) {
  Pose X;
  X.p_m = V(p.position_m);
  Quat q(p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z);
  // An all-zero quaternion (an unset pose) is taken as the identity.
  X.q = q.norm() > 0.0 ? q.normalized() : Quat::Identity();
  return X;
}
// Bounded copy of a fixed IDL char array (may lack its terminator if malformed).
template <size_t N>
std::string Str(const char (&s)[N]) {
  return std::string(s, strnlen(s, N));
}

struct ToolSample {
  double t_s;
  Vec3 tip_m;
  Vec3 axis;
};

struct SceneCopy {
  bool valid = false;
  std::string scenario_name;
  Pose X_WV;  // volume frame in world
  std::string plan_bone;
  Vec3 plan_entry_W = Vec3::Zero();
  Vec3 plan_direction_W = Vec3::UnitZ();
  struct Bone {
    std::string name;
    Vec3 base_W, head_W;
    double shaft_radius_m;
  };
  std::vector<Bone> bones;
  struct Wire {
    uint16_t wire_id, instance;
    double radius_m;
    kwsim_WireStatus status;
    Vec3 tip_W, rear_W;
  };
  std::vector<Wire> wires;
  struct Risk {
    size_t minimum_index;  // into AttemptState::risk_minima
    Vec3 a_W, b_W;
    double radius_m;
  };
  std::vector<Risk> risks;
};

}  // namespace

struct SessionAnalyzer::AttemptState {
  SceneCopy scene;
  bool have_tool = false;
  double first_tool_s = 0.0, last_tool_s = 0.0;
  int last_state = 0;
  std::deque<ToolSample> recent;
  double last_series_s = -kInf;

  // Entry: the first #1, the #1 waiting for its #2, the chosen drilling.
  bool have_first1 = false;
  Vec3 first1_tip_W = Vec3::Zero();
  double first1_s = 0.0;
  bool candidate = false;
  Vec3 candidate_tip_W = Vec3::Zero();
  bool chosen = false;
  Vec3 chosen_tip_W = Vec3::Zero();
  double t2_s = 0.0;
  Vec3 tip2_W = Vec3::Zero();
  // Wire axes at the first #1 and at the drilling's #2 (first ToolState at or after).
  bool axis1_known = false, axis1_pending = false;
  Vec3 axis1 = Vec3::UnitZ();
  bool axis2_known = false, axis2_pending = false;
  Vec3 axis2 = Vec3::UnitZ();
  // Far-cortex overshoot window: sim time from the drilling's #2 to the next
  // #5/#11/#12 (by sim time, so that ToolStates written late still count).
  double window_end_s = kInf;
  bool exit_known = false;
  double s_exit_m = 0.0;       // along axis2 from tip2
  double max_past_exit_m = 0.0;

  std::vector<RiskApproach> risk_minima;  // one per risk structure name
  bool risk_changed = false;
};

SessionAnalyzer::SessionAnalyzer(AnalyzerOptions options) : options_(options) {}
SessionAnalyzer::~SessionAnalyzer() = default;
SessionAnalyzer::SessionAnalyzer(SessionAnalyzer&&) noexcept = default;
SessionAnalyzer& SessionAnalyzer::operator=(SessionAnalyzer&&) noexcept = default;

const char* StateName(int s) {
  static const char* const kNames[6] = {"Free", "Point locked", "Axis locked", "Fully locked", "Shift wire", "Align wire"};
  return s >= 0 && s < 6 ? kNames[s] : "?";
}

bool LineCylinderExit(const Vec3& origin, const Vec3& dir, const Vec3& a, const Vec3& b, double radius, double* s_exit) {
  const Vec3 axis = b - a;
  if (axis.squaredNorm() <= 0.0 || radius <= 0.0) return false;
  const Vec3 d = axis.normalized();
  // Components perpendicular to the cylinder axis: |w + s u|^2 = r^2.
  const Vec3 u = dir - dir.dot(d) * d;
  const Vec3 w0 = origin - a;
  const Vec3 w = w0 - w0.dot(d) * d;
  const double A = u.squaredNorm(), B = 2.0 * w.dot(u), C = w.squaredNorm() - radius * radius;
  if (A <= 1e-24) return false;  // parallel to the bone axis: never leaves it sideways
  const double disc = B * B - 4.0 * A * C;
  if (disc < 0.0) return false;
  *s_exit = (-B + std::sqrt(disc)) / (2.0 * A);
  return true;
}

int SessionAnalyzer::Attempt(uint64_t session_id, uint32_t attempt_id) {
  const auto key = std::make_pair(session_id, attempt_id);
  if (auto it = index_.find(key); it != index_.end()) return static_cast<int>(it->second);
  if (reports_.size() >= options_.max_attempts) {
    ++dropped_attempts_;
    return -1;
  }
  index_.emplace(key, reports_.size());
  AttemptReport r;
  r.metrics.session_id = session_id;
  r.metrics.attempt_id = attempt_id;
  r.metrics.risk_margin_m = options_.risk_margin_m;
  r.series.min_dt_s = options_.series_min_dt_s;
  reports_.push_back(std::move(r));
  states_.emplace_back();
  return static_cast<int>(reports_.size() - 1);
}

void SessionAnalyzer::SetCurrent(uint64_t session_id, uint32_t attempt_id) {
  const int i = Attempt(session_id, attempt_id);
  const bool newer = !has_current_ || session_id != current_session_ || attempt_id > current_attempt_;
  if (!newer) return;  // an older attempt's late sample (ServerStatus is 1 Hz) does not reopen it
  if (has_current_) {
    if (auto it = index_.find({current_session_, current_attempt_}); it != index_.end()) {
      reports_[it->second].metrics.complete = true;
      states_[it->second].recent = {};  // a finished attempt needs no look-back
    }
  }
  const bool first = !has_current_;
  has_current_ = true;
  current_session_ = session_id;
  current_attempt_ = attempt_id;
  (void)i;
  if (first) {
    // Transitions and edits that came before the first Scene/ServerStatus.
    std::vector<kwsim_FsmTransition> transitions;
    std::vector<std::pair<uint32_t, double>> edits;
    transitions.swap(pending_transitions_);
    edits.swap(pending_edits_);
    for (const auto& t : transitions) Add(t);
    for (const auto& [attempt, removed] : edits) {
      kwsim_VoxelEdit e{};
      e.attempt_id = attempt;
      e.removed_bone_m3 = removed;
      Add(e);
    }
  }
}

void SessionAnalyzer::Add(const kwsim_Scene& scene) {
  SetCurrent(scene.session_id, scene.attempt_id);
  const int i = Attempt(scene.session_id, scene.attempt_id);
  if (i < 0) return;
  AttemptState& st = states_[i];
  AttemptReport& rep = reports_[i];
  SceneCopy& c = st.scene;
  c.valid = true;
  c.scenario_name = Str(scene.scenario_name);
  rep.metrics.scenario_name = c.scenario_name;
  c.X_WV = ToPose(scene.volume.volume_pose);
  c.plan_bone = Str(scene.plan.bone);
  c.plan_entry_W = V(scene.plan.entry_m);
  c.plan_direction_W = V(scene.plan.direction);
  c.bones.clear();
  for (uint32_t k = 0; k < scene.bones._length && k < 32u && scene.bones._buffer; ++k) {
    const auto& b = scene.bones._buffer[k];
    c.bones.push_back({Str(b.name), c.X_WV.Apply(V(b.base_m)), c.X_WV.Apply(V(b.head_m)), b.shaft_radius_m});
  }
  c.wires.clear();
  for (uint32_t k = 0; k < scene.wires._length && k < 64u && scene.wires._buffer; ++k) {
    const auto& w = scene.wires._buffer[k];
    c.wires.push_back({w.wire_id, w.instance, w.diameter_m / 2.0, w.status, V(w.tip_m), V(w.rear_m)});
  }
  c.risks.clear();
  for (uint32_t k = 0; k < scene.risk_structures._length && k < 256u && scene.risk_structures._buffer; ++k) {
    const auto& r = scene.risk_structures._buffer[k];
    const std::string name = Str(r.name);
    size_t m = 0;
    while (m < st.risk_minima.size() && st.risk_minima[m].name != name) ++m;
    if (m == st.risk_minima.size()) {
      if (st.risk_minima.size() >= kMaxRiskNames) continue;
      st.risk_minima.push_back({name, r.label, kInf, 0.0});
    }
    c.risks.push_back({m, c.X_WV.Apply(V(r.start_m)), c.X_WV.Apply(V(r.end_m)), r.radius_m});
  }
  // Wires left in the bone count at the time this Scene lists them.
  const double t_s = st.have_tool ? st.last_tool_s : 0.0;
  for (const auto& w : c.wires) {
    if (w.status != kwsim_WIRE_DISCARDED) continue;
    for (const auto& r : c.risks) {
      const double d = SegmentSegmentDistance(w.tip_W, w.rear_W, r.a_W, r.b_W) - r.radius_m - w.radius_m;
      RiskApproach& m = st.risk_minima[r.minimum_index];
      if (d < m.min_distance_m) {
        m.min_distance_m = d;
        m.at_sim_time_s = t_s;
        st.risk_changed = true;
      }
    }
  }
  Refresh(static_cast<size_t>(i));
}

void SessionAnalyzer::Add(const kwsim_ServerStatus& status) {
  SetCurrent(status.session_id, status.attempt_id);
  const int i = Attempt(status.session_id, status.attempt_id);
  if (i < 0) return;
  Metrics& m = reports_[i].metrics;
  const std::string trainee = Str(status.trainee_id);
  if (!trainee.empty()) m.trainee_id = trainee;
  if (status.replay) m.replayed = true;
  if (status.phase == kwsim_SERVO_FINISHED) m.complete = true;
}

void SessionAnalyzer::Add(const kwsim_ToolState& tool) {
  if (!has_current_) {
    ++orphan_tool_states_;
    return;
  }
  const auto it = index_.find({current_session_, current_attempt_});
  if (it == index_.end()) return;
  const size_t i = it->second;
  AttemptState& st = states_[i];
  AttemptReport& rep = reports_[i];
  Metrics& m = rep.metrics;
  const double t = tool.sim_time_s;
  if (!std::isfinite(t)) return;

  // Duration and time per state: each delta goes to the earlier sample's state.
  if (!st.have_tool) {
    st.have_tool = true;
    st.first_tool_s = t;
  } else if (t > st.last_tool_s) {
    if (st.last_state >= 0 && st.last_state < 6) m.time_in_state_s[st.last_state] += t - st.last_tool_s;
  }
  st.last_tool_s = std::max(st.last_tool_s, t);
  st.last_state = static_cast<int>(tool.state);
  m.duration_s = st.last_tool_s - st.first_tool_s;

  const Vec3 F = V(tool.force_N), T = V(tool.torque_Nm), tip = V(tool.wire_tip_m);
  Vec3 axis = V(tool.wire_axis);
  if (axis.norm() > 0.0) axis.normalize();
  const double axial = -F.dot(axis);
  m.max_force_N = std::max(m.max_force_N, F.norm());
  m.max_torque_Nm = std::max(m.max_torque_Nm, T.norm());
  m.max_axial_force_N = std::max(m.max_axial_force_N, std::abs(axial));
  m.max_continuous_load = std::max(m.max_continuous_load, tool.continuous_load);

  // Plot series, bounded in spacing and count.
  Series& s = rep.series;
  if (t - st.last_series_s >= s.min_dt_s) {
    if (s.size() >= options_.series_max_points) {
      auto halve = [](auto& v) {
        size_t k = 0;
        for (size_t j = 0; j < v.size(); j += 2) v[k++] = v[j];
        v.resize(k);
      };
      halve(s.sim_time_s), halve(s.axial_force_N), halve(s.force_N), halve(s.torque_Nm), halve(s.feed_rate_mps);
      halve(s.thrust_N), halve(s.depth_m), halve(s.continuous_load), halve(s.force_limit_N), halve(s.state);
      s.min_dt_s = std::max(2.0 * s.min_dt_s, 1e-6);
    }
    st.last_series_s = t;
    s.sim_time_s.push_back(t);
    s.axial_force_N.push_back(axial);
    s.force_N.push_back(F.norm());
    s.torque_Nm.push_back(T.norm());
    s.feed_rate_mps.push_back(tool.feed_rate_mps);
    s.thrust_N.push_back(tool.thrust_N);
    s.depth_m.push_back(tool.depth_m);
    s.continuous_load.push_back(tool.continuous_load);
    s.force_limit_N.push_back(tool.force_limit_N);
    s.state.push_back(static_cast<int>(tool.state));
  }

  st.recent.push_back({t, tip, axis});
  if (st.recent.size() > kRecentTools) st.recent.pop_front();
  bool refresh = false;
  if (st.axis1_pending && t >= st.first1_s) {
    st.axis1_pending = false;
    st.axis1_known = true;
    st.axis1 = axis;
    refresh = true;
  }
  if (st.axis2_pending && t >= st.t2_s) {
    st.axis2_pending = false;
    st.axis2_known = true;
    st.axis2 = axis;
    refresh = true;  // Refresh finds the exit and scores this sample
  } else if (st.chosen && st.exit_known && t >= st.t2_s && t <= st.window_end_s) {
    st.max_past_exit_m = std::max(st.max_past_exit_m, (tip - st.tip2_W).dot(st.axis2) - st.s_exit_m);
    m.far_cortex_overshoot_m = std::max(0.0, st.max_past_exit_m);
  }

  // Risk structures: the shaft from the tip back along the axis by the free length.
  if (tool.wire_id != 0 && st.scene.valid && !st.scene.risks.empty()) {
    double wire_r = 0.0;
    bool found = false;
    for (const auto& w : st.scene.wires) {
      if (w.wire_id != tool.wire_id || w.status == kwsim_WIRE_DISCARDED) continue;
      if (!found || w.instance == 0) wire_r = w.radius_m;
      found = true;
      if (w.instance == 0) break;
    }
    const double len = std::isfinite(tool.wire_free_length_m) ? std::max(0.0, tool.wire_free_length_m) : 0.0;
    const Vec3 rear = tip - axis * len;
    for (const auto& r : st.scene.risks) {
      const double d = SegmentSegmentDistance(tip, rear, r.a_W, r.b_W) - r.radius_m - wire_r;
      RiskApproach& mm = st.risk_minima[r.minimum_index];
      if (d < mm.min_distance_m) {
        mm.min_distance_m = d;
        mm.at_sim_time_s = t;
        st.risk_changed = true;
      }
    }
  }
  if (refresh || st.risk_changed) Refresh(i);
}

void SessionAnalyzer::Add(const kwsim_FsmTransition& tr) {
  if (!has_current_) {
    if (pending_transitions_.size() < kMaxPending) pending_transitions_.push_back(tr);
    return;
  }
  const int i = Attempt(current_session_, tr.attempt_id);
  if (i < 0) return;
  AttemptState& st = states_[i];
  AttemptReport& rep = reports_[i];
  Metrics& m = rep.metrics;
  const int n = static_cast<int>(tr.number);
  if (n < 1 || n > 12) return;  // not a transition: nothing to count
  ++m.transitions;
  ++m.transition_counts[n];
  if (n == 1) ++m.entries;
  if (n == 12) ++m.slips;
  if (n == 5) ++m.wires_placed;
  if (rep.transitions.size() < options_.max_transitions) {
    rep.transitions.push_back({tr.seq, n, tr.from_state, tr.to_state, tr.cause, tr.sim_time_s, tr.depth_m,
                               V(tr.wire_tip_m), tr.incidence_angle_rad});
  }
  // The first ToolState at or after time t among those already seen.
  auto axis_at = [&](double t, Vec3* axis) {
    for (const auto& s : st.recent) {
      if (s.t_s >= t) {
        *axis = s.axis;
        return true;
      }
    }
    return false;
  };
  const Vec3 tip = V(tr.wire_tip_m);
  if (n == 1) {
    if (!st.have_first1) {
      st.have_first1 = true;
      st.first1_tip_W = tip;
      st.first1_s = tr.sim_time_s;
      // The transition carries the axis at its tick (older recordings: 0,
      // then the first ToolState at or after it).
      if (std::abs(V(tr.wire_axis).norm() - 1.0) < 1e-6) {
        st.axis1 = V(tr.wire_axis);
        st.axis1_known = true;
      } else {
        st.axis1_known = axis_at(st.first1_s, &st.axis1);
      }
      st.axis1_pending = !st.axis1_known;
    }
    if (!st.chosen) {
      st.candidate = true;
      st.candidate_tip_W = tip;
    }
  } else if (n == 2) {
    if (!st.chosen && st.candidate) {
      st.chosen = true;
      st.chosen_tip_W = st.candidate_tip_W;
      st.t2_s = tr.sim_time_s;
      st.tip2_W = tip;
      if (std::abs(V(tr.wire_axis).norm() - 1.0) < 1e-6) {
        st.axis2 = V(tr.wire_axis);
        st.axis2_known = true;
      } else {
        st.axis2_known = axis_at(st.t2_s, &st.axis2);
      }
      st.axis2_pending = !st.axis2_known;
    }
  } else if (n == 5 || n == 11 || n == 12) {
    st.candidate = false;
    if (st.chosen && st.window_end_s == kInf) st.window_end_s = tr.sim_time_s;
  }
  Refresh(static_cast<size_t>(i));
}

void SessionAnalyzer::Add(const kwsim_VoxelEdit& edit) {
  if (!has_current_) {
    if (pending_edits_.size() < kMaxPending) pending_edits_.emplace_back(edit.attempt_id, edit.removed_bone_m3);
    return;
  }
  const int i = Attempt(current_session_, edit.attempt_id);
  if (i < 0 || !std::isfinite(edit.removed_bone_m3)) return;
  reports_[i].metrics.bone_removed_m3 += edit.removed_bone_m3;
}

void SessionAnalyzer::Add(const kwsim_XrayImage& image) {
  const int i = Attempt(image.session_id, image.attempt_id);
  if (i < 0) return;
  Metrics& m = reports_[i].metrics;
  m.xray_shots = image.shots_total;
  m.fluoro_frames = image.fluoro_frames_total;
  m.exposure_time_s = image.exposure_time_s;
}

void SessionAnalyzer::Finish() {
  if (!has_current_ && (!pending_transitions_.empty() || !pending_edits_.empty())) SetCurrent(0, 0);
  for (auto& r : reports_) r.metrics.complete = true;
}

void SessionAnalyzer::Refresh(size_t i) {
  AttemptState& st = states_[i];
  Metrics& m = reports_[i].metrics;
  const SceneCopy& sc = st.scene;
  // Entry and angle error against the plan.
  m.entry_measured = st.have_first1;
  if (st.have_first1 && sc.valid) {
    m.entry_error_m = ((st.chosen ? st.chosen_tip_W : st.first1_tip_W) - sc.plan_entry_W).norm();
    const Vec3* axis = st.chosen && st.axis2_known ? &st.axis2 : (st.axis1_known ? &st.axis1 : nullptr);
    if (axis && sc.plan_direction_W.norm() > 0.0) {
      const Vec3 d = sc.plan_direction_W.normalized();
      m.angle_error_rad = std::atan2(axis->cross(d).norm(), axis->dot(d));
    }
  }
  // The drilled line's exit from the planned bone, once the axis at #2 is known.
  if (st.chosen && st.axis2_known && !st.exit_known && sc.valid) {
    for (const auto& b : sc.bones) {
      if (b.name != sc.plan_bone) continue;
      double s_exit = 0.0;
      if (LineCylinderExit(st.tip2_W, st.axis2, b.base_W, b.head_W, b.shaft_radius_m, &s_exit)) {
        st.exit_known = true;
        st.s_exit_m = s_exit;
        st.max_past_exit_m = -kInf;
        // Samples already seen inside the window.
        for (const auto& s : st.recent) {
          if (s.t_s >= st.t2_s && s.t_s <= st.window_end_s)
            st.max_past_exit_m = std::max(st.max_past_exit_m, (s.tip_m - st.tip2_W).dot(st.axis2) - s_exit);
        }
        m.far_cortex_overshoot_m = std::max(0.0, st.max_past_exit_m);
      }
      break;
    }
  }
  if (st.risk_changed) {
    st.risk_changed = false;
    m.risk_structures.clear();
    for (const auto& r : st.risk_minima)
      if (r.min_distance_m <= options_.risk_margin_m) m.risk_structures.push_back(r);
    std::stable_sort(m.risk_structures.begin(), m.risk_structures.end(),
                     [](const RiskApproach& a, const RiskApproach& b) { return a.min_distance_m < b.min_distance_m; });
    if (m.risk_structures.size() > options_.max_risk_listed) m.risk_structures.resize(options_.max_risk_listed);
  }
}

kwsim_Assessment ToAssessment(const AttemptReport& report, std::vector<kwsim_RiskApproach>& storage) {
  const Metrics& m = report.metrics;
  kwsim_Assessment a{};
  a.session_id = m.session_id;
  a.attempt_id = m.attempt_id;
  std::snprintf(a.trainee_id, sizeof a.trainee_id, "%s", m.trainee_id.c_str());
  std::snprintf(a.scenario_name, sizeof a.scenario_name, "%s", m.scenario_name.c_str());
  a.replayed = m.replayed;
  a.complete = m.complete;
  a.duration_s = m.duration_s;
  for (int k = 0; k < 6; ++k) a.time_in_state_s[k] = m.time_in_state_s[k];
  a.transitions = m.transitions;
  for (int k = 0; k < 13; ++k) a.transition_counts[k] = m.transition_counts[k];
  a.entries = m.entries;
  a.slips = m.slips;
  a.wires_placed = m.wires_placed;
  a.xray_shots = m.xray_shots;
  a.fluoro_frames = m.fluoro_frames;
  a.exposure_time_s = m.exposure_time_s;
  a.entry_measured = m.entry_measured;
  a.entry_error_m = m.entry_error_m;
  a.angle_error_rad = m.angle_error_rad;
  a.far_cortex_overshoot_m = m.far_cortex_overshoot_m;
  a.max_force_N = m.max_force_N;
  a.max_torque_Nm = m.max_torque_Nm;
  a.max_axial_force_N = m.max_axial_force_N;
  a.max_continuous_load = m.max_continuous_load;
  a.bone_removed_m3 = m.bone_removed_m3;
  a.risk_margin_m = m.risk_margin_m;
  const size_t n = std::min<size_t>(m.risk_structures.size(), 16);
  storage.assign(n, kwsim_RiskApproach{});
  for (size_t k = 0; k < n; ++k) {
    const RiskApproach& r = m.risk_structures[k];
    std::snprintf(storage[k].name, sizeof storage[k].name, "%s", r.name.c_str());
    storage[k].label = r.label;
    storage[k].min_distance_m = r.min_distance_m;
    storage[k].at_sim_time_s = r.at_sim_time_s;
  }
  a.risk_structures._maximum = static_cast<uint32_t>(n);
  a.risk_structures._length = static_cast<uint32_t>(n);
  a.risk_structures._buffer = n > 0 ? storage.data() : nullptr;
  a.risk_structures._release = false;
  return a;
}

}  // namespace kwsim::report
