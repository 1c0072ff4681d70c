// The servo tick allocates nothing: global operator new is counted while
// SimStep runs in every state of the default procedure, including drilling
// with erosion and the Free-state contact.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>


#include "tests/server/sim/sim_test_support.h"
#include "tests/support/alloc_counter.h"


namespace kwsim::sim {
namespace {

TEST(SimAlloc, SimStepAllocatesNothingInAnyState) {
  auto model = MakeSimModel(test::CoarseDefaultScenario());
  SimState state(*model);
  auto dev = MakeScenarioDevice(*model);
  SimInput in;
  SimOutput out;
  long per_state[6] = {0, 0, 0, 0, 0, 0};
  long ticks_per_state[6] = {0, 0, 0, 0, 0, 0};
  const auto ticks = static_cast<int>(model->scenario.duration_s / model->dt_s);
  for (int k = 1; k <= ticks; ++k) {
    const double now = k * model->dt_s;
    dev->Read(&in.reading);
    in.reading.time_s = in.now_s = now;
    in.command = dev->CommandThisTick() ? ToSimCommand(*dev->CommandThisTick()) : SimCommand{};
    const int s = static_cast<int>(state.fsm);
    {
      kwsim::test::AllocationCounter counter;
      SimStep(*model, in, &state, &out);
      per_state[s] += counter.Count();
    }
    ++ticks_per_state[s];
    dev->Write(out.wrench);
    if (state.contact_tool_stale) RefreshContactTool(*model, &state);  // non-RT, between ticks
    dev->SetWireLength(state.drill.wire_id > 0 ? state.drill.free_length_m : 0.0);
  }
  for (int s = 0; s < 6; ++s) {
    EXPECT_GT(ticks_per_state[s], 0) << physics::ToString(static_cast<physics::DrillState>(s)) << " never ran";
    EXPECT_EQ(per_state[s], 0) << "allocations in " << physics::ToString(static_cast<physics::DrillState>(s));
  }
  EXPECT_GT(state.counters.removed_bone_m3, 0.0);
}

// The rarer paths of the tick, counted with malloc too: a slip (#12), a
// device that stops answering and comes back (fault, recovery ramp), the
// tracked hand moving every tick, a select-wire command, and the skid of a
// tip steeper than the lock angle.
TEST(SimAlloc, SlipFaultRecoveryMovingHandAndSelectWireAllocateNothing) {
  auto model = MakeSimModel(test::PlateScenario(), test::MakePlate(3e-3, 2.4195, 0.1e-3));
  SimState state(*model);
  test::Driver d(*model, state);
  const double L = state.drill.free_length_m;
  d.forces.reserve(100000);  // the test's own bookkeeping, inside the counted scope
  d.events.reserve(1000);
  long allocations = 0;
  const auto step = [&](const device::DeviceReading& r, const SimCommand& c = {}) {
    kwsim::test::AllocationCounter counter;
    d.Step(r, c);
    allocations += counter.Count();
  };
  // Touch (#1), then tilt past 45° (#12), still touching: the tip skids.
  for (double z = 1.5e-3; z > -0.2e-3 && state.fsm == physics::DrillState::kFree; z -= 2e-6)
    step(test::ReadingWithTip({0, 0, z}, -Vec3::UnitZ(), L));
  ASSERT_EQ(state.fsm, physics::DrillState::kPointLocked);
  const Vec3 tip = d.out.p_W_tip_m;
  for (int k = 0; k <= 600 && state.fsm != physics::DrillState::kFree; ++k) {
    const double a = k * 0.1 * M_PI / 180.0;
    step(test::ReadingWithTip(tip, Vec3(std::sin(a), 0, -std::cos(a)), L));
  }
  ASSERT_EQ(state.counters.slips, 1u);
  const double slip_a = std::acos(-d.out.wire_axis_W.z());
  for (int k = 1; k <= 100; ++k) {
    const double a = slip_a + (0.9 - slip_a) * k / 100.0;  // on to 52°, skidding
    step(test::ReadingWithTip(tip, Vec3(std::sin(a), 0, -std::cos(a)), L));
  }
  // Lift off, then select another wire (in Free).
  for (int k = 1; k <= 500; ++k) {
    const double a = 0.9 * (1.0 - k / 500.0);
    step(test::ReadingWithTip(tip + Vec3(0, 0, 5e-3 * k / 500.0), Vec3(std::sin(a), 0, -std::cos(a)), L));
  }
  SimCommand select;
  select.kind = SimCommand::Kind::kSelectWire;
  select.wire_id = 2;
  step(test::ReadingWithTip(tip + Vec3(0, 0, 5e-3), -Vec3::UnitZ(), L), select);
  ASSERT_TRUE(d.out.command_accepted) << d.out.command_reason << " in state " << static_cast<int>(state.fsm) << " deferred " << d.out.command_deferred << " fault " << static_cast<int>(d.out.fault);
  if (state.contact_tool_stale) RefreshContactTool(*model, &state);  // non-RT, between ticks
  // The device stops answering (same sample again), then comes back.
  device::DeviceReading frozen = test::ReadingWithTip({0, 0, 5e-3}, -Vec3::UnitZ(), state.drill.free_length_m);
  frozen.seq = d.seq;
  frozen.time_s = d.t;
  for (int k = 1; k <= 20; ++k) {
    SimInput in;
    in.reading = frozen;
    in.now_s = d.t + k * 1e-3;
    kwsim::test::AllocationCounter counter;
    SimStep(*model, in, &state, &d.out);
    allocations += counter.Count();
  }
  ASSERT_EQ(d.out.fault, device::DeviceFault::kStale);
  d.t += 20e-3;
  for (int k = 0; k < 200; ++k) step(test::ReadingWithTip({0, 0, 5e-3}, -Vec3::UnitZ(), state.drill.free_length_m));
  ASSERT_NE(d.First(SimEventKind::kDeviceRecovered), nullptr);
  // The tracked hand moves every tick while the wire touches again.
  for (int k = 0; k < 2000; ++k) {
    SimInput in;
    in.reading = test::ReadingWithTip({0, 0, 1e-3 - k * 1e-6}, -Vec3::UnitZ(), state.drill.free_length_m);
    d.t += 1e-3;
    in.reading.time_s = in.now_s = d.t;
    in.reading.seq = ++d.seq;
    in.X_W_hand = Pose{Vec3(1e-6 * k, 0, 0), Quat::Identity()};
    kwsim::test::AllocationCounter counter;
    SimStep(*model, in, &state, &d.out);
    allocations += counter.Count();
  }
  EXPECT_EQ(state.fsm, physics::DrillState::kPointLocked);
  std::printf("[alloc] slip, skid, select wire, fault + recovery, moving hand: %ld allocations (malloc counted: %s)\n",
              allocations, kwsim::test::AllocationCounter::CountsMalloc() ? "yes" : "no, ASan");
  EXPECT_EQ(allocations, 0);
}

TEST(SimAlloc, CounterSeesAnAllocation) {
  long count = 0;
  {
    kwsim::test::AllocationCounter counter;
    auto* p = new std::vector<int>(10);
    count = counter.Count();
    delete p;
  }
  EXPECT_GE(count, 1);
}

// Bullet and C code allocate through malloc: the guard sees those too.
TEST(SimAlloc, CounterSeesMallocCallocAndRealloc) {
  if (!kwsim::test::AllocationCounter::CountsMalloc()) GTEST_SKIP() << "AddressSanitizer owns malloc";
  long count = 0;
  {
    kwsim::test::AllocationCounter counter;
    void* volatile a = std::malloc(64);
    void* volatile b = std::calloc(4, 16);
    void* volatile c = std::realloc(nullptr, 32);
    count = counter.Count();
    std::free(a);
    std::free(b);
    std::free(c);
  }
  EXPECT_EQ(count, 3);
}

}  // namespace
}  // namespace kwsim::sim
