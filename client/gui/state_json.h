// kwsim-gui --state-json: the GUI's own widget state as JSON, for tests and
// demos: every named control (label, enabled and why not, rect, visible,
// highlighted, how often it fired, the result of its last command), the
// status line as shown, the command log, the FSM state lit with the box of
// every state, the transitions listed, the X-ray image shown, the gauges,
// the server's health and the script's failures. Written atomically (a
// temporary file renamed), so a reader never sees half a file.
//
// Thread: the GUI's main thread. Not real-time.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "client/gui/model.h"
#include "client/gui/script.h"

namespace kwsim::gui {

nlohmann::json StateJson(const GuiModel& m, const ScriptRunner* script);
// Throws std::runtime_error naming the path when it cannot be written.
void WriteJsonAtomically(const std::string& path, const nlohmann::json& j);

}  // namespace kwsim::gui
