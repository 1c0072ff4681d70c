#include "server/app/bone_mesher.h"

#include <sys/resource.h>

#include <cstdio>
#include <exception>

#include "common/rt/thread_priority.h"
#include "server/sim/bone_collider.h"

namespace kwsim::server {

BoneMesherThread::BoneMesherThread(const sim::SimModel& model, std::chrono::milliseconds min_interval)
    : model_(model), min_interval_(min_interval) {}

BoneMesherThread::~BoneMesherThread() { Stop(); }

void BoneMesherThread::Start(const volume::Volume& volume) {
  auto copy = std::make_unique<volume::Volume>(volume);
  {
    std::lock_guard lock(mutex_);
    pending_copy_ = std::move(copy);
    pending_source_ = nullptr;
    pending_generation_ = generation_.load() + 1;
    generation_.store(pending_generation_, std::memory_order_release);
  }
  if (!thread_.joinable()) {
    stop_ = false;
    thread_ = std::thread([this] { Run(); });
  }
}

void BoneMesherThread::Restart(const volume::Volume* source) {
  std::lock_guard lock(mutex_);
  pending_copy_.reset();
  pending_source_ = source;
  pending_generation_ = generation_.load() + 1;
  generation_.store(pending_generation_, std::memory_order_release);
}

void BoneMesherThread::Stop() {
  if (!thread_.joinable()) return;
  stop_ = true;
  thread_.join();
  // What is left in the queues belongs to the attempt that ended.
  MesherBrick b;
  while (bricks_.TryPop(&b)) {
  }
  ColliderSwap sw;
  while (swaps_.TryPop(&sw)) {
    contact::MeshGeometryDeleter{}(sw.base);
    contact::MeshGeometryDeleter{}(sw.bores);
  }
  FreeReturned();
  std::lock_guard lock(mutex_);
  pending_copy_.reset();
  pending_source_ = nullptr;
}

void BoneMesherThread::FreeReturned() {
  contact::MeshGeometry* g = nullptr;
  while (returned_.TryPop(&g)) contact::MeshGeometryDeleter{}(g);
}

BoneMesherStats BoneMesherThread::stats() const {
  BoneMesherStats s;
  s.rebuilds = rebuilds_.load();
  s.base_rebuilds = base_rebuilds_.load();
  s.bricks = bricks_applied_.load();
  s.bricks_dropped = bricks_.dropped();
  s.last_rebuild_ms = last_rebuild_ms_.load();
  s.fine_chunks = fine_chunks_.load();
  return s;
}

void BoneMesherThread::Run() {
  // Background work: it yields to every other thread on the machine (the
  // servo's helpers, a remote device's process, the clients), whatever the
  // servo was granted; the collider is then late, never the samples.
  setpriority(PRIO_PROCESS, static_cast<id_t>(rt::CurrentThreadId()), 19);
  std::unique_ptr<sim::BoneColliderMesher> mesher;
  uint64_t generation = 0;
  auto last = std::chrono::steady_clock::now() - min_interval_;
  while (!stop_.load(std::memory_order_relaxed)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    FreeReturned();
    // Start over when asked (a RESET, a new attempt): the copy is made here,
    // not while the servo waits.
    {
      std::unique_ptr<volume::Volume> copy;
      const volume::Volume* source = nullptr;
      uint64_t g = 0;
      {
        std::lock_guard lock(mutex_);
        if (pending_copy_ || pending_source_) {
          copy = std::move(pending_copy_);
          source = pending_source_;
          pending_source_ = nullptr;
          g = pending_generation_;
        }
      }
      if (copy || source) {
        mesher.reset();
        generation = g;
        if (!model_.bone_meshes.empty())
          mesher = std::make_unique<sim::BoneColliderMesher>(copy ? *copy : *source, model_.bone_meshes[0]);
      }
    }
    MesherBrick b;
    while (bricks_.TryPop(&b)) {
      if (b.generation != generation || !mesher) continue;  // the volume before a restart, or no bone
      try {
        mesher->SetBrick(b.brick.id, b.brick.voxels);
        bricks_applied_.fetch_add(1, std::memory_order_relaxed);
      } catch (const std::exception& e) {
        std::fprintf(stderr, "kwsim-server: bone collider: brick %d: %s\n", b.brick.id, e.what());
      }
    }
    // One swap in flight at a time, and the servo's returns drained first:
    // the returned queue (8) can then never be full when the servo gives
    // back the two geometries of a swap.
    const auto now = std::chrono::steady_clock::now();
    if (!mesher || !mesher->dirty() || now - last < min_interval_ || !swaps_.empty() || !returned_.empty()) continue;
    last = now;
    try {
      const sim::BoneColliderUpdate u = mesher->Rebuild();
      ColliderSwap sw;
      sw.generation = generation;
      contact::MeshGeometryPtr bores = contact::BuildMeshGeometry(model_.contact, contact::ViewOf(u.bores), "bores");
      contact::MeshGeometryPtr base;
      if (u.base_changed) base = contact::BuildMeshGeometry(model_.contact, contact::ViewOf(u.base), "bone_0");
      sw.bores = bores.release();
      sw.base = base.release();
      last_rebuild_ms_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - now).count();
      fine_chunks_ = u.fine_chunks;
      if (!swaps_.TryPush(sw)) {  // cannot happen: checked empty above
        contact::MeshGeometryDeleter{}(sw.base);
        contact::MeshGeometryDeleter{}(sw.bores);
        continue;
      }
      rebuilds_.fetch_add(1, std::memory_order_relaxed);
      if (sw.base) base_rebuilds_.fetch_add(1, std::memory_order_relaxed);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "kwsim-server: bone collider rebuild failed (the Free state keeps the last one): %s\n",
                   e.what());
    }
  }
}

}  // namespace kwsim::server
