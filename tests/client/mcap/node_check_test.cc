// Cross-check with the standard readers: tests/node/mcap_check.mjs reads our files with
// @mcap/core (indexed, CRCs validated, and stream mode) and decodes the CDR messages
// with @foxglove/omgidl-serialization from the schema text in the file.
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "client/mcap/mcap.h"
#include "tests/client/mcap/test_util.h"
#include "tests/support/node_mcap.h"

namespace kwsim::mcap {
namespace {

using test::Bytes;
using test::ReadBytes;
using test::TempPath;
using test::WriteBytes;
using nlohmann::json;

constexpr const char* kSchemaP =
    "module t { @final struct P { double x; unsigned long long n; string<16> s; sequence<octet, 8> b; }; };";

// XCDR1 little endian, hand-rolled: encapsulation 00 01 00 00, then each field aligned to
// its size counted from the first byte after those 4.
class Cdr {
 public:
  Cdr() : b_{0x00, 0x01, 0x00, 0x00} {}
  Cdr& F64(double v) {
    uint64_t u;
    std::memcpy(&u, &v, 8);
    return U64(u);
  }
  Cdr& U64(uint64_t v) { return Raw(v, 8); }
  Cdr& U32(uint32_t v) { return Raw(v, 4); }
  Cdr& Str(const std::string& s) {
    U32(static_cast<uint32_t>(s.size() + 1));  // the length counts the NUL
    b_.insert(b_.end(), s.begin(), s.end());
    b_.push_back(0);
    return *this;
  }
  Cdr& Octets(const Bytes& o) {
    U32(static_cast<uint32_t>(o.size()));
    b_.insert(b_.end(), o.begin(), o.end());
    return *this;
  }
  const Bytes& bytes() const { return b_; }

 private:
  Cdr& Raw(uint64_t v, size_t n) {
    while ((b_.size() - 4) % n != 0) b_.push_back(0);
    for (size_t i = 0; i < n; ++i) b_.push_back(static_cast<uint8_t>(v >> (8 * i)));
    return *this;
  }
  Bytes b_;
};

Bytes EncodeP(double x, uint64_t n, const std::string& s, const Bytes& b) {
  return Cdr().F64(x).U64(n).Str(s).Octets(b).bytes();
}

TEST(McapNode, CdrEncoderMatchesHandBytes) {
  // x = 1.5 (0x3FF8000000000000), n = 7, s = "hi" (length 3 with NUL, ends at body 23,
  // one pad byte), b = {1, 2, 3}.
  const Bytes want = {0x00, 0x01, 0x00, 0x00,
                      0, 0, 0, 0, 0, 0, 0xF8, 0x3F,
                      7, 0, 0, 0, 0, 0, 0, 0,
                      3, 0, 0, 0, 'h', 'i', 0,
                      0,
                      3, 0, 0, 0, 1, 2, 3};
  EXPECT_EQ(EncodeP(1.5, 7, "hi", {1, 2, 3}), want);
}

// tests/support's runner fails (never skips) when node or tests/node/node_modules is missing.
bool RunNode(const std::string& args, json* out) { return kwsim::test::RunMcapCheck(args, out); }

std::string ReadText(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// /p: 60 messages t::P at 0, 1, ..., 59 ms; /vec: 30 messages kwsim::Vec3 (schema: the
// whole idl/kwsim.idl) at 0.5, 2.5, ..., 58.5 ms. Chunks close by age every 10 ms: 6 chunks.
constexpr uint64_t k2To60 = uint64_t{1} << 60;

void WriteCrossCheckFile(const std::filesystem::path& path) {
  WriterOptions opts;
  opts.profile = "kwsim-test";
  opts.library = "kwsim-mcap node check";
  opts.chunk_max_age_ns = 10'000'000;
  Writer w = Writer::Open(path, opts);
  const uint16_t sp = w.AddSchema("t::P", "omgidl", kSchemaP);
  const uint16_t sv = w.AddSchema("kwsim::Vec3", "omgidl", ReadText(std::filesystem::path(KWSIM_SOURCE_DIR) / "idl" / "kwsim.idl"));
  const uint16_t cp = w.AddChannel(sp, "/p", "cdr", {{"rate_hz", "1000"}});
  const uint16_t cv = w.AddChannel(sv, "/vec", "cdr");
  w.AddMetadata("session", {{"trainee", "t-01"}});
  for (uint32_t i = 0; i < 60; ++i) {
    Bytes b;
    for (uint32_t k = 0; k < i % 9; ++k) b.push_back(static_cast<uint8_t>(i + k));
    std::string name = std::to_string(i);
    name.insert(name.begin(), 'm');
    const Bytes p = EncodeP(i * 0.5 + 0.25, k2To60 + i, name, b);
    w.Write(cp, i, i * 1'000'000ull, i * 1'000'000ull + 3, p);
    if (i % 2 == 0) {
      const uint32_t j = i / 2;
      const Bytes v = Cdr().F64(j).F64(-double(j)).F64(0.125).bytes();
      w.Write(cv, j, i * 1'000'000ull + 500'000, i * 1'000'000ull + 500'000, v);
    }
  }
  EXPECT_EQ(w.chunk_count(), 5u);  // the sixth is still open
  w.Close();
  EXPECT_EQ(w.chunk_count(), 6u);
}

TEST(McapNode, IndexedReaderDecodesWhatWeWrote) {
  const auto path = TempPath("node_indexed");
  WriteCrossCheckFile(path);
  json j;
  ASSERT_TRUE(RunNode(path.string(), &j));
  EXPECT_EQ(j["mode"], "indexed");
  EXPECT_EQ(j["header"]["profile"], "kwsim-test");
  EXPECT_EQ(j["header"]["library"], "kwsim-mcap node check");
  EXPECT_EQ(j["schemas"], json::parse(R"([{"id":1,"name":"t::P","encoding":"omgidl"},
                                          {"id":2,"name":"kwsim::Vec3","encoding":"omgidl"}])"));
  EXPECT_EQ(j["channels"], json::parse(R"([
      {"id":1,"topic":"/p","schemaId":1,"messageEncoding":"cdr","metadata":{"rate_hz":"1000"}},
      {"id":2,"topic":"/vec","schemaId":2,"messageEncoding":"cdr","metadata":{}}])"));
  const json& st = j["statistics"];
  EXPECT_EQ(st["messageCount"], "90");
  EXPECT_EQ(st["schemaCount"], 2);
  EXPECT_EQ(st["channelCount"], 2);
  EXPECT_EQ(st["metadataCount"], 1);
  EXPECT_EQ(st["chunkCount"], 6);
  EXPECT_EQ(st["messageStartTime"], "0");
  EXPECT_EQ(st["messageEndTime"], "59000000");
  EXPECT_EQ(st["channelMessageCounts"], json::parse(R"({"1":"60","2":"30"})"));
  EXPECT_EQ(j["chunkCount"], 6);
  EXPECT_NE(j["dataSectionCrc"], 0);
  EXPECT_EQ(j["metadata"], json::parse(R"([{"name":"session","metadata":{"trainee":"t-01"}}])"));

  const json& p = j["topics"]["/p"];
  EXPECT_EQ(p["count"], 60);
  EXPECT_EQ(p["first"]["sequence"], 0);
  EXPECT_EQ(p["first"]["logTime"], "0");
  EXPECT_EQ(p["first"]["publishTime"], "3");
  EXPECT_EQ(p["first"]["decoded"], json::parse(R"({"x":0.25,"n":"1152921504606846976","s":"m0","b":[]})"));
  EXPECT_EQ(p["last"]["sequence"], 59);
  EXPECT_EQ(p["last"]["logTime"], "59000000");
  // i = 59: x = 29.75, n = 2^60 + 59, b = 59 % 9 = 5 bytes from 59.
  EXPECT_EQ(p["last"]["decoded"],
            json::parse(R"({"x":29.75,"n":"1152921504606847035","s":"m59","b":[59,60,61,62,63]})"));
  const json& v = j["topics"]["/vec"];
  EXPECT_EQ(v["count"], 30);
  EXPECT_EQ(v["first"]["logTime"], "500000");
  EXPECT_EQ(v["first"]["decoded"]["x"], 0.0);
  EXPECT_EQ(v["first"]["decoded"]["y"], 0.0);
  EXPECT_EQ(v["first"]["decoded"]["z"], 0.125);
  EXPECT_EQ(v["last"]["logTime"], "58500000");
  EXPECT_EQ(v["last"]["decoded"], json::parse(R"({"x":29,"y":-29,"z":0.125})"));
  // Seek from (0 + 59 ms) / 2 = 29.5 ms: /p 30..59 (30) and /vec at 30.5..58.5 ms (15).
  EXPECT_EQ(j["seek"]["startTime"], "29500000");
  EXPECT_EQ(j["seek"]["count"], 45);
  std::filesystem::remove(path);
}

TEST(McapNode, StreamReaderGetsTheCompleteChunksOfACutFile) {
  const auto path = TempPath("node_stream");
  WriteCrossCheckFile(path);
  json full;
  ASSERT_TRUE(RunNode(path.string() + " --stream", &full));
  EXPECT_EQ(full["stream"]["messages"], 90);
  EXPECT_EQ(full["stream"]["endedCleanly"], true);
  EXPECT_EQ(full["stream"]["error"], nullptr);
  EXPECT_EQ(full["metadata"].size(), 1u);

  // Cut 20 bytes into the fourth chunk: chunks 1-3 hold /p 0..29 and /vec at 0.5..28.5 ms.
  uint64_t cut = 0;
  {
    Reader r = Reader::Open(path);
    ASSERT_EQ(r.chunks().size(), 6u);
    cut = r.chunks()[3].chunk_start_offset + 20;
  }
  const Bytes bytes = ReadBytes(path);
  WriteBytes(path, Bytes(bytes.begin(), bytes.begin() + static_cast<ptrdiff_t>(cut)));
  json j;
  ASSERT_TRUE(RunNode(path.string() + " --stream", &j));
  EXPECT_EQ(j["mode"], "stream");
  EXPECT_EQ(j["header"]["profile"], "kwsim-test");
  EXPECT_EQ(j["stream"]["messages"], 45);
  EXPECT_EQ(j["stream"]["endedCleanly"], false);
  EXPECT_EQ(j["stream"]["error"], nullptr);
  EXPECT_EQ(j["stream"]["bytesRemaining"], 20);
  EXPECT_EQ(j["topics"]["/p"]["count"], 30);
  EXPECT_EQ(j["topics"]["/vec"]["count"], 15);
  EXPECT_EQ(j["topics"]["/p"]["last"]["decoded"]["s"], "m29");
  EXPECT_EQ(j["metadata"].size(), 1u);
  // Our reader agrees on the same cut file.
  Reader r = Reader::Open(path);
  EXPECT_TRUE(r.truncated());
  EXPECT_EQ(r.statistics().message_count, 45u);
  std::filesystem::remove(path);
}

TEST(McapNode, OmgIdlParserUnderstandsKwsimIdl) {
  json j;
  ASSERT_TRUE(RunNode("--parse-idl " + (std::filesystem::path(KWSIM_SOURCE_DIR) / "idl" / "kwsim.idl").string(), &j));
  // idl/kwsim.idl declares 25 @final structs and 13 enums in module kwsim.
  EXPECT_EQ(j["structCount"], 25);
  EXPECT_EQ(j["unreadable"], json::array());
  std::vector<std::string> names;
  for (const auto& s : j["structs"]) names.push_back(s["name"]);
  EXPECT_NE(std::find(names.begin(), names.end(), "kwsim::ToolState"), names.end());
  EXPECT_NE(std::find(names.begin(), names.end(), "kwsim::XrayImage"), names.end());
  size_t enums = 0;
  for (const auto& m : j["modules"]) enums += m["name"] != "kwsim" ? 1 : 0;
  EXPECT_EQ(enums, 13u);
}

}  // namespace
}  // namespace kwsim::mcap
