// The server's whole tick (device read, commands in, SimStep, device write,
// events, edited bricks and snapshots out through the queues and seqlocks)
// allocates nothing, in every state of the default procedure.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <thread>
#include <cstdio>

#include "server/app/remote_device.h"
#include "server/app/servo.h"
#include "server/sim/procedure.h"
#include "tests/support/alloc_counter.h"

namespace kwsim::server {
namespace {

// The default scenario on 0.5 mm voxels (same physics, faster to build).
sim::Scenario CoarseDefault() {
  sim::Scenario sc = sim::DefaultScenario();
  sc.phantom.voxel_size_m = 0.5e-3;
  return sc;
}

// What the main thread and the comm thread do between ticks: take the
// events and bricks off the servo's queues.
void DrainQueues(ServoLoop& servo) {
  EventMessage e;
  BrickMessage b;
  while (servo.events().TryPop(&e)) {
  }
  while (servo.events_for_main().TryPop(&e)) {
  }
  while (servo.bricks().TryPop(&b)) {
  }
}

TEST(ServoAlloc, TheServerTickAllocatesNothing) {
  auto model = sim::MakeSimModel(CoarseDefault());
  sim::SimState state(*model);
  auto dev = sim::MakeScenarioDevice(*model);
  ServoLoop servo(*model, state, *dev, ClockMode::kVirtual, dev.get());
  // The bone collider's mesher beside it, as in the server: its rebuilt
  // meshes are swapped in between ticks, on this thread, and counted.
  servo.StartBoneMesher();
  servo.RunInline(10);  // first touch of every buffer
  long allocations = 0;
  bool states[6] = {};
  for (int chunk = 0; chunk < 10000; ++chunk) {  // 100 s in 10-tick chunks
    {
      kwsim::test::AllocationCounter counter(kwsim::test::AllocationCounter::Scope::kThisThread);
      servo.RunInline(10);
      allocations += counter.Count();
    }
    states[static_cast<int>(state.fsm)] = true;
    // Off the servo: what the main thread and the comm thread do.
    if (state.contact_tool_stale) sim::RefreshContactTool(*model, &state);
    DrainQueues(servo);
    // The virtual clock outruns the mesher (at nice 19): once bone was
    // removed, give it the time a real-time run would, so that the next
    // chunk's ticks take its swap.
    if (state.counters.removed_bone_m3 > 0.0 && servo.mesher_stats().rebuilds == 0) {
      const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
      while (servo.mesher_stats().rebuilds == 0 && std::chrono::steady_clock::now() < until)
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }
  const BoneMesherStats mesher = servo.mesher_stats();
  std::printf("[servo] default procedure, %llu ticks: %ld allocations on the servo thread; the mesher offered %llu "
              "bone colliders (%llu with a new base), %zu fine chunks\n",
              static_cast<unsigned long long>(servo.tool().Load().tick), allocations,
              static_cast<unsigned long long>(mesher.rebuilds), static_cast<unsigned long long>(mesher.base_rebuilds),
              mesher.fine_chunks);
  EXPECT_EQ(allocations, 0);
  EXPECT_GT(mesher.rebuilds, 0u);
  EXPECT_GT(mesher.base_rebuilds, 0u);
  EXPECT_GT(mesher.fine_chunks, 0u);
  EXPECT_TRUE(state.bone_collider_drilled);  // a swap was taken
  for (int i = 0; i < 6; ++i) EXPECT_TRUE(states[i]) << "state " << i << " never seen between chunks";
  EXPECT_GT(state.counters.removed_bone_m3, 0.0);
  EXPECT_EQ(state.counters.transitions, 11u);
  EXPECT_TRUE(servo.tool().Load().tick > 100000);
}

// The same whole tick with the remote-device backend (samples arriving in
// its seqlock as the comm thread delivers them) and the tracked hand moving
// every tick (its seqlock), the scripted operator standing in for the
// remote hand and the malloc family counted too.
TEST(ServoAlloc, TheServerTickWithARemoteDeviceAndAMovingHandAllocatesNothing) {
  const sim::Scenario sc = CoarseDefault();
  auto model = sim::MakeSimModel(sc);
  sim::SimState state(*model);
  auto hand = sim::MakeScenarioDevice(*model);
  RemoteDevice remote(sc.device);
  ServoLoop servo(*model, state, remote, ClockMode::kVirtual);
  long allocations = 0;
  bool states[6] = {};
  uint64_t seq = 0;
  const auto one_tick = [&](int k, bool count) {
    device::DeviceReading r;
    hand->Read(&r);
    r.time_s = state.time_s + model->dt_s;  // arrives just before the tick
    r.seq = ++seq;
    remote.Push(r);
    servo.hand_pose().Store(Pose{sc.X_W_hand.p_m + Vec3(0, 0, 0.2e-3 * std::sin(1e-3 * k)), sc.X_W_hand.q});
    {
      kwsim::test::AllocationCounter counter;
      servo.RunInline(1);
      if (count) allocations += counter.Count();
    }
    hand->Write(remote.LatestWrench());
    hand->SetWireLength(state.drill.wire_id > 0 ? state.drill.free_length_m : 0.0);
  };
  for (int k = 0; k < 10; ++k) one_tick(k, false);  // first touch of every buffer
  for (int k = 10; k < 62000; ++k) {  // to the wire left in the bone (#5)
    one_tick(k, true);
    states[static_cast<int>(state.fsm)] = true;
    if (servo.needs_maintenance()) sim::RefreshContactTool(*model, &state);
    DrainQueues(servo);
  }
  std::printf("[servo] remote device + moving hand, %llu ticks: %ld allocations (malloc counted: %s), %u transitions\n",
              static_cast<unsigned long long>(servo.tool().Load().tick), allocations,
              kwsim::test::AllocationCounter::CountsMalloc() ? "yes" : "no, ASan", state.counters.transitions);
  EXPECT_EQ(allocations, 0);
  for (int i = 0; i <= 4; ++i) EXPECT_TRUE(states[i]) << "state " << i << " never seen";
  EXPECT_GE(state.counters.transitions, 5u);
  EXPECT_EQ(state.counters.device_faults, 0u);
}

}  // namespace
}  // namespace kwsim::server
