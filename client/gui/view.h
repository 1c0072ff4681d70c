// kwsim-gui's ImGui drawing: the panels (Session, Wires, X-ray, X-ray image,
// Parameters, FSM, Gauges, Server health, Command log) laid out for a
// 1280 x 800 touch screen and scaled to the display. Every named control is
// drawn with its enabled flag from the rules (model.h) and recorded into the
// model with its rectangle as drawn, so scripts and tests find it; touch
// sizes come from the style (controls at least 48 px tall). The view returns
// the commands the touches asked for; it sends nothing itself.
//
// Thread: the GUI's main thread, between ImGui::NewFrame and ImGui::Render.
#pragma once

#include <string>
#include <vector>

#include "client/gui/model.h"
#include "client/gui/session_view.h"

struct ImFont;

namespace kwsim::gui {

struct ViewResources {
  unsigned texture = 0;    // the latest X-ray image (GL texture name), 0: none
  int texture_w = 0, texture_h = 0;
  ImFont* small_font = nullptr;  // diagram labels (nullptr: the default font)
};

// Touch style: fonts of `font_px`, controls of 48 px or more.
void ApplyTouchStyle(float font_px);

// Draws every panel for a display of ImGui::GetIO().DisplaySize.
std::vector<Action> DrawGui(GuiModel& m, const ViewResources& r);

}  // namespace kwsim::gui
