// kwsim::mcap: a writer and a reader of the MCAP container (https://mcap.dev/spec),
// used by the recorder, the replay tool and the report. Our own implementation
// of the spec (major version 0), little-endian throughout.
//
// Writer layout (what Close() leaves on disk):
//   magic, Header, { Chunk, MessageIndex per channel of that chunk | Metadata }*,
//   DataEnd (data section CRC: computed, never 0),
//   summary: Schema*, Channel*, Statistics, ChunkIndex*, MetadataIndex*,
//   SummaryOffset per group, Footer (summary CRC), magic.
// Schema and Channel records are written inside the chunk that first uses them,
// so every chunk up to a crash point is readable by a stream reader.
//
// Threads: a Writer or a Reader is used by one thread at a time; neither is
// real-time safe (they do file I/O and may throw). Writer::Write allocates only
// by amortised buffer growth (chunk, compression and index buffers are reused).
#pragma once

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace kwsim::mcap {

// Record opcodes of the spec.
enum class Op : uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kAttachment = 0x09,
  kAttachmentIndex = 0x0A,
  kStatistics = 0x0B,
  kMetadata = 0x0C,
  kMetadataIndex = 0x0D,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

inline constexpr uint8_t kMagic[8] = {0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n'};

// Bounds the reader applies before allocating (a malformed file never makes it
// allocate more than this per chunk).
inline constexpr uint64_t kMaxChunkUncompressedBytes = uint64_t{1} << 30;  // 1 GiB

struct WriterOptions {
  std::string compression = "zstd";            // "zstd" or "" (none)
  uint64_t chunk_size_bytes = 1 << 20;         // close a chunk once its records reach this size
  uint64_t chunk_max_age_ns = 500'000'000;     // close a chunk on the next Write whose log_time is
                                               // this much later than the chunk's first message
  int zstd_level = 3;
  std::string profile;                         // Header.profile
  std::string library = "kwsim-mcap";          // Header.library
  void ValidateOrThrow() const;
};

struct Schema {
  uint16_t id = 0;
  std::string name;
  std::string encoding;
  std::string data;
};

struct Channel {
  uint16_t id = 0;
  uint16_t schema_id = 0;
  std::string topic;
  std::string message_encoding;
  std::map<std::string, std::string> metadata;
};

struct Metadata {
  std::string name;
  std::map<std::string, std::string> metadata;
};

struct Statistics {
  uint64_t message_count = 0;
  uint16_t schema_count = 0;
  uint32_t channel_count = 0;
  uint32_t attachment_count = 0;
  uint32_t metadata_count = 0;
  uint32_t chunk_count = 0;
  uint64_t message_start_time_ns = 0;
  uint64_t message_end_time_ns = 0;
  std::map<uint16_t, uint64_t> channel_message_counts;

  // One more message on a channel at a log time: the count, the channel's
  // count and the time span (the writer as it writes, the reader as it scans).
  void Count(uint16_t channel_id, uint64_t log_time_ns) {
    if (message_count == 0) {
      message_start_time_ns = message_end_time_ns = log_time_ns;
    } else {
      message_start_time_ns = std::min(message_start_time_ns, log_time_ns);
      message_end_time_ns = std::max(message_end_time_ns, log_time_ns);
    }
    ++message_count;
    ++channel_message_counts[channel_id];
  }
};

// Where a chunk lies and what it holds (a ChunkIndex record).
struct ChunkInfo {
  uint64_t message_start_time_ns = 0;
  uint64_t message_end_time_ns = 0;
  uint64_t chunk_start_offset = 0;
  uint64_t chunk_length = 0;  // whole record, opcode and length included
  std::map<uint16_t, uint64_t> message_index_offsets;
  uint64_t message_index_length = 0;
  std::string compression;
  uint64_t compressed_size = 0;
  uint64_t uncompressed_size = 0;
};

class Writer {
 public:
  // Creates (truncates) `path`; throws std::runtime_error naming the path and errno text.
  static Writer Open(const std::filesystem::path& path, WriterOptions options = {});
  Writer(Writer&&) noexcept;
  Writer& operator=(Writer&&) noexcept;
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;
  ~Writer();  // closes if not closed (errors are swallowed there: call Close() to see them)

  uint16_t AddSchema(std::string_view name, std::string_view encoding, std::string_view data);
  uint16_t AddChannel(uint16_t schema_id, std::string_view topic, std::string_view message_encoding,
                      const std::map<std::string, std::string>& metadata = {});
  void Write(uint16_t channel_id, uint32_t sequence, uint64_t log_time_ns, uint64_t publish_time_ns,
             std::span<const uint8_t> data);
  void AddMetadata(std::string_view name, const std::map<std::string, std::string>& metadata);
  // Closes the open chunk and hands every byte to the OS with write(2): a SIGKILL after
  // Flush() returns loses nothing written before it.
  void Flush();
  void Close();

  uint64_t bytes_written() const;  // bytes handed to the OS so far
  uint64_t message_count() const;
  uint64_t chunk_count() const;

 private:
  struct Impl;
  explicit Writer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

struct MessageView {
  uint16_t channel_id = 0;
  uint32_t sequence = 0;
  uint64_t log_time_ns = 0;
  uint64_t publish_time_ns = 0;
  std::span<const uint8_t> data;  // valid during the callback only
};

class Reader {
 public:
  // Throws std::runtime_error naming the file and what is wrong (not MCAP, bad summary
  // CRC, a summary record whose lengths do not fit). A file cut short is not an error:
  // see truncated().
  static Reader Open(const std::filesystem::path& path);
  Reader(Reader&&) noexcept;
  Reader& operator=(Reader&&) noexcept;
  Reader(const Reader&) = delete;
  Reader& operator=(const Reader&) = delete;
  ~Reader();

  // True when the footer and summary were present and valid and are what the reader uses.
  bool indexed() const;
  // True when the file has no valid footer; the reader then scanned the data section and
  // kept what precedes good_data_end_offset(). truncation_reason() says why it stopped.
  bool truncated() const;
  uint64_t good_data_end_offset() const;
  const std::string& truncation_reason() const;

  const std::string& profile() const;
  const std::string& library() const;
  const std::vector<Schema>& schemas() const;
  const std::vector<Channel>& channels() const;
  const std::vector<Metadata>& metadata() const;
  // From the summary when indexed(); counted from the scanned records otherwise.
  const Statistics& statistics() const;
  const std::vector<ChunkInfo>& chunks() const;  // in file order

  // Calls `on_message` for every message with start_ns <= log_time < end_ns, in log-time
  // order (file order among equal times), until it returns false. Skips chunks entirely
  // outside the range. Throws on a chunk whose CRC or compression is bad, naming its offset.
  void ReadMessages(uint64_t start_ns, uint64_t end_ns,
                    const std::function<bool(const MessageView&)>& on_message);
  // Chunks decompressed and CRC-checked so far (Open's scan of a truncated file included).
  uint64_t chunks_decoded() const;

 private:
  struct Impl;
  explicit Reader(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace kwsim::mcap
