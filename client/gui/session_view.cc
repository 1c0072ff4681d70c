// The session mirror into kwsim-gui's model (see session_view.h).
#include "client/gui/session_view.h"

#include <cmath>
#include <cstdio>
#include <cstring>

#include "client/core/command_client.h"

namespace kwsim::gui {
namespace {

double Norm(const kwsim_Vec3& v) { return std::sqrt(v.x * v.x + v.y * v.y + v.z * v.z); }

std::string Bounded(const char* s, size_t capacity) { return std::string(s, strnlen(s, capacity)); }

// Enums from the wire are read through their bytes (common/validate).
template <typename E>
int EnumValue(const E& e) {
  int v = 0;
  std::memcpy(&v, &e, sizeof v);
  return v;
}

}  // namespace

void UpdateFromSession(const client::SessionMirror& mirror, const client::MirrorChanges& ch, bool commands_matched,
                       int command_readers, double now_s, GuiModel* m) {
  m->now_s = now_s;
  Facts& f = m->facts;
  switch (mirror.liveness()) {
    case client::Liveness::kWaiting: f.liveness = Facts::Liveness::kWaiting; break;
    case client::Liveness::kAlive: f.liveness = Facts::Liveness::kAlive; break;
    case client::Liveness::kGone: f.liveness = Facts::Liveness::kGone; break;
  }
  if (ch.server_gone) m->gone_since_s = now_s;
  if (ch.server_up) m->gone_since_s = -1.0;
  f.commands_matched = commands_matched;
  f.command_readers = command_readers;
  if (ch.status) m->last_status_s = now_s;
  m->status_age_s = m->last_status_s >= 0 ? now_s - m->last_status_s : -1.0;

  const auto& status = mirror.status();
  f.has_status = status.has_value();
  if (status) {
    const kwsim_ServerStatus& s = *status;
    const int phase = EnumValue(s.phase);
    f.phase = phase >= kwsim_SERVO_WAITING && phase <= kwsim_SERVO_FINISHED ? s.phase : kwsim_SERVO_WAITING;
    m->server_trainee_id = Bounded(s.trainee_id, sizeof s.trainee_id);
    m->loop_rate_hz = s.loop_rate_hz;
    m->period_error_p99_us = s.period_error_p99_us;
    m->period_error_max_us = s.period_error_max_us;
    m->overruns = s.overruns;
    m->device_faults = s.device_faults;
    const int health = EnumValue(s.device_health);
    m->device_health = health >= kwsim_DEVICE_OK && health <= kwsim_DEVICE_RECOVERING ? s.device_health : kwsim_DEVICE_DISCONNECTED;
    m->device_name = Bounded(s.device_name, sizeof s.device_name);
    m->realtime_clock = s.clock == kwsim_CLOCK_REALTIME;
    m->realtime_scheduling = s.realtime_scheduling;
    if (s.session_id != m->session_id) {
      m->session_id = s.session_id;
      m->session_seen_s = now_s;  // a new server: its Start is still to be sent
    }
  }
  switch (f.liveness) {
    case Facts::Liveness::kWaiting: m->liveness_text = "waiting for kwsim-server"; break;
    case Facts::Liveness::kAlive: m->liveness_text = commands_matched ? "server alive" : "server alive, commands not matched yet"; break;
    case Facts::Liveness::kGone: {
      char buf[96];
      std::snprintf(buf, sizeof buf, "SERVER GONE (%.1f s ago)", m->gone_since_s >= 0 ? now_s - m->gone_since_s : 0.0);
      m->liveness_text = buf;
      break;
    }
  }
  m->phase_text = !status ? "no ServerStatus yet"
                          : f.phase == kwsim_SERVO_WAITING  ? "waiting for Start"
                          : f.phase == kwsim_SERVO_RUNNING  ? "running"
                                                            : "finished (the server lingers)";
  // Start is not offered twice: a START_SESSION of ours to this server
  // pending or accepted (the phase follows within a second, at 1 Hz).
  f.start_outstanding = false;
  for (const LogEntry& e : m->log.entries())
    if (e.kind == kwsim_COMMAND_START_SESSION && e.sent_s >= m->session_seen_s &&
        (e.state == CommandState::kPending || e.state == CommandState::kAccepted))
      f.start_outstanding = true;

  const auto& scene = mirror.scene();
  f.has_scene = scene.has_value();
  m->catalogue.clear();
  m->discarded_wires = 0;
  if (scene) {
    m->attempt_id = scene->attempt_id;
    m->scenario_name = scene->scenario_name;
    m->device_max_force_N = scene->device_max_force_N;
    m->device_max_torque_Nm = scene->device_max_torque_Nm;
    m->thrust_scale = scene->thrust_scale;
    int mounted = 0;
    for (const client::WireInfo& w : scene->wires) {
      if (w.instance == 0) {
        m->catalogue.push_back({w.wire_id, w.diameter_m, w.length_m});
        if (w.status == kwsim_WIRE_MOUNTED) mounted = w.wire_id;
      } else if (w.status == kwsim_WIRE_DISCARDED) {
        ++m->discarded_wires;
      }
    }
    m->mounted_wire_id = mounted;
    // The parameters the Scene carries are the server's values now.
    if (ch.scene || ch.new_session) {
      const std::pair<const char*, double> known[] = {{"thrust_scale", scene->thrust_scale},
                                                       {"max_force_N", scene->device_max_force_N},
                                                       {"max_torque_Nm", scene->device_max_torque_Nm}};
      for (const auto& [name, value] : known)
        if (ParamSlider* p = m->FindParam(name)) {
          p->value = value;
          p->known = true;
        }
    }
  }
  f.discarded_wire = m->discarded_wires > 0;

  const auto& tool = mirror.latest_tool();
  m->has_tool = tool.has_value();
  if (tool) {
    const kwsim_ToolState& t = *tool;
    m->force_N = Norm(t.force_N);
    m->torque_Nm = Norm(t.torque_Nm);
    m->force_limit_N = t.force_limit_N;
    m->continuous_load = t.continuous_load;
    m->thrust_N = t.thrust_N;
    m->depth_m = t.depth_m;
    m->drill_rpm = t.drill_rpm;
    m->sim_time_s = t.sim_time_s;
    m->mounted_wire_id = t.wire_id;  // live: the ToolState's (docs/protocol.md, late joining step 5)
  } else if (status) {
    m->force_limit_N = status->force_limit_N;
    m->continuous_load = status->continuous_load;
  }

  m->has_state = tool.has_value() || status.has_value() || !mirror.transitions().empty();
  m->state = mirror.state();
  const auto& all = mirror.transitions();
  m->transitions.clear();
  const size_t first = all.size() > GuiModel::kTransitionsListed ? all.size() - GuiModel::kTransitionsListed : 0;
  for (size_t i = first; i < all.size(); ++i) {
    const client::Transition& t = all[i];
    m->transitions.push_back({t.seq, t.attempt_id, t.number, t.from, t.to, t.cause, t.sim_time_s});
  }
}

bool ShowsImage(const kwsim_XrayImage& image) {
  const int mode = EnumValue(image.mode);
  return (mode == kwsim_XRAY_MODE_SHOT || mode == kwsim_XRAY_MODE_FLUORO) && image.bits == 8 && image.png._length > 0;
}

void TakeImageInfo(const kwsim_XrayImage& im, GuiModel* m) {
  XrayImageInfo& i = m->image;
  i.present = true;
  i.source_id = Bounded(im.source_id, sizeof im.source_id);
  i.requester_id = Bounded(im.requester_id, sizeof im.requester_id);
  i.mode = im.mode;
  i.image_seq = im.image_seq;
  i.request_id = im.request_id;
  i.view = im.carm.view;
  i.primary_angle_rad = im.carm.primary_angle_rad;
  i.secondary_angle_rad = im.carm.secondary_angle_rad;
  i.width = im.width;
  i.height = im.height;
  i.shots_total = im.shots_total;
  i.fluoro_frames_total = im.fluoro_frames_total;
  i.fluoro_time_s = im.fluoro_time_s;
  i.exposure_time_s = im.exposure_time_s;
}

void SetXrayView(const GuiModel& m, kwsim_Command* c) {
  c->carm_angles_rad[0] = c->carm_angles_rad[1] = 0.0;
  switch (m.preset) {
    case XrayPreset::kAp: c->xray_view = kwsim_XRAY_AP; break;
    case XrayPreset::kLateral: c->xray_view = kwsim_XRAY_LATERAL; break;
    case XrayPreset::kOblique: c->xray_view = kwsim_XRAY_OBLIQUE; break;
    case XrayPreset::kCustom:
      c->xray_view = kwsim_XRAY_CUSTOM;
      c->carm_angles_rad[0] = m.custom_primary_deg * M_PI / 180.0;
      c->carm_angles_rad[1] = m.custom_secondary_deg * M_PI / 180.0;
      break;
  }
}

std::string XrayViewSummary(const GuiModel& m) {
  if (m.preset != XrayPreset::kCustom) return ToString(m.preset);
  char buf[64];
  std::snprintf(buf, sizeof buf, "custom %s %.0f %s %.0f", m.custom_primary_deg >= 0 ? "LAO" : "RAO",
                std::abs(m.custom_primary_deg), m.custom_secondary_deg >= 0 ? "CRAN" : "CAUD", std::abs(m.custom_secondary_deg));
  return buf;
}

std::vector<Action> PedalActions(GuiModel& m, double now_s) {
  std::vector<Action> out;
  auto it = m.controls.find("xray.pedal");
  const bool held = it != m.controls.end() && it->second.active && it->second.drawn_frame == m.frame;
  const bool was_pressed = m.pedal.pressed();
  switch (m.pedal.Update(held, now_s)) {
    case PedalRepeater::Send::kNothing: break;
    case PedalRepeater::Send::kPress: {
      Action a;
      a.control = "xray.pedal";
      a.command = client::CommandClient::FluoroPedal(true);
      SetXrayView(m, &a.command);
      a.quiet = was_pressed;
      a.summary = std::string(was_pressed ? "FLUORO_PEDAL held (" : "FLUORO_PEDAL pressed (") + XrayViewSummary(m) + ")";
      out.push_back(a);
      break;
    }
    case PedalRepeater::Send::kRelease: {
      Action a;
      a.control = "xray.pedal";
      a.command = client::CommandClient::FluoroPedal(false);
      SetXrayView(m, &a.command);
      a.summary = "FLUORO_PEDAL released";
      out.push_back(a);
      break;
    }
  }
  return out;
}

void SyncControlResults(GuiModel* m) {
  for (auto& [name, c] : m->controls) {
    if (c.last_command == 0) continue;
    const LogEntry* e = m->log.Find(c.last_command);
    if (!e) continue;
    c.last_result = ToString(e->state);
    if (!e->reason.empty()) c.last_result += ": " + e->reason;
  }
}

}  // namespace kwsim::gui
