// The live X-ray client (issue: kwsim-xray; DESIGN section 7): a C-arm on
// the server's session, fed only by DDS through the client library.
//
// - The session mirror (client/core) gives the volume with every hole, the
//   Scene (hand pose, plan, wires left in the bone) and the ToolState (the
//   wire in the chuck); a client that joins late has the same.
// - COMMAND_XRAY_SHOT: one image; COMMAND_FLUORO_PEDAL held: pulsed
//   fluoroscopy at a set rate; XrayRequest: an image for one client (image
//   generation), not counted as exposure.
// - Shots and frames reuse the previous image of the same view and trace
//   again only the rays through bricks edited since (FrameCache).
// - Each image goes out as an XrayImage (PNG), with the attempt's exposure
//   counters; shots can also be written as PNG and DICOM files.
//
// The pure parts (pedal, counters, the scene's wires, the C-arm for a view)
// are free functions and plain structs; LiveXray owns the DDS endpoints.
// Thread: one thread runs LiveXray (rendering spreads over worker threads).
#pragma once

#include <chrono>
#include <cstdint>
#include <deque>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "client/core/session_mirror.h"
#include "client/xray/carm.h"
#include "client/xray/drr.h"
#include "client/xray/frame_cache.h"
#include "client/xray/look.h"
#include "common/dds/participant.h"
#include "kwsim.h"

namespace kwsim::xray {

// Exposure per image (a training metric). A radiographic shot is one
// exposure of shot_s; pulsed fluoroscopy one pulse of pulse_s per frame.
struct ExposureModel {
  double shot_s = 0.05;
  double pulse_s = 0.01;
};

struct ExposureCounters {
  uint32_t shots = 0;
  uint32_t fluoro_frames = 0;
  double fluoro_time_s = 0.0;    // pedal held
  double exposure_time_s = 0.0;  // beam on
};

inline ExposureCounters CountShot(ExposureCounters c, const ExposureModel& m) {
  ++c.shots;
  c.exposure_time_s += m.shot_s;
  return c;
}
inline ExposureCounters CountFluoroFrame(ExposureCounters c, const ExposureModel& m) {
  ++c.fluoro_frames;
  c.exposure_time_s += m.pulse_s;
  return c;
}

// A fluoroscopy pedal that a client must keep pressing: released by a
// release command, or when no press was heard for hold_timeout_s (the GUI
// repeats the press while the pedal is held; a dead GUI stops the beam).
struct FluoroPedal {
  double hold_timeout_s = 1.0;
  bool pressed = false;
  double last_press_s = 0.0;
  double held_since_s = 0.0;  // this hold's start
  kwsim_XrayView view = kwsim_XRAY_AP;
  PoseAngles angles;

  void Press(double now_s, kwsim_XrayView v, const PoseAngles& a) {
    if (!pressed) held_since_s = now_s;
    pressed = true;
    last_press_s = now_s;
    view = v;
    angles = a;
  }
  void Release() { pressed = false; }
  // Held at now_s (releases a pedal whose presses stopped).
  bool Held(double now_s) {
    if (pressed && now_s - last_press_s > hold_timeout_s) pressed = false;
    return pressed;
  }
  // The end of the time the pedal counts as held up to now_s (a pedal that
  // timed out counts up to its last press).
  double HeldUntil(double now_s) const { return std::min(now_s, last_press_s + hold_timeout_s); }
};

// The angles of a view: AP (0, 0), lateral LAO90, oblique LAO45, custom
// from Command/XrayRequest.carm_angles_rad (primary, secondary) in radians.
PoseAngles AnglesOfView(kwsim_XrayView view, const double carm_angles_rad[2]);

// Metal in the beam: the wire in the chuck (ToolState: tip, axis and free
// length; the catalogue diameter) and every wire left in the bone (Scene,
// moved by X_moved: the hand's motion since the Scene, identity if none).
std::vector<WireCylinder> WiresOf(const client::SceneInfo& scene, const std::optional<kwsim_ToolState>& tool,
                                  const Pose& X_moved = {});

// The isocentre the C-arm is centred on by default: the plan's target point.
Vec3 DefaultIsocentre_W(const client::SceneInfo& scene);

// 16-bit line integrals in 1e-4 nepers (0 .. 6.5535), clamped.
constexpr double kLineIntegralUnit = 1e-4;

struct LiveOptions {
  std::string source_id = "xray-1";
  CArmGeometry geometry;        // columns/rows/distances/detector; angles per image
  std::optional<Vec3> isocentre_W;  // empty: the plan's target point
  LookOptions look;
  ExposureModel exposure;
  double fluoro_rate_hz = 15.0;
  int threads = 0;              // 0: every core
  std::filesystem::path save_dir;  // non-empty: every shot as PNG and DICOM here
};

struct LiveFigures {
  uint64_t images = 0, shots = 0, fluoro_frames = 0, requests = 0, rejected = 0;
  uint64_t full_renders = 0;  // shots and frames traced in full (a new view or volume), the rest incrementally
  double render_ms_max = 0.0;
  double render_ms_sum = 0.0;
};

class LiveXray {
 public:
  LiveXray(const dds::Participant& participant, LiveOptions options);
  ~LiveXray();
  LiveXray(const LiveXray&) = delete;
  LiveXray& operator=(const LiveXray&) = delete;

  // One round: takes what arrived (waiting up to `wait` when there is
  // nothing to render), then renders at most one image (a pending shot,
  // else a due fluoroscopy frame, else a pending request).
  void Step(std::chrono::milliseconds wait);

  const client::SessionMirror& mirror() const { return mirror_; }
  const ExposureCounters& counters() const { return counters_; }
  const LiveFigures& figures() const { return figures_; }
  bool fluoro_on() const { return pedal_.pressed; }
  const std::string& last_error() const { return last_error_; }

 private:
  struct Job {
    kwsim_XrayMode mode = kwsim_XRAY_MODE_SHOT;
    uint64_t request_id = 0;
    std::string requester;
    kwsim_XrayView view = kwsim_XRAY_AP;
    PoseAngles angles;
    CArmGeometry geometry;
    std::optional<Vec3> isocentre_W;  // else the options', else the plan's target
    bool line_integrals = false;
    std::string label;                // a shot's file name (Command.text, else shot-<seq>-<pose>)
  };
  struct Endpoints;

  double NowS() const;
  void TakeCommands();
  void TakeRequests();
  void AccountPedal(double now_s);
  void Render(const Job& job);
  void Save(const Job& job, const cv::Mat& picture, const CArmGeometry& g);

  LiveOptions options_;
  client::SessionMirror mirror_;
  std::unique_ptr<Endpoints> dds_;
  std::deque<Job> shots_, requests_;
  FluoroPedal pedal_;
  // Shots and fluoroscopy frames: the last view's volume image, updated on
  // the bricks written since (requests render in full, on their own).
  FrameCache cache_;
  std::vector<int32_t> pending_bricks_;
  double next_frame_s_ = 0.0;
  double fluoro_counted_until_s_ = 0.0;
  ExposureCounters counters_;
  uint64_t counted_session_ = 0;
  uint32_t counted_attempt_ = 0;
  uint32_t image_seq_ = 0;
  LiveFigures figures_;
  std::string last_error_;
  std::chrono::steady_clock::time_point t0_;
  std::vector<uint8_t> png_;
};

}  // namespace kwsim::xray
