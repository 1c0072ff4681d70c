// kwsim-gui's script: parsing (every error names the file and the step) and
// the step machine that drives the mouse.
#include "client/gui/script.h"

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

namespace kwsim::gui {
namespace {

using nlohmann::json;

const std::set<std::string> kWaits = {"server", "scene", "replies", "gone", "phase", "state", "enabled", "image", "command_readers"};

std::string Where(const std::string& path, size_t i) { return path + ": step " + std::to_string(i); }

std::string Fmt(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

}  // namespace

std::string ScriptStep::Describe() const {
  switch (kind) {
    case Kind::kWaitFor:
      return "wait_for " + target + (text.empty() ? "" : " " + text) + (target == "command_readers" ? " " + Fmt(number) : "");
    case Kind::kWaitS: return "wait_s " + Fmt(number);
    case Kind::kClick: return "click \"" + target + "\"";
    case Kind::kHold: return "hold \"" + target + "\" for " + Fmt(number) + " s";
    case Kind::kSetText: return "set_text \"" + target + "\" to \"" + text + "\"";
    case Kind::kSetValue: return "set_value \"" + target + "\" to " + Fmt(number);
    case Kind::kScreenshot: return "screenshot " + text;
    case Kind::kQuit: return "quit";
  }
  return "?";
}

Script ParseScript(const std::string& json_text, const std::string& path) {
  json doc;
  try {
    doc = json::parse(json_text);
  } catch (const json::parse_error& e) {
    throw ScriptError(path + ": not JSON: " + e.what());
  }
  if (!doc.is_array()) throw ScriptError(path + ": expected a JSON list of steps, got " + std::string(doc.type_name()));
  Script script;
  script.path = path;
  for (size_t i = 0; i < doc.size(); ++i) {
    const json& j = doc[i];
    const std::string at = Where(path, i);
    if (!j.is_object()) throw ScriptError(at + ": expected an object, got " + j.dump());
    ScriptStep s;
    s.index = i;
    auto str = [&](const char* key) {
      if (!j.contains(key) || !j[key].is_string()) throw ScriptError(at + ": \"" + key + "\" must be a string in " + j.dump());
      return j[key].get<std::string>();
    };
    auto num = [&](const char* key, double lo, double hi) {
      if (!j.contains(key) || !j[key].is_number())
        throw ScriptError(at + ": \"" + key + "\" must be a number in " + j.dump());
      const double v = j[key].get<double>();
      if (!std::isfinite(v) || v < lo || v > hi)
        throw ScriptError(at + ": \"" + key + "\" " + Fmt(v) + " is outside [" + Fmt(lo) + ", " + Fmt(hi) + "]");
      return v;
    };
    std::set<std::string> allowed;
    if (j.contains("wait_for")) {
      s.kind = ScriptStep::Kind::kWaitFor;
      s.target = str("wait_for");
      if (!kWaits.count(s.target)) throw ScriptError(at + ": unknown wait_for \"" + s.target + "\"");
      if (s.target == "phase" || s.target == "state" || s.target == "enabled") {
        s.text = str("value");
        if (s.target == "phase" && s.text != "waiting" && s.text != "running" && s.text != "finished")
          throw ScriptError(at + ": phase \"" + s.text + "\" is not waiting, running or finished");
        if (s.target == "state" && !StateFromKey(s.text))
          throw ScriptError(at + ": state \"" + s.text + "\" is not one of free, point_locked, axis_locked, fully_locked, "
                                 "shift_wire, align_wire");
      }
      if (s.target == "command_readers") s.number = num("value", 1.0, 1000.0);
      if (j.contains("timeout_s")) s.timeout_s = num("timeout_s", 0.0, 3600.0);
      allowed = {"wait_for", "value", "timeout_s"};
    } else if (j.contains("wait_s")) {
      s.kind = ScriptStep::Kind::kWaitS;
      s.number = num("wait_s", 0.0, 3600.0);
      allowed = {"wait_s"};
    } else if (j.contains("click")) {
      s.kind = ScriptStep::Kind::kClick;
      s.target = str("click");
      allowed = {"click"};
    } else if (j.contains("hold")) {
      s.kind = ScriptStep::Kind::kHold;
      s.target = str("hold");
      s.number = num("for_s", 0.0, 600.0);
      allowed = {"hold", "for_s"};
    } else if (j.contains("set_text")) {
      s.kind = ScriptStep::Kind::kSetText;
      s.target = str("set_text");
      s.text = str("value");
      allowed = {"set_text", "value"};
    } else if (j.contains("set_value")) {
      s.kind = ScriptStep::Kind::kSetValue;
      s.target = str("set_value");
      s.number = num("value", -1e300, 1e300);
      allowed = {"set_value", "value"};
    } else if (j.contains("screenshot")) {
      s.kind = ScriptStep::Kind::kScreenshot;
      s.text = str("screenshot");
      if (s.text.empty()) throw ScriptError(at + ": \"screenshot\" needs a path");
      allowed = {"screenshot"};
    } else if (j.contains("quit")) {
      s.kind = ScriptStep::Kind::kQuit;
      if (!j["quit"].is_boolean() || !j["quit"].get<bool>()) throw ScriptError(at + ": \"quit\" must be true");
      allowed = {"quit"};
    } else {
      throw ScriptError(at + ": no action (wait_for, wait_s, click, hold, set_text, set_value, screenshot, quit) in " +
                        j.dump());
    }
    for (const auto& [key, value] : j.items())
      if (!allowed.count(key)) throw ScriptError(at + ": unexpected key \"" + key + "\" in " + j.dump());
    if (s.target.empty() && s.kind != ScriptStep::Kind::kWaitS && s.kind != ScriptStep::Kind::kScreenshot &&
        s.kind != ScriptStep::Kind::kQuit)
      throw ScriptError(at + ": empty control name in " + j.dump());
    script.steps.push_back(std::move(s));
  }
  return script;
}

Script LoadScript(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ScriptError(path + ": cannot open the script for reading");
  std::stringstream ss;
  ss << in.rdbuf();
  return ParseScript(ss.str(), path);
}

bool SliderRange(const GuiModel& m, const std::string& control, double* min, double* max) {
  if (control == "xray.custom.primary_deg") {
    *min = -180.0;
    *max = 180.0;
    return true;
  }
  if (control == "xray.custom.secondary_deg") {
    *min = -90.0;
    *max = 90.0;
    return true;
  }
  if (control.rfind("param.", 0) == 0) {
    for (const ParamSlider& p : m.params)
      if (control == "param." + p.name) {
        *min = p.min;
        *max = p.max;
        return true;
      }
  }
  return false;
}

std::string* TextField(GuiModel& m, const std::string& control) {
  if (control == "session.trainee_id") return &m.trainee_id;
  if (control == "session.scenario_path") return &m.scenario_path;
  return nullptr;
}

ScriptRunner::ScriptRunner(Script script) : script_(std::move(script)) {}

bool ScriptRunner::WaitMet(const ScriptStep& s, const GuiModel& m, std::string* now_is) const {
  const Facts& f = m.facts;
  if (s.target == "server") {
    *now_is = f.liveness == Facts::Liveness::kAlive ? (f.commands_matched ? "up" : "alive, commands not matched yet")
                                                    : "not up";
    return f.liveness == Facts::Liveness::kAlive && f.commands_matched;
  }
  if (s.target == "scene") {
    *now_is = f.has_scene ? "a scene" : "no scene";
    return f.has_scene;
  }
  if (s.target == "gone") {
    *now_is = f.liveness == Facts::Liveness::kGone ? "gone" : "not gone";
    return f.liveness == Facts::Liveness::kGone;
  }
  if (s.target == "replies") {
    *now_is = std::to_string(m.log.pending()) + " commands pending";
    return m.log.pending() == 0;
  }
  if (s.target == "phase") {
    *now_is = f.has_status ? std::string("phase ") + PhaseKey(f.phase) : "no ServerStatus";
    return f.has_status && s.text == PhaseKey(f.phase);
  }
  if (s.target == "state") {
    *now_is = m.has_state ? std::string("state ") + StateKey(m.state) : "no state";
    return m.has_state && s.text == StateKey(m.state);
  }
  if (s.target == "enabled") {
    const Control* c = m.Drawn(s.text);
    *now_is = !c ? "not on screen" : c->enabled ? "enabled" : "disabled: " + c->why_disabled;
    return c && c->enabled && c->visible;
  }
  if (s.target == "command_readers") {
    *now_is = std::to_string(f.command_readers) + " Command readers matched";
    return f.command_readers >= s.number;
  }
  if (s.target == "image") {
    *now_is = std::to_string(m.image.images_received) + " images";
    return m.image.present;
  }
  *now_is = "?";
  return false;
}

MouseInjection ScriptRunner::BeforeFrame(GuiModel& m, double now_s) {
  MouseInjection inj;
  if (finished()) return inj;
  const ScriptStep& s = script_.steps[next_];
  if (phase_ == Phase::kStart) {
    started_s_ = now_s;
    pending_failure_.clear();
    const bool touches = s.kind == ScriptStep::Kind::kClick || s.kind == ScriptStep::Kind::kHold ||
                         s.kind == ScriptStep::Kind::kSetText || s.kind == ScriptStep::Kind::kSetValue;
    if (!touches) {
      phase_ = Phase::kCheck;
      return inj;
    }
    const Control* c = m.Drawn(s.target);
    if (!c) {
      pending_failure_ = "no control \"" + s.target + "\" is on screen";
    } else if (!c->visible) {
      pending_failure_ = "\"" + s.target + "\" is not visible (outside its panel)";
    }
    if (!pending_failure_.empty()) {
      phase_ = Phase::kCheck;
      return inj;
    }
    fired_before_ = c->fired;
    enabled_before_ = c->enabled;
    why_before_ = c->why_disabled;
    x_ = c->rect.cx();
    y_ = c->rect.cy();
    active_frames_ = 0;
    held_frames_ = 0;
    if (s.kind == ScriptStep::Kind::kSetText || s.kind == ScriptStep::Kind::kSetValue) {
      // A field only takes typing when it is enabled (a disabled one ignores the keyboard).
      if (!c->enabled) {
        pending_failure_ = "\"" + s.target + "\" is disabled (" + c->why_disabled + ")";
      } else if (s.kind == ScriptStep::Kind::kSetText) {
        if (std::string* t = TextField(m, s.target)) *t = s.text;
        else pending_failure_ = "\"" + s.target + "\" is not a text field";
      } else {
        double lo = 0, hi = 0;
        if (!SliderRange(m, s.target, &lo, &hi)) {
          pending_failure_ = "\"" + s.target + "\" is not a slider";
        } else if (s.number < lo || s.number > hi) {
          pending_failure_ = "value " + Fmt(s.number) + " is outside the slider's range [" + Fmt(lo) + ", " + Fmt(hi) + "]";
        } else {
          m.pending_values[s.target] = s.number;  // the view lets go of the slider at it
        }
      }
      phase_ = Phase::kCheck;
      return inj;
    }
    inj = {true, x_, y_, true};
    phase_ = s.kind == ScriptStep::Kind::kHold ? Phase::kHolding : Phase::kDown;
    return inj;
  }
  if (phase_ == Phase::kHolding) {
    const bool release = now_s - started_s_ >= s.number;
    inj = {true, x_, y_, !release};
    if (release) phase_ = Phase::kUp;
    return inj;
  }
  if (phase_ == Phase::kUp) return {true, x_, y_, false};
  return inj;
}

void ScriptRunner::Finish(GuiModel& m, bool ok, const std::string& why, Effects* fx) {
  const ScriptStep& s = script_.steps[next_];
  const std::string line = "script " + script_.path + " step " + std::to_string(s.index) + " (" + s.Describe() + "): ";
  if (ok) {
    fx->message = line + "ok";
  } else {
    ++failures_;
    fx->message = line + "FAILED: " + why;
    m.script_failures.push_back("step " + std::to_string(s.index) + " (" + s.Describe() + "): " + why);
  }
  fx->step_done = true;
  ++next_;
  phase_ = Phase::kStart;
}

ScriptRunner::Effects ScriptRunner::AfterFrame(GuiModel& m, double now_s) {
  Effects fx;
  if (finished()) return fx;
  const ScriptStep& s = script_.steps[next_];
  if (!pending_failure_.empty()) {
    Finish(m, false, pending_failure_, &fx);
    return fx;
  }
  const Control* c = m.Drawn(s.target);
  switch (phase_) {
    case Phase::kStart:
      return fx;
    case Phase::kDown:
      phase_ = Phase::kUp;  // released next frame
      if (c && c->active) ++active_frames_;
      return fx;
    case Phase::kHolding:
      ++held_frames_;
      if (c && c->active) ++active_frames_;
      return fx;
    case Phase::kUp:
    case Phase::kCheck:
      break;
  }
  switch (s.kind) {
    case ScriptStep::Kind::kClick:
    case ScriptStep::Kind::kHold: {
      const bool acted = c && (s.kind == ScriptStep::Kind::kClick ? c->fired > fired_before_ : active_frames_ > 0);
      if (acted && s.kind == ScriptStep::Kind::kHold && active_frames_ < held_frames_) {
        // A hold is down in every frame of it, or the pedal was let go early.
        Finish(m, false, "\"" + s.target + "\" was held in only " + std::to_string(active_frames_) + " of " +
                             std::to_string(held_frames_) + " frames of the touch", &fx);
      } else if (acted) {
        Finish(m, true, "", &fx);
      } else if (!enabled_before_) {
        Finish(m, false, "\"" + s.target + "\" is disabled (" + why_before_ + "); the touch did not fire it", &fx);
      } else {
        Finish(m, false, "the touch at (" + Fmt(x_) + ", " + Fmt(y_) + ") did not reach \"" + s.target + "\"", &fx);
      }
      return fx;
    }
    case ScriptStep::Kind::kSetText:
      Finish(m, true, "", &fx);
      return fx;
    case ScriptStep::Kind::kSetValue:
      // The view applied it when it drew the slider this frame.
      if (c && c->fired > fired_before_) Finish(m, true, "", &fx);
      else if (now_s - started_s_ > 2.0) Finish(m, false, "\"" + s.target + "\" did not take the value", &fx);
      return fx;
    case ScriptStep::Kind::kWaitFor: {
      std::string now_is;
      if (WaitMet(s, m, &now_is)) Finish(m, true, "", &fx);
      else if (now_s - started_s_ > s.timeout_s)
        Finish(m, false, "not reached within " + Fmt(s.timeout_s) + " s (" + now_is + ")", &fx);
      return fx;
    }
    case ScriptStep::Kind::kWaitS:
      if (now_s - started_s_ >= s.number) Finish(m, true, "", &fx);
      return fx;
    case ScriptStep::Kind::kScreenshot:
      fx.screenshot = s.text;
      Finish(m, true, "", &fx);
      return fx;
    case ScriptStep::Kind::kQuit:
      fx.quit = true;
      Finish(m, true, "", &fx);
      return fx;
  }
  return fx;
}

}  // namespace kwsim::gui
