// An edited brick as the servo hands it on (to the DDS publisher and the
// bone collider's mesher): a copy of its voxels after the tick's erosion.
#pragma once

#include <array>
#include <cstdint>

#include "common/volume/volume.h"

namespace kwsim::server {

struct BrickMessage {
  int32_t id = 0;
  uint64_t edit_seq = 0;         // the servo's batch number (one per eroding tick)
  double sim_time_s = 0.0;
  double batch_removed_m3 = 0.0; // bone the batch removed, on its last brick only (0 on the others)
  std::array<volume::Voxel, volume::kBrickVoxels> voxels;
};

}  // namespace kwsim::server
