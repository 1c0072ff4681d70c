#include "client/xray/live.h"

#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <thread>

#include "client/xray/dicom.h"
#include "common/dds/endpoint.h"
#include "common/dds/topics.h"
#include "common/validate/validate.h"

namespace kwsim::xray {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;

kwsim_Vec3 ToIdl(const Vec3& v) { return {v.x(), v.y(), v.z()}; }
Vec3 FromIdl(const kwsim_Vec3& v) { return {v.x, v.y, v.z}; }

template <size_t N>
void CopyText(char (&dst)[N], const std::string& s) {
  std::snprintf(dst, N, "%s", s.c_str());
}

// Enum fields from the wire are read through their bytes (validate.cc).
int EnumValue(const void* field) {
  int v = 0;
  std::memcpy(&v, field, sizeof v);
  return v;
}

// A label from Command.text for a saved file: letters, digits, '-', '_'.
std::string FileLabel(const char* text, uint32_t seq, const PoseAngles& a) {
  std::string label;
  for (const char* c = text; *c && label.size() < 64; ++c)
    if (std::isalnum(static_cast<unsigned char>(*c)) || *c == '-' || *c == '_') label.push_back(*c);
  if (!label.empty()) return label;
  char buf[96];
  std::snprintf(buf, sizeof buf, "shot-%04u-%s", seq, FormatPose(a).c_str());
  for (char* c = buf; *c; ++c)
    if (*c == ',' || *c == '.') *c = '_';
  return buf;
}

}  // namespace

PoseAngles AnglesOfView(kwsim_XrayView view, const double carm_angles_rad[2]) {
  switch (EnumValue(&view)) {
    case kwsim_XRAY_LATERAL: return ParsePose("lateral");
    case kwsim_XRAY_OBLIQUE: return ParsePose("oblique");
    case kwsim_XRAY_CUSTOM: return {carm_angles_rad[0] * kRadToDeg, carm_angles_rad[1] * kRadToDeg};
    default: return {};
  }
}

std::vector<WireCylinder> WiresOf(const client::SceneInfo& scene, const std::optional<kwsim_ToolState>& tool,
                                  const Pose& X_moved) {
  std::vector<WireCylinder> wires;
  for (const client::WireInfo& w : scene.wires)
    if (w.instance > 0 && w.status == kwsim_WIRE_DISCARDED)
      wires.push_back({X_moved.Apply(w.rear_m), X_moved.Apply(w.tip_m), 0.5 * w.diameter_m});
  if (tool && tool->wire_id != 0 && tool->wire_free_length_m > 0.0) {
    double diameter_m = 0.0;
    for (const client::WireInfo& w : scene.wires)
      if (w.instance == 0 && w.wire_id == tool->wire_id) diameter_m = w.diameter_m;
    const Vec3 tip = FromIdl(tool->wire_tip_m), axis = FromIdl(tool->wire_axis);
    if (diameter_m > 0.0 && tip.allFinite() && std::abs(axis.norm() - 1.0) < 1e-3)
      wires.push_back({tip - tool->wire_free_length_m * axis, tip, 0.5 * diameter_m});
  }
  return wires;
}

Vec3 DefaultIsocentre_W(const client::SceneInfo& scene) { return scene.plan.target_m; }

struct LiveXray::Endpoints {
  explicit Endpoints(const dds::Participant& p) : images(p), commands(p), requests(p) {}
  dds::Writer<kwsim_XrayImage> images;
  dds::Reader<kwsim_Command> commands;
  dds::Reader<kwsim_XrayRequest> requests;
};

LiveXray::LiveXray(const dds::Participant& participant, LiveOptions options)
    : options_(std::move(options)),
      mirror_(participant),
      dds_(std::make_unique<Endpoints>(participant)),
      t0_(std::chrono::steady_clock::now()) {
  options_.geometry.ValidateOrThrow();
  if (!(options_.fluoro_rate_hz > 0.0 && options_.fluoro_rate_hz <= 60.0))
    throw std::invalid_argument("fluoroscopy rate " + std::to_string(options_.fluoro_rate_hz) + " Hz is outside (0, 60]");
  if (!options_.save_dir.empty()) std::filesystem::create_directories(options_.save_dir);
}

LiveXray::~LiveXray() = default;

double LiveXray::NowS() const { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count(); }

void LiveXray::TakeCommands() {
  dds_->commands.TakeEach([&](const kwsim_Command& c, const dds::SampleInfo&) {
    const int kind = EnumValue(&c.kind);
    if (kind != kwsim_COMMAND_XRAY_SHOT && kind != kwsim_COMMAND_FLUORO_PEDAL) return;
    if (auto error = ValidateCommand(c)) {  // the server replies with the reason
      ++figures_.rejected;
      last_error_ = *error;
      return;
    }
    const PoseAngles angles = AnglesOfView(c.xray_view, c.carm_angles_rad);
    const double now = NowS();
    if (kind == kwsim_COMMAND_XRAY_SHOT) {
      Job job;
      job.mode = kwsim_XRAY_MODE_SHOT;
      job.request_id = c.command_id;
      job.requester = c.client_id;  // validated: NUL-terminated, not empty
      job.view = c.xray_view;
      job.angles = angles;
      job.geometry = options_.geometry;
      job.label = FileLabel(c.text, image_seq_ + 1 + static_cast<uint32_t>(shots_.size()), angles);
      shots_.push_back(std::move(job));
    } else if (c.value == 1.0) {
      if (!pedal_.pressed) next_frame_s_ = now;
      pedal_.Press(now, c.xray_view, angles);
    } else {
      AccountPedal(now);
      pedal_.Release();
    }
  });
}

void LiveXray::TakeRequests() {
  dds_->requests.TakeEach([&](const kwsim_XrayRequest& r, const dds::SampleInfo&) {
    Job job;
    job.mode = kwsim_XRAY_MODE_REQUEST;
    job.request_id = r.request_id;
    job.view = r.view;
    job.line_integrals = r.line_integrals;
    job.geometry = options_.geometry;
    const int view = EnumValue(&r.view);
    try {
      if (view < kwsim_XRAY_AP || view > kwsim_XRAY_CUSTOM) throw std::invalid_argument("XrayRequest.view: unknown value " + std::to_string(view));
      if (r.client_id[sizeof r.client_id - 1] != '\0' && std::memchr(r.client_id, 0, sizeof r.client_id) == nullptr)
        throw std::invalid_argument("XrayRequest.client_id: not NUL-terminated");
      job.requester = r.client_id;
      for (int i = 0; i < 2; ++i)
        if (!std::isfinite(r.carm_angles_rad[i]) || std::abs(r.carm_angles_rad[i]) > M_PI)
          throw std::invalid_argument("XrayRequest.carm_angles_rad[" + std::to_string(i) + "]: " +
                                      std::to_string(r.carm_angles_rad[i]) + " is outside [-pi, pi]");
      job.angles = AnglesOfView(r.view, r.carm_angles_rad);
      if (r.geometry.columns > 0) {
        CArmGeometry& g = job.geometry;
        g.source_detector_m = r.geometry.source_detector_m;
        g.source_isocentre_m = r.geometry.source_isocentre_m;
        g.detector_width_m = r.geometry.detector_width_m;
        g.detector_height_m = r.geometry.detector_height_m;
        g.columns = r.geometry.columns;
        g.rows = r.geometry.rows;
        if (r.geometry.isocentre_given) job.isocentre_W = FromIdl(r.geometry.isocentre_m);
        g.ValidateOrThrow();
        const double pu = g.detector_width_m / g.columns, pv = g.detector_height_m / g.rows;
        if (std::abs(pu - pv) > 1e-9 * std::max(pu, pv))
          throw std::invalid_argument("XrayRequest.geometry: pixels " + std::to_string(pu * 1e3) + " x " +
                                      std::to_string(pv * 1e3) + " mm are not square (XrayImage has one pixel spacing)");
        if (job.isocentre_W && !job.isocentre_W->allFinite())
          throw std::invalid_argument("XrayRequest.geometry.isocentre_m: not finite");
      }
    } catch (const std::exception& e) {
      ++figures_.rejected;
      last_error_ = std::string(e.what()) + " (request " + std::to_string(r.request_id) + " from '" + job.requester + "')";
      std::fprintf(stderr, "kwsim-xray: %s\n", last_error_.c_str());
      return;
    }
    requests_.push_back(std::move(job));
  });
}

void LiveXray::AccountPedal(double now) {
  if (!pedal_.pressed) return;
  const double from = std::max(fluoro_counted_until_s_, pedal_.held_since_s);
  const double to = pedal_.HeldUntil(now);
  if (to > from) counters_.fluoro_time_s += to - from;
  fluoro_counted_until_s_ = std::max(fluoro_counted_until_s_, to);
}

void LiveXray::Step(std::chrono::milliseconds wait) {
  const bool busy = !shots_.empty() || !requests_.empty() || pedal_.pressed;
  const client::MirrorChanges ch = mirror_.Poll(busy ? std::chrono::milliseconds(0) : wait);
  if (ch.new_session || ch.new_attempt) {
    cache_.Invalidate();
    pending_bricks_.clear();
  }
  pending_bricks_.insert(pending_bricks_.end(), ch.changed_bricks.begin(), ch.changed_bricks.end());
  if (pending_bricks_.size() > 65536) {  // long without an image: the next one renders in full
    cache_.Invalidate();
    pending_bricks_.clear();
  }
  TakeCommands();
  TakeRequests();
  const double now = NowS();
  AccountPedal(now);
  const bool fluoro = pedal_.Held(now);
  if (!mirror_.scene() || !mirror_.volume() || !mirror_.volume_complete()) return;  // shots wait for the volume
  // The counters are the attempt's: a RESET or a new session starts them again.
  if (mirror_.scene()->session_id != counted_session_ || mirror_.scene()->attempt_id != counted_attempt_) {
    counted_session_ = mirror_.scene()->session_id;
    counted_attempt_ = mirror_.scene()->attempt_id;
    counters_ = {};
  }
  if (!shots_.empty()) {
    const Job job = std::move(shots_.front());
    shots_.pop_front();
    Render(job);
  } else if (fluoro && now >= next_frame_s_) {
    Job job;
    job.mode = kwsim_XRAY_MODE_FLUORO;
    job.view = pedal_.view;
    job.angles = pedal_.angles;
    job.geometry = options_.geometry;
    Render(job);
    // Pulses on a fixed grid; one that rendering made us miss is skipped.
    const double period = 1.0 / options_.fluoro_rate_hz;
    next_frame_s_ += period;
    if (next_frame_s_ < NowS()) next_frame_s_ = NowS();
  } else if (!requests_.empty()) {
    const Job job = std::move(requests_.front());
    requests_.pop_front();
    Render(job);
  } else if (fluoro) {
    std::this_thread::sleep_for(std::chrono::duration<double>(std::max(0.0, std::min(next_frame_s_ - now, 0.005))));
  }
}

void LiveXray::Render(const Job& job) {
  const client::SceneInfo& scene = *mirror_.scene();
  const volume::Volume& vol = *mirror_.volume();
  CArmGeometry g = job.geometry;
  g.angles = job.angles;
  g.isocentre_W = job.isocentre_W    ? *job.isocentre_W
                  : options_.isocentre_W ? *options_.isocentre_W
                                         : mirror_.ToCurrentWorld(DefaultIsocentre_W(scene));
  const auto t0 = std::chrono::steady_clock::now();
  // The C-arm's angles are about the hand (tracked, when a tracker runs).
  const Pose X_W_hand = mirror_.X_W_hand();
  const Projector pr = MakeProjector(g, X_W_hand);
  const std::vector<WireCylinder> wires = WiresOf(scene, mirror_.latest_tool(), X_W_hand * scene.X_W_hand.Inverse());
  const int threads = options_.threads > 0 ? options_.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  LineIntegralImage li;
  if (job.mode == kwsim_XRAY_MODE_REQUEST) {
    li = RenderLineIntegrals(pr, vol, wires, AttenuationModel{}, threads);
  } else {
    const LineIntegralImage& volume_only = cache_.Update(pr, vol, pending_bricks_, threads);
    pending_bricks_.clear();
    if (cache_.last().full) ++figures_.full_renders;
    li = WithWires(volume_only, pr, vol, wires, AttenuationModel{}, cache_.mu_table());
  }
  cv::Mat picture;
  LookOptions look = options_.look;
  look.seed = options_.look.seed + image_seq_ + 1;
  if (job.line_integrals) {
    cv::Mat f(li.rows, li.columns, CV_32FC1, const_cast<float*>(li.value.data()));
    f.convertTo(picture, CV_16UC1, 1.0 / kLineIntegralUnit);  // saturating
  } else {
    picture = Fluoroscopy8(li, look);
  }
  png_.clear();
  if (!cv::imencode(".png", picture, png_, {cv::IMWRITE_PNG_COMPRESSION, 1})) {
    last_error_ = "PNG encoding failed";
    return;
  }
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  // Counted once the image exists (a failed encoding exposes nobody).
  if (job.mode == kwsim_XRAY_MODE_SHOT) counters_ = CountShot(counters_, options_.exposure);
  if (job.mode == kwsim_XRAY_MODE_FLUORO) counters_ = CountFluoroFrame(counters_, options_.exposure);

  kwsim_XrayImage m{};
  CopyText(m.source_id, options_.source_id);
  CopyText(m.requester_id, job.requester);
  m.mode = job.mode;
  m.image_seq = ++image_seq_;
  m.request_id = job.request_id;
  m.session_id = scene.session_id;
  m.attempt_id = scene.attempt_id;
  m.sim_time_s = mirror_.latest_tool() ? mirror_.latest_tool()->sim_time_s : 0.0;
  m.volume_edit_seq = mirror_.newest_edit_seq();
  m.volume_hash = mirror_.volume_hash();
  m.wires = static_cast<uint16_t>(wires.size());
  m.carm.view = job.view;
  m.carm.primary_angle_rad = g.angles.primary_deg / kRadToDeg;
  m.carm.secondary_angle_rad = g.angles.secondary_deg / kRadToDeg;
  m.carm.geometry = {g.source_detector_m, g.source_isocentre_m, g.detector_width_m, g.detector_height_m,
                     static_cast<uint16_t>(g.columns), static_cast<uint16_t>(g.rows), true, ToIdl(g.isocentre_W)};
  m.carm.source_m = ToIdl(pr.source_W);
  m.carm.detector_center_m = ToIdl(pr.detector_centre_W);
  m.carm.detector_u = ToIdl(pr.u_W);
  m.carm.detector_v = ToIdl(pr.v_W);
  m.carm.pixel_spacing_m = pr.pixel_u_m;
  m.width = static_cast<uint16_t>(g.columns);
  m.height = static_cast<uint16_t>(g.rows);
  m.bits = job.line_integrals ? 16 : 8;
  m.inverted = !job.line_integrals && look.invert;
  m.png = {static_cast<uint32_t>(png_.size()), static_cast<uint32_t>(png_.size()), png_.data(), false};
  m.render_ms = ms;
  m.shots_total = counters_.shots;
  m.fluoro_frames_total = counters_.fluoro_frames;
  m.fluoro_time_s = counters_.fluoro_time_s;
  m.exposure_time_s = counters_.exposure_time_s;
  dds_->images.Write(m);

  ++figures_.images;
  if (job.mode == kwsim_XRAY_MODE_SHOT) ++figures_.shots;
  if (job.mode == kwsim_XRAY_MODE_FLUORO) ++figures_.fluoro_frames;
  if (job.mode == kwsim_XRAY_MODE_REQUEST) ++figures_.requests;
  figures_.render_ms_max = std::max(figures_.render_ms_max, ms);
  figures_.render_ms_sum += ms;
  if (job.mode == kwsim_XRAY_MODE_SHOT && !options_.save_dir.empty()) Save(job, picture, g);
}

void LiveXray::Save(const Job& job, const cv::Mat& picture, const CArmGeometry& g) {
  const std::filesystem::path png = options_.save_dir / (job.label + ".png");
  if (!cv::imwrite(png.string(), picture)) {
    last_error_ = "could not write " + png.string();
    std::fprintf(stderr, "kwsim-xray: %s\n", last_error_.c_str());
    return;
  }
  try {
    XrayDicomInfo info;
    info.geometry = g;
    info.series_description = "kwsim-xray " + FormatPose(g.angles);
    info.shot_number = counters_.shots;
    info.exposure_s = options_.exposure.shot_s;
    WriteXrayDicom(options_.save_dir / (job.label + ".dcm"), picture, info);
  } catch (const std::exception& e) {
    last_error_ = e.what();
    std::fprintf(stderr, "kwsim-xray: %s\n", last_error_.c_str());
  }
}

}  // namespace kwsim::xray
