// Builders of IDL samples for the report tests: a scripted session with
// known geometry, as a scripted operator would produce it. Test-only.
#pragma once

#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "kwsim.h"

namespace kwsim::report::test {

inline kwsim_Vec3 V3(double x, double y, double z) { return {x, y, z}; }

// A Scene whose sequences point into vectors it owns.
struct SceneSample {
  kwsim_Scene scene{};
  std::vector<kwsim_BoneInfo> bones;
  std::vector<kwsim_WireInfo> wires;
  std::vector<kwsim_RiskStructure> risks;
  const kwsim_Scene& get() {
    scene.bones = {static_cast<uint32_t>(bones.size()), static_cast<uint32_t>(bones.size()), bones.data(), false};
    scene.wires = {static_cast<uint32_t>(wires.size()), static_cast<uint32_t>(wires.size()), wires.data(), false};
    scene.risk_structures = {static_cast<uint32_t>(risks.size()), static_cast<uint32_t>(risks.size()), risks.data(),
                             false};
    return scene;
  }
};

inline kwsim_BoneInfo Bone(const char* name, kwsim_Vec3 base, kwsim_Vec3 head, double radius_m) {
  kwsim_BoneInfo b{};
  std::snprintf(b.name, sizeof b.name, "%s", name);
  b.base_m = base;
  b.head_m = head;
  b.shaft_radius_m = radius_m;
  b.cortex_thickness_m = 1e-3;
  return b;
}

inline kwsim_RiskStructure Risk(const char* name, kwsim_TissueLabel label, kwsim_Vec3 a, kwsim_Vec3 b, double r) {
  kwsim_RiskStructure s{};
  std::snprintf(s.name, sizeof s.name, "%s", name);
  s.label = label;
  s.start_m = a;
  s.end_m = b;
  s.radius_m = r;
  return s;
}

inline kwsim_WireInfo Wire(uint16_t id, uint16_t instance, double diameter_m, kwsim_WireStatus status,
                           kwsim_Vec3 tip = {}, kwsim_Vec3 rear = {}) {
  kwsim_WireInfo w{};
  w.wire_id = id;
  w.instance = instance;
  w.diameter_m = diameter_m;
  w.length_m = 0.1;
  w.status = status;
  w.tip_m = tip;
  w.rear_m = rear;
  return w;
}

inline kwsim_ToolState Tool(double t_s, kwsim_DrillState state, kwsim_Vec3 tip, kwsim_Vec3 axis) {
  kwsim_ToolState s{};
  s.sim_time_s = t_s;
  s.state = state;
  s.wire_tip_m = tip;
  s.wire_axis = axis;
  s.wire_id = 1;
  s.wire_free_length_m = 0.05;
  s.force_limit_N = 10.0;
  return s;
}

inline kwsim_FsmTransition Transition(uint64_t seq, uint32_t attempt, int number, double t_s, kwsim_Vec3 tip) {
  static const kwsim_DrillState kFrom[13] = {kwsim_DRILL_FREE,         kwsim_DRILL_FREE,         kwsim_DRILL_POINT_LOCKED,
                                             kwsim_DRILL_AXIS_LOCKED,  kwsim_DRILL_FULLY_LOCKED, kwsim_DRILL_SHIFT_WIRE,
                                             kwsim_DRILL_FREE,         kwsim_DRILL_ALIGN_WIRE,   kwsim_DRILL_SHIFT_WIRE,
                                             kwsim_DRILL_FULLY_LOCKED, kwsim_DRILL_AXIS_LOCKED,  kwsim_DRILL_POINT_LOCKED,
                                             kwsim_DRILL_POINT_LOCKED};
  static const kwsim_DrillState kTo[13] = {kwsim_DRILL_FREE,         kwsim_DRILL_POINT_LOCKED, kwsim_DRILL_AXIS_LOCKED,
                                           kwsim_DRILL_FULLY_LOCKED, kwsim_DRILL_SHIFT_WIRE,   kwsim_DRILL_FREE,
                                           kwsim_DRILL_ALIGN_WIRE,   kwsim_DRILL_SHIFT_WIRE,   kwsim_DRILL_FULLY_LOCKED,
                                           kwsim_DRILL_AXIS_LOCKED,  kwsim_DRILL_POINT_LOCKED, kwsim_DRILL_FREE,
                                           kwsim_DRILL_FREE};
  kwsim_FsmTransition t{};
  t.seq = seq;
  t.attempt_id = attempt;
  t.sim_time_s = t_s;
  t.number = static_cast<kwsim_TransitionNumber>(number);
  t.from_state = kFrom[number];
  t.to_state = kTo[number];
  t.wire_tip_m = tip;
  return t;
}

inline kwsim_ServerStatus Status(uint64_t session, uint32_t attempt, const char* trainee, kwsim_ServoPhase phase) {
  kwsim_ServerStatus s{};
  s.session_id = session;
  s.attempt_id = attempt;
  std::snprintf(s.trainee_id, sizeof s.trainee_id, "%s", trainee);
  s.phase = phase;
  return s;
}

}  // namespace kwsim::report::test
