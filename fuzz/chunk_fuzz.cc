// Fuzz target: the client library's chunk decoding. SessionMirror applies a
// VolumeChunk in its private ApplyChunk, reached only through Poll() on live
// DDS readers (its constructor takes a Participant), so this target drives
// the same steps on a volume of fixed size instead:
// - the input as a VolumeChunk sample's CDR bytes (common/dds/cdr.h, as
//   kwsim-record stores them): brick id bound, Volume::DecodeBrickInto,
//   BrickHash against brick_hash, ContentHasher::Update;
// - the raw input as one brick's zstd bytes, into a brick inside the grid
//   and into the corner brick that overhangs all three far faces.
// A refused brick must throw std::runtime_error and leave the volume as it
// was; a decoded one must hold valid voxels, encode back to the same voxels
// and keep the incremental hash equal to the full ContentHash.
#include <array>
#include <exception>
#include <stdexcept>
#include <string_view>

#include "common/dds/cdr.h"
#include "common/volume/volume.h"
#include "fuzz/fuzz_util.h"

namespace kwsim::fuzz {
namespace {

constexpr const char* kTarget = "chunk";
// 20 voxels: two whole bricks and one overhanging by 4 along each axis; 27 bricks.
const Eigen::Vector3i kDims(20, 20, 20);
constexpr double kVoxel_m = 0.25e-3;

// Decodes `bytes` into brick `id`; true when accepted. Checks the invariants either way.
bool DecodeInto(volume::Volume& v, volume::ContentHasher& hasher, int32_t id, std::span<const uint8_t> bytes) {
  std::array<volume::Voxel, volume::kBrickVoxels> before{}, after{};
  v.CopyBrick(id, before);
  const uint64_t hash_before = v.ContentHash();
  try {
    v.DecodeBrickInto(id, bytes);
  } catch (const std::runtime_error& e) {
    NoteRejection(kTarget, e.what());
    KWSIM_FUZZ_CHECK(kTarget, std::string_view(e.what()).starts_with("Volume::DecodeBrickInto: brick "));
    v.CopyBrick(id, after);
    KWSIM_FUZZ_CHECK(kTarget, before == after);  // documented: the brick is unchanged
    KWSIM_FUZZ_CHECK(kTarget, v.ContentHash() == hash_before);
    return false;
  }
  v.CopyBrick(id, after);
  for (const volume::Voxel x : after) KWSIM_FUZZ_CHECK(kTarget, volume::IsValidVoxel(x));
  // What the server would send for this brick decodes to the same voxels.
  volume::Volume copy(kDims, kVoxel_m);
  copy.DecodeBrickInto(id, v.EncodeBrick(id));
  std::array<volume::Voxel, volume::kBrickVoxels> again{};
  copy.CopyBrick(id, again);
  KWSIM_FUZZ_CHECK(kTarget, again == after);
  KWSIM_FUZZ_CHECK(kTarget, volume::Volume::HashBrickVoxels(after) == v.BrickHash(id));
  KWSIM_FUZZ_CHECK(kTarget, hasher.Update(id, v.BrickHash(id)));
  KWSIM_FUZZ_CHECK(kTarget, hasher.Value() == v.ContentHash());
  return true;
}

}  // namespace

Outcome FuzzChunk(std::span<const uint8_t> data) {
  bool accepted = false;
  {
    // The mirror's path for one VolumeChunk sample.
    dds::DecodedSample<kwsim_VolumeChunk> chunk;
    if (chunk.Decode(data).empty()) {
      const kwsim_VolumeChunk& c = chunk.get();
      volume::Volume v(kDims, kVoxel_m);
      volume::ContentHasher hasher(kDims, kVoxel_m);
      KWSIM_FUZZ_CHECK(kTarget, hasher.Value() == v.ContentHash());
      const auto id = static_cast<int32_t>(c.brick_id);
      if (id >= 0 && id < v.brick_count()) {
        const std::span<const uint8_t> bytes(c.data._buffer, c.data._length);
        accepted = DecodeInto(v, hasher, id, bytes) && v.BrickHash(id) == c.brick_hash;
      }
    }
  }
  // The raw input as brick bytes: an inner brick and the overhanging corner.
  volume::Volume v(kDims, kVoxel_m);
  volume::ContentHasher hasher(kDims, kVoxel_m);
  accepted |= DecodeInto(v, hasher, 0, data);
  DecodeInto(v, hasher, v.brick_count() - 1, data);
  return accepted ? Outcome::kAccepted : Outcome::kRejected;
}

}  // namespace kwsim::fuzz

KWSIM_FUZZ_ENTRY(kwsim::fuzz::FuzzChunk)
