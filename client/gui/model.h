// kwsim-gui's state as plain C++ (STYLE: "the UI is a function of a state
// struct"): every named control as last drawn (label, enabled and why not,
// rectangle, highlight, how often it acted, the result of the command it
// sent), the command log with its status line, the fluoroscopy pedal's
// repeat schedule, and the values the panels show, derived from the session
// mirror. The ImGui code (view.h) only reads this and records into it; the
// script runner and the state JSON read it too, so all of it is testable
// without a window or a server.
//
// Thread: the GUI's main thread. Not real-time.
#pragma once

#include <cstdint>
#include <deque>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "kwsim.h"

namespace kwsim::gui {

// Screen pixels, origin top-left (ImGui's and the screenshot's).
struct Rect {
  float x = 0, y = 0, w = 0, h = 0;
  float cx() const { return x + 0.5f * w; }
  float cy() const { return y + 0.5f * h; }
  bool Contains(float px, float py) const { return px >= x && px < x + w && py >= y && py < y + h; }
};

// One named control ("session.start", "wire.select.3", "param.thrust_scale").
struct Control {
  std::string label;
  bool enabled = false;
  std::string why_disabled;   // empty when enabled
  bool visible = false;       // drawn in the last frame with its centre inside its panel
  Rect rect;
  uint64_t drawn_frame = 0;   // last frame it was drawn in
  bool highlighted = false;   // the mounted wire, the selected C-arm preset, the held pedal
  bool active = false;        // held down in the last frame (the pedal)
  uint64_t fired = 0;         // times it acted: a press, a slider released, a held pedal
  uint64_t last_command = 0;  // command id it last sent (0: none)
  std::string last_result;    // of that command: "pending", "accepted", "rejected: ...", "timed out"
};

// ---- command log ----------------------------------------------------------

enum class CommandState { kPending, kAccepted, kRejected, kTimedOut, kNotSent };
const char* ToString(CommandState s);  // "pending", "accepted", "rejected", "timed out", "not sent"
const char* KindName(kwsim_CommandKind k);  // "START_SESSION", ...

struct LogEntry {
  uint64_t command_id = 0;   // 0: not sent (no server matched)
  kwsim_CommandKind kind = kwsim_COMMAND_RESET;
  std::string summary;       // "SELECT_WIRE 3", "XRAY_SHOT lateral"
  std::string control;       // the control that sent it
  CommandState state = CommandState::kPending;
  std::string reason;        // the server's, when rejected; ours when not sent or timed out
  double sent_s = 0.0;       // GUI clock
  double replied_s = -1.0;
  bool late = false;         // the reply came after the timeout
  bool quiet = false;        // a repeat (the held pedal): accepted, it leaves the status line alone
};

// Every command the GUI sent and what became of it; a command with no reply
// within timeout_s is shown as timed out (its late reply is still recorded).
class CommandLog {
 public:
  static constexpr double kTimeout_s = 5.0;
  static constexpr size_t kMaxEntries = 500;

  // A command went out (id > 0) or could not (id 0: `why`). `quiet`: a
  // repeat (the held pedal) that does not take over the status line.
  void Sent(uint64_t command_id, kwsim_CommandKind kind, std::string summary, std::string control, double now_s,
            const std::string& why_not_sent = {}, bool quiet = false);
  // The server's reply; false when the id is unknown (another run's).
  bool Replied(uint64_t command_id, bool accepted, const std::string& reason, double now_s);
  // Marks commands older than the timeout; returns how many timed out now.
  size_t Expire(double now_s);

  const std::deque<LogEntry>& entries() const { return entries_; }
  const LogEntry* Find(uint64_t command_id) const;
  std::vector<uint64_t> PendingIds() const;
  size_t pending() const;
  // The newest event, as shown at the top of the log:
  // "LOAD_SCENARIO x.json: rejected: x.json: cannot open file for reading".
  const std::string& status_line() const { return status_line_; }
  CommandState status_state() const { return status_state_; }

 private:
  LogEntry* FindMutable(uint64_t command_id);
  void Announce(const LogEntry& e);
  std::deque<LogEntry> entries_;
  std::string status_line_ = "no command sent yet";
  CommandState status_state_ = CommandState::kPending;
};

// Status-line text of one entry (also the log's line).
std::string Describe(const LogEntry& e);

// ---- fluoroscopy pedal ----------------------------------------------------

// A dead-man pedal (docs/protocol.md): pressed (value 1) when the control is
// first held, pressed again at the first frame kRepeat_s or more after the
// last press while it stays held (the X-ray client releases a pedal it has
// not heard of for 1 s), released (value 0) once when it is let go.
class PedalRepeater {
 public:
  static constexpr double kRepeat_s = 0.25;
  enum class Send { kNothing, kPress, kRelease };
  Send Update(bool held, double now_s);
  bool pressed() const { return pressed_; }

 private:
  bool pressed_ = false;
  double last_press_s_ = 0.0;
};

// ---- what the panels show -------------------------------------------------

struct WireButton {
  int wire_id = 0;
  double diameter_m = 0.0;
  double length_m = 0.0;
};

struct ParamSlider {
  std::string name;   // ParameterSpec::name
  std::string unit;
  std::string what;
  double min = 0.0, max = 0.0;
  double value = 0.0;
  bool known = false;  // the value is the server's (Scene) or the last one we sent
};

enum class XrayPreset { kAp, kLateral, kOblique, kCustom };
const char* ToString(XrayPreset p);  // "ap", "lateral", "oblique", "custom"

struct XrayImageInfo {
  bool present = false;
  std::string source_id;
  kwsim_XrayMode mode = kwsim_XRAY_MODE_SHOT;
  uint32_t image_seq = 0;
  uint64_t request_id = 0;
  std::string requester_id;
  kwsim_XrayView view = kwsim_XRAY_AP;
  double primary_angle_rad = 0.0, secondary_angle_rad = 0.0;
  int width = 0, height = 0;
  uint32_t shots_total = 0, fluoro_frames_total = 0;
  double fluoro_time_s = 0.0, exposure_time_s = 0.0;
  uint64_t images_received = 0;
};

struct TransitionRow {
  uint64_t seq = 0;
  uint32_t attempt_id = 0;
  int number = 0;
  kwsim_DrillState from = kwsim_DRILL_FREE, to = kwsim_DRILL_FREE;
  kwsim_TransitionCause cause = kwsim_CAUSE_CONDITION;
  double sim_time_s = 0.0;
};

// What the GUI knows of the server this frame (from the session mirror and
// the command client), the input of the enable rules.
struct Facts {
  enum class Liveness { kWaiting, kAlive, kGone } liveness = Liveness::kWaiting;
  bool commands_matched = false;  // the server's Command reader and reply writer
  int command_readers = 0;        // Command readers matched (server, X-ray clients, ...)
  bool has_status = false;
  kwsim_ServoPhase phase = kwsim_SERVO_WAITING;
  bool has_scene = false;
  bool discarded_wire = false;    // a Scene wire with instance > 0 and WIRE_DISCARDED
  bool start_outstanding = false; // a START_SESSION of ours pending or accepted this session
};

struct Enable {
  bool enabled = false;
  std::string why;  // why not
};
// Commands need the server matched (and alive).
Enable CommandRule(const Facts& f);
// Start: the server waits for a trainee (ServerStatus.phase WAITING).
Enable StartRule(const Facts& f);
// Align wire (#6): a wire left in the bone.
Enable AlignRule(const Facts& f);

struct GuiModel {
  uint64_t frame = 0;
  double now_s = 0.0;
  std::map<std::string, Control> controls;
  CommandLog log;
  PedalRepeater pedal;
  Facts facts;

  // Session panel.
  std::string trainee_id;
  std::string scenario_path = "default";
  std::string phase_text = "no server yet";
  std::string server_trainee_id;
  uint64_t session_id = 0;
  double session_seen_s = 0.0;  // GUI clock when this session_id was first seen
  uint32_t attempt_id = 0;
  std::string scenario_name;
  std::string liveness_text = "waiting for kwsim-server";
  double gone_since_s = -1.0;  // GUI clock when the server was seen gone

  // Wires panel.
  std::vector<WireButton> catalogue;
  int mounted_wire_id = 0;
  int discarded_wires = 0;

  // X-ray panel.
  XrayPreset preset = XrayPreset::kAp;
  double custom_primary_deg = 0.0;    // LAO +, RAO -
  double custom_secondary_deg = 0.0;  // CRAN +, CAUD -
  XrayImageInfo image;
  Rect image_rect;  // where the image was drawn (0 size: none)

  // Parameters panel and the device profile.
  std::vector<ParamSlider> params;
  std::string device_name;
  double device_max_force_N = 0.0, device_max_torque_Nm = 0.0, thrust_scale = 0.0;

  // FSM panel.
  bool has_state = false;
  kwsim_DrillState state = kwsim_DRILL_FREE;
  std::vector<TransitionRow> transitions;  // the newest last, at most kTransitionsListed
  static constexpr size_t kTransitionsListed = 12;
  std::map<int, Rect> fsm_nodes;  // drawn state boxes, by kwsim_DrillState

  // Gauges.
  bool has_tool = false;
  double force_N = 0.0, torque_Nm = 0.0, force_limit_N = 0.0, continuous_load = 0.0;
  double thrust_N = 0.0, depth_m = 0.0, drill_rpm = 0.0, sim_time_s = 0.0;

  // Server health.
  double loop_rate_hz = 0.0, period_error_p99_us = 0.0, period_error_max_us = 0.0;
  uint64_t overruns = 0, device_faults = 0;
  kwsim_DeviceHealth device_health = kwsim_DEVICE_OK;
  bool realtime_clock = false, realtime_scheduling = false;
  double last_status_s = -1.0;  // GUI clock of the last ServerStatus
  double status_age_s = -1.0;   // since then

  Rect status_rect;  // the status line as drawn

  // Script failures, shown in red and written to the state JSON.
  std::vector<std::string> script_failures;

  // Scripted edits the view applies when it draws the control (as a touch
  // would: a text typed in, a slider let go at a value).
  std::map<std::string, double> pending_values;

  // Records a control as drawn this frame (the view calls it per widget).
  Control& Record(const std::string& name, const std::string& label, const Enable& e, const Rect& r, bool visible,
                  bool highlighted = false);
  // The control if it was drawn in the last frame.
  const Control* Drawn(const std::string& name) const;
  // The runtime parameters of common/validate's table, as sliders.
  void InitParams();
  ParamSlider* FindParam(const std::string& name);
};

// Applies the rules to every command control of the model (enabled flags
// the view draws with).
Enable RuleFor(const std::string& control, const GuiModel& m);

// "Free", "Point locked", ... and the snake_case name scripts use.
const char* StateName(kwsim_DrillState s);
const char* StateKey(kwsim_DrillState s);  // "free", "point_locked", ...
std::optional<kwsim_DrillState> StateFromKey(const std::string& key);
const char* PhaseKey(kwsim_ServoPhase p);  // "waiting", "running", "finished"

}  // namespace kwsim::gui
