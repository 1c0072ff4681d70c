// docs/protocol.md is the wire contract: a third party must be able to
// rebuild the volume and its content hash from that page and the IDL alone.
// This test does exactly that against a real kwsim-server, without
// common/volume: the hash constants come from the page's `hash-constants`
// block, the bricks are decoded with libzstd directly, and the hashing is
// the page's algorithm written out here.
#include <gtest/gtest.h>
#include <signal.h>
#include <zstd.h>

#include <algorithm>
#include <array>
#include <bit>
#include <chrono>
#include <cinttypes>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "common/dds/endpoint.h"
#include "tests/server/app/server_fixture.h"
#include "tests/support/subprocess.h"

namespace kwsim {
namespace {

using namespace std::chrono_literals;

constexpr size_t kBrickEdge = 8;
constexpr size_t kBrickVoxels = kBrickEdge * kBrickEdge * kBrickEdge;
constexpr size_t kBrickRawBytes = kBrickVoxels * 2;
using Brick = std::array<uint16_t, kBrickVoxels>;

std::string Hex(uint64_t v) {
  char buf[24];
  std::snprintf(buf, sizeof buf, "0x%016" PRIx64, v);
  return buf;
}

std::string Trim(const std::string& s) {
  const size_t b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  const size_t e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

// "0x" followed by 1..16 hex digits, nothing else.
std::optional<uint64_t> ParseHex(const std::string& s) {
  if (s.size() < 3 || s.size() > 18 || s[0] != '0' || (s[1] != 'x' && s[1] != 'X')) return std::nullopt;
  uint64_t v = 0;
  for (size_t i = 2; i < s.size(); ++i) {
    const char c = s[i];
    unsigned d = 0;
    if (c >= '0' && c <= '9') d = static_cast<unsigned>(c - '0');
    else if (c >= 'a' && c <= 'f') d = static_cast<unsigned>(c - 'a') + 10u;
    else if (c >= 'A' && c <= 'F') d = static_cast<unsigned>(c - 'A') + 10u;
    else return std::nullopt;
    v = (v << 4) | d;
  }
  return v;
}

struct HashConstants {
  uint64_t seed = 0;
  uint64_t step_multiplier = 0;
  uint64_t avalanche_multiplier_1 = 0;
  uint64_t avalanche_multiplier_2 = 0;
};

// Reads the fenced block that starts with ```hash-constants: one
// `name = 0xHEX` per line, exactly the four names. Returns an empty string
// on success, else what is wrong.
std::string ParseHashConstants(const std::string& doc, HashConstants* out) {
  std::istringstream in(doc);
  std::string line;
  bool in_block = false;
  bool closed = false;
  int line_no = 0;
  int block_line = 0;
  std::map<std::string, uint64_t> values;
  while (std::getline(in, line)) {
    ++line_no;
    const std::string t = Trim(line);
    if (!in_block) {
      if (t == "```hash-constants") {
        in_block = true;
        block_line = line_no;
      }
      continue;
    }
    if (t.rfind("```", 0) == 0) {
      closed = true;
      break;
    }
    if (t.empty()) continue;
    const size_t eq = t.find('=');
    if (eq == std::string::npos) return "line " + std::to_string(line_no) + ": expected `name = 0xHEX`, got '" + t + "'";
    const std::string name = Trim(t.substr(0, eq));
    const std::string value = Trim(t.substr(eq + 1));
    const auto v = ParseHex(value);
    if (!v) return "line " + std::to_string(line_no) + ": '" + name + "' has value '" + value + "', expected 0x and 1-16 hex digits";
    if (!values.emplace(name, *v).second) return "line " + std::to_string(line_no) + ": '" + name + "' given twice";
  }
  if (!in_block) return "no fenced block starting with ```hash-constants";
  if (!closed) return "the ```hash-constants block opened at line " + std::to_string(block_line) + " is never closed";
  struct Field {
    const char* name;
    uint64_t* dst;
  };
  const Field fields[] = {{"seed", &out->seed},
                          {"step_multiplier", &out->step_multiplier},
                          {"avalanche_multiplier_1", &out->avalanche_multiplier_1},
                          {"avalanche_multiplier_2", &out->avalanche_multiplier_2}};
  for (const auto& f : fields) {
    const auto it = values.find(f.name);
    if (it == values.end()) return "the hash-constants block (line " + std::to_string(block_line) + ") has no '" + f.name + "'";
    *f.dst = it->second;
    values.erase(it);
  }
  if (!values.empty()) return "the hash-constants block has an unknown name '" + values.begin()->first + "'";
  return "";
}

// The content hash as docs/protocol.md specifies it.
class DocHash {
 public:
  explicit DocHash(const HashConstants& k) : k_(k) {}

  uint64_t Step(uint64_t h, uint64_t w) const {
    h ^= w;
    h *= k_.step_multiplier;
    h ^= h >> 32;
    return h;
  }
  uint64_t Avalanche(uint64_t x) const {
    x ^= x >> 30;
    x *= k_.avalanche_multiplier_1;
    x ^= x >> 27;
    x *= k_.avalanche_multiplier_2;
    x ^= x >> 31;
    return x;
  }
  uint64_t BrickHash(const Brick& v) const {
    uint64_t h = k_.seed;
    for (size_t i = 0; i < kBrickVoxels; i += 4) {
      const uint64_t w = static_cast<uint64_t>(v[i]) | (static_cast<uint64_t>(v[i + 1]) << 16) |
                         (static_cast<uint64_t>(v[i + 2]) << 32) | (static_cast<uint64_t>(v[i + 3]) << 48);
      h = Step(h, w);
    }
    return Avalanche(h);
  }
  // brick_hashes: one per brick id, in id order (air bricks hashed as zeros).
  uint64_t VolumeHash(const std::array<uint32_t, 3>& dims, double voxel_size_m,
                      const std::vector<uint64_t>& brick_hashes) const {
    uint64_t h = k_.seed;
    h = Step(h, static_cast<uint64_t>(dims[0]) | (static_cast<uint64_t>(dims[1]) << 32));
    h = Step(h, static_cast<uint64_t>(dims[2]));
    h = Step(h, std::bit_cast<uint64_t>(voxel_size_m));
    for (const uint64_t b : brick_hashes) h = Step(h, b);
    return Avalanche(h);
  }

 private:
  HashConstants k_;
};

// One VolumeChunk's data: exactly one zstd frame of 1024 bytes, 512
// little-endian uint16 voxels. Empty string on success.
std::string DecodeChunk(const kwsim_VolumeChunk& c, Brick* out) {
  const std::string where = "brick " + std::to_string(c.brick_id) + ": ";
  if (c.raw_bytes != kBrickRawBytes) return where + "raw_bytes " + std::to_string(c.raw_bytes) + ", expected 1024";
  if (c.compression != kwsim_COMPRESSION_ZSTD) return where + "compression is not COMPRESSION_ZSTD";
  if (c.data._length == 0 || c.data._buffer == nullptr) return where + "no data";
  const size_t frame = ZSTD_findFrameCompressedSize(c.data._buffer, c.data._length);
  if (ZSTD_isError(frame)) return where + "not a zstd frame (" + ZSTD_getErrorName(frame) + ")";
  if (frame != c.data._length)
    return where + std::to_string(c.data._length - frame) + " bytes after the first zstd frame";
  std::array<uint8_t, kBrickRawBytes> raw{};
  const size_t n = ZSTD_decompress(raw.data(), raw.size(), c.data._buffer, c.data._length);
  if (ZSTD_isError(n)) return where + "zstd: " + ZSTD_getErrorName(n);
  if (n != kBrickRawBytes) return where + "decompressed to " + std::to_string(n) + " bytes, expected 1024";
  for (size_t i = 0; i < kBrickVoxels; ++i)
    (*out)[i] = static_cast<uint16_t>(raw[2 * i] | (static_cast<unsigned>(raw[2 * i + 1]) << 8));
  return "";
}

// What the test needs of a Scene (the sample's sequences are on loan).
struct SceneInfo {
  bool have = false;
  uint16_t schema_version = 0;
  uint64_t session_id = 0;
  uint32_t attempt_id = 0;
  std::array<uint32_t, 3> dims{};
  double voxel_size_m = 0.0;
  uint16_t brick_edge = 0;
  std::array<uint32_t, 3> brick_dims{};
  uint32_t stored_bricks = 0;
};

struct KeptChunk {
  uint32_t attempt_id = 0;
  uint64_t edit_seq = 0;
  Brick voxels{};
};

class ProtocolHash : public test::ServerFixture {};

TEST_F(ProtocolHash, VolumeHashRecomputedFromTheProtocolPageMatchesTheServer) {
  // The constants, from the page only.
  const std::string doc_path = KWSIM_SOURCE_DIR "/docs/protocol.md";
  std::ifstream doc_in(doc_path);
  ASSERT_TRUE(doc_in.good()) << "cannot read " << doc_path;
  std::ostringstream doc;
  doc << doc_in.rdbuf();
  HashConstants k;
  const std::string parse_error = ParseHashConstants(doc.str(), &k);
  ASSERT_TRUE(parse_error.empty()) << doc_path << ": " << parse_error;
  const DocHash hash(k);
  const uint64_t air_hash = hash.BrickHash(Brick{});

  // A finished run with holes drilled, still serving DDS.
  test::Subprocess server(
      {test::BinPath("kwsim-server"), "--scenario", scenario_, "--clock", "virtual", "--linger", "60"});
  ASSERT_TRUE(server.WaitForLine("serving DDS", 150s)) << server.output();

  dds::Participant p({domain_, "", "hash-test"});
  dds::Reader<kwsim_Scene> scene_r(p);
  dds::Reader<kwsim_VolumeChunk> chunk_r(p);
  dds::Reader<kwsim_ServerStatus> status_r(p);

  SceneInfo scene;
  std::map<uint32_t, KeptChunk> chunks;  // newest chunk per brick id, any attempt
  kwsim_ServerStatus status{};
  bool have_status = false;
  size_t chunks_received = 0;
  size_t decode_errors = 0;
  size_t brick_hash_mismatches = 0;
  std::string first_decode_error;
  std::string first_mismatch;

  // Newest edit_seq and count of the bricks of the Scene's attempt.
  auto attempt_bricks = [&](uint64_t* newest_edit) {
    size_t n = 0;
    uint64_t newest = 0;
    for (const auto& [id, c] : chunks) {
      if (c.attempt_id != scene.attempt_id) continue;
      ++n;
      newest = std::max(newest, c.edit_seq);
    }
    if (newest_edit) *newest_edit = newest;
    return n;
  };

  const auto start = std::chrono::steady_clock::now();
  const auto end = start + 40s;
  std::optional<std::chrono::steady_clock::time_point> all_bricks_at;
  while (std::chrono::steady_clock::now() < end) {
    scene_r.TakeEach([&](const kwsim_Scene& s, const dds::SampleInfo&) {
      scene.have = true;
      scene.schema_version = s.schema_version;
      scene.session_id = s.session_id;
      scene.attempt_id = s.attempt_id;
      for (size_t d = 0; d < 3; ++d) {
        scene.dims[d] = s.volume.dims[d];
        scene.brick_dims[d] = s.volume.brick_dims[d];
      }
      scene.voxel_size_m = s.volume.voxel_size_m;
      scene.brick_edge = s.volume.brick_edge;
      scene.stored_bricks = s.volume.stored_bricks;
    });
    chunk_r.TakeEach([&](const kwsim_VolumeChunk& c, const dds::SampleInfo&) {
      ++chunks_received;
      KeptChunk kept;
      const std::string err = DecodeChunk(c, &kept.voxels);
      if (!err.empty()) {
        if (decode_errors++ == 0) first_decode_error = err;
        return;
      }
      const uint64_t h = hash.BrickHash(kept.voxels);
      if (h != c.brick_hash) {
        if (brick_hash_mismatches++ == 0)
          first_mismatch = "brick " + std::to_string(c.brick_id) + ": brick_hash " + Hex(c.brick_hash) +
                           ", the page's hash of its voxels " + Hex(h);
      }
      kept.attempt_id = c.attempt_id;
      kept.edit_seq = c.edit_seq;
      chunks[c.brick_id] = kept;  // samples of one writer arrive in write order: the newest wins
    });
    status_r.TakeEach([&](const kwsim_ServerStatus& s, const dds::SampleInfo&) {
      status = s;
      have_status = true;
    });
    uint64_t newest_edit = 0;
    const bool bricks_done = scene.have && scene.stored_bricks > 0 && attempt_bricks(&newest_edit) >= scene.stored_bricks;
    if (bricks_done && have_status && status.volume_hash != 0) {
      // The hash is comparable once the newest applied edit is the one the
      // status covers. The run is over, so this holds at once unless chunks
      // or a newer status are in transit; give that a few status periods.
      if (newest_edit == status.edit_seq) break;
      if (!all_bricks_at) all_bricks_at = std::chrono::steady_clock::now();
      if (std::chrono::steady_clock::now() - *all_bricks_at > 5s) break;
    }
    std::this_thread::sleep_for(20ms);
  }

  ASSERT_TRUE(scene.have) << "no Scene within 40 s";
  ASSERT_TRUE(have_status) << "no ServerStatus within 40 s";
  ASSERT_NE(status.volume_hash, 0u) << "ServerStatus.volume_hash is 0";
  EXPECT_EQ(scene.schema_version, kwsim_SCHEMA_VERSION);
  EXPECT_EQ(status.session_id, scene.session_id) << "ServerStatus and Scene of different sessions";
  EXPECT_EQ(status.attempt_id, scene.attempt_id) << "ServerStatus and Scene of different attempts";

  // Geometry as the page states it.
  ASSERT_EQ(scene.brick_edge, kBrickEdge);
  uint64_t brick_count = 1;
  for (size_t d = 0; d < 3; ++d) {
    ASSERT_GT(scene.dims[d], 0u);
    ASSERT_EQ(scene.brick_dims[d], (scene.dims[d] + kBrickEdge - 1) / kBrickEdge) << "axis " << d;
    brick_count *= scene.brick_dims[d];
  }
  ASSERT_GT(scene.stored_bricks, 0u);

  EXPECT_EQ(decode_errors, 0u) << "first: " << first_decode_error;
  EXPECT_EQ(brick_hash_mismatches, 0u) << "of " << chunks_received << " chunks; first: " << first_mismatch;

  // The whole volume, bricks never written are air.
  std::vector<uint64_t> brick_hashes(static_cast<size_t>(brick_count), air_hash);
  size_t kept_bricks = 0;
  uint64_t newest_edit = 0;
  uint32_t some_stored_id = 0;
  for (const auto& [id, c] : chunks) {
    if (c.attempt_id != scene.attempt_id) continue;
    ASSERT_LT(id, brick_count) << "brick_id outside the brick grid";
    brick_hashes[id] = hash.BrickHash(c.voxels);
    if (kept_bricks == 0) some_stored_id = id;
    ++kept_bricks;
    newest_edit = std::max(newest_edit, c.edit_seq);
  }
  ASSERT_EQ(kept_bricks, scene.stored_bricks) << "distinct bricks of attempt " << scene.attempt_id
                                              << " vs Scene.volume.stored_bricks (" << chunks_received
                                              << " chunks received)";
  EXPECT_EQ(newest_edit, status.edit_seq) << "newest VolumeChunk.edit_seq vs ServerStatus.edit_seq";
  EXPECT_GT(newest_edit, 0u) << "no brick was edited: the run drilled no bone?";

  const uint64_t mine = hash.VolumeHash(scene.dims, scene.voxel_size_m, brick_hashes);
  std::printf("[protocol-hash] volume %ux%ux%u at %g m, %zu stored of %" PRIu64
              " bricks, newest edit %" PRIu64 ": page hash %s, server %s\n",
              scene.dims[0], scene.dims[1], scene.dims[2], scene.voxel_size_m, kept_bricks, brick_count, newest_edit,
              Hex(mine).c_str(), Hex(status.volume_hash).c_str());
  EXPECT_EQ(Hex(mine), Hex(status.volume_hash)) << "the volume hash recomputed from docs/protocol.md differs";

  // The check can fail: one voxel changed gives another brick and volume hash.
  Brick changed = chunks.at(some_stored_id).voxels;
  changed[0] = changed[0] == 0 ? static_cast<uint16_t>((3u << 12) | 2420u) : uint16_t{0};
  const uint64_t changed_brick = hash.BrickHash(changed);
  EXPECT_NE(changed_brick, brick_hashes[some_stored_id]);
  std::vector<uint64_t> altered = brick_hashes;
  altered[some_stored_id] = changed_brick;
  EXPECT_NE(hash.VolumeHash(scene.dims, scene.voxel_size_m, altered), mine);

  server.Kill(SIGTERM);
  EXPECT_EQ(server.Wait(20s), 0) << server.output();
}

}  // namespace
}  // namespace kwsim
