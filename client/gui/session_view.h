// What kwsim-gui's panels show, taken from the client library each frame:
// the session mirror (Scene, wires, transitions, ToolState, ServerStatus,
// liveness) and the latest XrayImage go into the GuiModel, and the enable
// rules are applied. No ImGui here; the view draws what this leaves.
//
// Thread: the GUI's main thread. Not real-time.
#pragma once

#include <string>
#include <vector>

#include "client/core/session_mirror.h"
#include "client/gui/model.h"
#include "kwsim.h"

namespace kwsim::gui {

// `changes`: what the mirror's Poll() of this frame said; `commands_matched`:
// CommandClient::ServerMatched(); `command_readers`: MatchedCommandReaders().
void UpdateFromSession(const client::SessionMirror& mirror, const client::MirrorChanges& changes, bool commands_matched,
                       int command_readers, double now_s, GuiModel* m);

// An XrayImage to show: display images (shots and fluoroscopy, 8 bit), not
// another client's requests. Returns false for one the GUI does not show.
bool ShowsImage(const kwsim_XrayImage& image);
// The image's figures for the panel (images_received is counted by the caller).
void TakeImageInfo(const kwsim_XrayImage& image, GuiModel* m);

// A command a control asked for (the view's output; the program posts it).
struct Action {
  std::string control;
  std::string summary;   // for the log: "SELECT_WIRE 3"
  kwsim_Command command{};
  bool quiet = false;    // a repeat (the held pedal)
};

// The X-ray command fields (view, C-arm angles) of the selected preset.
void SetXrayView(const GuiModel& m, kwsim_Command* c);
std::string XrayViewSummary(const GuiModel& m);  // "lateral", "custom LAO 30 CRAN 10"

// The pedal's commands this frame (press, repeat every 0.25 s, release),
// from whether the pedal control was held as drawn.
std::vector<Action> PedalActions(GuiModel& m, double now_s);

// Each control's last_result from the log entry of its last command.
void SyncControlResults(GuiModel* m);

}  // namespace kwsim::gui
