// The MCAP writer and reader: round trip, byte layout against hand-computed bytes,
// seeking, truncation (cut files and a writer killed after Flush) and corruption.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>
#include <zlib.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <new>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "client/mcap/mcap.h"
#include "tests/client/mcap/test_util.h"

// The largest single operator-new request, to show a malformed length does not
// make the reader allocate it.
namespace {
std::atomic<size_t> g_max_alloc_bytes{0};
}
namespace {
void* Track(size_t n) {
  size_t seen = g_max_alloc_bytes.load(std::memory_order_relaxed);
  while (n > seen && !g_max_alloc_bytes.compare_exchange_weak(seen, n, std::memory_order_relaxed)) {
  }
  return std::malloc(n ? n : 1);
}
void* TrackAligned(size_t n, std::align_val_t a) {
  size_t seen = g_max_alloc_bytes.load(std::memory_order_relaxed);
  while (n > seen && !g_max_alloc_bytes.compare_exchange_weak(seen, n, std::memory_order_relaxed)) {
  }
  void* p = nullptr;
  return posix_memalign(&p, std::max(sizeof(void*), static_cast<size_t>(a)), n ? n : 1) == 0 ? p : nullptr;
}
void* OrThrow(void* p) {
  if (!p) throw std::bad_alloc();
  return p;
}
}  // namespace
// Every form, so that whatever operator new hands out, the matching delete frees it.
void* operator new(size_t n) { return OrThrow(Track(n)); }
void* operator new[](size_t n) { return OrThrow(Track(n)); }
void* operator new(size_t n, const std::nothrow_t&) noexcept { return Track(n); }
void* operator new[](size_t n, const std::nothrow_t&) noexcept { return Track(n); }
void* operator new(size_t n, std::align_val_t a) { return OrThrow(TrackAligned(n, a)); }
void* operator new[](size_t n, std::align_val_t a) { return OrThrow(TrackAligned(n, a)); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t, std::align_val_t) noexcept { std::free(p); }

namespace kwsim::mcap {
namespace {

using test::Bytes;
using test::Msg;
using test::ReadAll;
using test::ReadBytes;
using test::TempPath;
using test::WriteBytes;

constexpr uint64_t k2To60 = uint64_t{1} << 60;  // 1152921504606846976

uint64_t U64At(const Bytes& b, size_t at) {
  uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | b[at + i];
  return v;
}
void PutU64At(Bytes& b, size_t at, uint64_t v) {
  for (int i = 0; i < 8; ++i) b[at + i] = static_cast<uint8_t>(v >> (8 * i));
}
uint32_t U32At(const Bytes& b, size_t at) {
  return uint32_t{b[at]} | (uint32_t{b[at + 1]} << 8) | (uint32_t{b[at + 2]} << 16) | (uint32_t{b[at + 3]} << 24);
}

// Message i: channel 1 + i % 3; log time 1 ms + 1 us * (i / 2), so pairs share a log time
// (the reader must keep them in file order); 0..40 bytes of data.
std::vector<Msg> MakeMessages(int n) {
  std::vector<Msg> out;
  for (int i = 0; i < n; ++i) {
    Msg m;
    m.channel_id = static_cast<uint16_t>(1 + i % 3);
    m.sequence = static_cast<uint32_t>(i);
    m.log_time_ns = 1'000'000 + 1'000 * static_cast<uint64_t>(i / 2);
    m.publish_time_ns = m.log_time_ns - 7;
    for (int k = 0; k < i % 41; ++k) m.data.push_back(static_cast<uint8_t>(i + k));
    out.push_back(std::move(m));
  }
  return out;
}

// Two schemas, three channels, two metadata records (one before, one among the messages).
void WriteSample(const std::filesystem::path& path, const WriterOptions& opts, const std::vector<Msg>& msgs,
                 uint64_t* chunks = nullptr) {
  Writer w = Writer::Open(path, opts);
  const uint16_t sa = w.AddSchema("t::A", "omgidl", "module t { struct A { double x; }; };");
  const uint16_t sb = w.AddSchema("B", "jsonschema", "{\"type\":\"object\"}");
  ASSERT_EQ(sa, 1);
  ASSERT_EQ(sb, 2);
  ASSERT_EQ(w.AddChannel(sa, "/a", "cdr", {{"qos", "reliable"}}), 1);
  ASSERT_EQ(w.AddChannel(sb, "/b", "json"), 2);
  ASSERT_EQ(w.AddChannel(sa, "/c", "cdr", {{"k1", "v1"}, {"k2", ""}}), 3);
  w.AddMetadata("session", {{"trainee", "t-01"}, {"scenario", "hand"}});
  for (size_t i = 0; i < msgs.size(); ++i) {
    const Msg& m = msgs[i];
    w.Write(m.channel_id, m.sequence, m.log_time_ns, m.publish_time_ns, m.data);
    if (i == msgs.size() / 2) w.AddMetadata("middle", {{"i", std::to_string(i)}});
  }
  EXPECT_EQ(w.message_count(), msgs.size());
  w.Close();
  if (chunks) *chunks = w.chunk_count();
}

class RoundTrip : public ::testing::TestWithParam<std::string> {};

TEST_P(RoundTrip, EveryMessageMetadataAndStatisticsComeBack) {
  const auto path = TempPath("roundtrip_" + (GetParam().empty() ? std::string("none") : GetParam()));
  const auto msgs = MakeMessages(3000);
  WriterOptions opts;
  opts.compression = GetParam();
  opts.chunk_size_bytes = 8 * 1024;
  opts.profile = "kwsim";
  opts.library = "kwsim-mcap test";
  uint64_t chunks = 0;
  WriteSample(path, opts, msgs, &chunks);
  // 3000 messages of 31 + 20 bytes on average (about 150 KB) in 8 KiB chunks.
  EXPECT_GE(chunks, 10u);

  Reader r = Reader::Open(path);
  EXPECT_TRUE(r.indexed());
  EXPECT_FALSE(r.truncated());
  EXPECT_EQ(r.profile(), "kwsim");
  EXPECT_EQ(r.library(), "kwsim-mcap test");
  ASSERT_EQ(r.schemas().size(), 2u);
  EXPECT_EQ(r.schemas()[0].name, "t::A");
  EXPECT_EQ(r.schemas()[0].encoding, "omgidl");
  EXPECT_EQ(r.schemas()[0].data, "module t { struct A { double x; }; };");
  EXPECT_EQ(r.schemas()[1].name, "B");
  ASSERT_EQ(r.channels().size(), 3u);
  EXPECT_EQ(r.channels()[0].topic, "/a");
  EXPECT_EQ(r.channels()[0].schema_id, 1);
  EXPECT_EQ(r.channels()[0].message_encoding, "cdr");
  EXPECT_EQ(r.channels()[0].metadata, (std::map<std::string, std::string>{{"qos", "reliable"}}));
  EXPECT_EQ(r.channels()[1].schema_id, 2);
  EXPECT_EQ(r.channels()[2].metadata, (std::map<std::string, std::string>{{"k1", "v1"}, {"k2", ""}}));
  ASSERT_EQ(r.metadata().size(), 2u);
  EXPECT_EQ(r.metadata()[0].name, "session");
  EXPECT_EQ(r.metadata()[0].metadata.at("trainee"), "t-01");
  EXPECT_EQ(r.metadata()[1].name, "middle");
  EXPECT_EQ(r.metadata()[1].metadata.at("i"), "1500");

  const Statistics& s = r.statistics();
  EXPECT_EQ(s.message_count, 3000u);
  EXPECT_EQ(s.schema_count, 2);
  EXPECT_EQ(s.channel_count, 3u);
  EXPECT_EQ(s.metadata_count, 2u);
  EXPECT_EQ(s.chunk_count, chunks);
  EXPECT_EQ(r.chunks().size(), chunks);
  EXPECT_EQ(s.message_start_time_ns, 1'000'000u);
  EXPECT_EQ(s.message_end_time_ns, 1'000'000u + 1'000u * 1499u);  // message 2999: 1 ms + 1499 us
  EXPECT_EQ(s.channel_message_counts, (std::map<uint16_t, uint64_t>{{1, 1000}, {2, 1000}, {3, 1000}}));
  for (const ChunkInfo& ci : r.chunks()) EXPECT_EQ(ci.compression, GetParam());

  const auto got = ReadAll(r);
  ASSERT_EQ(got.size(), msgs.size());
  for (size_t i = 0; i < msgs.size(); ++i) ASSERT_EQ(got[i], msgs[i]) << "message " << i;
  // One decode per chunk, none at Open of an indexed file.
  EXPECT_EQ(r.chunks_decoded(), chunks);
  std::filesystem::remove(path);
}

INSTANTIATE_TEST_SUITE_P(Compression, RoundTrip, ::testing::Values(std::string("zstd"), std::string("")));

TEST(McapOrder, OutOfOrderLogTimesComeBackSortedAndStable) {
  // Channel 1 at 10, 20, 30 ... ms; channel 2 lags by 25 ms and is written later, so
  // chunks overlap in time. Equal times keep their file order.
  const auto path = TempPath("order");
  WriterOptions opts;
  opts.compression = "";
  opts.chunk_size_bytes = 200;  // a few messages per chunk
  std::vector<Msg> written;
  {
    Writer w = Writer::Open(path, opts);
    w.AddChannel(0, "/x", "raw");
    w.AddChannel(0, "/y", "raw");
    for (uint32_t i = 1; i <= 40; ++i) {
      const uint64_t t1 = i * 10'000'000ull;
      written.push_back({1, i, t1, t1, {uint8_t(i)}});
      w.Write(1, i, t1, t1, written.back().data);
      if (i > 3) {
        const uint64_t t2 = (i - 3) * 10'000'000ull + 5'000'000ull * ((i % 2) + 0);  // x0 or x5 ms
        written.push_back({2, i, t2, t2, {uint8_t(100 + i)}});
        w.Write(2, i, t2, t2, written.back().data);
      }
    }
    w.Close();
  }
  auto expected = written;
  std::stable_sort(expected.begin(), expected.end(),
                   [](const Msg& a, const Msg& b) { return a.log_time_ns < b.log_time_ns; });
  Reader r = Reader::Open(path);
  ASSERT_GT(r.chunks().size(), 5u);
  const auto got = ReadAll(r);
  ASSERT_EQ(got.size(), expected.size());
  for (size_t i = 0; i < got.size(); ++i) ASSERT_EQ(got[i], expected[i]) << "position " << i;
  std::filesystem::remove(path);
}

// Header, one uncompressed chunk holding Schema, Channel, Message; the MessageIndex after
// it; DataEnd before the summary; Footer and magic at the end. All bytes worked out by hand.
TEST(McapLayout, BytesMatchTheSpec) {
  const auto path = TempPath("layout");
  WriterOptions opts;
  opts.compression = "";
  opts.profile = "kw";
  opts.library = "lib1";
  {
    Writer w = Writer::Open(path, opts);
    const uint16_t s = w.AddSchema("s", "e", "d");
    const uint16_t c = w.AddChannel(s, "/t", "x");
    const uint8_t data[] = {0xAA, 0xBB};
    w.Write(c, 7, 100, 90, data);
    w.Close();
  }
  const Bytes f = ReadBytes(path);
  // magic; Header op 01, length 14 = (4 + 2 "kw") + (4 + 4 "lib1").
  const Bytes head = {0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n',
                      0x01, 14, 0, 0, 0, 0, 0, 0, 0,
                      2, 0, 0, 0, 'k', 'w',
                      4, 0, 0, 0, 'l', 'i', 'b', '1'};
  ASSERT_GE(f.size(), head.size());
  EXPECT_EQ(Bytes(f.begin(), f.begin() + 31), head);

  // Chunk records: Schema (9 + 17 = 2 + 5 + 5 + 5), Channel (9 + 19 = 2 + 2 + 6 + 5 + 4),
  // Message (9 + 24 = 22 + 2): 87 bytes; the Message at chunk offset 26 + 28 = 54.
  const Bytes records = {
      0x03, 17, 0, 0, 0, 0, 0, 0, 0, 1, 0, 1, 0, 0, 0, 's', 1, 0, 0, 0, 'e', 1, 0, 0, 0, 'd',
      0x04, 19, 0, 0, 0, 0, 0, 0, 0, 1, 0, 1, 0, 2, 0, 0, 0, '/', 't', 1, 0, 0, 0, 'x', 0, 0, 0, 0,
      0x05, 24, 0, 0, 0, 0, 0, 0, 0, 1, 0, 7, 0, 0, 0, 100, 0, 0, 0, 0, 0, 0, 0, 90, 0, 0, 0, 0, 0, 0, 0,
      0xAA, 0xBB};
  ASSERT_EQ(records.size(), 87u);
  const uint32_t crc = static_cast<uint32_t>(crc32(0, records.data(), 87));
  // Chunk at 31: op 06, length 127 = 8 + 8 + 8 + 4 + (4 + 0) + 8 + 87.
  Bytes chunk = {0x06, 127, 0, 0, 0, 0, 0, 0, 0,
                 100, 0, 0, 0, 0, 0, 0, 0,  // message_start_time
                 100, 0, 0, 0, 0, 0, 0, 0,  // message_end_time
                 87, 0, 0, 0, 0, 0, 0, 0,   // uncompressed_size
                 uint8_t(crc), uint8_t(crc >> 8), uint8_t(crc >> 16), uint8_t(crc >> 24),
                 0, 0, 0, 0,                // compression ""
                 87, 0, 0, 0, 0, 0, 0, 0};  // records length
  chunk.insert(chunk.end(), records.begin(), records.end());
  ASSERT_GE(f.size(), 31u + 136u);
  EXPECT_EQ(Bytes(f.begin() + 31, f.begin() + 167), chunk);
  // MessageIndex at 167: op 07, length 22 = 2 + 4 + 16; channel 1, (log 100, offset 54).
  const Bytes index = {0x07, 22, 0, 0, 0, 0, 0, 0, 0, 1, 0, 16, 0, 0, 0,
                       100, 0, 0, 0, 0, 0, 0, 0, 54, 0, 0, 0, 0, 0, 0, 0};
  EXPECT_EQ(Bytes(f.begin() + 167, f.begin() + 198), index);
  // The Message sits where the index says: records start at 31 + 9 + 40 = 80, plus 54.
  EXPECT_EQ(f[80 + 54], 0x05);

  // End: Footer (op 02, length 20) then magic; DataEnd (op 0F, length 4) right before
  // summary_start, holding the CRC of every byte before it.
  const size_t footer = f.size() - 8 - 29;
  EXPECT_EQ(Bytes(f.end() - 8, f.end()), Bytes(head.begin(), head.begin() + 8));
  EXPECT_EQ(f[footer], 0x02);
  EXPECT_EQ(U64At(f, footer + 1), 20u);
  const uint64_t summary_start = U64At(f, footer + 9);
  const uint64_t summary_offset_start = U64At(f, footer + 17);
  // DataEnd directly after the index, so the summary starts at 198 + 13 = 211.
  EXPECT_EQ(summary_start, 211u);
  EXPECT_EQ(f[198], 0x0F);
  EXPECT_EQ(U64At(f, 199), 4u);
  EXPECT_EQ(U32At(f, 207), static_cast<uint32_t>(crc32(0, f.data(), 198)));
  EXPECT_EQ(U32At(f, footer + 25),
            static_cast<uint32_t>(crc32(0, f.data() + summary_start, footer + 25 - summary_start)));
  // The summary begins with the Schema group: the same 26 bytes as in the chunk.
  EXPECT_EQ(Bytes(f.begin() + 211, f.begin() + 237), Bytes(records.begin(), records.begin() + 26));
  // SummaryOffset records (op 0E, length 17) from summary_offset_start to the Footer, the
  // first for the Schema group: 211, 26 bytes.
  ASSERT_GT(footer, summary_offset_start);
  EXPECT_EQ((footer - summary_offset_start) % 26, 0u);
  EXPECT_EQ(f[summary_offset_start], 0x0E);
  EXPECT_EQ(U64At(f, summary_offset_start + 1), 17u);
  EXPECT_EQ(f[summary_offset_start + 9], 0x03);
  EXPECT_EQ(U64At(f, summary_offset_start + 10), 211u);
  EXPECT_EQ(U64At(f, summary_offset_start + 18), 26u);
  // Groups: Schema, Channel, Statistics, ChunkIndex (no metadata).
  EXPECT_EQ((footer - summary_offset_start) / 26, 4u);

  Reader r = Reader::Open(path);
  ASSERT_EQ(r.chunks().size(), 1u);
  EXPECT_EQ(r.chunks()[0].chunk_start_offset, 31u);
  EXPECT_EQ(r.chunks()[0].chunk_length, 136u);
  EXPECT_EQ(r.chunks()[0].message_index_offsets, (std::map<uint16_t, uint64_t>{{1, 167}}));
  EXPECT_EQ(r.chunks()[0].message_index_length, 31u);
  EXPECT_EQ(r.chunks()[0].uncompressed_size, 87u);
  EXPECT_EQ(r.chunks()[0].compressed_size, 87u);
  std::filesystem::remove(path);
}

// 1000 messages 1 ms apart, chunks closed by age every 10 ms: 100 chunks of 10.
class Seeking : public ::testing::Test {
 protected:
  void SetUp() override {
    path_ = TempPath("seek");
    WriterOptions opts;
    opts.chunk_max_age_ns = 10'000'000;
    Writer w = Writer::Open(path_, opts);
    w.AddChannel(0, "/m", "raw");
    for (uint32_t i = 0; i < 1000; ++i) {
      const uint8_t d[4] = {uint8_t(i), uint8_t(i >> 8), 0, 0};
      w.Write(1, i, i * 1'000'000ull, i * 1'000'000ull, d);
    }
    EXPECT_EQ(w.chunk_count(), 99u);  // the last chunk is still open
    w.Close();
    EXPECT_EQ(w.chunk_count(), 100u);
  }
  void TearDown() override { std::filesystem::remove(path_); }
  std::filesystem::path path_;
};

TEST_F(Seeking, FromTheMiddleDecodesOnlyTheChunksItNeeds) {
  Reader r = Reader::Open(path_);
  ASSERT_EQ(r.chunks().size(), 100u);
  EXPECT_EQ(r.chunks_decoded(), 0u);
  std::vector<uint32_t> seqs;
  r.ReadMessages(500'000'000, UINT64_MAX, [&](const MessageView& m) {
    seqs.push_back(m.sequence);
    return true;
  });
  ASSERT_EQ(seqs.size(), 500u);
  for (uint32_t i = 0; i < 500; ++i) ASSERT_EQ(seqs[i], 500 + i);
  EXPECT_EQ(r.chunks_decoded(), 50u);  // chunks 50..99

  // [250 ms, 260 ms): exactly chunk 25.
  seqs.clear();
  r.ReadMessages(250'000'000, 260'000'000, [&](const MessageView& m) {
    seqs.push_back(m.sequence);
    return true;
  });
  ASSERT_EQ(seqs.size(), 10u);
  EXPECT_EQ(seqs.front(), 250u);
  EXPECT_EQ(seqs.back(), 259u);
  EXPECT_EQ(r.chunks_decoded(), 51u);

  // [255 ms, 265 ms): chunks 25 and 26. Start inside a chunk, end exclusive.
  seqs.clear();
  r.ReadMessages(255'000'000, 265'000'000, [&](const MessageView& m) {
    seqs.push_back(m.sequence);
    return true;
  });
  ASSERT_EQ(seqs.size(), 10u);
  EXPECT_EQ(seqs.front(), 255u);
  EXPECT_EQ(seqs.back(), 264u);
  EXPECT_EQ(r.chunks_decoded(), 53u);

  // Stopping after 3 messages decodes the first chunk only.
  int n = 0;
  r.ReadMessages(0, UINT64_MAX, [&](const MessageView&) { return ++n < 3; });
  EXPECT_EQ(n, 3);
  EXPECT_EQ(r.chunks_decoded(), 54u);
}

// A finished file (zstd, 100 chunks of 10 messages) cut at many byte positions: the reader
// keeps exactly the messages of the chunks that end before the cut.
TEST_F(Seeking, CutAnywhereGivesTheCompleteChunks) {
  const Bytes full = ReadBytes(path_);
  std::vector<uint64_t> chunk_ends;
  {
    Reader r = Reader::Open(path_);
    for (const ChunkInfo& ci : r.chunks()) chunk_ends.push_back(ci.chunk_start_offset + ci.chunk_length);
  }
  ASSERT_EQ(chunk_ends.size(), 100u);
  std::vector<size_t> cuts;
  for (size_t c = 0; c < full.size(); c += 37) cuts.push_back(c);
  for (const uint64_t e : chunk_ends) {
    cuts.push_back(e - 1);
    cuts.push_back(e);
    cuts.push_back(e + 1);
  }
  for (size_t c = full.size() - 60; c < full.size(); ++c) cuts.push_back(c);  // inside summary and footer
  const auto cut_path = TempPath("seek_cut");
  for (const size_t c : cuts) {
    WriteBytes(cut_path, Bytes(full.begin(), full.begin() + static_cast<ptrdiff_t>(c)));
    size_t complete = 0;
    for (const uint64_t e : chunk_ends) complete += e <= c ? 1 : 0;
    try {
      Reader r = Reader::Open(cut_path);
      EXPECT_TRUE(r.truncated()) << "cut " << c;
      EXPECT_FALSE(r.indexed()) << "cut " << c;
      EXPECT_LE(r.good_data_end_offset(), c);
      const auto got = ReadAll(r);
      ASSERT_EQ(got.size(), complete * 10) << "cut at " << c << ": " << r.truncation_reason();
      for (size_t i = 0; i < got.size(); ++i) ASSERT_EQ(got[i].sequence, i) << "cut " << c;
      EXPECT_EQ(r.statistics().message_count, complete * 10) << "cut " << c;
    } catch (const std::exception& e) {
      ADD_FAILURE() << "cut at " << c << " threw: " << e.what();
    }
  }
  std::filesystem::remove(cut_path);
}

// A writer process killed (SIGKILL) after Flush: what was flushed is all there, and what
// was written after the flush (still in the open chunk) is gone.
TEST(McapTruncation, WriterKilledAfterFlushKeepsEverythingFlushed) {
  const auto path = TempPath("killed");
  int pipe_fd[2];
  ASSERT_EQ(::pipe(pipe_fd), 0);
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    ::close(pipe_fd[0]);
    WriterOptions opts;
    opts.chunk_size_bytes = 1 << 20;
    opts.chunk_max_age_ns = UINT64_MAX;
    Writer w = Writer::Open(path, opts);
    w.AddChannel(w.AddSchema("S", "omgidl", "struct S { long a; };"), "/s", "cdr");
    w.AddMetadata("m", {{"a", "b"}});
    for (uint32_t i = 0; i < 700; ++i) {
      const uint8_t d[3] = {1, 2, uint8_t(i)};
      w.Write(1, i, 1000 + i, 1000 + i, d);
      if (i == 299 || i == 499) w.Flush();  // two chunks: 300 and 200 messages
    }
    const uint64_t flushed = w.bytes_written();
    (void)!::write(pipe_fd[1], &flushed, sizeof flushed);
    ::kill(::getpid(), SIGKILL);  // messages 500..699 are only in memory
    ::_exit(3);
  }
  ::close(pipe_fd[1]);
  uint64_t flushed = 0;
  ASSERT_EQ(::read(pipe_fd[0], &flushed, sizeof flushed), static_cast<ssize_t>(sizeof flushed));
  ::close(pipe_fd[0]);
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFSIGNALED(status));
  EXPECT_EQ(WTERMSIG(status), SIGKILL);

  EXPECT_EQ(std::filesystem::file_size(path), flushed);
  Reader r = Reader::Open(path);
  EXPECT_TRUE(r.truncated());
  EXPECT_FALSE(r.indexed());
  EXPECT_EQ(r.good_data_end_offset(), flushed);
  EXPECT_EQ(r.chunks().size(), 2u);
  ASSERT_EQ(r.schemas().size(), 1u);
  EXPECT_EQ(r.schemas()[0].name, "S");
  ASSERT_EQ(r.channels().size(), 1u);
  EXPECT_EQ(r.channels()[0].topic, "/s");
  ASSERT_EQ(r.metadata().size(), 1u);
  EXPECT_EQ(r.metadata()[0].metadata.at("a"), "b");
  const auto got = ReadAll(r);
  ASSERT_EQ(got.size(), 500u);
  for (uint32_t i = 0; i < 500; ++i) {
    ASSERT_EQ(got[i].sequence, i);
    ASSERT_EQ(got[i].data, (Bytes{1, 2, uint8_t(i)}));
  }
  EXPECT_EQ(r.statistics().message_count, 500u);
  std::filesystem::remove(path);
}

TEST(McapTruncation, EmptyAndMagicOnlyFilesAreEmptyTruncatedFiles) {
  const auto path = TempPath("tiny");
  WriteBytes(path, {});
  EXPECT_TRUE(Reader::Open(path).truncated());
  WriteBytes(path, {0x89, 'M', 'C'});
  EXPECT_TRUE(Reader::Open(path).truncated());
  WriteBytes(path, {'N', 'O', 'T', 'M', 'C', 'A', 'P', '!', 0, 0});
  try {
    Reader::Open(path);
    ADD_FAILURE() << "bad magic accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("bad magic"), std::string::npos) << e.what();
  }
  try {
    Reader::Open(path.string() + ".missing");
    ADD_FAILURE() << "missing file opened";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("No such file"), std::string::npos) << e.what();
  }
  std::filesystem::remove(path);
}

TEST(McapWriter, OpenNamesThePathAndErrno) {
  try {
    Writer::Open("/nonexistent-dir/x.mcap");
    ADD_FAILURE() << "opened";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent-dir/x.mcap"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("No such file or directory"), std::string::npos) << e.what();
  }
}

// Corruption: the first chunk starts at offset 8 + 9 + (4 + 0) + (4 + 10 "kwsim-mcap") = 35.
constexpr size_t kFirstChunk = 35;

class Corruption : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    path_ = TempPath("corrupt_" + (GetParam().empty() ? std::string("none") : GetParam()));
    WriterOptions opts;
    opts.compression = GetParam();
    opts.chunk_max_age_ns = 10'000'000;
    Writer w = Writer::Open(path_, opts);
    w.AddChannel(0, "/m", "raw");
    for (uint32_t i = 0; i < 100; ++i) {
      const uint8_t d[8] = {uint8_t(i), 1, 2, 3, 4, 5, 6, 7};
      w.Write(1, i, i * 1'000'000ull, i * 1'000'000ull, d);
    }
    w.Close();
    bytes_ = ReadBytes(path_);
    ASSERT_EQ(bytes_[kFirstChunk], 0x06);
  }
  void TearDown() override { std::filesystem::remove(path_); }
  std::string ReadError(const Bytes& b) {
    WriteBytes(path_, b);
    try {
      Reader r = Reader::Open(path_);
      ReadAll(r);
    } catch (const std::runtime_error& e) {
      return e.what();
    }
    return "";
  }
  std::filesystem::path path_;
  Bytes bytes_;
};

TEST_P(Corruption, FlippedByteInAChunkNamesTheChunkOffset) {
  Bytes b = bytes_;
  b[kFirstChunk + 9 + 40 + 4 + 10] ^= 0x40;  // inside the records (after the chunk fields)
  const std::string err = ReadError(b);
  EXPECT_NE(err.find(path_.string()), std::string::npos) << err;
  EXPECT_TRUE(err.find("chunk at offset 35") != std::string::npos ||
              err.find("Chunk record (op 0x06) at offset 35:") != std::string::npos)
      << err;
  if (GetParam().empty()) {
    EXPECT_NE(err.find("CRC mismatch"), std::string::npos) << err;
  }

  // Without its footer the file is read linearly: the bad chunk ends the good data.
  WriteBytes(path_, Bytes(b.begin(), b.end() - 20));
  Reader r = Reader::Open(path_);
  EXPECT_TRUE(r.truncated());
  EXPECT_EQ(r.good_data_end_offset(), kFirstChunk);
  EXPECT_TRUE(r.truncation_reason().find("chunk at offset 35") != std::string::npos ||
              r.truncation_reason().find("Chunk record (op 0x06) at offset 35:") != std::string::npos)
      << r.truncation_reason();
  EXPECT_EQ(ReadAll(r).size(), 0u);
}

TEST_P(Corruption, HugeLengthsAreErrorsWithoutHugeAllocations) {
  g_max_alloc_bytes = 0;
  // Chunk record length 2^60.
  Bytes b = bytes_;
  PutU64At(b, kFirstChunk + 1, k2To60);
  std::string err = ReadError(b);
  EXPECT_NE(err.find("Chunk record (op 0x06) at offset 35"), std::string::npos) << err;
  EXPECT_NE(err.find("length = 1152921504606846976"), std::string::npos) << err;

  // uncompressed_size 2^60: over the 1 GiB bound.
  b = bytes_;
  PutU64At(b, kFirstChunk + 9 + 16, k2To60);
  err = ReadError(b);
  EXPECT_NE(err.find("field uncompressed_size"), std::string::npos) << err;
  EXPECT_NE(err.find("1152921504606846976 exceeds the bound of 1073741824"), std::string::npos) << err;

  // uncompressed_size 512 MiB: under the bound, but more than the chunk can hold.
  b = bytes_;
  PutU64At(b, kFirstChunk + 9 + 16, uint64_t{1} << 29);
  err = ReadError(b);
  EXPECT_NE(err.find("field uncompressed_size"), std::string::npos) << err;
  EXPECT_NE(err.find("offset 35"), std::string::npos) << err;

  // The same huge chunk length in a file without footer: the good data ends there.
  b = bytes_;
  PutU64At(b, kFirstChunk + 1, k2To60);
  WriteBytes(path_, Bytes(b.begin(), b.end() - 20));
  {
    Reader r = Reader::Open(path_);
    EXPECT_TRUE(r.truncated());
    EXPECT_EQ(r.good_data_end_offset(), kFirstChunk);
    EXPECT_NE(r.truncation_reason().find("length = 1152921504606846976"), std::string::npos)
        << r.truncation_reason();
  }

  // A summary record of length 2^60 (summary CRC set to 0 so that the length is what fails).
  b = bytes_;
  const size_t footer = b.size() - 8 - 29;
  const uint64_t summary_start = U64At(b, footer + 9);
  for (int i = 0; i < 4; ++i) b[footer + 25 + i] = 0;
  PutU64At(b, summary_start + 1, k2To60);
  err = ReadError(b);
  EXPECT_NE(err.find("at offset " + std::to_string(summary_start) + ": field length = 1152921504606846976"),
            std::string::npos)
      << err;

  // A flipped summary byte with the CRC in place: a CRC error naming the summary offset.
  b = bytes_;
  b[summary_start + 12] ^= 1;
  err = ReadError(b);
  EXPECT_NE(err.find("summary at offset " + std::to_string(summary_start) + ": CRC mismatch"), std::string::npos)
      << err;

  EXPECT_LT(g_max_alloc_bytes.load(), size_t{1} << 20);
}

INSTANTIATE_TEST_SUITE_P(Compression, Corruption, ::testing::Values(std::string("zstd"), std::string("")));

TEST(McapWriter, RejectsBadOptionsAndUnknownIds) {
  WriterOptions bad;
  bad.compression = "lz4";
  EXPECT_THROW(bad.ValidateOrThrow(), std::invalid_argument);
  const auto path = TempPath("ids");
  Writer w = Writer::Open(path, {});
  EXPECT_THROW(w.AddChannel(5, "/x", "raw"), std::invalid_argument);
  const uint8_t d[1] = {0};
  EXPECT_THROW(w.Write(1, 0, 0, 0, d), std::invalid_argument);
  w.Close();
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace kwsim::mcap
