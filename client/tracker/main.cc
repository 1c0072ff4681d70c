// kwsim-tracker: tracks the hand phantom with a camera and printed ArUco
// markers and publishes HandPose (paper sections 2.1, 2.5).
//   calibrate: ChArUco camera calibration -> camera.yaml
//   track:     marker-set pose, outlier rejection, one-euro filter,
//              registration to the hand frame, HandPose at the camera's rate
//   render:    a video of the marker set with the hand at a given pose, as
//              the camera file and markers.json say it would be seen (a dry
//              run without a camera: the demo, checking a set-up)
// Exit codes: 0 done, 1 --once found no markers, 2 bad arguments or input,
// 3 DDS or camera failure.
#include <CLI/CLI.hpp>
#include <signal.h>
#include <time.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <string>
#include <thread>
#include <vector>

#include "client/tracker/calibrate.h"
#include "client/tracker/pose_filter.h"
#include "client/tracker/synthetic.h"
#include "client/tracker/tracker.h"
#include "common/dds/endpoint.h"
#include "common/dds/error.h"
#include "common/dds/participant.h"
#include "common/dds/topics.h"
#include "common/validate/validate.h"

namespace {

using namespace kwsim;
using namespace kwsim::tracker;

std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop = true; }

int64_t MonotonicNs() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

struct Source {
  int camera = -1;
  std::string video, images;
};

// Opens a camera or a video file; throws naming it.
cv::VideoCapture Open(const Source& s, double rate_hz) {
  cv::VideoCapture cap;
  if (!s.video.empty()) {
    if (!std::filesystem::is_regular_file(s.video)) throw std::runtime_error("--video " + s.video + ": no such file");
    cap.open(s.video, cv::CAP_ANY);
    if (!cap.isOpened()) throw std::runtime_error("--video " + s.video + ": cannot be decoded (OpenCV videoio)");
  } else {
    cap.open(s.camera, cv::CAP_ANY);
    if (!cap.isOpened()) throw std::runtime_error("--camera " + std::to_string(s.camera) + ": cannot be opened");
    if (rate_hz > 0) cap.set(cv::CAP_PROP_FPS, rate_hz);
  }
  return cap;
}

cv::Mat Gray(const cv::Mat& frame) {
  if (frame.channels() == 1) return frame;
  cv::Mat g;
  cv::cvtColor(frame, g, frame.channels() == 4 ? cv::COLOR_BGRA2GRAY : cv::COLOR_BGR2GRAY);
  return g;
}

kwsim_Pose ToIdl(const Pose& X) {
  return {{X.p_m.x(), X.p_m.y(), X.p_m.z()}, {X.q.w(), X.q.x(), X.q.y(), X.q.z()}};
}

// ---- calibrate ------------------------------------------------------------

struct CalibrateArgs {
  std::string board = "7x5", output = "camera.yaml";
  double square_mm = 30, marker_mm = 18;
  std::string dict = "DICT_4X4_50";
  Source src;
  int min_views = 8, max_frames = 0, every = 1, min_corners = 8;
  bool fix_k3 = true, zero_tangential = false, no_distortion = false;
};

int RunCalibrate(const CalibrateArgs& a) {
  BoardSpec spec;
  ParseBoardSize(a.board, &spec);
  spec.square_m = a.square_mm * 1e-3;
  spec.marker_m = a.marker_mm * 1e-3;
  spec.dictionary = a.dict;
  CharucoCollector views(spec, a.min_corners);
  if (!a.src.images.empty()) {
    if (!std::filesystem::is_directory(a.src.images)) throw std::runtime_error("--images " + a.src.images + ": not a folder");
    std::vector<std::filesystem::path> files;
    for (const auto& e : std::filesystem::directory_iterator(a.src.images)) {
      std::string ext = e.path().extension().string();
      std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
      if (ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".bmp" || ext == ".tif" || ext == ".tiff")
        files.push_back(e.path());
    }
    std::sort(files.begin(), files.end());
    for (const auto& f : files) {
      const cv::Mat img = cv::imread(f.string(), cv::IMREAD_GRAYSCALE);
      if (img.empty()) throw std::runtime_error(f.string() + ": cannot be read as an image");
      const bool kept = views.Add(img);
      std::printf("kwsim-tracker: %s: %s\n", f.filename().c_str(), kept ? "board found" : "board not found (skipped)");
    }
  } else {
    cv::VideoCapture cap = Open(a.src, 0);
    cv::Mat frame;
    int n = 0;
    while (!g_stop && cap.read(frame)) {
      if (n++ % a.every != 0) continue;
      views.Add(Gray(frame));
      if (a.max_frames > 0 && views.frames_seen() >= a.max_frames) break;
    }
  }
  CalibrationOptions co;
  co.min_views = a.min_views;
  co.fix_k3 = a.fix_k3;
  co.zero_tangential = a.zero_tangential;
  co.no_distortion = a.no_distortion;
  const CameraModel cam = CalibrateCharuco(views, co);
  SaveCamera(cam, a.output);
  std::printf("kwsim-tracker: calibrated from %d view(s) of %d frame(s), %dx%d: fx %.2f fy %.2f cx %.2f cy %.2f px, "
              "dist [",
              cam.views, views.frames_seen(), cam.image_size.width, cam.image_size.height, cam.K.at<double>(0, 0),
              cam.K.at<double>(1, 1), cam.K.at<double>(0, 2), cam.K.at<double>(1, 2));
  for (int i = 0; i < cam.dist.cols; ++i) std::printf("%s%.5f", i ? " " : "", cam.dist.at<double>(0, i));
  std::printf("], RMS reprojection error %.3f px -> %s\n", cam.rms_px, a.output.c_str());
  return 0;
}

// ---- track ----------------------------------------------------------------

struct TrackArgs {
  std::string camera_file, markers, dds_config;
  Source src;
  double rate_hz = 0;
  bool once = false, fast = false, realtime = false, verbose = false;
  int wait_readers = 0;
  double wait_readers_s = 10;
  double max_frames = 0;
  EstimatorOptions est;
  PoseFilterOptions filter;
};

int RunTrack(TrackArgs a) {
  const CameraModel cam = LoadCamera(a.camera_file);
  const MarkerSet set = LoadMarkerSet(a.markers);
  const MarkerSetEstimator estimator(set, cam, a.est);
  PoseFilter filter(a.filter);
  cv::VideoCapture cap = Open(a.src, a.rate_hz);
  const bool from_video = !a.src.video.empty();
  double fps = a.rate_hz > 0 ? a.rate_hz : cap.get(cv::CAP_PROP_FPS);
  if (!(fps > 0 && fps < 1000)) fps = 30.0;  // cameras that do not say
  const bool paced = from_video && !a.fast;  // a file plays at its own rate unless --fast

  dds::ParticipantOptions po;
  po.domain_id = dds::DomainFromEnv(0);
  po.config_path = a.dds_config;
  po.name = "kwsim-tracker";
  dds::Participant participant(po);
  dds::Writer<kwsim_HandPose> writer(participant);
  if (a.wait_readers > 0 &&
      !writer.WaitForReaders(a.wait_readers, std::chrono::milliseconds(static_cast<int64_t>(a.wait_readers_s * 1e3)))) {
    std::fprintf(stderr, "kwsim-tracker: %d HandPose reader(s) not matched within %.1f s (%d are)\n", a.wait_readers,
                 a.wait_readers_s, writer.MatchedReaders());
    return 3;
  }
  std::printf("kwsim-tracker: marker set '%s' (%zu markers, %s), %s at %.2f Hz%s, camera %dx%d; publishing HandPose\n",
              set.name.c_str(), set.markers.size(), set.dictionary.c_str(),
              from_video ? ("video " + a.src.video).c_str() : ("camera " + std::to_string(a.src.camera)).c_str(), fps,
              from_video ? (paced ? " (paced)" : " (as fast as possible)") : "", cam.image_size.width,
              cam.image_size.height);
  std::fflush(stdout);

  kwsim_HandPose h{};
  std::snprintf(h.marker_set, sizeof h.marker_set, "%s", set.name.c_str());
  Pose last_X_WH;  // identity until the first fix
  bool ever_tracked = false;
  uint64_t frames = 0, tracked = 0, lost = 0, rejected = 0;
  double residual_sum_m = 0, frame_ms_max = 0, frame_ms_sum = 0;
  const int64_t t0_ns = MonotonicNs();
  cv::Mat frame;
  int rc = 0;
  while (!g_stop) {
    if (paced) {
      const int64_t due = t0_ns + static_cast<int64_t>(static_cast<double>(frames) / fps * 1e9);
      const int64_t wait = due - MonotonicNs();
      if (wait > 0) std::this_thread::sleep_for(std::chrono::nanoseconds(wait));
    }
    if (!cap.read(frame) || frame.empty()) {
      if (!from_video) {
        std::fprintf(stderr, "kwsim-tracker: camera %d: no frame\n", a.src.camera);
        rc = 3;
      }
      break;
    }
    // A video's frames are stamped on its own time line (from the start), so
    // --fast and paced runs filter alike; a camera's at capture.
    const int64_t stamp_ns =
        from_video ? t0_ns + static_cast<int64_t>(static_cast<double>(frames) / fps * 1e9) : MonotonicNs();
    if (frame.size() != cam.image_size) {
      std::fprintf(stderr, "kwsim-tracker: frame %llu is %dx%d but %s was calibrated at %dx%d\n",
                   static_cast<unsigned long long>(frames + 1), frame.cols, frame.rows, a.camera_file.c_str(),
                   cam.image_size.width, cam.image_size.height);
      return 2;
    }
    const int64_t work0 = MonotonicNs();
    const Estimate e = estimator.Process(Gray(frame));
    ++frames;
    rejected += e.rejected_ids.size();
    h.seq = frames;
    h.stamp_ns = static_cast<uint64_t>(stamp_ns);
    if (e.ok) {
      const Pose X_WH = set.X_WC * e.X_CM * set.X_MH;
      last_X_WH = filter.Update(X_WH, static_cast<double>(stamp_ns - t0_ns) * 1e-9);
      ever_tracked = true;
      ++tracked;
      residual_sum_m += e.residual_m;
      h.tracked = true;
      h.residual_m = std::min(1.0, e.residual_m);
    } else {
      ++lost;
      h.tracked = false;  // the last pose stays, marked stale
      h.residual_m = 0.0;
    }
    h.pose = ToIdl(last_X_WH);
    const double ms = static_cast<double>(MonotonicNs() - work0) * 1e-6;
    frame_ms_sum += ms;
    frame_ms_max = std::max(frame_ms_max, ms);
    if (auto err = ValidateHandPose(h)) {
      std::fprintf(stderr, "kwsim-tracker: frame %llu: not published: %s\n", static_cast<unsigned long long>(frames),
                   err->c_str());
    } else {
      writer.Write(h);
    }
    if (a.verbose || a.once) {
      std::printf("{\"seq\": %llu, \"tracked\": %s, \"markers\": %zu, \"rejected\": %zu, \"position_m\": [%.6f, %.6f, %.6f], "
                  "\"wxyz\": [%.6f, %.6f, %.6f, %.6f], \"rms_px\": %.3f, \"residual_m\": %.6f, \"frame_ms\": %.2f}\n",
                  static_cast<unsigned long long>(h.seq), h.tracked ? "true" : "false", e.used_ids.size(),
                  e.rejected_ids.size(), last_X_WH.p_m.x(), last_X_WH.p_m.y(), last_X_WH.p_m.z(), last_X_WH.q.w(),
                  last_X_WH.q.x(), last_X_WH.q.y(), last_X_WH.q.z(), e.rms_px, e.residual_m, ms);
      std::fflush(stdout);
    }
    if (a.once) {
      rc = e.ok ? 0 : 1;
      break;
    }
    if (a.max_frames > 0 && static_cast<double>(frames) >= a.max_frames) break;
  }
  // Best effort: give the last samples a moment on the wire before leaving.
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  std::printf("kwsim-tracker: %llu frames, %llu tracked, %llu lost, %llu markers rejected, mean residual %.3f mm, "
              "frame time mean %.2f ms max %.2f ms%s\n",
              static_cast<unsigned long long>(frames), static_cast<unsigned long long>(tracked),
              static_cast<unsigned long long>(lost), static_cast<unsigned long long>(rejected),
              tracked ? residual_sum_m / static_cast<double>(tracked) * 1e3 : 0.0,
              frames ? frame_ms_sum / static_cast<double>(frames) : 0.0, frame_ms_max,
              ever_tracked ? "" : " (the markers were never found)");
  return rc;
}

struct RenderArgs {
  std::string camera_file, markers, output;
  std::vector<double> hand_mm{0, 0, 0}, hand_rpy_deg{0, 0, 0};
  int frames = 60;
  double fps = 30;
  double noise = 2.0, blur_px = 0.6;
};

// The hand frame H at X_WH in world: the marker set is at X_WH · X_MH⁻¹ and
// the camera sees it at X_CM = X_WC⁻¹ · X_WH · X_MH⁻¹ (markers.json's frames).
int RunRender(const RenderArgs& a) {
  const CameraModel cam = LoadCamera(a.camera_file);
  const MarkerSet set = LoadMarkerSet(a.markers);
  const Pose X_WH{Vec3(a.hand_mm[0], a.hand_mm[1], a.hand_mm[2]) * 1e-3,
                  FromRpyDeg(Vec3(a.hand_rpy_deg[0], a.hand_rpy_deg[1], a.hand_rpy_deg[2]))};
  const Pose X_CM = set.X_WC.Inverse() * X_WH * set.X_MH.Inverse();
  if (X_CM.p_m.z() <= 0) {
    std::fprintf(stderr, "kwsim-tracker: render: the marker set is behind the camera (z %.3f m in the camera frame)\n",
                 X_CM.p_m.z());
    return 2;
  }
  cv::VideoWriter out(a.output, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), a.fps, cam.image_size, true);
  if (!out.isOpened()) {
    std::fprintf(stderr, "kwsim-tracker: render: %s cannot be written (an .avi path; OpenCV videoio)\n", a.output.c_str());
    return 2;
  }
  RenderOptions o;
  o.size = cam.image_size;
  o.noise_sigma = a.noise;
  o.blur_sigma_px = a.blur_px;
  for (int i = 0; i < a.frames; ++i) {
    o.seed = static_cast<uint64_t>(i) + 1;  // fresh sensor noise each frame
    cv::Mat grey = RenderMarkerSet(set, cam, X_CM, o), bgr;
    cv::cvtColor(grey, bgr, cv::COLOR_GRAY2BGR);  // OpenCV 4.6's MJPEG writer wants colour frames
    out.write(bgr);
  }
  std::printf("kwsim-tracker: rendered %d frames at %.0f/s of '%s' with the hand at (%.1f, %.1f, %.1f) mm: %s\n", a.frames,
              a.fps, set.name.c_str(), a.hand_mm[0], a.hand_mm[1], a.hand_mm[2], a.output.c_str());
  return 0;
}

void AddSource(CLI::App* app, Source* s, bool images) {
  auto* g = app->add_option_group("source", "where the frames come from");
  g->add_option("--camera", s->camera, "camera index (OpenCV videoio)")->check(CLI::Range(0, 63));
  g->add_option("--video", s->video, "a video file instead of a camera");
  if (images) g->add_option("--images", s->images, "a folder of still images (png, jpg, bmp, tif)");
  g->require_option(1);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"kwsim-tracker: optical tracking of the hand phantom (ArUco markers) -> HandPose"};
  app.require_subcommand(1);

  CalibrateArgs ca;
  auto* cal = app.add_subcommand("calibrate", "camera calibration from views of a ChArUco board");
  cal->add_option("--board", ca.board, "squares WxH (default 7x5)");
  cal->add_option("--square-mm", ca.square_mm, "chessboard square edge in mm (default 30)")->check(CLI::Range(1.0, 1000.0));
  cal->add_option("--marker-mm", ca.marker_mm, "marker edge in mm (default 18; at most ~0.6 of the square)")->check(CLI::Range(0.5, 1000.0));
  cal->add_option("--dict", ca.dict, "ArUco dictionary (default DICT_4X4_50)");
  AddSource(cal, &ca.src, true);
  cal->add_option("-o,--output", ca.output, "camera file to write (YAML, default camera.yaml)");
  cal->add_option("--min-views", ca.min_views, "refuse with fewer usable views (default 8)")->check(CLI::Range(3, 10000));
  cal->add_option("--min-corners", ca.min_corners, "chessboard corners a view needs (default 8)")->check(CLI::Range(4, 10000));
  cal->add_option("--every", ca.every, "camera/video: use every Nth frame (default 1)")->check(CLI::Range(1, 10000));
  cal->add_option("--max-frames", ca.max_frames, "camera/video: stop after this many frames (default: the end)")
      ->check(CLI::Range(0, 1000000));
  cal->add_flag("!--free-k3", ca.fix_k3, "also fit k3 (wide-angle lenses); default k3 = 0");
  cal->add_flag("--zero-tangential", ca.zero_tangential, "fix p1 = p2 = 0");
  cal->add_flag("--no-distortion", ca.no_distortion, "fit focal length and centre only (all distortion 0)");

  TrackArgs ta;
  auto* tr = app.add_subcommand("track", "track the marker set and publish HandPose");
  tr->add_option("--camera-file", ta.camera_file, "camera.yaml from calibrate")->required()->check(CLI::ExistingFile);
  tr->add_option("--markers", ta.markers, "markers.json: the marker set, registration, camera in world")
      ->required()
      ->check(CLI::ExistingFile);
  AddSource(tr, &ta.src, false);
  tr->add_option("--rate-hz", ta.rate_hz, "camera: frame rate to ask for; video: play at this rate (default: the file's)")
      ->check(CLI::Range(0.1, 1000.0));
  auto* fast = tr->add_flag("--fast", ta.fast, "video: as fast as possible (stamps stay on the video's time line)");
  tr->add_flag("--realtime", ta.realtime, "video: paced at its frame rate (the default)")->excludes(fast);
  tr->add_flag("--once", ta.once, "one frame: print its pose as JSON, publish it, exit (1: no markers)");
  tr->add_flag("-v,--verbose", ta.verbose, "one JSON line per frame");
  tr->add_option("--max-frames", ta.max_frames, "stop after this many frames")->check(CLI::Range(0.0, 1e9));
  tr->add_option("--max-marker-error-px", ta.est.max_marker_error_px,
                 "outlier rejection: drop a marker whose reprojection RMS exceeds this (default 2)")
      ->check(CLI::Range(0.05, 100.0));
  tr->add_option("--hypothesis-inlier-px", ta.est.hypothesis_inlier_px,
                 "outlier rejection: a marker explains another within this (default 6)")
      ->check(CLI::Range(0.1, 1000.0));
  tr->add_option("--min-markers", ta.est.min_markers, "markers needed for a fix (default 1)")->check(CLI::Range(1, 1000));
  tr->add_flag("!--no-filter", ta.filter.enabled, "publish the raw poses");
  tr->add_option("--filter-min-cutoff-hz", ta.filter.min_cutoff_hz, "one-euro cutoff at rest (default 3)")
      ->check(CLI::Range(0.01, 1000.0));
  tr->add_option("--filter-beta", ta.filter.beta_translation, "one-euro: Hz of cutoff per m/s (default 30)")
      ->check(CLI::Range(0.0, 1e6));
  tr->add_option("--filter-beta-rotation", ta.filter.beta_rotation, "one-euro: Hz of cutoff per rad/s (default 2)")
      ->check(CLI::Range(0.0, 1e6));
  tr->add_option("--filter-derivative-cutoff-hz", ta.filter.derivative_cutoff_hz, "one-euro speed cutoff (default 2)")
      ->check(CLI::Range(0.01, 1000.0));
  tr->add_option("--wait-readers", ta.wait_readers, "wait for this many HandPose readers before the first frame")
      ->check(CLI::Range(0, 100));
  tr->add_option("--wait-readers-s", ta.wait_readers_s, "... at most this long (default 10 s)")->check(CLI::Range(0.0, 600.0));
  tr->add_option("--dds-config", ta.dds_config, "Cyclone DDS XML config (default: KWSIM_DDS_CONFIG, else loopback)");

  RenderArgs ra;
  auto* rn = app.add_subcommand("render", "a video of the marker set with the hand at a pose (no camera needed)");
  rn->add_option("--camera-file", ra.camera_file, "camera.yaml")->required()->check(CLI::ExistingFile);
  rn->add_option("--markers", ra.markers, "markers.json (marker set, registration, camera in world)")
      ->required()
      ->check(CLI::ExistingFile);
  rn->add_option("--hand-mm", ra.hand_mm, "the hand frame's origin in world, mm (default 0 0 0)")->expected(3);
  rn->add_option("--hand-rpy-deg", ra.hand_rpy_deg, "its roll pitch yaw, degrees (R = Rz Ry Rx; default 0 0 0)")
      ->expected(3);
  rn->add_option("--frames", ra.frames, "frames to write (default 60)")->check(CLI::Range(1, 100000));
  rn->add_option("--fps", ra.fps, "the video's frame rate (default 30)")->check(CLI::Range(1.0, 240.0));
  rn->add_option("--noise", ra.noise, "sensor noise, grey levels (default 2)")->check(CLI::Range(0.0, 50.0));
  rn->add_option("--blur-px", ra.blur_px, "optical blur sigma, px (default 0.6)")->check(CLI::Range(0.0, 10.0));
  rn->add_option("-o,--output", ra.output, "the video to write (.avi, MJPG)")->required();

  CLI11_PARSE(app, argc, argv);
  signal(SIGINT, OnSignal);
  signal(SIGTERM, OnSignal);
  try {
    if (cal->parsed()) return RunCalibrate(ca);
    if (rn->parsed()) return RunRender(ra);
    return RunTrack(ta);
  } catch (const kwsim::dds::DdsError& e) {
    std::fprintf(stderr, "kwsim-tracker: DDS: %s\n", e.what());
    return 3;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kwsim-tracker: %s\n", e.what());
    return 2;
  }
}
