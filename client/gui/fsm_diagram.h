// The FSM panel's diagram as geometry (paper Fig. 3, Table 1): the six
// states as boxes on a ring (Free → Point locked → Axis locked on top, Fully
// locked → Shift wire → Align wire below) and the twelve transitions as
// arrows between their boxes, each with its "#n" label. Opposite
// transitions of one pair run side by side; #5 crosses the middle. Pure: the
// view draws it with ImDrawList, a test checks it without a window.
//
// Thread: any. Not real-time.
#pragma once

#include <array>

#include "client/gui/model.h"
#include "kwsim.h"

namespace kwsim::gui {

struct Point2 {
  float x = 0, y = 0;
};

struct FsmArrow {
  int number = 0;  // 1..12
  kwsim_DrillState from = kwsim_DRILL_FREE, to = kwsim_DRILL_FREE;
  Point2 start, end;  // on the boundary of the from and to boxes; the head is at `end`
  Rect label;         // the "#n" label's box
};

struct FsmLayout {
  std::array<Rect, 6> nodes;     // by kwsim_DrillState ordinal
  std::array<FsmArrow, 12> arrows;  // by transition number - 1
};

// The transitions of Table 1 (from, to), by number 1..12.
kwsim_DrillState TransitionFrom(int number);
kwsim_DrillState TransitionTo(int number);

// The diagram inside `area` (screen pixels); `label_w/h`: the size of a
// "#12" label in the font it is drawn with.
FsmLayout LayoutFsm(const Rect& area, float label_w, float label_h);

}  // namespace kwsim::gui
