// The bone collider's mesher thread: the Free state's Bullet bone meshes
// follow the drilled bores (sim/bone_collider.h) without the servo ever
// meshing or building a BVH.
//
// The servo forwards each edited brick (a copy of its voxels) to Bricks();
// this thread (at nice 19: background work that yields to everything else
// on the machine) applies them to its own copy of the volume, re-extracts
// the chunks they touch at most every min_interval, builds the contact
// geometry (PrepareMesh + BVH) and offers it in one ColliderSwap; the servo
// takes it between two ticks (ContactWorld::SwapMeshGeometry, O(1), no
// allocation) and hands the replaced geometry back, which is freed here.
//
// Thread: Start/Stop/Restart from the thread that owns the servo, with the
// servo not ticking for Start and Restart (the volume is copied). Bricks()
// producer, TakeSwap and GiveBack: the servo thread only (RT-safe).
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <thread>

#include "common/rt/spsc_queue.h"
#include "server/app/brick_message.h"
#include "server/contact/contact_world.h"
#include "server/sim/sim.h"

namespace kwsim::server {

// Both meshes of one rebuild; base null when it did not change.
struct ColliderSwap {
  contact::MeshGeometry* base = nullptr;
  contact::MeshGeometry* bores = nullptr;
  uint64_t generation = 0;  // the volume it was built from (see Restart)
};

// An edited brick for the mesher, stamped with the volume it belongs to.
struct MesherBrick {
  uint64_t generation = 0;
  BrickMessage brick;
};

struct BoneMesherStats {
  uint64_t rebuilds = 0;       // swaps offered
  uint64_t base_rebuilds = 0;  // of which also the base
  uint64_t bricks = 0;         // edited bricks applied
  uint64_t bricks_dropped = 0; // the queue was full (the next rebuild of that chunk catches up only if edited again)
  double last_rebuild_ms = 0;  // extraction + geometry of the last one
  size_t fine_chunks = 0;
};

class BoneMesherThread {
 public:
  explicit BoneMesherThread(const sim::SimModel& model,
                            std::chrono::milliseconds min_interval = std::chrono::milliseconds(200));
  ~BoneMesherThread();
  BoneMesherThread(const BoneMesherThread&) = delete;
  BoneMesherThread& operator=(const BoneMesherThread&) = delete;

  // Copies `volume` (as the servo's state has it now) and starts the thread
  // (or, running, makes it start over from that copy).
  void Start(const volume::Volume& volume);
  // Without waiting (the servo is paused for a RESET): the thread starts
  // over from `source`, which it copies itself; `source` must stay unchanged
  // and alive (the model's pristine volume). Whatever was queued or built
  // for the volume before is dropped.
  void Restart(const volume::Volume* source);
  // Stops the thread; geometry still queued either way is freed.
  void Stop();

  // RT (servo thread).
  void PushBrick(const BrickMessage& b) noexcept {
    scratch_.generation = generation_.load(std::memory_order_acquire);
    scratch_.brick = b;
    bricks_.TryPush(scratch_);
  }
  // A swap built from the current volume; one built before a Restart is
  // handed back (false).
  bool TakeSwap(ColliderSwap* out) noexcept {
    if (!swaps_.TryPop(out)) return false;
    if (out->generation == generation_.load(std::memory_order_acquire)) return true;
    GiveBack(out->base);
    GiveBack(out->bores);
    return false;
  }
  void GiveBack(contact::MeshGeometry* g) noexcept {
    if (g) returned_.TryPush(g);  // room by construction: see Run
  }

  // Any thread, approximately current.
  BoneMesherStats stats() const;

 private:
  void Run();
  void FreeReturned();

  const sim::SimModel& model_;
  std::chrono::milliseconds min_interval_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  // What the thread starts over from next (one of the two), under mutex_.
  std::mutex mutex_;
  std::unique_ptr<volume::Volume> pending_copy_;
  const volume::Volume* pending_source_ = nullptr;
  uint64_t pending_generation_ = 0;
  std::atomic<uint64_t> generation_{0};
  MesherBrick scratch_;  // servo thread only
  SpscQueue<MesherBrick, 1024> bricks_;
  SpscQueue<ColliderSwap, 2> swaps_;
  SpscQueue<contact::MeshGeometry*, 8> returned_;
  std::atomic<uint64_t> rebuilds_{0}, base_rebuilds_{0}, bricks_applied_{0};
  std::atomic<double> last_rebuild_ms_{0.0};
  std::atomic<size_t> fine_chunks_{0};
};

}  // namespace kwsim::server
