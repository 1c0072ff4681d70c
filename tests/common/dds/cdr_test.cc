// XCDR1 bytes of the IDL types: the layout against hand-computed offsets,
// malformed bytes refused with a reason, and Cyclone's own serialized
// samples (what the recorder stores) equal to what EncodeCdr writes.
#include "common/dds/cdr.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cstring>

#include "common/dds/endpoint.h"
#include "common/dds/raw_reader.h"
#include "tests/common/dds/topic_samples.h"

namespace kwsim {
namespace {

using namespace std::chrono_literals;

template <typename V>
V At(const std::vector<uint8_t>& b, size_t payload_offset) {
  V v;
  std::memcpy(&v, b.data() + 4 + payload_offset, sizeof v);
  return v;
}

kwsim_VoxelEdit ThreeBrickEdit(uint32_t* ids) {
  kwsim_VoxelEdit e{};
  e.seq = 0x0102030405060708ull;
  e.attempt_id = 7;
  e.sim_time_s = 1.25;
  ids[0] = 11; ids[1] = 22; ids[2] = 33;
  e.brick_ids = {3, 3, ids, false};
  e.removed_bone_m3 = 2.5e-9;
  e.volume_hash = 0xfeedbeefull;
  return e;
}

TEST(Cdr, VoxelEditBytesSitWhereXcdr1AlignsThem) {
  uint32_t ids[3];
  const kwsim_VoxelEdit e = ThreeBrickEdit(ids);
  const std::vector<uint8_t> b = dds::EncodeCdr(e);
  // Header 00 01 (CDR little endian) 00 00; then, from the payload start:
  // seq u64 @0, attempt_id u32 @8, 4 bytes pad, sim_time_s @16,
  // brick_ids length @24 and 3 x u32 @28..39, removed_bone_m3 @40,
  // volume_hash @48: 56 bytes.
  ASSERT_EQ(b.size(), 4u + 56u);
  EXPECT_EQ(b[0], 0x00);
  EXPECT_EQ(b[1], 0x01);
  EXPECT_EQ(At<uint64_t>(b, 0), 0x0102030405060708ull);
  EXPECT_EQ(b[4], 0x08) << "little endian: the low byte first";
  EXPECT_EQ(At<uint32_t>(b, 8), 7u);
  EXPECT_EQ(At<double>(b, 16), 1.25);
  EXPECT_EQ(At<uint32_t>(b, 24), 3u);
  EXPECT_EQ(At<uint32_t>(b, 28), 11u);
  EXPECT_EQ(At<uint32_t>(b, 36), 33u);
  EXPECT_EQ(At<double>(b, 40), 2.5e-9);
  EXPECT_EQ(At<uint64_t>(b, 48), 0xfeedbeefull);

  dds::DecodedSample<kwsim_VoxelEdit> d;
  ASSERT_EQ(d.Decode(b), "");
  EXPECT_EQ(d.get().seq, e.seq);
  ASSERT_EQ(d.get().brick_ids._length, 3u);
  EXPECT_EQ(d.get().brick_ids._buffer[2], 33u);
  EXPECT_EQ(d.get().volume_hash, e.volume_hash);
}

TEST(Cdr, BigEndianBytesDecodeToo) {
  uint32_t ids[3];
  const kwsim_VoxelEdit e = ThreeBrickEdit(ids);
  std::vector<uint8_t> b(4 + 56, 0);
  b[1] = 0x00;  // CDR_BE
  auto put = [&](size_t off, const void* v, size_t n) {
    const auto* p = static_cast<const uint8_t*>(v);
    for (size_t i = 0; i < n; ++i) b[4 + off + i] = p[n - 1 - i];
  };
  put(0, &e.seq, 8);
  put(8, &e.attempt_id, 4);
  put(16, &e.sim_time_s, 8);
  const uint32_t three = 3;
  put(24, &three, 4);
  for (int i = 0; i < 3; ++i) put(28 + 4 * i, &ids[i], 4);
  put(40, &e.removed_bone_m3, 8);
  put(48, &e.volume_hash, 8);
  dds::DecodedSample<kwsim_VoxelEdit> d;
  ASSERT_EQ(d.Decode(b), "");
  EXPECT_EQ(d.get().seq, e.seq);
  EXPECT_EQ(d.get().sim_time_s, 1.25);
  EXPECT_EQ(d.get().brick_ids._buffer[1], 22u);
  EXPECT_EQ(d.get().volume_hash, e.volume_hash);
}

TEST(Cdr, MalformedBytesAreRefusedWithAReason) {
  uint32_t ids[3];
  const std::vector<uint8_t> good = dds::EncodeCdr(ThreeBrickEdit(ids));
  dds::DecodedSample<kwsim_VoxelEdit> d;
  EXPECT_NE(d.Decode(std::span<const uint8_t>(good.data(), 3)).find("4-byte encapsulation header"), std::string::npos);
  std::vector<uint8_t> cut(good.begin(), good.end() - 9);
  EXPECT_NE(d.Decode(cut).find("does not decode as kwsim::VoxelEdit"), std::string::npos) << d.Decode(cut);
  std::vector<uint8_t> over = good;
  const uint32_t huge = 4097;  // brick_ids is sequence<unsigned long, 4096>
  std::memcpy(over.data() + 4 + 24, &huge, 4);
  EXPECT_NE(d.Decode(over), "");
  std::vector<uint8_t> billion = good;
  const uint32_t lots = 0x40000000;
  std::memcpy(billion.data() + 4 + 24, &lots, 4);
  EXPECT_NE(d.Decode(billion), "");
  std::vector<uint8_t> xcdr2 = good;
  xcdr2[1] = 0x07;  // CDR2_LE
  EXPECT_NE(d.Decode(xcdr2).find("not plain CDR"), std::string::npos);
  EXPECT_EQ(d.get().seq, 0u) << "a refused decode leaves the sample zero";
}

template <typename T>
void ExpectWireBytesEqualEncode(const dds::Participant& p, uint32_t k) {
  dds::Writer<T> w(p);
  dds::RawReader r(p, *dds::TopicTraits<T>::Descriptor(), dds::TopicTraits<T>::kName, dds::TopicTraits<T>::kProfile);
  ASSERT_TRUE(w.WaitForReaders(1, 10s));
  test::SampleStorage st;
  T sample{};
  test::Fill(&sample, k, &st);
  const std::vector<uint8_t> want = dds::EncodeCdr(sample);
  w.Write(sample);
  std::vector<uint8_t> got;
  ASSERT_TRUE(dds::PollUntil([&] {
    r.TakeEach([&](std::span<const uint8_t> b, const dds::RawSampleInfo&) { got.assign(b.begin(), b.end()); });
    return !got.empty();
  }, 10s)) << dds::TopicTraits<T>::kName;
  EXPECT_EQ(got, want) << dds::TopicTraits<T>::kName;
  dds::DecodedSample<T> d;
  ASSERT_EQ(d.Decode(got), "");
  EXPECT_EQ(test::Describe(d.get()), test::Describe(sample)) << dds::TopicTraits<T>::kName;
}

TEST(Cdr, CycloneSerializedSamplesAreTheBytesEncodeWritesForEveryType) {
  dds::Participant p({dds::DomainFromEnv(0), "", "cdr-test"});
  ExpectWireBytesEqualEncode<kwsim_ToolState>(p, 3);
  ExpectWireBytesEqualEncode<kwsim_FsmTransition>(p, 4);
  ExpectWireBytesEqualEncode<kwsim_Scene>(p, 5);
  ExpectWireBytesEqualEncode<kwsim_VolumeChunk>(p, 6);
  ExpectWireBytesEqualEncode<kwsim_VoxelEdit>(p, 7);
  ExpectWireBytesEqualEncode<kwsim_Command>(p, 8);
  ExpectWireBytesEqualEncode<kwsim_CommandReply>(p, 9);
  ExpectWireBytesEqualEncode<kwsim_DeviceInput>(p, 10);
  ExpectWireBytesEqualEncode<kwsim_DeviceWrench>(p, 11);
  ExpectWireBytesEqualEncode<kwsim_HandPose>(p, 12);
  ExpectWireBytesEqualEncode<kwsim_XrayRequest>(p, 13);
  ExpectWireBytesEqualEncode<kwsim_XrayImage>(p, 14);
  ExpectWireBytesEqualEncode<kwsim_ServerStatus>(p, 15);
  ExpectWireBytesEqualEncode<kwsim_Assessment>(p, 16);
}

}  // namespace
}  // namespace kwsim
