// ContactWorld::Step, SetMeshPose and Reset allocate nothing, from the first
// Step after construction on: free-space shortcut, approach, pressing,
// sliding, yawing, lifting off, re-touching elsewhere, a moving second mesh
// and a Reset — more than 1000 steps. Counted through a replaced global
// operator new and Bullet's own allocator hook (Bullet allocates through
// btAlignedAlloc → malloc, which operator new would not see). A binary of its
// own because it replaces operator new.
#include <LinearMath/btAlignedAllocator.h>
#include <gtest/gtest.h>

#include <atomic>

#include "tests/support/alloc_counter.h"
#include <cstdlib>
#include <new>
#include <numbers>
#include <string>

#include "server/contact/contact_world.h"
#include "tests/server/contact/contact_test_util.h"

namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_bullet_calls{0};

void* CountingBulletAlloc(size_t size) {
  if (g_counting.load(std::memory_order_relaxed)) g_bullet_calls.fetch_add(1, std::memory_order_relaxed);
  return std::malloc(size);
}
void BulletFree(void* p) { std::free(p); }
}  // namespace


namespace kwsim::contact {
namespace {

using testing::Drive;
using testing::Hold;
using testing::MakePlane;
using testing::WireTiltedDown;

// Allocations (operator new + Bullet) made while fn runs.
template <class Fn>
long CountAllocations(Fn&& fn) {
  const long bullet_before = g_bullet_calls.load();
  long new_calls = 0;
  g_counting = true;
  {
    kwsim::test::AllocationCounter counter;
    fn();
    new_calls = counter.Count();
  }
  g_counting = false;
  return new_calls + g_bullet_calls.load() - bullet_before;
}

TEST(ContactNoAlloc, StepAllocatesNothingFromTheFirstTick) {
  btAlignedAllocSetCustom(&CountingBulletAlloc, &BulletFree);
  // The hook sees Bullet's allocations at all (a sanity check of the test).
  g_counting = true;
  void* probe = btAlignedAlloc(64, 16);
  g_counting = false;
  btAlignedFree(probe);
  ASSERT_EQ(g_bullet_calls.load(), 1);

  const ContactModel model;  // friction 0.2, internal-edge correction on
  ContactWorld w(model, 0.06, 0.8e-3);
  const int plane = w.AddMesh(MakePlane(-0.1, 0.3, -0.2, 0.2, 40), Pose{}, "plane");
  const int bump = w.AddMesh(MakePlane(-0.01, 0.01, -0.01, 0.01, 2), Pose{Vec3(0.5, 0.5, 0.0), Quat::Identity()}, "bump");

  const double beta = std::numbers::pi / 6;
  const double h_touch = (0.059 - 0.4e-3) * std::sin(beta) + 0.4e-3;
  const Quat q = WireTiltedDown(beta);
  const Pose far{Vec3(0, 0, 0.2), q};
  const Pose above{Vec3(0, 0, h_touch + 0.003), q};
  const Pose pressed{Vec3(0, 0, h_touch - 1e-3), q};
  const Pose slid{Vec3(0.1, 0.0, h_touch - 1e-3), q};
  const Pose yawed{slid.p_m, QuatFromRotationVector(Vec3(0, 0, 0.5)) * q};
  const Pose lifted{Vec3(0.1, 0.0, h_touch + 0.01), yawed.q};
  const Pose elsewhere{Vec3(-0.05, 0.1, h_touch - 0.5e-3), q};
  int steps = 0;
  const auto count = [&](const ContactOutput&) { ++steps; };
  std::vector<ContactOutput> outs;
  outs.reserve(4000);  // the test's own buffer, sized before counting

  std::string phase;
  long total = 0;
  auto run = [&](const char* name, auto&& fn) {
    phase = name;
    const long n = CountAllocations(fn);
    EXPECT_EQ(n, 0) << "phase " << name;
    total += n;
  };
  w.Reset(far);
  run("free space", [&] { Drive(w, far, above, 100, 1e-3, &outs); });
  run("touch and press", [&] { Drive(w, above, pressed, 100, 1e-3, &outs); Hold(w, pressed, 100); });
  run("slide 0.5 m/s", [&] { Drive(w, pressed, slid, 200, 1e-3, &outs); });
  run("yaw", [&] { Drive(w, slid, yawed, 100, 1e-3, &outs); });
  run("lift off", [&] { Drive(w, yawed, lifted, 50, 1e-3, &outs); Hold(w, lifted, 50); });
  run("press elsewhere", [&] { Drive(w, lifted, elsewhere, 150, 1e-3, &outs); Hold(w, elsewhere, 100); });
  run("meshes move", [&] {
    w.SetMeshPose(bump, Pose{Vec3(-0.05, 0.1, 0.5e-3), Quat::Identity()});  // jumps (far), then creeps in
    w.SetMeshPose(plane, Pose{Vec3(0, 0, 0.3e-3), Quat::Identity()});
    Hold(w, elsewhere, 200);
    w.SetMeshPose(bump, Pose{Vec3(0.5, 0.5, 0.0), Quat::Identity()});
    Hold(w, elsewhere, 200);
  });
  // A re-meshed plane built off the servo (here, before counting), swapped
  // in while pressed on it: the tick that swaps and the ticks after
  // allocate nothing, and the old geometry comes back to be freed later.
  MeshGeometryPtr lowered = BuildMeshGeometry(model, ViewOf(MakePlane(-0.1, 0.3, -0.2, 0.2, 20)), "plane");
  MeshGeometryPtr old;
  run("swap geometry while pressed", [&] {
    old = w.SwapMeshGeometry(plane, std::move(lowered));
    Hold(w, elsewhere, 100);
    lowered = w.SwapMeshGeometry(plane, std::move(old));  // and back
    Hold(w, elsewhere, 100);
  });
  EXPECT_TRUE(lowered != nullptr);
  run("reset", [&] { w.Reset(far); Drive(w, far, above, 50, 1e-3, &outs); });
  for (const auto& o : outs) count(o);
  EXPECT_GE(steps + 1100, 1200);  // outs holds the driven ticks; holds add 1100
  EXPECT_EQ(total, 0);
  // The run did touch: the press phases were in contact.
  EXPECT_TRUE(outs[250].in_contact);
}

}  // namespace
}  // namespace kwsim::contact
