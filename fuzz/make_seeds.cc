// Writes the fuzz corpus seeds (fuzz/corpus/<target>/) with the project's own
// writers, so the seeds are the real formats: kwsim-fuzz-make-seeds DIR.
// Run once when a format changes; the seeds are committed. Names: "ok-*"
// must be accepted, "bad-*" refused (tests/fuzz checks both), others are
// edge cases either way.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "client/mcap/mcap.h"
#include "common/dds/cdr.h"
#include "common/volume/volume.h"
#include "common/volume/volume_io.h"
#include "server/sim/scenario.h"

namespace fs = std::filesystem;
using namespace kwsim;

namespace {

fs::path g_root;

void Put(const std::string& rel, const std::string& bytes) {
  const fs::path p = g_root / rel;
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary | std::ios::trunc).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}
std::string Bytes(const std::vector<uint8_t>& v) { return std::string(v.begin(), v.end()); }
std::string Slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

const std::string kMarker = "\nKWSIM-FUZZ-DATA-FILE\n";

void Scenarios() {
  Put("scenario/ok-default.json", sim::DefaultScenarioJson());
  Put("scenario/ok-minimal.json",
      R"({"plan": {"bone": "metacarpal_4", "from_base_mm": 20, "side": [0, 0, 1]},
 "wires": [{"id": 3, "diameter_mm": 1.0, "length_mm": 80}]})");
  Put("scenario/ok-ct-file.json",
      R"({"name": "ct", "volume": {"file": "hand.nrrd"}, "hand_pose": {"position_mm": [1, 2, 3], "rpy_deg": [10, -20, 30]},
 "plan": {"bone": "proximal_phalanx_3", "entry_mm": [0, 1, 2], "direction": [0, 0.2, -1], "length_mm": 12},
 "wires": [{"id": 1, "diameter_mm": 1.6, "length_mm": 120}, {"id": 2, "diameter_mm": 2.0, "length_mm": 150}],
 "initial_wire": 2, "device": {"profile": "generic", "peak_force_N": 20, "continuous_force_N": 5, "peak_torque_Nm": 1},
 "fsm": {"max_incidence_deg": 40}, "fixtures": {"ramp_alpha_at_1kHz": 0.99, "passivity_controller": true},
 "drilling": {"max_feed_mm_per_s": 4}, "timeline": [{"t_s": 0, "drill_rpm": 1000}, {"t_s": 1, "command": {"name": "select_wire", "wire_id": 1}}]})");
  Put("scenario/bad-syntax.json", "{\"plan\": {\"bone\": \"metacarpal_4\",, }");
  Put("scenario/bad-unknown-field.json", R"({"plan": {"bone": "metacarpal_4", "from_base_mm": 20}, "wires": [], "colour": 1})");
  Put("scenario/bad-wire-range.json",
      R"({"plan": {"bone": "metacarpal_4", "from_base_mm": 20}, "wires": [{"id": 1, "diameter_mm": 9, "length_mm": 80}]})");
  Put("scenario/bad-timeline.json",
      R"({"plan": {"bone": "metacarpal_4", "from_base_mm": 20}, "wires": [{"id": 1, "diameter_mm": 1, "length_mm": 80}],
 "timeline": [{"t_s": 2}, {"t_s": 1}]})");
  // Found by the fuzzer: nlohmann's number overflow escaped ParseJsonText without the source name.
  Put("scenario/bad-number-overflow.json", R"({"plan": {"bone": "metacarpal_4", "from_base_mm": 1e400}})");
  Put("scenario/bad-deep.json", std::string(300, '[') + std::string(300, ']'));
}

volume::Volume SmallVolume() {
  volume::Volume v({5, 4, 3}, 0.5e-3, Pose{Vec3(0.01, -0.02, 0.03), Quat(Eigen::AngleAxisd(0.3, Vec3(1, 2, 3).normalized()))});
  for (int z = 0; z < 3; ++z)
    for (int y = 0; y < 4; ++y)
      for (int x = 0; x < 5; ++x) {
        const int k = (x + 2 * y + 3 * z) % 5;
        const volume::Tissue t = k == 0 ? volume::Tissue::kAir : k == 1 ? volume::Tissue::kSoftTissue
                                 : k == 2 ? volume::Tissue::kCancellous : k == 3 ? volume::Tissue::kCortical
                                          : volume::Tissue::kTendon;
        v.Set({x, y, z}, volume::MakeVoxel(t, 0.4 * k + 0.05 * x));
      }
  return v;
}

void Volumes() {
  const fs::path tmp = fs::temp_directory_path() / "kwsim-make-seeds";
  fs::create_directories(tmp);
  const volume::Volume v = SmallVolume();
  volume::WriteMetaImage(v, tmp / "a.mha", volume::VolumeFileEncoding::kNative);
  Put("volume/ok-native.mha", Slurp(tmp / "a.mha"));
  volume::WriteMetaImage(v, tmp / "b.mha", volume::VolumeFileEncoding::kHounsfield);
  Put("volume/ok-hounsfield.mha", Slurp(tmp / "b.mha"));
  volume::WriteMetaImage(v, tmp / "c.mhd", volume::VolumeFileEncoding::kHounsfield);
  std::string hdr = Slurp(tmp / "c.mhd");
  const auto at = hdr.find("ElementDataFile = ");
  hdr = hdr.substr(0, at) + "ElementDataFile = data.raw";
  Put("volume/ok-detached.mhd", hdr + kMarker + Slurp(tmp / "c.raw"));
  // NRRD, written by hand as other tools write it.
  std::string shorts;
  for (int i = 0; i < 4 * 3 * 2; ++i) {
    const int16_t hu = static_cast<int16_t>(-1000 + 150 * i);
    shorts += static_cast<char>(hu & 0xFF);
    shorts += static_cast<char>((hu >> 8) & 0xFF);
  }
  Put("volume/ok-attached.nrrd",
      "NRRD0004\n# Complete NRRD file format specification at:\ntype: short\ndimension: 3\nspace: left-posterior-superior\n"
      "sizes: 4 3 2\nspace directions: (0.5,0,0) (0,0.5,0) (0,0,0.5)\nkinds: domain domain domain\nendian: little\n"
      "encoding: raw\nspace origin: (-10.5,20,3.25)\nspace units: \"mm\" \"mm\" \"mm\"\n\n" + shorts);
  std::string uchars;
  for (int i = 0; i < 3 * 3 * 3; ++i) uchars += static_cast<char>(i * 9);
  Put("volume/ok-uchar-spacings.nrrd",
      "NRRD0001\ntype: uchar\ndimension: 3\nsizes: 3 3 3\nspacings: 1 1 1\nencoding: raw\n\n" + uchars);
  std::string ushorts;
  for (int i = 0; i < 2 * 2 * 2; ++i) ushorts += std::string{static_cast<char>(0x10 * i), 0x04};
  Put("volume/ok-detached-skip.nhdr",
      "NRRD0005\ntype: uint16\ndimension: 3\nsizes: 2 2 2\nspace dimension: 3\n"
      "space directions: (0,1,0) (-1,0,0) (0,0,1)\nendian: little\nencoding: raw\nbyte skip: -1\ndata file: data.raw\n" +
      kMarker + "ignored header bytes " + ushorts);
  std::string floats;
  for (int i = 0; i < 2 * 2 * 1; ++i) {
    const float f = i == 3 ? NAN : 400.0f * static_cast<float>(i);
    char b[4];
    std::memcpy(b, &f, 4);
    floats.append(b, 4);
  }
  Put("volume/ok-float-nan.mha",
      "ObjectType = Image\nNDims = 3\nDimSize = 2 2 1\nElementSpacing = 0.3 0.3 0.3\nOffset = 1e3 -2 0\n"
      "ElementType = MET_FLOAT\nHeaderSize = 0\nElementDataFile = LOCAL\n" + floats);
  Put("volume/bad-size.mha", "NDims = 3\nDimSize = 4 4 4\nElementType = MET_UCHAR\nElementDataFile = LOCAL\nxyz");
  Put("volume/bad-directions.nrrd",
      "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 1 1 1\nspace directions: (1,0,0) (1,1,0) (0,0,1)\nencoding: raw\n\nA");
  Put("volume/bad-anisotropic.mha", "NDims = 3\nDimSize = 1 1 1\nElementSpacing = 1 1 2\nElementType = MET_UCHAR\nElementDataFile = LOCAL\nA");
  Put("volume/bad-missing-data-file.mhd", "NDims = 3\nDimSize = 1 1 1\nElementType = MET_UCHAR\nElementDataFile = nothing.raw\n");
  // A device as the data file was read without end (an unbounded allocation) before volume_io refused it.
  Put("volume/bad-data-file-is-device.mhd", "NDims = 3\nDimSize = 1 1 1\nElementType = MET_UCHAR\nElementDataFile = /dev/zero\n");
  Put("volume/bad-big-endian.nrrd", "NRRD0004\ntype: short\ndimension: 3\nsizes: 1 1 1\nendian: big\nencoding: raw\n\nAB");
  fs::remove_all(tmp);
}

void Validation() {
  kwsim_Command c{};
  std::strcpy(c.client_id, "kwsim-gui-1");
  c.command_id = 7;
  c.kind = kwsim_COMMAND_SELECT_WIRE;
  c.wire_id = 2;
  Put("validate/ok-command-select-wire.cdr", Bytes(dds::EncodeCdr(c)));
  c.kind = kwsim_COMMAND_SET_PARAMETER;
  std::strcpy(c.text, "thrust_scale");
  c.value = 2.5;
  Put("validate/ok-command-set-parameter.cdr", Bytes(dds::EncodeCdr(c)));
  c.kind = kwsim_COMMAND_XRAY_SHOT;
  c.xray_view = kwsim_XRAY_CUSTOM;
  c.carm_angles_rad[0] = 0.5;
  c.carm_angles_rad[1] = -0.25;
  c.text[0] = '\0';
  Put("validate/ok-command-xray-custom.cdr", Bytes(dds::EncodeCdr(c)));
  c.kind = kwsim_COMMAND_LOAD_SCENARIO;
  std::strcpy(c.text, "default");
  Put("validate/ok-command-load-scenario.cdr", Bytes(dds::EncodeCdr(c)));
  c.kind = kwsim_COMMAND_SET_PARAMETER;
  std::strcpy(c.text, "toolstate_rate_hz");
  c.value = 100;
  std::vector<uint8_t> bytes = dds::EncodeCdr(c);
  Put("validate/bad-command-not-runtime.cdr", Bytes(bytes));
  c.kind = static_cast<kwsim_CommandKind>(99);
  Put("validate/bad-command-kind.cdr", Bytes(dds::EncodeCdr(c)));

  kwsim_DeviceInput d{};
  std::strcpy(d.device_id, "desk-1");
  d.seq = 12;
  d.pose.position_m = {0.1, 0.2, 0.3};
  d.pose.orientation = {1, 0, 0, 0};
  d.velocity_mps = {0.01, 0, 0};
  d.drill_rpm = 1200;
  d.drill_button = true;
  Put("validate/ok-device-input.cdr", Bytes(dds::EncodeCdr(d)));
  d.velocity_mps.y = INFINITY;
  Put("validate/bad-device-input-inf.cdr", Bytes(dds::EncodeCdr(d)));

  kwsim_HandPose h{};
  std::strcpy(h.marker_set, "hand");
  h.pose.orientation = {0, 0, 0, 1};
  h.tracked = true;
  h.residual_m = 1e-4;
  Put("validate/ok-hand-pose.cdr", Bytes(dds::EncodeCdr(h)));
  // Big-endian encapsulation of the same hand pose would need a byte swap; a cut one is refused.
  std::vector<uint8_t> hb = dds::EncodeCdr(h);
  hb.resize(hb.size() / 2);
  Put("validate/bad-hand-pose-cut.cdr", Bytes(hb));
  // Found by the fuzzer: padding bytes that leave no payload (DecodeCdr passed Cyclone a null buffer).
  Put("validate/bad-empty-payload.cdr", std::string("\0\0\xff\xff\0\0\0", 7));
  // Raw struct bytes: a client id with no NUL.
  Put("validate/raw-unterminated.bin", std::string(600, 'A'));
}

void Mcaps() {
  const fs::path tmp = fs::temp_directory_path() / "kwsim-make-seeds.mcap";
  for (const bool zstd : {true, false}) {
    mcap::WriterOptions o;
    o.compression = zstd ? "zstd" : "";
    o.chunk_size_bytes = 200;
    o.profile = "kwsim";
    {
      mcap::Writer w = mcap::Writer::Open(tmp, o);
      const uint16_t s = w.AddSchema("kwsim::ToolState", "omgidl", "module kwsim { struct ToolState { double t; }; };");
      const uint16_t a = w.AddChannel(s, "kwsim/ToolState", "cdr", {{"qos", "best_effort"}});
      const uint16_t b = w.AddChannel(s, "kwsim/Scene", "cdr");
      w.AddMetadata("session", {{"trainee", "t1"}, {"scenario", "default"}});
      for (uint32_t i = 0; i < 12; ++i) {
        const uint8_t payload[12] = {0, 1, 0, 0, static_cast<uint8_t>(i), 2, 3, 4, 5, 6, 7, 8};
        // Out of order once: log-time order is the reader's job.
        const uint64_t t = 1'000'000ull * (i == 5 ? 2 : i + 1);
        w.Write(i % 3 == 0 ? b : a, i, t, t + 10, payload);
      }
      w.Close();
    }
    const std::string file = Slurp(tmp);
    Put(zstd ? "mcap/ok-zstd.mcap" : "mcap/ok-uncompressed.mcap", file);
    if (zstd) {
      Put("mcap/truncated-zstd.mcap", file.substr(0, file.size() * 3 / 5));
      std::string crc = file;
      crc[crc.size() / 3] ^= 0x40;  // a flipped bit inside the data section
      Put("mcap/corrupt-bit.mcap", crc);
    } else {
      Put("mcap/truncated-in-summary.mcap", file.substr(0, file.size() - 40));
    }
  }
  fs::remove(tmp);
  Put("mcap/bad-magic.mcap", "\x89MCAQ0\r\n");
  Put("mcap/magic-only.mcap", std::string(reinterpret_cast<const char*>(mcap::kMagic), 8));
}

void Chunks() {
  volume::Volume v({20, 20, 20}, 0.25e-3);
  for (int z = 0; z < 8; ++z)
    for (int y = 0; y < 8; ++y)
      for (int x = 0; x < 8; ++x)
        if ((x + y + z) % 3 != 0) v.Set({x, y, z}, volume::MakeVoxel(x < 4 ? volume::Tissue::kCortical : volume::Tissue::kCancellous, 1.0 + 0.1 * z));
  for (int z = 16; z < 20; ++z) v.Set({19, 19, z}, volume::MakeVoxel(volume::Tissue::kNerve, 1.05));
  auto chunk = [&](int32_t id, uint64_t hash) {
    const std::vector<uint8_t> data = v.EncodeBrick(id);
    kwsim_VolumeChunk c{};
    c.brick_id = static_cast<uint32_t>(id);
    c.attempt_id = 1;
    c.edit_seq = 0;
    c.raw_bytes = volume::kBrickRawBytes;
    c.compression = kwsim_COMPRESSION_ZSTD;
    c.brick_hash = hash;
    c.data._buffer = const_cast<uint8_t*>(data.data());
    c.data._length = c.data._maximum = static_cast<uint32_t>(data.size());
    return Bytes(dds::EncodeCdr(c));
  };
  Put("chunk/ok-bone-brick-0.cdr", chunk(0, v.BrickHash(0)));
  Put("chunk/ok-corner-brick-26.cdr", chunk(26, v.BrickHash(26)));
  Put("chunk/ok-air-brick-13.cdr", chunk(13, v.BrickHash(13)));
  Put("chunk/hash-mismatch.cdr", chunk(0, v.BrickHash(0) ^ 1));
  Put("chunk/ok-raw-brick.zst", Bytes(v.EncodeBrick(0)));
  std::array<volume::Voxel, volume::kBrickVoxels> bad{};
  bad[7] = 0x9123;  // label 9 does not exist
  Put("chunk/bad-raw-label.zst", Bytes(volume::Volume::EncodeBrickVoxels(bad)));
  Put("chunk/bad-raw-not-zstd.bin", "not a zstd frame");
  Put("chunk/bad-empty-cdr-payload.cdr", std::string("\0\0\0\x0a\0\xf5", 6));  // found by the fuzzer (see validate/)
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s CORPUS_DIR\n", argv[0]);
    return 2;
  }
  g_root = argv[1];
  Scenarios();
  Volumes();
  Validation();
  Mcaps();
  Chunks();
  return 0;
}
