#pragma once
/// \file LAZ (LASzip-compressed LAS): the laszip VLR, the chunk table, and a codec that
/// turns one chunk's bytes into LAS point records and back.
///
/// Supported, as the format defines them (LASzip 2.x/3.x, "laszip encoded" VLR 22204):
///  - point formats 0-5 with the point-wise chunked compressor (items POINT10, GPSTIME11,
///    RGB12, BYTE, version 2);
///  - point formats 6-8 with the layered chunked compressor (items POINT14, RGB14,
///    RGBNIR14, BYTE14, version 3), fixed or variable chunk sizes (COPC files);
/// Not supported (refused with a message naming the item): item version 1 (LASzip 1.x
/// files), wave packets (formats 4, 5, 9, 10 compressed), the point-wise compressor
/// without chunks.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "core/base/status.hpp"

namespace sscreg::io::laz {

enum ItemType : std::uint16_t {
  kByte = 0,
  kPoint10 = 6,
  kGpsTime11 = 7,
  kRgb12 = 8,
  kWavePacket13 = 9,
  kPoint14 = 10,
  kRgb14 = 11,
  kRgbNir14 = 12,
  kWavePacket14 = 13,
  kByte14 = 14,
};

struct Item {
  std::uint16_t type = 0, size = 0, version = 0;
};

/// The laszip VLR's content.
struct LazVlr {
  static constexpr std::uint16_t kPointWiseChunked = 2;
  static constexpr std::uint16_t kLayeredChunked = 3;
  static constexpr std::uint32_t kVariableChunks = 0xFFFFFFFFu;

  std::uint16_t compressor = kPointWiseChunked;
  std::uint16_t coder = 0;  ///< 0: arithmetic
  std::uint8_t version_major = 3, version_minor = 4;
  std::uint16_t version_revision = 3;
  std::uint32_t options = 0;
  std::uint32_t chunk_size = 50000;  ///< points per chunk, or kVariableChunks
  std::int64_t special_evlrs = -1, special_evlrs_offset = -1;
  std::vector<Item> items;

  bool layered() const { return compressor == kLayeredChunked; }
  std::uint32_t record_length() const;
};

/// Parses the VLR payload; `where` prefixes error messages (file and VLR position).
Result<LazVlr> parse_vlr(std::span<const std::byte> data, const std::string& where);
std::vector<std::byte> serialize_vlr(const LazVlr& vlr);
/// The VLR our writer uses for a point format (0-3, 6-8) with `extra_bytes` extra bytes.
LazVlr vlr_for(unsigned point_format, unsigned extra_bytes, std::uint32_t chunk_size = 50000);
/// Checks that `vlr` describes records of `point_format` and `record_length` and that every
/// item is one we decode; the message names the file and the first unsupported item.
Status check_supported(const LazVlr& vlr, unsigned point_format, unsigned record_length, const std::string& file);

/// Limits on what a chunk may declare (see decode_chunk_table).
inline constexpr std::uint64_t kMaxChunkPoints = 10'000'000;
inline constexpr std::uint64_t kMaxPointsPerByte = 2000;

/// One chunk of the file: where its bytes are and how many points it holds.
struct Chunk {
  std::uint64_t offset = 0, bytes = 0, points = 0;
};

/// Decodes the chunk table's entries (arithmetic-coded sizes, and point counts for
/// variable chunks): `table_bytes` follow the table's version and count; chunk 0 starts at
/// `first_chunk_offset` and all chunks must fit in the `data_bytes` before the table.
Result<std::vector<Chunk>> decode_chunk_table(std::span<const std::uint8_t> table_bytes, std::uint32_t chunk_count,
                                              bool variable, std::uint64_t first_chunk_offset,
                                              std::uint64_t total_points, std::uint32_t chunk_size,
                                              std::uint64_t data_bytes, const std::string& file);
/// Encodes a chunk table (version 0, count, coded entries).
std::vector<std::uint8_t> encode_chunk_table(const std::vector<Chunk>& chunks, bool variable);

/// Decodes and encodes chunks of one file's layout. Not thread-safe: use one per thread.
class ChunkCodec {
 public:
  explicit ChunkCodec(const LazVlr& vlr);
  ~ChunkCodec();
  ChunkCodec(const ChunkCodec&) = delete;
  ChunkCodec& operator=(const ChunkCodec&) = delete;

  /// Decodes `points` records (record_length() bytes each) from one chunk's bytes. A
  /// failure says what is wrong relative to the chunk's start; the caller adds which chunk
  /// and where it lies in the file.
  Status decode(std::span<const std::uint8_t> chunk, std::uint64_t points, std::uint8_t* records);
  /// Appends one chunk holding `points` records to `out`.
  void encode(const std::uint8_t* records, std::uint64_t points, std::vector<std::uint8_t>& out);

  std::uint32_t record_length() const { return record_length_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::uint32_t record_length_;
};

}  // namespace sscreg::io::laz
