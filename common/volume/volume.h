// Bricked voxel volume of labelled tissue with density: the bone model the
// server drills into (erosion in the 1 kHz tick) and that the clients render
// (display surfaces, X-ray DRR). DESIGN section 5.
//
// Thread: one writer at a time; concurrent readers need their own copy or
// external synchronisation (the server hands edited bricks to its
// communication thread with CopyBrick into a preallocated buffer).
// Real-time safe: every const query, set_X_WV, CopyBrick and ErodeCapsule
// (noexcept, no allocation, no locks). Not real-time safe: the constructor,
// Set/SetBrick/DecodeBrickInto (they may allocate a brick), EncodeBrick and
// ContentHash (fine off-tick; the hash walks every brick).
//
// Frames: the volume frame V has its origin at the outer corner of voxel
// (0,0,0) and its axes along the voxel indices; voxel (i,j,k) covers
// [i,i+1)x[j,j+1)x[k,k+1) voxel sizes, so its centre is at ((i,j,k)+0.5)·h.
// X_WV is the pose of V in world; it changes when the (tracked) hand moves,
// so every query takes world points and transforms them once.
//
// Voxels: one uint16_t, label in the high 4 bits, density in mg/cc (g/cc in
// steps of 0.001, 0..4.095) in the low 12 bits, as VolumeChunk.data in the
// IDL. Air always has density 0, so "empty" has exactly one representation
// (value 0) and a missing brick equals a stored all-air brick.
//
// Bricks: kBrickEdge³ voxels; brick id = bx + nbx·(by + nby·bz); the brick
// table maps each id to a stored brick or -1 (all air, not stored). Bricks
// are stored on first non-air write and never dropped by erosion: a stored
// brick eroded to all air stays stored (erosion cannot allocate or free) and
// hashes, encodes and reads exactly like a missing one.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "common/math/spatial.h"

namespace kwsim::volume {

// Ordinals match the IDL's TissueLabel.
enum class Tissue : uint8_t {
  kAir = 0,
  kSoftTissue = 1,
  kCancellous = 2,
  kCortical = 3,
  kTendon = 4,
  kNerve = 5,
  kVessel = 6,
  kMetal = 7,  // e.g. discarded wires, implants in CT
};
inline constexpr int kTissueCount = 8;

// A set of labels: bit n stands for Tissue n.
using TissueMask = uint16_t;
constexpr TissueMask MaskOf(Tissue t) { return static_cast<TissueMask>(1u << static_cast<unsigned>(t)); }
inline constexpr TissueMask kBoneMask = MaskOf(Tissue::kCortical) | MaskOf(Tissue::kCancellous);
inline constexpr TissueMask kRiskMask = MaskOf(Tissue::kTendon) | MaskOf(Tissue::kNerve) | MaskOf(Tissue::kVessel);
// Every label but air: its surface is the skin.
inline constexpr TissueMask kAnyTissueMask = static_cast<TissueMask>(((1u << kTissueCount) - 1u) & ~1u);
constexpr bool InMask(TissueMask m, Tissue t) { return (m & MaskOf(t)) != 0; }

// "air", "soft_tissue", ...; "unknown" for out-of-range values.
const char* TissueName(Tissue t);

using Voxel = uint16_t;
inline constexpr uint16_t kMaxDensity_mgcc = 4095;

constexpr Tissue LabelOf(Voxel v) { return static_cast<Tissue>(v >> 12); }
constexpr uint16_t DensityOf_mgcc(Voxel v) { return static_cast<uint16_t>(v & 0x0FFFu); }
constexpr double DensityOf_gcc(Voxel v) { return 1e-3 * DensityOf_mgcc(v); }
// Packs a label and a density in mg/cc (clamped to 4095); air packs to 0.
constexpr Voxel PackVoxel(Tissue t, uint16_t density_mgcc) {
  if (t == Tissue::kAir) return 0;
  const uint16_t d = density_mgcc > kMaxDensity_mgcc ? kMaxDensity_mgcc : density_mgcc;
  return static_cast<Voxel>((static_cast<unsigned>(t) << 12) | d);
}
// Density rounded to the nearest mg/cc and clamped to [0, 4.095] g/cc;
// non-finite densities count as 0.
Voxel MakeVoxel(Tissue t, double density_gcc) noexcept;
// Labels 8..15 do not exist; a decoded or read voxel carrying one is corrupt.
constexpr bool IsValidVoxel(Voxel v) { return (v >> 12) < kTissueCount && (LabelOf(v) != Tissue::kAir || v == 0); }

inline constexpr int kBrickEdge = 8;
inline constexpr int kBrickVoxels = kBrickEdge * kBrickEdge * kBrickEdge;
inline constexpr size_t kBrickRawBytes = kBrickVoxels * sizeof(Voxel);
// Voxel offset inside a brick: x fastest.
constexpr int BrickVoxelOffset(int x, int y, int z) { return x + kBrickEdge * (y + kBrickEdge * z); }

// Caller-provided fixed-capacity list of brick ids, filled by ErodeCapsule
// without allocating. Ids are unique within the sink; when it is full further
// ids are dropped and overflowed() turns true (the caller must then treat the
// capsule's whole bounding box as edited).
class BrickIdSink {
 public:
  BrickIdSink(int32_t* storage, size_t capacity) noexcept : ids_(storage), capacity_(capacity) {}
  template <size_t N>
  explicit BrickIdSink(std::array<int32_t, N>& storage) noexcept : BrickIdSink(storage.data(), N) {}

  // True when id is (now) in the list.
  bool Add(int32_t id) noexcept {
    for (size_t i = 0; i < count_; ++i) {
      if (ids_[i] == id) return true;
    }
    if (count_ == capacity_) {
      overflowed_ = true;
      return false;
    }
    ids_[count_++] = id;
    return true;
  }
  void Clear() noexcept {
    count_ = 0;
    overflowed_ = false;
  }
  std::span<const int32_t> ids() const noexcept { return {ids_, count_}; }
  size_t size() const noexcept { return count_; }
  size_t capacity() const noexcept { return capacity_; }
  bool overflowed() const noexcept { return overflowed_; }

 private:
  int32_t* ids_;
  size_t capacity_;
  size_t count_ = 0;
  bool overflowed_ = false;
};

struct ErodeResult {
  int64_t voxels_removed = 0;
  double removed_m3 = 0.0;       // voxels_removed · h³
  double removed_mass_kg = 0.0;  // Σ density · h³ of the removed voxels
  bool sink_overflowed = false;  // some changed brick ids did not fit
};

// What a segment passes through, sampled every half voxel (both ends
// included) at the voxel containing each sample.
struct SegmentProbe {
  double max_density_gcc = 0.0;
  Tissue label_at_max = Tissue::kAir;
  TissueMask labels_seen = 0;
  // Fraction along p0→p1 of the first sample whose label is in the hit mask;
  // negative when none is.
  double first_hit_fraction = -1.0;
};

class Volume;

// "0x" + 16 lowercase hex digits: how content and brick hashes are written
// in JSON and text (a plain JSON number loses digits in jq and JavaScript).
std::string HexHash(uint64_t v);

// The content hash kept current brick by brick: per-brick hashes in a table,
// combined on demand (one multiply-xor per brick: ~25 µs for the default
// phantom instead of re-hashing 13 M voxels). Value() equals
// Volume::ContentHash() of a volume holding the same bricks; the algorithm is
// specified in docs/protocol.md. Thread: one at a time. Not real-time.
class ContentHasher {
 public:
  ContentHasher() = default;
  // Hashes every brick of `v` once.
  explicit ContentHasher(const Volume& v);
  // A volume of these dimensions, all air.
  ContentHasher(const Eigen::Vector3i& dims_vox, double voxel_size_m);
  // Brick `id` now hashes to `brick_hash`; false (no change) for a bad id.
  bool Update(int32_t id, uint64_t brick_hash) noexcept;
  uint64_t brick_hash(int32_t id) const noexcept { return brick_hashes_[static_cast<size_t>(id)]; }
  uint64_t Value() const noexcept;
  size_t brick_count() const noexcept { return brick_hashes_.size(); }

 private:
  Eigen::Vector3i dims_ = Eigen::Vector3i::Zero();
  double h_ = 0.0;
  std::vector<uint64_t> brick_hashes_;
};

class Volume {
 public:
  // All air. Throws std::invalid_argument naming the field when a dimension
  // is outside [1, 16384], the voxel count exceeds 2^34, the voxel size is
  // not finite in [1 µm, 1 m] or the pose is not finite.
  Volume(const Eigen::Vector3i& dims_vox, double voxel_size_m = 0.25e-3, const Pose& X_WV = {});

  const Eigen::Vector3i& dims_vox() const noexcept { return dims_; }
  const Eigen::Vector3i& brick_dims() const noexcept { return brick_dims_; }
  double voxel_size_m() const noexcept { return h_; }
  int32_t brick_count() const noexcept { return static_cast<int32_t>(table_.size()); }
  int32_t stored_brick_count() const noexcept { return static_cast<int32_t>(storage_.size() / kBrickVoxels); }
  // Extent of the grid in V: dims · h.
  Vec3 extent_m() const noexcept { return dims_.cast<double>() * h_; }

  const Pose& X_WV() const noexcept { return X_WV_; }
  // Real-time safe; the pose must be finite (not checked here).
  void set_X_WV(const Pose& X_WV) noexcept;
  Vec3 ToVolume(const Vec3& p_W) const noexcept { return X_VW_.Apply(p_W); }
  Vec3 ToWorld(const Vec3& p_V) const noexcept { return X_WV_.Apply(p_V); }
  Vec3 VoxelCentre_V(const Eigen::Vector3i& ijk) const noexcept { return (ijk.cast<double>().array() + 0.5).matrix() * h_; }

  bool InBounds(const Eigen::Vector3i& ijk) const noexcept {
    return (ijk.array() >= 0).all() && (ijk.array() < dims_.array()).all();
  }
  // Air outside the grid.
  Voxel Get(const Eigen::Vector3i& ijk) const noexcept;
  // Building only (may allocate a brick). Throws std::out_of_range outside
  // the grid and std::invalid_argument for an invalid voxel value.
  void Set(const Eigen::Vector3i& ijk, Voxel v);

  // Brick ids.
  int32_t BrickId(const Eigen::Vector3i& brick) const noexcept {
    return brick.x() + brick_dims_.x() * (brick.y() + brick_dims_.y() * brick.z());
  }
  Eigen::Vector3i BrickCoords(int32_t id) const noexcept;
  bool BrickStored(int32_t id) const noexcept { return table_[static_cast<size_t>(id)] >= 0; }
  // The 512 voxels of a brick (all zero for a missing one). Real-time safe.
  // Requires 0 <= id < brick_count().
  void CopyBrick(int32_t id, std::span<Voxel, kBrickVoxels> out) const noexcept;
  // Replaces a whole brick (building, decoding). All-air content into a
  // missing brick stores nothing. Throws std::out_of_range for a bad id and
  // std::invalid_argument for an invalid voxel or a non-air voxel outside the
  // grid (bricks on the far faces overhang it).
  void SetBrick(int32_t id, std::span<const Voxel, kBrickVoxels> voxels);
  // Reserve storage for this many stored bricks (avoids regrowth while
  // building); ShrinkToFit returns unused storage.
  void ReserveBricks(int32_t n);
  void ShrinkToFit();

  // ---- Queries (world points) -------------------------------------------
  // Label of the voxel containing the point; air outside the grid.
  Tissue LabelAt(const Vec3& p_W) const noexcept;
  // Density trilinearly interpolated between voxel centres; air (0) outside.
  double DensityAt_gcc(const Vec3& p_W) const noexcept;
  // Samples p0→p1 every h/2 (see SegmentProbe).
  SegmentProbe ProbeSegment(const Vec3& p0_W, const Vec3& p1_W, TissueMask hit_mask = kBoneMask) const noexcept;
  // Labels of all voxels whose centres lie inside the capsule (segment
  // p0–p1, radius r; a sphere when p0 == p1).
  TissueMask CapsuleLabels(const Vec3& p0_W, const Vec3& p1_W, double radius_m) const noexcept;
  // Whether a voxel with a label in `mask` has its centre inside the capsule
  // (stops at the first one).
  bool CapsuleTouches(const Vec3& p0_W, const Vec3& p1_W, double radius_m, TissueMask mask) const noexcept;
  int64_t CountInCapsule(const Vec3& p0_W, const Vec3& p1_W, double radius_m, TissueMask mask) const noexcept;
  // Depth of a point inside `mask`: distance from the point to the nearest
  // voxel centre whose label is not in `mask` (≤ h/2 more than the distance
  // to the voxelised surface), capped at max_search_m; 0 when the point's own
  // voxel is not in `mask`. Cost grows with (depth/h)³: keep max_search_m
  // to a few voxels inside the tick.
  double DepthInside_m(const Vec3& p_W, TissueMask mask, double max_search_m) const noexcept;

  // ---- Erosion (1 kHz tick) ---------------------------------------------
  // Turns every voxel whose centre lies inside the capsule and whose label is
  // in `erode_mask` into air, and adds the id of every brick it changed to
  // `sink`. The default mask erodes bone only: a wire pushes soft tissue,
  // tendons, nerves and vessels aside rather than coring them, so those stay
  // for display and risk checks (the server detects contact with them via
  // CapsuleTouches). Missing bricks are air and stay missing.
  // Cost ∝ rows crossed + voxels inside: a few µs for a 1 mm wire advancing
  // 0.05 mm per tick at h = 0.25 mm.
  ErodeResult ErodeCapsule(const Vec3& p0_W, const Vec3& p1_W, double radius_m, TissueMask erode_mask,
                           BrickIdSink& sink) noexcept;

  // ---- Hash, network encoding, memory -----------------------------------
  // 64-bit content hash over dims, voxel size and every voxel in canonical
  // order (brick id order, x fastest inside a brick); missing bricks hash as
  // air. Equal volumes give equal hashes whatever the storage order.
  uint64_t ContentHash() const;
  // Hash of one brick's voxels (VolumeChunk.brick_hash).
  uint64_t BrickHash(int32_t id) const noexcept;
  static uint64_t HashBrickVoxels(std::span<const Voxel, kBrickVoxels> voxels) noexcept;

  // zstd frame of the brick's 512 voxels as little-endian uint16 (a missing
  // brick encodes as all air). Throws std::out_of_range for a bad id.
  std::vector<uint8_t> EncodeBrick(int32_t id) const;
  static std::vector<uint8_t> EncodeBrickVoxels(std::span<const Voxel, kBrickVoxels> voxels);
  // Inverse of EncodeBrick. Throws std::runtime_error naming the brick id and
  // the byte count when the bytes are not one zstd frame of exactly
  // kBrickRawBytes or hold an invalid voxel; the brick is unchanged then.
  void DecodeBrickInto(int32_t id, std::span<const uint8_t> bytes);

  // Bytes held: voxel storage capacity plus the brick table.
  size_t StoredBytes() const noexcept;

  // A stored brick's 512 voxels (BrickVoxelOffset order), or nullptr for a
  // missing (all-air) one: for readers that walk a brick at a time (the
  // DRR). Valid until the volume is changed. Requires 0 <= id < brick_count().
  const Voxel* BrickData(int32_t id) const noexcept {
    const int32_t slot = table_[static_cast<size_t>(id)];
    return slot < 0 ? nullptr : storage_.data() + static_cast<size_t>(slot) * kBrickVoxels;
  }

 private:
  Voxel* AllocateBrick(int32_t id);
  Voxel GetUnchecked(int x, int y, int z) const noexcept;

  Eigen::Vector3i dims_;
  Eigen::Vector3i brick_dims_;
  double h_;
  Pose X_WV_;
  Pose X_VW_;
  std::vector<int32_t> table_;
  std::vector<Voxel> storage_;
};

}  // namespace kwsim::volume
