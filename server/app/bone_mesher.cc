#include "server/app/bone_mesher.h"

#include <cstdio>
#include <exception>

#include "server/sim/bone_collider.h"

namespace kwsim::server {

BoneMesherThread::BoneMesherThread(const sim::SimModel& model, std::chrono::milliseconds min_interval)
    : model_(model), min_interval_(min_interval) {}

BoneMesherThread::~BoneMesherThread() { Stop(); }

void BoneMesherThread::Start(const volume::Volume& volume) {
  Stop();
  stop_ = false;
  auto copy = std::make_unique<volume::Volume>(volume);
  thread_ = std::thread([this, v = std::move(copy)]() mutable { Run(std::move(v)); });
}

void BoneMesherThread::Stop() {
  if (!thread_.joinable()) return;
  stop_ = true;
  thread_.join();
  // What is left in the queues belongs to the attempt that ended.
  BrickMessage b;
  while (bricks_.TryPop(&b)) {
  }
  ColliderSwap sw;
  while (swaps_.TryPop(&sw)) {
    contact::MeshGeometryDeleter{}(sw.base);
    contact::MeshGeometryDeleter{}(sw.bores);
  }
  FreeReturned();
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

void BoneMesherThread::Run(std::unique_ptr<volume::Volume> volume) {
  if (model_.bone_meshes.empty()) return;  // no bone: nothing to follow
  sim::BoneColliderMesher mesher(*volume, model_.bone_meshes[0]);
  volume.reset();
  auto last = std::chrono::steady_clock::now() - min_interval_;
  while (!stop_.load(std::memory_order_relaxed)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    FreeReturned();
    BrickMessage b;
    while (bricks_.TryPop(&b)) {
      try {
        mesher.SetBrick(b.id, b.voxels);
        bricks_applied_.fetch_add(1, std::memory_order_relaxed);
      } catch (const std::exception& e) {
        std::fprintf(stderr, "kwsim-server: bone collider: brick %d: %s\n", b.id, e.what());
      }
    }
    // One swap in flight at a time, and the servo's returns drained first:
    // the returned queue (8) can then never be full when the servo gives
    // back the two geometries of a swap.
    const auto now = std::chrono::steady_clock::now();
    if (!mesher.dirty() || now - last < min_interval_ || !swaps_.empty() || !returned_.empty()) continue;
    last = now;
    try {
      const sim::BoneColliderUpdate u = mesher.Rebuild();
      ColliderSwap sw;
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
