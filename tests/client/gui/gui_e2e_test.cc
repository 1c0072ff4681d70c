// kwsim-gui --headless under Xvfb + Mesa against a real kwsim-server (and a
// live kwsim-xray) on an isolated DDS domain, driven by scripted touches that
// go through ImGui's hit-testing. The test listens on DDS itself (Command,
// CommandReply, XrayImage and the session mirror) and checks what the GUI
// put on the wire and what it shows (state JSON and screenshot):
// 1. touches on named controls send the expected Commands: Start with a
//    trainee id (ServerStatus then carries it and runs), a wire (mounted),
//    a lateral shot, the pedal held ~1 s (pressed, repeated every 0.25 s,
//    released), a parameter (the new Scene has it); the latest image is on
//    screen;
// 2. commands the server rejects show its reason (status line, log, red
//    on the screenshot: a wire change after the run, a missing scenario
//    file), and a killed server is shown gone within about a second (the
//    5 s reply timeout is model_test's);
// 3. Align wire is disabled while no wire is left in the bone (the touch
//    fails the step, nothing is sent) and works once one is;
// 4. the FSM diagram lights the state the server reports and lists its
//    transitions;
// and a malformed script or a bad option exits 2, naming it.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "client/core/session_mirror.h"
#include "common/dds/endpoint.h"
#include "common/dds/topics.h"
#include "server/sim/scenario.h"
#include "tests/server/app/server_fixture.h"
#include "tests/support/subprocess.h"
#include "tests/support/xvfb.h"

namespace kwsim {
namespace {

using namespace std::chrono_literals;
using nlohmann::json;
using Clock = std::chrono::steady_clock;
using test::Subprocess;

constexpr const char* kClient = "gui-test";

struct SentCommand {
  kwsim_Command c{};
  int64_t stamp_ns = 0;  // the GUI's source timestamp
};

class GuiE2E : public test::ServerFixture {
 protected:
  void SetUp() override {
    ServerFixture::SetUp();
    xvfb_ = std::make_unique<test::Xvfb>();
  }
  void TearDown() override {
    xvfb_.reset();
    ServerFixture::TearDown();
  }

  // The fixture's coarse default scenario with its timeline cut after t_s
  // (-1: only the first target, the tip held away from the bone: Free).
  std::string Scenario(const std::string& name, double keep_until_s) {
    auto j = json::parse(sim::DefaultScenarioJson());
    j["volume"]["phantom"]["voxel_size_mm"] = 0.5;
    json kept = json::array();
    for (const json& e : j["timeline"])
      if (kept.empty() || e["t_s"].get<double>() <= keep_until_s) kept.push_back(e);
    j["timeline"] = kept;
    const std::string path = (dir_ / (name + ".json")).string();
    std::ofstream(path) << j.dump(2);
    return path;
  }

  std::unique_ptr<Subprocess> WaitingServer(const std::string& scenario, std::vector<std::string> args) {
    args.insert(args.begin(), {test::BinPath("kwsim-server"), "--scenario", scenario, "--wait-for-start"});
    auto p = std::make_unique<Subprocess>(args);
    EXPECT_TRUE(p->WaitForLine("the servo starts on COMMAND_START_SESSION", 60s)) << p->output();
    return p;
  }

  std::unique_ptr<Subprocess> Gui(const std::string& name, const json& script, std::vector<std::string> extra = {}) {
    const std::string path = (dir_ / (name + ".script.json")).string();
    std::ofstream(path) << script.dump(2);
    state_ = (dir_ / (name + ".state.json")).string();
    // --nice 0: the test measures the GUI's timing, on a machine other tests load too.
    std::vector<std::string> args{test::BinPath("kwsim-gui"), "--headless", "--script", path, "--state-json", state_,
                                  "--client-id", kClient, "--nice", "0"};
    args.insert(args.end(), extra.begin(), extra.end());
    return std::make_unique<Subprocess>(args);
  }

  json State() const {
    std::ifstream in(state_);
    return json::parse(in);
  }

  static std::vector<SentCommand> Commands(dds::Reader<kwsim_Command>& r) {
    std::vector<SentCommand> out;
    r.TakeEach([&](const kwsim_Command& c, const dds::SampleInfo& si) {
      if (std::string(c.client_id) == kClient) out.push_back({c, si.source_timestamp_ns});
    }, 100000);
    return out;
  }

  static std::map<uint64_t, std::pair<bool, std::string>> Replies(dds::Reader<kwsim_CommandReply>& r) {
    std::map<uint64_t, std::pair<bool, std::string>> out;
    r.TakeEach([&](const kwsim_CommandReply& c, const dds::SampleInfo&) {
      if (std::string(c.client_id) == kClient) out[c.command_id] = {c.status == kwsim_COMMAND_ACCEPTED, c.reason};
    }, 100000);
    return out;
  }

  // Polls the mirror for `d` (the 1 Hz ServerStatus catches up).
  static void PollFor(client::SessionMirror& m, std::chrono::milliseconds d) {
    for (const auto end = Clock::now() + d; Clock::now() < end;) m.Poll(50ms);
  }

  static cv::Vec3b Pixel(const cv::Mat& bgr, double x, double y) {
    return bgr.at<cv::Vec3b>(static_cast<int>(y), static_cast<int>(x));
  }

  std::unique_ptr<test::Xvfb> xvfb_;
  std::string state_;
};

TEST_F(GuiE2E, ScriptedTouchesPutTheExpectedCommandsOnDds) {
  auto server = WaitingServer(Scenario("hold", -1), {"--clock", "realtime", "--duration", "120", "--linger", "2"});
  auto xray = std::make_unique<Subprocess>(std::vector<std::string>{
      test::BinPath("kwsim-xray"), "--live", "--size", "128", "--threads", "1", "--fluoro-rate", "15"});
  ASSERT_TRUE(xray->WaitForLine("server up", 30s)) << xray->output();
  dds::Participant p({domain_, "", "test"});
  dds::Reader<kwsim_Command> cmd_r(p);
  dds::Reader<kwsim_CommandReply> reply_r(p);
  dds::Reader<kwsim_XrayImage> img_r(p);
  client::SessionMirror mirror(p);

  const std::string shot = (dir_ / "touches.png").string();
  // Each touch waits for its control to be enabled, as a trainee would (a
  // loaded machine may show the server gone for a moment).
  auto gui = Gui("touches",
                 json::parse(R"([
    {"wait_for": "server"}, {"wait_for": "command_readers", "value": 3}, {"wait_for": "scene"},
    {"wait_for": "phase", "value": "waiting"},
    {"set_text": "session.trainee_id", "value": "trainee-42"},
    {"wait_for": "enabled", "value": "session.start"}, {"click": "session.start"},
    {"wait_for": "phase", "value": "running"},
    {"wait_for": "enabled", "value": "wire.select.3"}, {"click": "wire.select.3"}, {"wait_for": "replies"},
    {"click": "xray.preset.lateral"},
    {"wait_for": "enabled", "value": "xray.shot"}, {"click": "xray.shot"}, {"wait_for": "replies"}, {"wait_for": "image"},
    {"wait_for": "enabled", "value": "xray.pedal"}, {"hold": "xray.pedal", "for_s": 1.0}, {"wait_for": "replies"},
    {"wait_for": "enabled", "value": "param.thrust_scale"}, {"set_value": "param.thrust_scale", "value": 2.5},
    {"wait_for": "replies"},
    {"wait_s": 1.5}, {"quit": true}])"),
                 {"--screenshot", shot});
  ASSERT_EQ(gui->Wait(120s), 0) << gui->output() << "\n--- kwsim-xray:\n" << xray->output();
  PollFor(mirror, 1500ms);

  // What went out on kwsim/Command, in order.
  const std::vector<SentCommand> sent = Commands(cmd_r);
  const auto replies = Replies(reply_r);
  ASSERT_GE(sent.size(), 6u) << gui->output();  // start, wire, shot, a press, its release, a parameter
  for (size_t k = 0; k < sent.size(); ++k) EXPECT_EQ(sent[k].c.command_id, k + 1) << "ids count up from 1";
  EXPECT_EQ(sent[0].c.kind, kwsim_COMMAND_START_SESSION);
  EXPECT_STREQ(sent[0].c.text, "trainee-42");
  EXPECT_EQ(sent[1].c.kind, kwsim_COMMAND_SELECT_WIRE);
  EXPECT_EQ(sent[1].c.wire_id, 3);
  EXPECT_EQ(sent[2].c.kind, kwsim_COMMAND_XRAY_SHOT);
  EXPECT_EQ(sent[2].c.xray_view, kwsim_XRAY_LATERAL);
  std::vector<SentCommand> presses;
  size_t k = 3;
  for (; k < sent.size() && sent[k].c.kind == kwsim_COMMAND_FLUORO_PEDAL && sent[k].c.value == 1.0; ++k) presses.push_back(sent[k]);
  ASSERT_LT(k + 1, sent.size());
  const SentCommand& release = sent[k];
  EXPECT_EQ(release.c.kind, kwsim_COMMAND_FLUORO_PEDAL);
  EXPECT_EQ(release.c.value, 0.0);
  for (const SentCommand& s : presses) EXPECT_EQ(s.c.xray_view, kwsim_XRAY_LATERAL);
  EXPECT_EQ(sent[k + 1].c.kind, kwsim_COMMAND_SET_PARAMETER);
  EXPECT_STREQ(sent[k + 1].c.text, "thrust_scale");
  EXPECT_EQ(sent[k + 1].c.value, 2.5);
  EXPECT_EQ(sent.size(), k + 2) << "nothing else was sent";
  double max_gap_s = 0.0, min_gap_s = 1e9;
  for (size_t i = 1; i < presses.size(); ++i) {
    const double gap_s = (presses[i].stamp_ns - presses[i - 1].stamp_ns) * 1e-9;
    max_gap_s = std::max(max_gap_s, gap_s);
    min_gap_s = std::min(min_gap_s, gap_s);
  }
  if (presses.size() < 2) min_gap_s = 0.0;
  const double held_s = (release.stamp_ns - presses.front().stamp_ns) * 1e-9;
  const double mean_gap_s = presses.size() > 1 ? (presses.back().stamp_ns - presses.front().stamp_ns) * 1e-9 / (presses.size() - 1) : 0;
  std::printf("[gui-e2e] %zu commands; pedal: %zu presses over %.2f s held (gaps mean %.3f s, min %.3f s, max %.3f s), "
              "then a release\n",
              sent.size(), presses.size(), held_s, mean_gap_s, min_gap_s, max_gap_s);
  // Each press at the first frame 0.25 s or more after the last: 4 in a 1 s
  // hold at 30 Hz. Frames of a loaded 2-core machine come late, never
  // early, so the bounds are the pedal's contract: no flood, and a repeat
  // within the X-ray client's 1 s dead-man time.
  EXPECT_GE(presses.size(), 2u);
  EXPECT_LE(presses.size(), 5u);  // 1 + 1.0 s / 0.25 s
  EXPECT_NEAR(held_s, 1.0, 0.4);
  EXPECT_GE(min_gap_s, 0.24);     // 0.25 s, less the jitter of the write
  EXPECT_GE(mean_gap_s, 0.24);
  EXPECT_LT(max_gap_s, 1.0);

  // Every command was answered and accepted; the GUI's log says so, with the ids.
  const json st = State();
  ASSERT_EQ(st["commands"].size(), sent.size());
  for (const json& e : st["commands"]) {
    const uint64_t id = e["command_id"];
    ASSERT_TRUE(replies.count(id)) << "no reply to " << id;
    EXPECT_TRUE(replies.at(id).first) << e.dump();
    EXPECT_EQ(e["status"], "accepted") << e.dump();
  }
  // The server took them: trainee and phase, the wire, the thrust scale.
  ASSERT_TRUE(mirror.status() && mirror.latest_tool() && mirror.scene());
  EXPECT_STREQ(mirror.status()->trainee_id, "trainee-42");
  EXPECT_EQ(mirror.status()->phase, kwsim_SERVO_RUNNING);
  EXPECT_EQ(mirror.latest_tool()->wire_id, 3);
  EXPECT_EQ(mirror.scene()->thrust_scale, 2.5);
  // And the GUI shows it: the mounted wire and the chosen preset lit, the server's trainee and phase.
  EXPECT_EQ(st["server"]["trainee_id"], "trainee-42");
  EXPECT_EQ(st["server"]["phase"], "running");
  for (int w = 1; w <= 4; ++w)
    EXPECT_EQ(st["controls"]["wire.select." + std::to_string(w)]["highlighted"], w == 3) << "wire " << w;
  EXPECT_EQ(st["controls"]["xray.preset.lateral"]["highlighted"], true);
  EXPECT_EQ(st["controls"]["xray.preset.ap"]["highlighted"], false);
  for (const char* c : {"session.start", "wire.select.3", "xray.shot", "xray.pedal", "param.thrust_scale"})
    EXPECT_GE(st["controls"][c]["rect"][3].get<double>(), 48.0) << c << " is touch-sized";
  EXPECT_EQ(st["controls"]["session.start"]["enabled"], false) << "the servo runs: Start is done";
  EXPECT_EQ(st["parameters"][0]["name"], "thrust_scale");
  EXPECT_EQ(st["parameters"][0]["value"], 2.5);

  // The X-ray images: the shot answered the GUI's command, and the newest
  // image (the last fluoroscopy frame) is the one on screen.
  std::vector<kwsim_XrayImage> metas;
  cv::Mat newest;
  uint32_t newest_seq = 0;
  img_r.TakeEach([&](const kwsim_XrayImage& m, const dds::SampleInfo&) {
    kwsim_XrayImage meta = m;
    meta.png = {};
    metas.push_back(meta);
    if (m.mode == kwsim_XRAY_MODE_FLUORO && m.image_seq > newest_seq) {
      newest_seq = m.image_seq;
      newest = cv::imdecode(cv::Mat(1, static_cast<int>(m.png._length), CV_8UC1, m.png._buffer), cv::IMREAD_GRAYSCALE);
    }
  });
  bool shot_seen = false;
  for (const auto& m : metas)
    shot_seen |= m.mode == kwsim_XRAY_MODE_SHOT && m.request_id == sent[2].c.command_id && std::string(m.requester_id) == kClient;
  EXPECT_TRUE(shot_seen) << "no XrayImage answered the GUI's shot";
  const json& im = st["xray"]["image"];
  ASSERT_FALSE(im.is_null());
  ASSERT_FALSE(newest.empty());
  EXPECT_EQ(im["mode"], "fluoro");
  EXPECT_EQ(im["image_seq"], newest_seq);
  EXPECT_EQ(im["shots_total"], 1);
  EXPECT_EQ(im["view"], "lateral");
  const cv::Mat screen = cv::imread(shot, cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(screen.empty()) << shot;
  const cv::Rect r(static_cast<int>(im["rect"][0].get<double>()), static_cast<int>(im["rect"][1].get<double>()),
                   static_cast<int>(im["rect"][2].get<double>()), static_cast<int>(im["rect"][3].get<double>()));
  ASSERT_GT(r.area(), 0);
  cv::Mat expected, shown;
  cv::resize(newest, expected, r.size(), 0, 0, cv::INTER_LINEAR);
  screen(r).convertTo(shown, CV_32F);
  expected.convertTo(expected, CV_32F);
  cv::Mat corr;
  cv::matchTemplate(shown, expected, corr, cv::TM_CCOEFF_NORMED);
  const double c = corr.at<float>(0, 0);
  std::printf("[gui-e2e] image #%u on screen at %dx%d px: correlation %.4f with the XrayImage\n", newest_seq, r.width, r.height, c);
  EXPECT_GT(c, 0.98);

  xray->Kill(SIGTERM);
  server->Kill(SIGTERM);
  EXPECT_EQ(xray->Wait(20s), 0);
  EXPECT_EQ(server->Wait(30s), 0);
}

TEST_F(GuiE2E, ARejectionShowsTheServersReasonAndAKilledServerIsGone) {
  auto server = WaitingServer(Scenario("short", 1e9), {"--clock", "virtual", "--duration", "5", "--linger", "120"});
  dds::Participant p({domain_, "", "test"});
  dds::Reader<kwsim_Command> cmd_r(p);
  dds::Reader<kwsim_CommandReply> reply_r(p);
  const std::string missing = (dir_ / "missing-scenario.json").string();
  const std::string shot = (dir_ / "rejected.png").string();
  json script = json::parse(R"([
    {"wait_for": "server"}, {"wait_for": "command_readers", "value": 2}, {"wait_for": "phase", "value": "waiting"},
    {"set_text": "session.trainee_id", "value": "t2"},
    {"wait_for": "enabled", "value": "session.start"}, {"click": "session.start"},
    {"wait_for": "phase", "value": "finished"},
    {"wait_for": "enabled", "value": "wire.select.2"}, {"click": "wire.select.2"}, {"wait_for": "replies"}])");
  script.push_back({{"set_text", "session.scenario_path"}, {"value", missing}});
  script.push_back({{"wait_for", "enabled"}, {"value", "session.load"}});
  script.push_back({{"click", "session.load"}});
  script.push_back({{"wait_for", "replies"}});
  script.push_back({{"screenshot", shot}});
  script.push_back({{"wait_for", "gone"}, {"timeout_s", 20}});
  script.push_back({{"quit", true}});
  auto gui = Gui("rejected", script);
  ASSERT_TRUE(gui->WaitForLine("(screenshot " + shot + "): ok", 90s)) << gui->output();
  server->Kill(SIGKILL);
  const auto t_kill = Clock::now();
  ASSERT_TRUE(gui->WaitForLine("(wait_for gone): ok", 20s)) << gui->output();
  const double gone_s = std::chrono::duration<double>(Clock::now() - t_kill).count();
  ASSERT_EQ(gui->Wait(30s), 0) << gui->output();

  const auto sent = Commands(cmd_r);
  const auto replies = Replies(reply_r);
  ASSERT_EQ(sent.size(), 3u) << gui->output();
  EXPECT_EQ(sent[1].c.kind, kwsim_COMMAND_SELECT_WIRE);
  EXPECT_EQ(sent[2].c.kind, kwsim_COMMAND_LOAD_SCENARIO);
  EXPECT_EQ(std::string(sent[2].c.text), missing);
  // The lingering server's servo is stopped: it refuses a wire change, with why.
  ASSERT_EQ(replies.count(sent[1].c.command_id), 1u);
  const auto& [wire_accepted, wire_reason] = replies.at(sent[1].c.command_id);
  EXPECT_FALSE(wire_accepted);
  EXPECT_NE(wire_reason.find("the run is over"), std::string::npos) << wire_reason;
  ASSERT_EQ(replies.count(sent[2].c.command_id), 1u);
  const auto& [accepted, reason] = replies.at(sent[2].c.command_id);
  EXPECT_FALSE(accepted);
  EXPECT_NE(reason.find(missing), std::string::npos) << "the server names the file: " << reason;

  const json st = State();
  ASSERT_EQ(st["commands"].size(), 3u);
  const json& refused = st["commands"][1];
  const json& rejected = st["commands"][2];
  EXPECT_EQ(refused["status"], "rejected");
  EXPECT_EQ(refused["reason"], wire_reason);
  EXPECT_EQ(rejected["status"], "rejected");
  EXPECT_EQ(rejected["reason"], reason);
  EXPECT_EQ(st["status_line"]["status"], "rejected");
  EXPECT_EQ(st["status_line"]["text"], "LOAD_SCENARIO " + missing + ": rejected: " + reason);
  EXPECT_EQ(st["controls"]["session.load"]["last_result"], "rejected: " + reason);
  EXPECT_EQ(st["controls"]["wire.select.2"]["last_result"], "rejected: " + wire_reason);
  EXPECT_EQ(st["server"]["liveness"], "gone");
  EXPECT_EQ(st["controls"]["session.reset"]["enabled"], false) << "no commands to a server that is gone";

  // On screen: the status line drawn in the rejection's red.
  const cv::Mat screen = cv::imread(shot, cv::IMREAD_COLOR);
  ASSERT_FALSE(screen.empty()) << shot;
  const json& sr = st["status_line"]["rect"];
  const cv::Rect r(static_cast<int>(sr[0].get<double>()), static_cast<int>(sr[1].get<double>()),
                   static_cast<int>(sr[2].get<double>()), static_cast<int>(sr[3].get<double>()));
  ASSERT_GT(r.area(), 0);
  int red = 0;
  for (int y = r.y; y < r.y + r.height; ++y)
    for (int x = r.x; x < r.x + r.width; ++x) {
      const cv::Vec3b c = screen.at<cv::Vec3b>(y, x);  // BGR
      red += c[2] > 180 && c[1] < 130 && c[0] < 130;
    }
  std::printf("[gui-e2e] rejected: \"%s\"; %d red pixels in the status line (%dx%d px); SELECT_WIRE refused: \"%s\"; "
              "server shown gone %.2f s after SIGKILL\n",
              reason.c_str(), red, r.width, r.height, wire_reason.c_str(), gone_s);
  EXPECT_GT(red, 100);
  EXPECT_LT(gone_s, 1.5);  // ServerStatus' 500 ms liveliness lease, and a frame
}

TEST_F(GuiE2E, AlignIsDisabledUntilAWireIsInTheBoneAndTheDiagramLightsTheServersState) {
  // The procedure up to #5 (the wire left in the bone at ~61 s), then the
  // scripted device holds still: the GUI's Align then takes it through #6-#8.
  // ToolState at 10 Hz of simulated time: the virtual clock runs ~300x real time.
  auto server = WaitingServer(Scenario("discard", 63.0),
                              {"--clock", "virtual", "--duration", "3600", "--linger", "2", "--toolstate-rate", "10"});
  dds::Participant p({domain_, "", "test"});
  dds::Reader<kwsim_Command> cmd_r(p);
  dds::Reader<kwsim_CommandReply> reply_r(p);
  client::SessionMirror mirror(p);
  const std::string shot = (dir_ / "fsm.png").string();
  json script = json::parse(R"([
    {"wait_for": "server"}, {"wait_for": "command_readers", "value": 2}, {"wait_for": "scene"},
    {"wait_for": "phase", "value": "waiting"},
    {"click": "wire.align"},
    {"set_text": "session.trainee_id", "value": "t3"},
    {"wait_for": "enabled", "value": "session.start"}, {"click": "session.start"},
    {"wait_for": "enabled", "value": "wire.align", "timeout_s": 120},
    {"click": "wire.align"},
    {"wait_for": "state", "value": "fully_locked", "timeout_s": 60},
    {"wait_s": 1.0}])");
  script.push_back({{"screenshot", shot}});
  script.push_back({{"quit", true}});
  auto gui = Gui("align", script);
  const int rc = gui->Wait(180s);
  EXPECT_EQ(rc, 1) << "exactly the disabled touch fails: " << gui->output();
  EXPECT_NE(gui->output().find("step 4 (click \"wire.align\"): FAILED: \"wire.align\" is disabled (no discarded wire in the "
                               "scene"),
            std::string::npos)
      << gui->output();
  EXPECT_NE(gui->output().find("script: 14 of 14 steps run, 1 failed"), std::string::npos) << gui->output();

  const auto sent = Commands(cmd_r);
  const auto replies = Replies(reply_r);
  ASSERT_EQ(sent.size(), 2u) << "the disabled Align sent nothing: " << gui->output();
  EXPECT_EQ(sent[0].c.kind, kwsim_COMMAND_START_SESSION);
  EXPECT_EQ(sent[1].c.kind, kwsim_COMMAND_ALIGN_WIRE);
  EXPECT_EQ(sent[1].c.wire_instance, 0);  // the last discarded wire
  ASSERT_EQ(replies.count(sent[1].c.command_id), 1u);
  EXPECT_TRUE(replies.at(sent[1].c.command_id).first) << replies.at(sent[1].c.command_id).second;

  // The state the server reports, and its transitions.
  PollFor(mirror, 1500ms);
  ASSERT_TRUE(mirror.status().has_value());
  const kwsim_DrillState server_state = mirror.status()->state;
  const json st = State();
  std::printf("[gui-e2e] server state %s, GUI lit %s; %zu transitions on DDS, %zu listed\n", client::ToString(server_state),
              st["fsm"]["lit"].get<std::string>().c_str(), mirror.transitions().size(), st["fsm"]["transitions"].size());
  EXPECT_EQ(server_state, kwsim_DRILL_FULLY_LOCKED);
  EXPECT_EQ(st["fsm"]["lit"].get<std::string>(), client::ToString(server_state));
  const auto& all = mirror.transitions();
  ASSERT_EQ(st["fsm"]["transitions"].size(), all.size());
  ASSERT_EQ(all.size(), 8u);  // #1-#5 of the procedure, #6 from the GUI, #7, #8
  for (size_t i = 0; i < all.size(); ++i) {
    const json& t = st["fsm"]["transitions"][i];
    EXPECT_EQ(t["seq"], all[i].seq);
    EXPECT_EQ(t["number"], all[i].number);
    EXPECT_EQ(t["number"], static_cast<int>(i) + 1);
    EXPECT_EQ(t["from"], client::ToString(all[i].from));
    EXPECT_EQ(t["to"], client::ToString(all[i].to));
    EXPECT_DOUBLE_EQ(t["sim_time_s"].get<double>(), all[i].sim_time_s);
  }
  EXPECT_EQ(st["fsm"]["transitions"][5]["cause"], "command");

  // On screen: exactly one state box is drawn differently, the server's.
  const cv::Mat screen = cv::imread(shot, cv::IMREAD_COLOR);
  ASSERT_FALSE(screen.empty()) << shot;
  ASSERT_EQ(st["fsm"]["nodes"].size(), 6u);
  std::map<std::string, cv::Vec3b> fill;
  for (const json& n : st["fsm"]["nodes"]) {
    const auto& r = n["rect"];
    // Inside the box, left of its centred name, clear of the border.
    fill[n["state"].get<std::string>()] = Pixel(screen, r[0].get<double>() + 6, r[1].get<double>() + r[3].get<double>() / 2);
  }
  const cv::Vec3b lit = fill.at(client::ToString(server_state));
  int same_as_lit = 0, differing_unlit = 0;
  const cv::Vec3b unlit = fill.at(server_state == kwsim_DRILL_FREE ? "Point locked" : "Free");
  for (const auto& [name, c] : fill) {
    if (name == client::ToString(server_state)) continue;
    same_as_lit += c == lit;
    differing_unlit += c != unlit;
  }
  std::printf("[gui-e2e] state boxes: lit (%d, %d, %d), the other five (%d, %d, %d): %d like the lit one, %d unlike each other\n",
              lit[2], lit[1], lit[0], unlit[2], unlit[1], unlit[0], same_as_lit, differing_unlit);
  EXPECT_EQ(same_as_lit, 0);
  EXPECT_EQ(differing_unlit, 0);
  EXPECT_NE(lit, unlit);

  server->Kill(SIGTERM);
  EXPECT_EQ(server->Wait(30s), 0);
}

// Bad input is refused before any window or DDS: exit 2, naming the file
// and the step, or the option.
TEST(GuiCli, AMalformedScriptOrABadOptionExitsTwoNamingIt) {
  const std::string dir = std::filesystem::temp_directory_path() / ("kwsim-gui-cli-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::string bad = dir + "/bad.json";
  std::ofstream(bad) << R"([{"wait_for": "server"}, {"click": "session.start"}, {"hold": "xray.pedal", "for": 2}])";
  auto run = [](const std::string& args) {
    auto p = std::make_unique<Subprocess>(
        std::vector<std::string>{"/bin/sh", "-c", "exec " + test::BinPath("kwsim-gui") + " " + args + " 2>&1"});
    const int rc = p->Wait(30s);
    return std::make_pair(rc, p->output());
  };
  const auto [rc, out] = run("--headless --script " + bad);
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find(bad + ": step 2: \"for_s\" must be a number"), std::string::npos) << out;
  const auto [rc_missing, out_missing] = run("--headless --script " + dir + "/none.json");
  EXPECT_EQ(rc_missing, 2) << out_missing;
  EXPECT_NE(out_missing.find(dir + "/none.json: cannot open the script for reading"), std::string::npos) << out_missing;
  const auto [rc_width, out_width] = run("--headless --width 10");
  EXPECT_EQ(rc_width, 2) << out_width;
  EXPECT_NE(out_width.find("--width"), std::string::npos) << out_width;
  std::printf("[gui-e2e] malformed script: exit %d; missing script: exit %d; --width 10: exit %d\n", rc, rc_missing, rc_width);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace kwsim
