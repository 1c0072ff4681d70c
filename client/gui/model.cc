// kwsim-gui's model: the command log, the pedal's schedule, the enable rules.
#include "client/gui/model.h"

#include "client/core/session_mirror.h"

#include <cstdio>

#include "common/validate/validate.h"

namespace kwsim::gui {

const char* ToString(CommandState s) {
  switch (s) {
    case CommandState::kPending: return "pending";
    case CommandState::kAccepted: return "accepted";
    case CommandState::kRejected: return "rejected";
    case CommandState::kTimedOut: return "timed out";
    case CommandState::kNotSent: return "not sent";
  }
  return "?";
}

const char* KindName(kwsim_CommandKind k) {
  switch (k) {
    case kwsim_COMMAND_SELECT_WIRE: return "SELECT_WIRE";
    case kwsim_COMMAND_ALIGN_WIRE: return "ALIGN_WIRE";
    case kwsim_COMMAND_XRAY_SHOT: return "XRAY_SHOT";
    case kwsim_COMMAND_RESET: return "RESET";
    case kwsim_COMMAND_LOAD_SCENARIO: return "LOAD_SCENARIO";
    case kwsim_COMMAND_SET_PARAMETER: return "SET_PARAMETER";
    case kwsim_COMMAND_FLUORO_PEDAL: return "FLUORO_PEDAL";
    case kwsim_COMMAND_START_SESSION: return "START_SESSION";
    case kwsim_COMMAND_EXPORT_VOLUME: return "EXPORT_VOLUME";
  }
  return "?";
}

std::string Describe(const LogEntry& e) {
  std::string s = e.summary + ": ";
  switch (e.state) {
    case CommandState::kPending: return s + "sent, waiting for the server's reply";
    case CommandState::kAccepted: {
      char ms[32];
      std::snprintf(ms, sizeof ms, " (%.0f ms)", (e.replied_s - e.sent_s) * 1e3);
      return s + "accepted" + ms + (e.late ? ", late" : "");
    }
    case CommandState::kRejected: return s + "rejected: " + e.reason + (e.late ? " (late)" : "");
    case CommandState::kTimedOut: return s + "timed out: " + e.reason;
    case CommandState::kNotSent: return s + "not sent: " + e.reason;
  }
  return s;
}

void CommandLog::Sent(uint64_t command_id, kwsim_CommandKind kind, std::string summary, std::string control, double now_s,
                      const std::string& why_not_sent, bool quiet) {
  LogEntry e;
  e.command_id = command_id;
  e.kind = kind;
  e.summary = std::move(summary);
  e.control = std::move(control);
  e.sent_s = now_s;
  e.quiet = quiet;
  if (command_id == 0) {
    e.state = CommandState::kNotSent;
    e.reason = why_not_sent.empty() ? "no server matched" : why_not_sent;
  }
  entries_.push_back(std::move(e));
  if (entries_.size() > kMaxEntries) entries_.pop_front();
  if (!quiet || command_id == 0) Announce(entries_.back());
}

LogEntry* CommandLog::FindMutable(uint64_t command_id) {
  for (auto it = entries_.rbegin(); it != entries_.rend(); ++it)
    if (it->command_id == command_id) return &*it;
  return nullptr;
}

const LogEntry* CommandLog::Find(uint64_t command_id) const {
  for (auto it = entries_.rbegin(); it != entries_.rend(); ++it)
    if (it->command_id == command_id) return &*it;
  return nullptr;
}

bool CommandLog::Replied(uint64_t command_id, bool accepted, const std::string& reason, double now_s) {
  LogEntry* e = command_id ? FindMutable(command_id) : nullptr;
  if (!e) return false;
  const bool was_pending = e->state == CommandState::kPending;
  e->late = e->state == CommandState::kTimedOut;
  e->state = accepted ? CommandState::kAccepted : CommandState::kRejected;
  e->reason = reason;
  e->replied_s = now_s;
  // An accepted repeat (the held pedal) says nothing new; every rejection
  // takes the status line.
  if ((was_pending || e->late) && !(e->quiet && accepted)) Announce(*e);
  return true;
}

size_t CommandLog::Expire(double now_s) {
  size_t n = 0;
  for (LogEntry& e : entries_) {
    if (e.state != CommandState::kPending || now_s - e.sent_s < kTimeout_s) continue;
    e.state = CommandState::kTimedOut;
    char why[64];
    std::snprintf(why, sizeof why, "no reply within %.0f s", kTimeout_s);
    e.reason = why;
    Announce(e);
    ++n;
  }
  return n;
}

std::vector<uint64_t> CommandLog::PendingIds() const {
  std::vector<uint64_t> ids;
  // Timed-out commands may still be answered late.
  for (const LogEntry& e : entries_)
    if (e.command_id && (e.state == CommandState::kPending || e.state == CommandState::kTimedOut)) ids.push_back(e.command_id);
  return ids;
}

size_t CommandLog::pending() const {
  size_t n = 0;
  for (const LogEntry& e : entries_) n += e.state == CommandState::kPending;
  return n;
}

void CommandLog::Announce(const LogEntry& e) {
  status_line_ = Describe(e);
  status_state_ = e.state;
}

PedalRepeater::Send PedalRepeater::Update(bool held, double now_s) {
  if (held && !pressed_) {
    pressed_ = true;
    last_press_s_ = now_s;
    return Send::kPress;
  }
  if (held && now_s - last_press_s_ >= kRepeat_s) {
    // Counted from the last press sent: never closer than kRepeat_s, late
    // by at most a frame (far inside the X-ray client's 1 s).
    last_press_s_ = now_s;
    return Send::kPress;
  }
  if (!held && pressed_) {
    pressed_ = false;
    return Send::kRelease;
  }
  return Send::kNothing;
}

const char* ToString(XrayPreset p) {
  switch (p) {
    case XrayPreset::kAp: return "ap";
    case XrayPreset::kLateral: return "lateral";
    case XrayPreset::kOblique: return "oblique";
    case XrayPreset::kCustom: return "custom";
  }
  return "?";
}

Enable CommandRule(const Facts& f) {
  if (f.liveness == Facts::Liveness::kGone) return {false, "the server is gone"};
  if (!f.commands_matched) return {false, "no server: nothing reads kwsim/Command yet"};
  return {true, ""};
}

Enable StartRule(const Facts& f) {
  Enable e = CommandRule(f);
  if (!e.enabled) return e;
  if (!f.has_status) return {false, "no ServerStatus yet"};
  if (f.phase != kwsim_SERVO_WAITING)
    return {false, std::string("the server's servo is ") + PhaseKey(f.phase) + " (Start needs a server run with --wait-for-start, still waiting)"};
  if (f.start_outstanding) return {false, "Start was already sent"};
  return {true, ""};
}

Enable AlignRule(const Facts& f) {
  Enable e = CommandRule(f);
  if (!e.enabled) return e;
  if (!f.has_scene) return {false, "no Scene yet"};
  if (!f.discarded_wire) return {false, "no discarded wire in the scene (align needs a wire left in the bone, #5)"};
  return {true, ""};
}

Enable RuleFor(const std::string& control, const GuiModel& m) {
  if (control == "session.start") return StartRule(m.facts);
  if (control == "wire.align") return AlignRule(m.facts);
  // Text fields and preset choices only change the GUI's own state.
  if (control == "session.trainee_id" || control == "session.scenario_path" || control.rfind("xray.preset.", 0) == 0)
    return {true, ""};
  if (control.rfind("xray.custom.", 0) == 0) {
    if (m.preset != XrayPreset::kCustom) return {false, "the custom angles apply to the Custom preset only"};
    return {true, ""};
  }
  return CommandRule(m.facts);
}

Control& GuiModel::Record(const std::string& name, const std::string& label, const Enable& e, const Rect& r, bool visible,
                          bool highlighted) {
  Control& c = controls[name];
  c.label = label;
  c.enabled = e.enabled;
  c.why_disabled = e.enabled ? "" : e.why;
  c.rect = r;
  c.visible = visible;
  c.highlighted = highlighted;
  c.active = false;
  c.drawn_frame = frame;
  return c;
}

const Control* GuiModel::Drawn(const std::string& name) const {
  auto it = controls.find(name);
  if (it == controls.end() || it->second.drawn_frame + 1 < frame) return nullptr;
  return &it->second;
}

void GuiModel::InitParams() {
  params.clear();
  size_t n = 0;
  const ParameterSpec* specs = ParameterSpecs(&n);
  for (size_t i = 0; i < n; ++i) {
    const ParameterSpec& s = specs[i];
    if (!s.runtime) continue;
    ParamSlider p;
    p.name = s.name;
    p.unit = s.unit;
    p.what = s.what;
    p.min = s.min;
    p.max = s.max;
    p.value = 0.5 * (s.min + s.max);  // shown as unknown until the server's or ours is known
    params.push_back(p);
  }
}

ParamSlider* GuiModel::FindParam(const std::string& name) {
  for (ParamSlider& p : params)
    if (p.name == name) return &p;
  return nullptr;
}

const char* StateName(kwsim_DrillState s) { return client::ToString(s); }

const char* StateKey(kwsim_DrillState s) {
  switch (s) {
    case kwsim_DRILL_FREE: return "free";
    case kwsim_DRILL_POINT_LOCKED: return "point_locked";
    case kwsim_DRILL_AXIS_LOCKED: return "axis_locked";
    case kwsim_DRILL_FULLY_LOCKED: return "fully_locked";
    case kwsim_DRILL_SHIFT_WIRE: return "shift_wire";
    case kwsim_DRILL_ALIGN_WIRE: return "align_wire";
  }
  return "?";
}

std::optional<kwsim_DrillState> StateFromKey(const std::string& key) {
  for (int s = kwsim_DRILL_FREE; s <= kwsim_DRILL_ALIGN_WIRE; ++s)
    if (key == StateKey(static_cast<kwsim_DrillState>(s))) return static_cast<kwsim_DrillState>(s);
  return std::nullopt;
}

const char* PhaseKey(kwsim_ServoPhase p) {
  switch (p) {
    case kwsim_SERVO_WAITING: return "waiting";
    case kwsim_SERVO_RUNNING: return "running";
    case kwsim_SERVO_FINISHED: return "finished";
  }
  return "?";
}

}  // namespace kwsim::gui
