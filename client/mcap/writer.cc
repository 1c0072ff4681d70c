// MCAP writer: chunked, zstd or uncompressed, with a full summary section.
#include <fcntl.h>
#include <unistd.h>
#include <zstd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <utility>

#include "client/mcap/internal.h"
#include "client/mcap/mcap.h"

namespace kwsim::mcap {

using namespace internal;

void WriterOptions::ValidateOrThrow() const {
  if (compression != "zstd" && !compression.empty()) {
    throw std::invalid_argument("mcap WriterOptions.compression: '" + compression +
                                "' is not one of \"zstd\", \"\"");
  }
  if (chunk_size_bytes == 0) throw std::invalid_argument("mcap WriterOptions.chunk_size_bytes: 0");
  if (compression == "zstd" && (zstd_level < ZSTD_minCLevel() || zstd_level > ZSTD_maxCLevel())) {
    throw std::invalid_argument("mcap WriterOptions.zstd_level: " + std::to_string(zstd_level) +
                                " outside [" + std::to_string(ZSTD_minCLevel()) + ", " +
                                std::to_string(ZSTD_maxCLevel()) + "]");
  }
}

namespace {

void PutStringMap(std::vector<uint8_t>& b, const std::map<std::string, std::string>& m) {
  const size_t len_at = b.size();
  PutU32(b, 0);
  for (const auto& [k, v] : m) {
    PutString(b, k);
    PutString(b, v);
  }
  PatchU32(b, len_at, static_cast<uint32_t>(b.size() - len_at - 4));
}

void PutSchema(std::vector<uint8_t>& b, const Schema& s) {
  const size_t c = BeginRecord(b, static_cast<uint8_t>(Op::kSchema));
  PutU16(b, s.id);
  PutString(b, s.name);
  PutString(b, s.encoding);
  PutString(b, s.data);
  EndRecord(b, c);
}

void PutChannel(std::vector<uint8_t>& b, const Channel& ch) {
  const size_t c = BeginRecord(b, static_cast<uint8_t>(Op::kChannel));
  PutU16(b, ch.id);
  PutU16(b, ch.schema_id);
  PutString(b, ch.topic);
  PutString(b, ch.message_encoding);
  PutStringMap(b, ch.metadata);
  EndRecord(b, c);
}

struct MetadataIndexEntry {
  uint64_t offset;
  uint64_t length;
  std::string name;
};

}  // namespace

struct Writer::Impl {
  std::string path;
  WriterOptions options;
  int fd = -1;
  bool closed = false;
  ZSTD_CCtx* cctx = nullptr;

  // Bytes not yet handed to the OS; `written` counts those that were.
  std::vector<uint8_t> out;
  uint64_t written = 0;
  uint32_t data_crc = 0;  // running CRC of the data section (everything before DataEnd)

  std::vector<Schema> schemas;    // id = index + 1
  std::vector<Channel> channels;  // id = index + 1
  std::vector<bool> schema_in_data;
  std::vector<bool> channel_in_data;

  // The open chunk: its uncompressed records, and per channel (log_time, offset) pairs.
  bool chunk_open = false;
  std::vector<uint8_t> chunk;
  std::vector<uint8_t> compressed;
  uint64_t chunk_first_log_time_ns = 0;
  uint64_t chunk_start_ns = 0;
  uint64_t chunk_end_ns = 0;
  std::vector<std::vector<std::pair<uint64_t, uint64_t>>> index;  // [channel id - 1]
  std::vector<uint16_t> touched;  // channels with messages in the open chunk

  std::vector<ChunkInfo> chunk_infos;
  std::vector<MetadataIndexEntry> metadata_index;
  Statistics stats;

  uint64_t Position() const { return written + out.size(); }

  [[noreturn]] void Fail(const char* what, int err) const {
    throw std::runtime_error("mcap writer: " + path + ": " + what + ": " + std::strerror(err));
  }

  void WriteOut(bool data_section) {
    if (data_section) data_crc = Crc32(data_crc, out.data(), out.size());
    size_t done = 0;
    while (done < out.size()) {
      const ssize_t n = ::write(fd, out.data() + done, out.size() - done);
      if (n < 0) {
        if (errno == EINTR) continue;
        Fail("write", errno);
      }
      done += static_cast<size_t>(n);
    }
    written += out.size();
    out.clear();
  }

  void CloseChunk() {
    if (!chunk_open) return;
    chunk_open = false;
    const uint32_t crc = Crc32(0, chunk.data(), chunk.size());
    std::span<const uint8_t> payload(chunk);
    if (options.compression == "zstd") {
      compressed.resize(ZSTD_compressBound(chunk.size()));
      const size_t n = ZSTD_compressCCtx(cctx, compressed.data(), compressed.size(), chunk.data(), chunk.size(),
                                         options.zstd_level);
      if (ZSTD_isError(n)) {
        throw std::runtime_error("mcap writer: " + path + ": zstd compression of chunk at offset " +
                                 std::to_string(Position()) + ": " + ZSTD_getErrorName(n));
      }
      payload = std::span<const uint8_t>(compressed.data(), n);
    }
    ChunkInfo info;
    info.message_start_time_ns = chunk_start_ns;
    info.message_end_time_ns = chunk_end_ns;
    info.chunk_start_offset = Position();
    info.compression = options.compression;
    info.compressed_size = payload.size();
    info.uncompressed_size = chunk.size();

    const size_t c = BeginRecord(out, static_cast<uint8_t>(Op::kChunk));
    PutU64(out, chunk_start_ns);
    PutU64(out, chunk_end_ns);
    PutU64(out, chunk.size());
    PutU32(out, crc);
    PutString(out, options.compression);
    PutU64(out, payload.size());
    PutBytes(out, payload.data(), payload.size());
    EndRecord(out, c);
    info.chunk_length = Position() - info.chunk_start_offset;

    // One MessageIndex per channel of the chunk, in channel order.
    std::sort(touched.begin(), touched.end());
    const uint64_t index_start = Position();
    for (const uint16_t id : touched) {
      auto& entries = index[id - 1];
      info.message_index_offsets[id] = Position();
      const size_t m = BeginRecord(out, static_cast<uint8_t>(Op::kMessageIndex));
      PutU16(out, id);
      PutU32(out, static_cast<uint32_t>(entries.size() * 16));
      for (const auto& [t, off] : entries) {
        PutU64(out, t);
        PutU64(out, off);
      }
      EndRecord(out, m);
      entries.clear();  // keeps its capacity for the next chunk
    }
    info.message_index_length = Position() - index_start;
    touched.clear();
    chunk.clear();
    chunk_infos.push_back(std::move(info));
    ++stats.chunk_count;
    WriteOut(true);
  }

  void StartChunk(uint64_t log_time_ns) {
    chunk_open = true;
    chunk.clear();
    chunk_first_log_time_ns = log_time_ns;
    chunk_start_ns = log_time_ns;
    chunk_end_ns = log_time_ns;
  }
};

Writer::Writer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Writer::Writer(Writer&&) noexcept = default;
Writer& Writer::operator=(Writer&& other) noexcept {
  if (this != &other) {
    if (impl_ && !impl_->closed) {
      try {
        Close();
      } catch (...) {
      }
    }
    impl_ = std::move(other.impl_);
  }
  return *this;
}

Writer::~Writer() {
  if (!impl_) return;
  if (!impl_->closed) {
    try {
      Close();
    } catch (...) {
      // A destructor cannot report; Close() is where errors are seen.
    }
  }
  if (impl_->fd >= 0) ::close(impl_->fd);
  if (impl_->cctx) ZSTD_freeCCtx(impl_->cctx);
}

Writer Writer::Open(const std::filesystem::path& path, WriterOptions options) {
  options.ValidateOrThrow();
  auto impl = std::make_unique<Impl>();
  impl->path = path.string();
  impl->options = std::move(options);
  impl->fd = ::open(impl->path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (impl->fd < 0) impl->Fail("open", errno);
  if (impl->options.compression == "zstd") {
    impl->cctx = ZSTD_createCCtx();
    if (!impl->cctx) throw std::runtime_error("mcap writer: " + impl->path + ": ZSTD_createCCtx failed");
  }
  impl->chunk.reserve(impl->options.chunk_size_bytes + 4096);
  PutBytes(impl->out, kMagic, sizeof kMagic);
  const size_t c = BeginRecord(impl->out, static_cast<uint8_t>(Op::kHeader));
  PutString(impl->out, impl->options.profile);
  PutString(impl->out, impl->options.library);
  EndRecord(impl->out, c);
  impl->WriteOut(true);
  return Writer(std::move(impl));
}

uint16_t Writer::AddSchema(std::string_view name, std::string_view encoding, std::string_view data) {
  Impl& w = *impl_;
  if (w.closed) throw std::logic_error("mcap writer: " + w.path + ": AddSchema after Close");
  if (w.schemas.size() >= 0xFFFF) throw std::runtime_error("mcap writer: " + w.path + ": more than 65535 schemas");
  Schema s;
  s.id = static_cast<uint16_t>(w.schemas.size() + 1);
  s.name = name;
  s.encoding = encoding;
  s.data = data;
  w.schemas.push_back(std::move(s));
  w.schema_in_data.push_back(false);
  return w.schemas.back().id;
}

uint16_t Writer::AddChannel(uint16_t schema_id, std::string_view topic, std::string_view message_encoding,
                            const std::map<std::string, std::string>& metadata) {
  Impl& w = *impl_;
  if (w.closed) throw std::logic_error("mcap writer: " + w.path + ": AddChannel after Close");
  if (schema_id > w.schemas.size()) {
    throw std::invalid_argument("mcap writer: " + w.path + ": AddChannel '" + std::string(topic) +
                                "': schema_id " + std::to_string(schema_id) + " not added");
  }
  if (w.channels.size() >= 0xFFFF) throw std::runtime_error("mcap writer: " + w.path + ": more than 65535 channels");
  Channel ch;
  ch.id = static_cast<uint16_t>(w.channels.size() + 1);
  ch.schema_id = schema_id;
  ch.topic = topic;
  ch.message_encoding = message_encoding;
  ch.metadata = metadata;
  w.channels.push_back(std::move(ch));
  w.channel_in_data.push_back(false);
  w.index.emplace_back();
  w.stats.channel_message_counts[w.channels.back().id] = 0;
  return w.channels.back().id;
}

void Writer::Write(uint16_t channel_id, uint32_t sequence, uint64_t log_time_ns, uint64_t publish_time_ns,
                   std::span<const uint8_t> data) {
  Impl& w = *impl_;
  if (w.closed) throw std::logic_error("mcap writer: " + w.path + ": Write after Close");
  if (channel_id == 0 || channel_id > w.channels.size()) {
    throw std::invalid_argument("mcap writer: " + w.path + ": Write: channel id " + std::to_string(channel_id) +
                                " not added");
  }
  // Age is measured in log time, so a recording replays into the same chunks.
  if (w.chunk_open && log_time_ns >= w.chunk_first_log_time_ns &&
      log_time_ns - w.chunk_first_log_time_ns >= w.options.chunk_max_age_ns) {
    w.CloseChunk();
  }
  if (!w.chunk_open) w.StartChunk(log_time_ns);

  const Channel& ch = w.channels[channel_id - 1];
  if (!w.channel_in_data[channel_id - 1]) {
    if (ch.schema_id != 0 && !w.schema_in_data[ch.schema_id - 1]) {
      PutSchema(w.chunk, w.schemas[ch.schema_id - 1]);
      w.schema_in_data[ch.schema_id - 1] = true;
    }
    PutChannel(w.chunk, ch);
    w.channel_in_data[channel_id - 1] = true;
  }

  auto& entries = w.index[channel_id - 1];
  if (entries.empty()) w.touched.push_back(channel_id);
  entries.emplace_back(log_time_ns, w.chunk.size());
  const size_t c = BeginRecord(w.chunk, static_cast<uint8_t>(Op::kMessage));
  PutU16(w.chunk, channel_id);
  PutU32(w.chunk, sequence);
  PutU64(w.chunk, log_time_ns);
  PutU64(w.chunk, publish_time_ns);
  PutBytes(w.chunk, data.data(), data.size());
  EndRecord(w.chunk, c);

  w.chunk_start_ns = std::min(w.chunk_start_ns, log_time_ns);
  w.chunk_end_ns = std::max(w.chunk_end_ns, log_time_ns);
  w.stats.Count(channel_id, log_time_ns);

  if (w.chunk.size() >= w.options.chunk_size_bytes) w.CloseChunk();
}

void Writer::AddMetadata(std::string_view name, const std::map<std::string, std::string>& metadata) {
  Impl& w = *impl_;
  if (w.closed) throw std::logic_error("mcap writer: " + w.path + ": AddMetadata after Close");
  // The open chunk is still in memory, so this record lands before it in the file.
  const uint64_t offset = w.Position();
  const size_t c = BeginRecord(w.out, static_cast<uint8_t>(Op::kMetadata));
  PutString(w.out, name);
  PutStringMap(w.out, metadata);
  EndRecord(w.out, c);
  w.metadata_index.push_back({offset, w.Position() - offset, std::string(name)});
  ++w.stats.metadata_count;
}

void Writer::Flush() {
  Impl& w = *impl_;
  if (w.closed) return;
  w.CloseChunk();
  w.WriteOut(true);
}

void Writer::Close() {
  Impl& w = *impl_;
  if (w.closed) return;
  // Schemas and channels that no message used still belong in the data
  // section: in the last chunk, compressed (an omgidl schema holds the whole
  // IDL text; a dozen uncompressed copies would outweigh a short file).
  const bool unused = std::find(w.schema_in_data.begin(), w.schema_in_data.end(), false) != w.schema_in_data.end() ||
                      std::find(w.channel_in_data.begin(), w.channel_in_data.end(), false) != w.channel_in_data.end();
  // A chunk without messages has zero start and end times (the spec's rule
  // for a chunk index without message indexes).
  if (unused && !w.chunk_open) w.StartChunk(0);
  for (size_t i = 0; i < w.schemas.size(); ++i) {
    if (!w.schema_in_data[i]) PutSchema(w.chunk, w.schemas[i]);
    w.schema_in_data[i] = true;
  }
  for (size_t i = 0; i < w.channels.size(); ++i) {
    if (!w.channel_in_data[i]) PutChannel(w.chunk, w.channels[i]);
    w.channel_in_data[i] = true;
  }
  w.CloseChunk();
  w.WriteOut(true);

  const size_t d = BeginRecord(w.out, static_cast<uint8_t>(Op::kDataEnd));
  PutU32(w.out, w.data_crc);
  EndRecord(w.out, d);
  w.WriteOut(false);

  // Summary: records grouped by opcode, each group listed in a SummaryOffset.
  const uint64_t summary_start = w.Position();
  struct Group {
    Op op;
    uint64_t start;
    uint64_t length;
  };
  std::vector<Group> groups;
  std::vector<uint8_t>& b = w.out;
  auto group = [&](Op op, auto&& body) {
    const uint64_t start = w.Position();
    body();
    if (w.Position() > start) groups.push_back({op, start, w.Position() - start});
  };
  group(Op::kSchema, [&] {
    for (const Schema& s : w.schemas) PutSchema(b, s);
  });
  group(Op::kChannel, [&] {
    for (const Channel& ch : w.channels) PutChannel(b, ch);
  });
  group(Op::kStatistics, [&] {
    const Statistics& s = w.stats;
    const size_t c = BeginRecord(b, static_cast<uint8_t>(Op::kStatistics));
    PutU64(b, s.message_count);
    PutU16(b, static_cast<uint16_t>(w.schemas.size()));
    PutU32(b, static_cast<uint32_t>(w.channels.size()));
    PutU32(b, 0);  // attachments: none written
    PutU32(b, s.metadata_count);
    PutU32(b, s.chunk_count);
    PutU64(b, s.message_start_time_ns);
    PutU64(b, s.message_end_time_ns);
    PutU32(b, static_cast<uint32_t>(s.channel_message_counts.size() * 10));
    for (const auto& [id, n] : s.channel_message_counts) {
      PutU16(b, id);
      PutU64(b, n);
    }
    EndRecord(b, c);
  });
  group(Op::kChunkIndex, [&] {
    for (const ChunkInfo& ci : w.chunk_infos) {
      const size_t c = BeginRecord(b, static_cast<uint8_t>(Op::kChunkIndex));
      PutU64(b, ci.message_start_time_ns);
      PutU64(b, ci.message_end_time_ns);
      PutU64(b, ci.chunk_start_offset);
      PutU64(b, ci.chunk_length);
      PutU32(b, static_cast<uint32_t>(ci.message_index_offsets.size() * 10));
      for (const auto& [id, off] : ci.message_index_offsets) {
        PutU16(b, id);
        PutU64(b, off);
      }
      PutU64(b, ci.message_index_length);
      PutString(b, ci.compression);
      PutU64(b, ci.compressed_size);
      PutU64(b, ci.uncompressed_size);
      EndRecord(b, c);
    }
  });
  group(Op::kMetadataIndex, [&] {
    for (const auto& mi : w.metadata_index) {
      const size_t c = BeginRecord(b, static_cast<uint8_t>(Op::kMetadataIndex));
      PutU64(b, mi.offset);
      PutU64(b, mi.length);
      PutString(b, mi.name);
      EndRecord(b, c);
    }
  });
  const uint64_t summary_offset_start = w.Position();
  for (const Group& g : groups) {
    const size_t c = BeginRecord(b, static_cast<uint8_t>(Op::kSummaryOffset));
    PutU8(b, static_cast<uint8_t>(g.op));
    PutU64(b, g.start);
    PutU64(b, g.length);
    EndRecord(b, c);
  }
  // Footer; its CRC covers the summary through summary_offset_start.
  PutU8(b, static_cast<uint8_t>(Op::kFooter));
  PutU64(b, 20);
  PutU64(b, summary_start);
  PutU64(b, summary_offset_start);
  const uint32_t summary_crc = Crc32(0, b.data(), b.size());  // `out` holds exactly the summary onwards
  PutU32(b, summary_crc);
  PutBytes(b, kMagic, sizeof kMagic);
  w.WriteOut(false);
  w.closed = true;
  if (::close(w.fd) != 0) {
    w.fd = -1;
    w.Fail("close", errno);
  }
  w.fd = -1;
}

uint64_t Writer::bytes_written() const { return impl_->written; }
uint64_t Writer::message_count() const { return impl_->stats.message_count; }
uint64_t Writer::chunk_count() const { return impl_->stats.chunk_count; }

}  // namespace kwsim::mcap
