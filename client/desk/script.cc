// Parsing and running desk-device scripts (script.h).
#include "client/desk/script.h"

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

namespace kwsim::desk {
namespace {

using json = nlohmann::json;

const std::set<std::string> kStates = {"Free", "Point locked", "Axis locked", "Fully locked", "Shift wire", "Align wire"};
const std::set<std::string> kWaitTargets = {"scene", "trusted", "home"};

[[noreturn]] void Fail(const std::string& path, size_t i, const std::string& what) {
  throw ScriptError(path + ": steps[" + std::to_string(i) + "]: " + what);
}

double Seconds(const json& v, const std::string& path, size_t i, const char* key, double max_s) {
  if (!v.is_number()) Fail(path, i, std::string(key) + " must be a number of seconds, got " + v.dump());
  const double s = v.get<double>();
  if (!std::isfinite(s) || s < 0 || s > max_s)
    Fail(path, i, std::string(key) + " must be in [0, " + std::to_string(static_cast<int>(max_s)) + "] s, got " + v.dump());
  return s;
}

// An action name or an array of them; `allow_home`/`allow_all` for press/release.
void Actions(const json& v, const std::string& path, size_t i, const char* verb, bool allow_home, bool allow_all,
             ScriptStep* st) {
  std::vector<json> names = v.is_array() ? std::vector<json>(v.begin(), v.end()) : std::vector<json>{v};
  if (names.empty()) Fail(path, i, std::string(verb) + ": no action given");
  for (const auto& n : names) {
    if (!n.is_string()) Fail(path, i, std::string(verb) + ": an action is a string, got " + n.dump());
    const std::string name = n.get<std::string>();
    if (allow_all && name == "all") {
      st->actions.set();
      continue;
    }
    const auto a = ActionFromName(name);
    if (!a) Fail(path, i, std::string(verb) + ": unknown action '" + name + "' (known: " + ActionNames() + ")");
    if (*a == Action::kHome) {
      if (!allow_home) Fail(path, i, std::string(verb) + ": 'home' is momentary: use {\"press\": \"home\"}");
      st->home = true;
      continue;
    }
    st->actions.set(static_cast<size_t>(*a));
  }
}

ScriptStep ParseStep(const json& j, const std::string& path, size_t i) {
  if (!j.is_object()) Fail(path, i, "a step is an object such as {\"wait_s\": 1}, got " + j.dump());
  static const std::vector<std::string> kVerbs = {"wait_for", "press", "hold", "release", "wait_for_state", "wait_s", "quit"};
  std::string verb;
  for (const auto& v : kVerbs)
    if (j.contains(v)) {
      if (!verb.empty()) Fail(path, i, "one verb per step, got both '" + verb + "' and '" + v + "'");
      verb = v;
    }
  if (verb.empty()) Fail(path, i, "no verb (one of wait_for, press, hold, release, wait_for_state, wait_s, quit) in " + j.dump());
  const std::set<std::string> allowed = verb == "hold" ? std::set<std::string>{"hold", "for_s"}
                                        : (verb == "wait_for" || verb == "wait_for_state")
                                            ? std::set<std::string>{verb, "timeout_s"}
                                            : std::set<std::string>{verb};
  for (const auto& [k, v] : j.items())
    if (!allowed.count(k)) Fail(path, i, "'" + k + "' does not belong to a '" + verb + "' step");
  ScriptStep st;
  const json& v = j.at(verb);
  if (j.contains("timeout_s")) st.timeout_s = Seconds(j["timeout_s"], path, i, "timeout_s", 3600);
  if (verb == "wait_for") {
    st.kind = ScriptStep::Kind::kWaitFor;
    if (!v.is_string() || !kWaitTargets.count(v.get<std::string>()))
      Fail(path, i, "wait_for must be \"scene\", \"trusted\" or \"home\", got " + v.dump());
    st.target = v.get<std::string>();
  } else if (verb == "press") {
    st.kind = ScriptStep::Kind::kPress;
    Actions(v, path, i, "press", true, false, &st);
  } else if (verb == "hold") {
    st.kind = ScriptStep::Kind::kHold;
    Actions(v, path, i, "hold", false, false, &st);
    if (!j.contains("for_s")) Fail(path, i, "hold needs for_s (seconds)");
    st.seconds = Seconds(j["for_s"], path, i, "for_s", 3600);
  } else if (verb == "release") {
    st.kind = ScriptStep::Kind::kRelease;
    Actions(v, path, i, "release", false, true, &st);
  } else if (verb == "wait_for_state") {
    st.kind = ScriptStep::Kind::kWaitForState;
    if (!v.is_string() || !kStates.count(v.get<std::string>()))
      Fail(path, i, "wait_for_state must name an FSM state (Free, Point locked, Axis locked, Fully locked, Shift wire, "
                    "Align wire), got " + v.dump());
    st.target = v.get<std::string>();
  } else if (verb == "wait_s") {
    st.kind = ScriptStep::Kind::kWaitS;
    st.seconds = Seconds(v, path, i, "wait_s", 3600);
  } else {
    st.kind = ScriptStep::Kind::kQuit;
    if (v != json(true)) Fail(path, i, "quit must be true, got " + v.dump());
  }
  return st;
}

}  // namespace

Script ParseScript(const std::string& text, const std::string& path) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::parse_error& e) {
    // Line and column of the byte nlohmann names.
    const size_t at = std::min(static_cast<size_t>(e.byte), text.size());
    size_t line = 1, col = 1;
    for (size_t k = 0; k + 1 < at; ++k) {
      if (text[k] == '\n') { ++line; col = 1; } else { ++col; }
    }
    throw ScriptError(path + ":" + std::to_string(line) + ":" + std::to_string(col) + ": not valid JSON (" + e.what() + ")");
  }
  if (j.is_object() && j.contains("steps")) j = j["steps"];
  if (!j.is_array()) throw ScriptError(path + ": expected an array of steps (or {\"steps\": [...]})");
  if (j.empty()) throw ScriptError(path + ": no steps");
  Script s;
  s.path = path;
  for (size_t i = 0; i < j.size(); ++i) s.steps.push_back(ParseStep(j[i], path, i));
  return s;
}

Script LoadScript(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw ScriptError(path + ": cannot read the script");
  std::stringstream ss;
  ss << f.rdbuf();
  return ParseScript(ss.str(), path);
}

ScriptRunner::Outcome ScriptRunner::Update(const ScriptWorld& w, ActionSet* held, uint32_t* home_presses) {
  using K = ScriptStep::Kind;
  while (index_ < script_.steps.size()) {
    const ScriptStep& st = script_.steps[index_];
    if (!step_started_) {
      step_started_ = true;
      step_t0_s_ = w.now_s;
      if (st.kind == K::kHold) *held |= st.actions;
    }
    const double elapsed = w.now_s - step_t0_s_;
    bool done = false;
    switch (st.kind) {
      case K::kPress:
        *held |= st.actions;
        if (st.home) ++*home_presses;
        done = true;
        break;
      case K::kRelease:
        *held &= ~st.actions;
        done = true;
        break;
      case K::kHold:
        if (elapsed >= st.seconds) {
          *held &= ~st.actions;
          done = true;
        }
        break;
      case K::kWaitS:
        done = elapsed >= st.seconds;
        break;
      case K::kQuit:
        return Outcome::kQuit;
      case K::kWaitFor:
      case K::kWaitForState: {
        if (st.kind == K::kWaitForState) {
          done = w.state == st.target;
        } else {
          done = st.target == "scene" ? w.scene : st.target == "trusted" ? w.trusted : w.home_done;
        }
        if (!done && elapsed > st.timeout_s) {
          char buf[64];
          std::snprintf(buf, sizeof buf, "%g s", st.timeout_s);
          failure_ = script_.path + ": steps[" + std::to_string(index_) + "]: " +
                     (st.kind == K::kWaitForState ? "wait_for_state '" + st.target + "'" : "wait_for " + st.target) +
                     " timed out after " + buf + "; the state seen was '" +
                     (w.state.empty() ? "none (no ToolState)" : w.state) + "'" +
                     (st.kind == K::kWaitFor ? std::string(w.scene ? ", scene yes" : ", scene no") +
                                                   (w.trusted ? ", trusted yes" : ", trusted no")
                                             : "");
          return Outcome::kFailed;
        }
        break;
      }
    }
    if (!done) return Outcome::kRunning;
    ++index_;
    step_started_ = false;
  }
  return Outcome::kFinished;
}

std::string ScriptRunner::Describe() const {
  if (index_ >= script_.steps.size()) return "script done";
  static const char* kKind[] = {"wait_for", "press", "hold", "release", "wait_for_state", "wait_s", "quit"};
  const ScriptStep& st = script_.steps[index_];
  std::string s = "step " + std::to_string(index_ + 1) + "/" + std::to_string(script_.steps.size()) + ": " +
                  kKind[static_cast<int>(st.kind)];
  for (int a = 0; a < kActionCount; ++a)
    if (st.actions[static_cast<size_t>(a)]) s += std::string(" ") + ActionName(static_cast<Action>(a));
  if (st.home) s += " home";
  if (!st.target.empty()) s += " " + st.target;
  return s;
}

}  // namespace kwsim::desk
