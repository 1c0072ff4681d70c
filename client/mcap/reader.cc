// MCAP reader: uses the summary when the footer is valid, otherwise scans the data
// section and keeps what is complete (a recording cut off by SIGKILL).
#define ZSTD_STATIC_LINKING_ONLY  // ZSTD_decompressBound: the most a compressed size can give
#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zstd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <tuple>
#include <utility>

#include "client/mcap/internal.h"
#include "client/mcap/mcap.h"

namespace kwsim::mcap {

using namespace internal;

const char* internal::OpName(uint8_t op) {
  switch (static_cast<Op>(op)) {
    case Op::kHeader: return "Header";
    case Op::kFooter: return "Footer";
    case Op::kSchema: return "Schema";
    case Op::kChannel: return "Channel";
    case Op::kMessage: return "Message";
    case Op::kChunk: return "Chunk";
    case Op::kMessageIndex: return "MessageIndex";
    case Op::kChunkIndex: return "ChunkIndex";
    case Op::kAttachment: return "Attachment";
    case Op::kAttachmentIndex: return "AttachmentIndex";
    case Op::kStatistics: return "Statistics";
    case Op::kMetadata: return "Metadata";
    case Op::kMetadataIndex: return "MetadataIndex";
    case Op::kSummaryOffset: return "SummaryOffset";
    case Op::kDataEnd: return "DataEnd";
  }
  return "unknown";
}

namespace {

constexpr uint64_t kRecordPrefix = 9;     // opcode u8 + length u64
constexpr uint64_t kFooterRecord = 29;    // prefix + summary_start + summary_offset_start + crc
constexpr uint64_t kMessageFixed = 22;    // channel u16, sequence u32, log_time u64, publish_time u64

std::string Hex(uint8_t op) {
  char buf[8];
  std::snprintf(buf, sizeof buf, "0x%02X", op);
  return buf;
}

// A bounds-checked view of one record's content (or of a region of the file). Every
// failure names the file, the record (opcode and offset), the field and the field offset.
class Cursor {
 public:
  Cursor(const std::string& file, uint8_t op, uint64_t record_offset, const uint8_t* data, uint64_t size,
         uint64_t data_offset)
      : file_(file), op_(op), record_offset_(record_offset), data_(data), size_(size), base_(data_offset) {}

  uint64_t remaining() const { return size_ - pos_; }
  uint64_t file_offset() const { return base_ + pos_; }
  uint64_t pos() const { return pos_; }

  [[noreturn]] void Fail(const char* field, const std::string& what) const {
    throw std::runtime_error(file_ + ": " + OpName(op_) + " record (op " + Hex(op_) + ") at offset " +
                             std::to_string(record_offset_) + ": field " + field + " at offset " +
                             std::to_string(file_offset()) + ": " + what);
  }
  void Need(const char* field, uint64_t n) const {
    if (n > remaining()) {
      Fail(field, "needs " + std::to_string(n) + " bytes, " + std::to_string(remaining()) + " remain");
    }
  }
  uint8_t U8(const char* f) { Need(f, 1); return data_[pos_++]; }
  uint16_t U16(const char* f) { Need(f, 2); const uint16_t v = GetU16(data_ + pos_); pos_ += 2; return v; }
  uint32_t U32(const char* f) { Need(f, 4); const uint32_t v = GetU32(data_ + pos_); pos_ += 4; return v; }
  uint64_t U64(const char* f) { Need(f, 8); const uint64_t v = GetU64(data_ + pos_); pos_ += 8; return v; }
  std::span<const uint8_t> Bytes(const char* f, uint64_t n) {
    Need(f, n);
    std::span<const uint8_t> s(data_ + pos_, n);
    pos_ += n;
    return s;
  }
  std::string String(const char* f) {
    const uint64_t at = pos_;
    const uint32_t n = U32(f);
    if (n > remaining()) {
      pos_ = at;
      Fail(f, "string length " + std::to_string(n) + " exceeds the " + std::to_string(remaining() - 4) +
                  " bytes left in the record");
    }
    const auto s = Bytes(f, n);
    return std::string(reinterpret_cast<const char*>(s.data()), s.size());
  }
  // A u32-byte-length-prefixed map or array: returns a cursor over its entries.
  Cursor Sub(const char* f) {
    const uint64_t at = pos_;
    const uint32_t n = U32(f);
    if (n > remaining()) {
      pos_ = at;
      Fail(f, "length " + std::to_string(n) + " exceeds the " + std::to_string(remaining() - 4) +
                  " bytes left in the record");
    }
    Cursor c(file_, op_, record_offset_, data_ + pos_, n, base_ + pos_);
    pos_ += n;
    return c;
  }
  std::map<std::string, std::string> StringMap(const char* f) {
    Cursor m = Sub(f);
    std::map<std::string, std::string> out;
    while (m.remaining() > 0) {
      std::string k = m.String(f);
      out[std::move(k)] = m.String(f);
    }
    return out;
  }

 private:
  const std::string& file_;
  uint8_t op_;
  uint64_t record_offset_;
  const uint8_t* data_;
  uint64_t size_;
  uint64_t base_;
  uint64_t pos_ = 0;
};

Schema ParseSchema(Cursor& c) {
  Schema s;
  s.id = c.U16("id");
  s.name = c.String("name");
  s.encoding = c.String("encoding");
  const uint32_t n = c.U32("data");
  const auto d = c.Bytes("data", n);
  s.data.assign(reinterpret_cast<const char*>(d.data()), d.size());
  return s;
}

Channel ParseChannel(Cursor& c) {
  Channel ch;
  ch.id = c.U16("id");
  ch.schema_id = c.U16("schema_id");
  ch.topic = c.String("topic");
  ch.message_encoding = c.String("message_encoding");
  ch.metadata = c.StringMap("metadata");
  return ch;
}

Metadata ParseMetadata(Cursor& c) {
  Metadata m;
  m.name = c.String("name");
  m.metadata = c.StringMap("metadata");
  return m;
}

Statistics ParseStatistics(Cursor& c) {
  Statistics s;
  s.message_count = c.U64("message_count");
  s.schema_count = c.U16("schema_count");
  s.channel_count = c.U32("channel_count");
  s.attachment_count = c.U32("attachment_count");
  s.metadata_count = c.U32("metadata_count");
  s.chunk_count = c.U32("chunk_count");
  s.message_start_time_ns = c.U64("message_start_time");
  s.message_end_time_ns = c.U64("message_end_time");
  Cursor m = c.Sub("channel_message_counts");
  while (m.remaining() > 0) {
    const uint16_t id = m.U16("channel_message_counts");
    s.channel_message_counts[id] = m.U64("channel_message_counts");
  }
  return s;
}

ChunkInfo ParseChunkIndex(Cursor& c) {
  ChunkInfo ci;
  ci.message_start_time_ns = c.U64("message_start_time");
  ci.message_end_time_ns = c.U64("message_end_time");
  ci.chunk_start_offset = c.U64("chunk_start_offset");
  ci.chunk_length = c.U64("chunk_length");
  Cursor m = c.Sub("message_index_offsets");
  while (m.remaining() > 0) {
    const uint16_t id = m.U16("message_index_offsets");
    ci.message_index_offsets[id] = m.U64("message_index_offsets");
  }
  ci.message_index_length = c.U64("message_index_length");
  ci.compression = c.String("compression");
  ci.compressed_size = c.U64("compressed_size");
  ci.uncompressed_size = c.U64("uncompressed_size");
  return ci;
}

// One unit of ReadMessages: a chunk, or (in a scanned file) a Message outside any chunk.
struct Unit {
  uint64_t start_ns;
  uint64_t end_ns;
  uint64_t file_offset;
  int64_t chunk;  // index into chunks, or -1 for a loose message at file_offset
};

}  // namespace

struct Reader::Impl {
  std::string path;
  int fd = -1;
  const uint8_t* file = nullptr;
  uint64_t size = 0;

  bool indexed = false;
  bool truncated = false;
  uint64_t good_end = 0;
  std::string reason;

  std::string profile;
  std::string library;
  std::vector<Schema> schemas;
  std::vector<Channel> channels;
  std::vector<Metadata> metadata;
  Statistics stats;
  std::vector<ChunkInfo> chunks;
  std::vector<uint64_t> loose_messages;  // file offsets of Message records outside chunks

  ZSTD_DCtx* dctx = nullptr;
  std::vector<std::vector<uint8_t>> buffers;  // decompressed chunks of the current cluster
  uint64_t decoded = 0;

  [[noreturn]] void Fail(const std::string& what) const { throw std::runtime_error(path + ": " + what); }

  Cursor RecordAt(uint64_t offset, uint64_t limit, uint8_t* op_out) const {
    // The caller has checked that 9 bytes fit before `limit`.
    const uint8_t op = file[offset];
    const uint64_t len = GetU64(file + offset + 1);
    if (len > limit - offset - kRecordPrefix) {
      Fail(std::string(OpName(op)) + " record (op " + Hex(op) + ") at offset " + std::to_string(offset) +
           ": field length = " + std::to_string(len) + " exceeds the " +
           std::to_string(limit - offset - kRecordPrefix) + " bytes left in its section");
    }
    *op_out = op;
    return Cursor(path, op, offset, file + offset + kRecordPrefix, len, offset + kRecordPrefix);
  }

  void AddSchema(Schema s) {
    for (const Schema& e : schemas) {
      if (e.id == s.id) return;
    }
    schemas.push_back(std::move(s));
  }
  void AddChannel(Channel ch) {
    for (const Channel& e : channels) {
      if (e.id == ch.id) return;
    }
    channels.push_back(std::move(ch));
  }

  // Validates a chunk record against its index entry, decompresses it (into `buf` when
  // compressed) and checks its CRC. Returns the uncompressed records.
  std::span<const uint8_t> DecodeChunk(const ChunkInfo& ci, std::vector<uint8_t>& buf) {
    const uint64_t at = ci.chunk_start_offset;
    if (at > size || size - at < kRecordPrefix || ci.chunk_length > size - at) {
      Fail("ChunkIndex for chunk at offset " + std::to_string(at) + ": chunk_length " +
           std::to_string(ci.chunk_length) + " runs past the end of the file (" + std::to_string(size) + " bytes)");
    }
    uint8_t op = 0;
    Cursor c = RecordAt(at, at + ci.chunk_length, &op);
    if (op != static_cast<uint8_t>(Op::kChunk)) {
      Fail("chunk at offset " + std::to_string(at) + ": opcode " + Hex(op) + ", expected 0x06 (Chunk)");
    }
    c.U64("message_start_time");
    c.U64("message_end_time");
    const uint64_t uncompressed_size = c.U64("uncompressed_size");
    const uint32_t crc = c.U32("uncompressed_crc");
    const std::string compression = c.String("compression");
    const uint64_t records_len = c.U64("records");
    const auto records = c.Bytes("records", records_len);
    if (uncompressed_size > kMaxChunkUncompressedBytes) {
      c.Fail("uncompressed_size", std::to_string(uncompressed_size) + " exceeds the bound of " +
                                      std::to_string(kMaxChunkUncompressedBytes) + " bytes");
    }
    std::span<const uint8_t> out;
    if (compression.empty()) {
      if (uncompressed_size != records_len) {
        c.Fail("uncompressed_size", std::to_string(uncompressed_size) + " differs from the " +
                                        std::to_string(records_len) + " bytes of an uncompressed chunk");
      }
      out = records;
    } else if (compression == "zstd") {
      const unsigned long long bound = ZSTD_decompressBound(records.data(), records.size());
      if (bound == ZSTD_CONTENTSIZE_ERROR) {
        c.Fail("records", "not a valid zstd frame (chunk at offset " + std::to_string(at) + ")");
      }
      if (uncompressed_size > bound) {
        c.Fail("uncompressed_size", std::to_string(uncompressed_size) + " exceeds the " + std::to_string(bound) +
                                        " bytes that its " + std::to_string(records_len) +
                                        " compressed bytes can give");
      }
      // The frame header's content size is only a claim: a zstd block yields at most 128 KiB
      // and takes at least 4 bytes (an RLE block), so check before allocating what it claims.
      const uint64_t can_give = records.size() / 4 * (uint64_t{128} << 10) + (uint64_t{128} << 10);
      if (uncompressed_size > can_give) {
        c.Fail("uncompressed_size", std::to_string(uncompressed_size) + " is more than " +
                                        std::to_string(records_len) + " bytes of zstd blocks can give (" +
                                        std::to_string(can_give) + ")");
      }
      if (!dctx) dctx = ZSTD_createDCtx();
      buf.resize(uncompressed_size);
      const size_t n = ZSTD_decompressDCtx(dctx, buf.data(), buf.size(), records.data(), records.size());
      if (ZSTD_isError(n) || n != uncompressed_size) {
        c.Fail("records", "zstd decompression of chunk at offset " + std::to_string(at) + " failed: " +
                              (ZSTD_isError(n) ? std::string(ZSTD_getErrorName(n))
                                               : "got " + std::to_string(n) + " bytes, uncompressed_size says " +
                                                     std::to_string(uncompressed_size)));
      }
      out = std::span<const uint8_t>(buf.data(), n);
    } else {
      c.Fail("compression", "'" + compression + "' is not supported (zstd or none)");
    }
    ++decoded;
    if (crc != 0) {
      const uint32_t got = Crc32(0, out.data(), out.size());
      if (got != crc) {
        char msg[160];
        std::snprintf(msg, sizeof msg, "chunk at offset %llu: CRC mismatch: records give 0x%08X, uncompressed_crc says 0x%08X",
                      static_cast<unsigned long long>(at), got, crc);
        Fail(msg);
      }
    }
    return out;
  }

  // Reading merges chunks by their declared time ranges: a message outside its chunk's
  // range would come out of log-time order, so the chunk is corrupt.
  static void CheckInChunkRange(const ChunkInfo& ci, uint64_t log_time_ns, const Cursor& c) {
    if (log_time_ns < ci.message_start_time_ns || log_time_ns > ci.message_end_time_ns) {
      c.Fail("log_time", std::to_string(log_time_ns) + " is outside the chunk's message time range [" +
                             std::to_string(ci.message_start_time_ns) + ", " + std::to_string(ci.message_end_time_ns) + "]");
    }
  }

  // Calls `fn(record_offset_in_chunk, op, cursor)` for every record in decoded chunk records.
  template <typename Fn>
  void ForEachInChunk(const ChunkInfo& ci, std::span<const uint8_t> records, Fn&& fn) const {
    uint64_t pos = 0;
    while (pos < records.size()) {
      if (records.size() - pos < kRecordPrefix) {
        Fail("chunk at offset " + std::to_string(ci.chunk_start_offset) + ": record at chunk offset " +
             std::to_string(pos) + ": " + std::to_string(records.size() - pos) +
             " bytes left, too few for an opcode and length");
      }
      const uint8_t op = records[pos];
      const uint64_t len = GetU64(records.data() + pos + 1);
      if (len > records.size() - pos - kRecordPrefix) {
        Fail("chunk at offset " + std::to_string(ci.chunk_start_offset) + ": " + OpName(op) + " record (op " +
             Hex(op) + ") at chunk offset " + std::to_string(pos) + ": field length = " + std::to_string(len) +
             " exceeds the " + std::to_string(records.size() - pos - kRecordPrefix) + " bytes left in the chunk");
      }
      // Offsets inside a chunk are named relative to the uncompressed records.
      Cursor c(path, op, pos, records.data() + pos + kRecordPrefix, len, pos + kRecordPrefix);
      fn(pos, op, c);
      pos += kRecordPrefix + len;
    }
  }

  void OpenIndexed(uint64_t header_end, uint64_t footer_at) {
    Cursor f(path, static_cast<uint8_t>(Op::kFooter), footer_at, file + footer_at + kRecordPrefix, 20,
             footer_at + kRecordPrefix);
    const uint64_t summary_start = f.U64("summary_start");
    const uint64_t summary_offset_start = f.U64("summary_offset_start");
    const uint32_t summary_crc = f.U32("summary_crc");
    if (summary_start < header_end || summary_start > footer_at) {
      Fail("Footer at offset " + std::to_string(footer_at) + ": field summary_start = " +
           std::to_string(summary_start) + " outside [" + std::to_string(header_end) + ", " +
           std::to_string(footer_at) + "]");
    }
    if (summary_offset_start != 0 && (summary_offset_start < summary_start || summary_offset_start > footer_at)) {
      Fail("Footer at offset " + std::to_string(footer_at) + ": field summary_offset_start = " +
           std::to_string(summary_offset_start) + " outside [" + std::to_string(summary_start) + ", " +
           std::to_string(footer_at) + "]");
    }
    if (summary_crc != 0) {
      const uint32_t got = Crc32(0, file + summary_start, footer_at + kRecordPrefix + 16 - summary_start);
      if (got != summary_crc) {
        char msg[200];
        std::snprintf(msg, sizeof msg,
                      "summary at offset %llu: CRC mismatch: bytes give 0x%08X, Footer.summary_crc says 0x%08X",
                      static_cast<unsigned long long>(summary_start), got, summary_crc);
        Fail(msg);
      }
    }
    const uint64_t summary_end = summary_offset_start != 0 ? summary_offset_start : footer_at;
    bool have_stats = false;
    for (uint64_t at = summary_start; at < summary_end;) {
      if (summary_end - at < kRecordPrefix) {
        Fail("summary record at offset " + std::to_string(at) + ": " + std::to_string(summary_end - at) +
             " bytes left, too few for an opcode and length");
      }
      uint8_t op = 0;
      Cursor c = RecordAt(at, summary_end, &op);
      switch (static_cast<Op>(op)) {
        case Op::kSchema: AddSchema(ParseSchema(c)); break;
        case Op::kChannel: AddChannel(ParseChannel(c)); break;
        case Op::kStatistics: stats = ParseStatistics(c); have_stats = true; break;
        case Op::kChunkIndex: {
          ChunkInfo ci = ParseChunkIndex(c);
          if (ci.chunk_start_offset < header_end || ci.chunk_start_offset > summary_start ||
              ci.chunk_length > summary_start - ci.chunk_start_offset) {
            Fail("ChunkIndex record at offset " + std::to_string(at) + ": chunk_start_offset " +
                 std::to_string(ci.chunk_start_offset) + " + chunk_length " + std::to_string(ci.chunk_length) +
                 " outside the data section [" + std::to_string(header_end) + ", " + std::to_string(summary_start) +
                 ")");
          }
          chunks.push_back(std::move(ci));
          break;
        }
        case Op::kMetadataIndex: {
          const uint64_t off = c.U64("offset");
          const uint64_t len = c.U64("length");
          if (off < header_end || off > summary_start || len > summary_start - off || len < kRecordPrefix) {
            c.Fail("offset", "metadata record at " + std::to_string(off) + " length " + std::to_string(len) +
                                 " is outside the data section");
          }
          uint8_t mop = 0;
          Cursor m = RecordAt(off, off + len, &mop);
          if (mop != static_cast<uint8_t>(Op::kMetadata) || m.remaining() != len - kRecordPrefix) {
            Fail("MetadataIndex record at offset " + std::to_string(at) + ": offset " + std::to_string(off) +
                 " holds op " + Hex(mop) + " of " + std::to_string(m.remaining() + kRecordPrefix) +
                 " bytes, not a Metadata record of " + std::to_string(len));
          }
          metadata.push_back(ParseMetadata(m));
          break;
        }
        default: break;  // other summary records (attachment indexes, ...) are not used
      }
      at += kRecordPrefix + c.remaining() + c.pos();
    }
    std::sort(chunks.begin(), chunks.end(),
              [](const ChunkInfo& a, const ChunkInfo& b) { return a.chunk_start_offset < b.chunk_start_offset; });
    if (!have_stats) {
      stats = Statistics{};
      stats.chunk_count = static_cast<uint32_t>(chunks.size());
    }
    indexed = true;
    good_end = size;
  }

  // Linear scan of the data section from `from`; stops at DataEnd, a Footer, or the first
  // record that is incomplete or bad (which ends the good data).
  void Scan(uint64_t from, bool footer_valid) {
    uint64_t at = from;
    bool data_end = false;
    std::vector<uint8_t> buf;
    auto stop = [&](const std::string& why) {
      truncated = true;
      reason = why;
    };
    while (true) {
      if (size - at < kRecordPrefix) {
        if (size != at) stop("record at offset " + std::to_string(at) + " is cut off after " +
                             std::to_string(size - at) + " bytes");
        else stop("file ends at offset " + std::to_string(at) + " without a DataEnd record");
        break;
      }
      const uint8_t op = file[at];
      const uint64_t len = GetU64(file + at + 1);
      if (len > size - at - kRecordPrefix) {
        stop(std::string(OpName(op)) + " record (op " + Hex(op) + ") at offset " + std::to_string(at) +
             ": field length = " + std::to_string(len) + " exceeds the " + std::to_string(size - at - kRecordPrefix) +
             " bytes left in the file");
        break;
      }
      Cursor c(path, op, at, file + at + kRecordPrefix, len, at + kRecordPrefix);
      try {
        switch (static_cast<Op>(op)) {
          case Op::kSchema: AddSchema(ParseSchema(c)); break;
          case Op::kChannel: AddChannel(ParseChannel(c)); break;
          case Op::kMetadata: metadata.push_back(ParseMetadata(c)); ++stats.metadata_count; break;
          case Op::kMessage: {
            const uint16_t ch = c.U16("channel_id");
            c.U32("sequence");
            const uint64_t t = c.U64("log_time");
            c.U64("publish_time");
            loose_messages.push_back(at);
            stats.Count(ch, t);
            break;
          }
          case Op::kChunk: ScanChunk(at, c, buf); break;
          case Op::kDataEnd: data_end = true; break;
          case Op::kFooter: data_end = true; break;
          default: break;  // MessageIndex and others: not needed to read messages
        }
      } catch (const std::exception& e) {
        stop(e.what());
        break;
      }
      if (data_end) {
        at += kRecordPrefix + len;
        if (!footer_valid) stop("data section complete, but no valid Footer after offset " + std::to_string(at));
        break;
      }
      at += kRecordPrefix + len;
    }
    good_end = at;
    stats.schema_count = static_cast<uint16_t>(schemas.size());
    stats.channel_count = static_cast<uint32_t>(channels.size());
    stats.chunk_count = static_cast<uint32_t>(chunks.size());
  }

  void ScanChunk(uint64_t at, Cursor& c, std::vector<uint8_t>& buf) {
    ChunkInfo ci;
    ci.message_start_time_ns = c.U64("message_start_time");
    ci.message_end_time_ns = c.U64("message_end_time");
    ci.uncompressed_size = c.U64("uncompressed_size");
    c.U32("uncompressed_crc");
    ci.compression = c.String("compression");
    ci.compressed_size = c.U64("records");
    ci.chunk_start_offset = at;
    ci.chunk_length = kRecordPrefix + c.remaining() + c.pos();
    const auto records = DecodeChunk(ci, buf);
    // Commit nothing from this chunk unless all of it parses.
    std::vector<Schema> new_schemas;
    std::vector<Channel> new_channels;
    std::vector<std::pair<uint16_t, uint64_t>> msgs;
    ForEachInChunk(ci, records, [&](uint64_t, uint8_t op, Cursor& r) {
      if (op == static_cast<uint8_t>(Op::kSchema)) new_schemas.push_back(ParseSchema(r));
      if (op == static_cast<uint8_t>(Op::kChannel)) new_channels.push_back(ParseChannel(r));
      if (op == static_cast<uint8_t>(Op::kMessage)) {
        r.Need("channel_id", kMessageFixed);
        const uint16_t ch = r.U16("channel_id");
        r.U32("sequence");
        const uint64_t t = r.U64("log_time");
        CheckInChunkRange(ci, t, r);
        msgs.emplace_back(ch, t);
      }
    });
    for (auto& s : new_schemas) AddSchema(std::move(s));
    for (auto& ch : new_channels) AddChannel(std::move(ch));
    for (const auto& [ch, t] : msgs) stats.Count(ch, t);
    chunks.push_back(std::move(ci));
  }
};

Reader::Reader(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Reader::Reader(Reader&&) noexcept = default;
Reader& Reader::operator=(Reader&&) noexcept = default;
Reader::~Reader() {
  if (!impl_) return;
  if (impl_->file) ::munmap(const_cast<uint8_t*>(impl_->file), impl_->size);
  if (impl_->fd >= 0) ::close(impl_->fd);
  if (impl_->dctx) ZSTD_freeDCtx(impl_->dctx);
}

Reader Reader::Open(const std::filesystem::path& path) {
  auto impl = std::make_unique<Impl>();
  Impl& r = *impl;
  Reader reader(std::move(impl));  // owns the mapping from here on, also when we throw
  r.path = path.string();
  r.fd = ::open(r.path.c_str(), O_RDONLY | O_CLOEXEC);
  if (r.fd < 0) throw std::runtime_error("mcap reader: " + r.path + ": open: " + std::strerror(errno));
  struct stat st {};
  if (::fstat(r.fd, &st) != 0) throw std::runtime_error("mcap reader: " + r.path + ": fstat: " + std::strerror(errno));
  r.size = static_cast<uint64_t>(st.st_size);
  if (r.size > 0) {
    void* p = ::mmap(nullptr, r.size, PROT_READ, MAP_PRIVATE, r.fd, 0);
    if (p == MAP_FAILED) throw std::runtime_error("mcap reader: " + r.path + ": mmap: " + std::strerror(errno));
    r.file = static_cast<const uint8_t*>(p);
  }

  // Magic: a file cut inside it (a recorder killed at once) is an empty truncated file.
  const uint64_t magic_n = std::min<uint64_t>(r.size, sizeof kMagic);
  if (r.size > 0 && std::memcmp(r.file, kMagic, magic_n) != 0) r.Fail("offset 0: not an MCAP file (bad magic)");
  if (r.size < sizeof kMagic) {
    r.truncated = true;
    r.reason = "file ends inside the leading magic (" + std::to_string(r.size) + " bytes)";
    return reader;
  }
  // Header.
  const uint64_t h = sizeof kMagic;
  if (r.size - h < kRecordPrefix || GetU64(r.file + h + 1) > r.size - h - kRecordPrefix) {
    if (r.size - h >= 1 && r.file[h] != static_cast<uint8_t>(Op::kHeader)) {
      r.Fail("offset 8: first record has op " + Hex(r.file[h]) + ", expected 0x01 (Header)");
    }
    r.truncated = true;
    r.good_end = h;
    r.reason = "Header record at offset 8 is cut off";
    return reader;
  }
  uint8_t op = 0;
  Cursor hc = r.RecordAt(h, r.size, &op);
  if (op != static_cast<uint8_t>(Op::kHeader)) {
    r.Fail("offset 8: first record has op " + Hex(op) + ", expected 0x01 (Header)");
  }
  r.profile = hc.String("profile");
  r.library = hc.String("library");
  const uint64_t header_end = h + kRecordPrefix + hc.remaining() + hc.pos();

  // Footer: a whole one right before the closing magic.
  bool footer_valid = false;
  uint64_t footer_at = 0;
  if (r.size >= header_end + kFooterRecord + sizeof kMagic &&
      std::memcmp(r.file + r.size - sizeof kMagic, kMagic, sizeof kMagic) == 0) {
    footer_at = r.size - sizeof kMagic - kFooterRecord;
    footer_valid = r.file[footer_at] == static_cast<uint8_t>(Op::kFooter) && GetU64(r.file + footer_at + 1) == 20;
  }
  if (footer_valid && GetU64(r.file + footer_at + kRecordPrefix) != 0) {
    r.OpenIndexed(header_end, footer_at);
  } else {
    r.Scan(header_end, footer_valid);
  }
  return reader;
}

bool Reader::indexed() const { return impl_->indexed; }
bool Reader::truncated() const { return impl_->truncated; }
uint64_t Reader::good_data_end_offset() const { return impl_->good_end; }
const std::string& Reader::truncation_reason() const { return impl_->reason; }
const std::string& Reader::profile() const { return impl_->profile; }
const std::string& Reader::library() const { return impl_->library; }
const std::vector<Schema>& Reader::schemas() const { return impl_->schemas; }
const std::vector<Channel>& Reader::channels() const { return impl_->channels; }
const std::vector<Metadata>& Reader::metadata() const { return impl_->metadata; }
const Statistics& Reader::statistics() const { return impl_->stats; }
const std::vector<ChunkInfo>& Reader::chunks() const { return impl_->chunks; }
uint64_t Reader::chunks_decoded() const { return impl_->decoded; }

void Reader::ReadMessages(uint64_t start_ns, uint64_t end_ns,
                          const std::function<bool(const MessageView&)>& on_message) {
  Impl& r = *impl_;
  if (start_ns >= end_ns) return;
  // Units that overlap [start, end), by start time; overlapping units form one cluster,
  // merged in memory, so only chunks that can hold a wanted message are decoded.
  std::vector<Unit> units;
  for (size_t i = 0; i < r.chunks.size(); ++i) {
    const ChunkInfo& ci = r.chunks[i];
    if (ci.message_end_time_ns >= start_ns && ci.message_start_time_ns < end_ns) {
      units.push_back({ci.message_start_time_ns, ci.message_end_time_ns, ci.chunk_start_offset,
                       static_cast<int64_t>(i)});
    }
  }
  if (!r.indexed) {
    for (const uint64_t off : r.loose_messages) {
      const uint64_t t = GetU64(r.file + off + kRecordPrefix + 6);
      if (t >= start_ns && t < end_ns) units.push_back({t, t, off, -1});
    }
  }
  std::sort(units.begin(), units.end(), [](const Unit& a, const Unit& b) {
    return std::tie(a.start_ns, a.file_offset) < std::tie(b.start_ns, b.file_offset);
  });

  struct Ref {
    uint64_t log_time_ns;
    uint64_t unit_offset;  // file order among equal times
    uint64_t record_offset;
    const uint8_t* record;  // record content
    uint64_t length;
  };
  std::vector<Ref> refs;
  size_t i = 0;
  while (i < units.size()) {
    size_t j = i + 1;
    uint64_t cluster_end = units[i].end_ns;
    while (j < units.size() && units[j].start_ns <= cluster_end) {
      cluster_end = std::max(cluster_end, units[j].end_ns);
      ++j;
    }
    if (r.buffers.size() < j - i) r.buffers.resize(j - i);
    refs.clear();
    for (size_t k = i; k < j; ++k) {
      const Unit& u = units[k];
      if (u.chunk < 0) {
        refs.push_back({u.start_ns, u.file_offset, 0, r.file + u.file_offset + kRecordPrefix,
                        GetU64(r.file + u.file_offset + 1)});
        continue;
      }
      const ChunkInfo& ci = r.chunks[static_cast<size_t>(u.chunk)];
      const auto records = r.DecodeChunk(ci, r.buffers[k - i]);
      r.ForEachInChunk(ci, records, [&](uint64_t pos, uint8_t op, Cursor& c) {
        if (op != static_cast<uint8_t>(Op::kMessage)) return;
        c.Need("channel_id", kMessageFixed);
        const uint8_t* content = records.data() + pos + kRecordPrefix;
        const uint64_t t = GetU64(content + 6);
        r.CheckInChunkRange(ci, t, c);
        if (t >= start_ns && t < end_ns) refs.push_back({t, u.file_offset, pos, content, c.remaining()});
      });
    }
    std::sort(refs.begin(), refs.end(), [](const Ref& a, const Ref& b) {
      return std::tie(a.log_time_ns, a.unit_offset, a.record_offset) <
             std::tie(b.log_time_ns, b.unit_offset, b.record_offset);
    });
    for (const Ref& ref : refs) {
      MessageView v;
      v.channel_id = GetU16(ref.record);
      v.sequence = GetU32(ref.record + 2);
      v.log_time_ns = ref.log_time_ns;
      v.publish_time_ns = GetU64(ref.record + 14);
      v.data = std::span<const uint8_t>(ref.record + kMessageFixed, ref.length - kMessageFixed);
      if (!on_message(v)) return;
    }
    i = j;
  }
}

}  // namespace kwsim::mcap
