// The desk device's readers of the server's session (server_link.h).
#include "client/desk/server_link.h"

#include <cstring>

#include "common/dds/endpoint.h"
#include "common/validate/validate.h"

namespace kwsim::desk {
namespace {

Vec3 FromIdl(const kwsim_Vec3& v) { return {v.x, v.y, v.z}; }
Pose FromIdl(const kwsim_Pose& p) {
  return {FromIdl(p.position_m), Quat(p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z).normalized()};
}

dds::QosOverrides Depth(int32_t n) { return {.history_depth = n, .liveliness_lease_ns = 0}; }

}  // namespace

struct ServerLink::Readers {
  explicit Readers(const dds::Participant& p)
      : scene(p),
        fsm(p),
        status(p),
        // Only the newest ToolState matters; a few deep so a take never races the writer.
        tool(p, dds::TopicTraits<kwsim_ToolState>::kProfile, dds::TopicTraits<kwsim_ToolState>::kName,
             Depth(16)),
        // Every tick's wrench between two polls (a frame at 1 kHz is tens of them).
        wrench(p, dds::TopicTraits<kwsim_DeviceWrench>::kProfile, dds::TopicTraits<kwsim_DeviceWrench>::kName,
               Depth(1024)),
        hand(p),
        waitset(p) {
    waitset.Attach(scene);
    waitset.Attach(fsm);
    waitset.Attach(status);
    waitset.Attach(tool);  // 250 Hz by default: the main loop's pace
    waitset.Attach(hand);  // (not the 1 kHz wrench: it is taken each pass, never waited for)
  }
  dds::Reader<kwsim_Scene> scene;
  dds::Reader<kwsim_FsmTransition> fsm;
  dds::Reader<kwsim_ServerStatus> status;
  dds::Reader<kwsim_ToolState> tool;
  dds::Reader<kwsim_DeviceWrench> wrench;
  dds::Reader<kwsim_HandPose> hand;
  dds::WaitSet waitset;
};

ServerLink::ServerLink(const dds::Participant& participant) : r_(std::make_unique<Readers>(participant)) {}
ServerLink::~ServerLink() = default;

LinkChanges ServerLink::Poll(std::chrono::milliseconds timeout) {
  LinkChanges ch;
  r_->waitset.Wait(timeout);
  r_->scene.TakeEach([&](const kwsim_Scene& s, const dds::SampleInfo&) {
    // Copy the plain fields only: the sequences live in the loan.
    PlanInfo p;
    p.scenario_name.assign(s.scenario_name, strnlen(s.scenario_name, sizeof s.scenario_name));
    p.session_id = s.session_id;
    p.attempt_id = s.attempt_id;
    p.entry_m = FromIdl(s.plan.entry_m);
    p.direction = FromIdl(s.plan.direction).normalized();
    p.X_W_hand = FromIdl(s.hand_pose);
    p.max_force_N = s.device_max_force_N;
    p.max_torque_Nm = s.device_max_torque_Nm;
    if (!p.direction.allFinite() || !p.entry_m.allFinite()) return;  // not a plan to aim at
    if (plan_ && plan_->session_id != p.session_id) hand_.reset();  // a new server
    plan_ = p;
    ch.scene = true;
  });
  r_->fsm.TakeEach([&](const kwsim_FsmTransition& t, const dds::SampleInfo&) { ch.transitions.push_back(t); });
  r_->status.TakeEach([&](const kwsim_ServerStatus& s, const dds::SampleInfo&) {
    status_ = s;
    stopping_ = s.stopping;
  });
  r_->tool.TakeEach([&](const kwsim_ToolState& t, const dds::SampleInfo&) {
    if (!tool_ || t.seq >= tool_->seq || t.seq + 1000 < tool_->seq) tool_ = t;  // newest (a restart begins at 1)
  });
  r_->wrench.TakeEach([&](const kwsim_DeviceWrench& w, const dds::SampleInfo&) { ch.wrenches.push_back(w); }, 4096);
  r_->hand.TakeEach([&](const kwsim_HandPose& h, const dds::SampleInfo&) {
    if (ValidateHandPose(h) || !h.tracked) return;
    hand_ = FromIdl(h.pose);
  });
  const bool alive = r_->status.AliveWriters() > 0 && !stopping_;
  if (alive && !alive_) ch.server_up = true;
  if (!alive && alive_) ch.server_gone = true;
  alive_ = alive;
  return ch;
}

Vec3 ServerLink::ToCurrentWorld(const Vec3& p_W) const {
  if (!plan_ || !hand_) return p_W;
  return (*hand_ * plan_->X_W_hand.Inverse()).Apply(p_W);
}

Vec3 ServerLink::DirectionNow(const Vec3& d_W) const {
  if (!plan_ || !hand_) return d_W;
  return (hand_->q * plan_->X_W_hand.q.conjugate()) * d_W;
}

}  // namespace kwsim::desk
