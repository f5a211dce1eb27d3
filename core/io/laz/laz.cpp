#include "core/io/laz/laz.hpp"

#include <cstring>

#include "core/io/laz/arith.hpp"
#include "core/io/laz/bits.hpp"
#include "core/io/laz/items10.hpp"
#include "core/io/laz/items14.hpp"

namespace sscreg::io::laz {

namespace {

template <typename T>
void put(std::vector<std::byte>& out, T v) {
  // resize + memcpy rather than insert: GCC 12 warns (falsely) of an overflow on inserting into an empty vector.
  const std::size_t at = out.size();
  out.resize(at + sizeof(T));
  std::memcpy(out.data() + at, &v, sizeof(T));
}
void put32(std::vector<std::uint8_t>& out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}
std::uint32_t get32(const std::uint8_t* p) { return get<std::uint32_t>(p); }

const char* item_name(std::uint16_t type) {
  switch (type) {
    case kByte: return "BYTE";
    case kPoint10: return "POINT10";
    case kGpsTime11: return "GPSTIME11";
    case kRgb12: return "RGB12";
    case kWavePacket13: return "WAVEPACKET13";
    case kPoint14: return "POINT14";
    case kRgb14: return "RGB14";
    case kRgbNir14: return "RGBNIR14";
    case kWavePacket14: return "WAVEPACKET14";
    case kByte14: return "BYTE14";
    default: return "unknown";
  }
}

}  // namespace

std::uint32_t LazVlr::record_length() const {
  std::uint32_t n = 0;
  for (const auto& it : items) n += it.size;
  return n;
}

Result<LazVlr> parse_vlr(std::span<const std::byte> d, const std::string& where) {
  if (d.size() < 34) {
    return invalid_argument("{}: the laszip VLR has {} bytes, expected at least 34 (compressor, coder, version, "
                            "options, chunk size, EVLR fields, item count)",
                            where, d.size());
  }
  LazVlr v;
  v.compressor = get<std::uint16_t>(d.data());
  v.coder = get<std::uint16_t>(d.data() + 2);
  v.version_major = static_cast<std::uint8_t>(d[4]);
  v.version_minor = static_cast<std::uint8_t>(d[5]);
  v.version_revision = get<std::uint16_t>(d.data() + 6);
  v.options = get<std::uint32_t>(d.data() + 8);
  v.chunk_size = get<std::uint32_t>(d.data() + 12);
  v.special_evlrs = get<std::int64_t>(d.data() + 16);
  v.special_evlrs_offset = get<std::int64_t>(d.data() + 24);
  const std::uint16_t n = get<std::uint16_t>(d.data() + 32);
  if (d.size() < 34 + 6u * n) {
    return invalid_argument("{}: the laszip VLR declares {} items ({} bytes) but holds {} bytes", where, n,
                            34 + 6u * n, d.size());
  }
  for (std::uint16_t i = 0; i < n; ++i) {
    const std::byte* p = d.data() + 34 + 6 * i;
    v.items.push_back({get<std::uint16_t>(p), get<std::uint16_t>(p + 2), get<std::uint16_t>(p + 4)});
  }
  return v;
}

std::vector<std::byte> serialize_vlr(const LazVlr& v) {
  std::vector<std::byte> out;
  out.reserve(34 + 6 * v.items.size());
  put<std::uint16_t>(out, v.compressor);
  put<std::uint16_t>(out, v.coder);
  put<std::uint8_t>(out, v.version_major);
  put<std::uint8_t>(out, v.version_minor);
  put<std::uint16_t>(out, v.version_revision);
  put<std::uint32_t>(out, v.options);
  put<std::uint32_t>(out, v.chunk_size);
  put<std::int64_t>(out, v.special_evlrs);
  put<std::int64_t>(out, v.special_evlrs_offset);
  put<std::uint16_t>(out, static_cast<std::uint16_t>(v.items.size()));
  for (const auto& it : v.items) {
    put<std::uint16_t>(out, it.type);
    put<std::uint16_t>(out, it.size);
    put<std::uint16_t>(out, it.version);
  }
  return out;
}

LazVlr vlr_for(unsigned f, unsigned extra, std::uint32_t chunk_size) {
  LazVlr v;
  v.chunk_size = chunk_size;
  if (f >= 6) {
    v.compressor = LazVlr::kLayeredChunked;
    v.items.push_back({kPoint14, 30, 3});
    if (f == 7) v.items.push_back({kRgb14, 6, 3});
    if (f == 8) v.items.push_back({kRgbNir14, 8, 3});
    if (extra > 0) v.items.push_back({kByte14, static_cast<std::uint16_t>(extra), 3});
  } else {
    v.compressor = LazVlr::kPointWiseChunked;
    v.items.push_back({kPoint10, 20, 2});
    if (f == 1 || f == 3) v.items.push_back({kGpsTime11, 8, 2});
    if (f == 2 || f == 3) v.items.push_back({kRgb12, 6, 2});
    if (extra > 0) v.items.push_back({kByte, static_cast<std::uint16_t>(extra), 2});
  }
  return v;
}

Status check_supported(const LazVlr& v, unsigned point_format, unsigned record_length, const std::string& file) {
  if (v.coder != 0) return unimplemented("{}: laszip VLR: coder {} is unknown (0, arithmetic, expected)", file, v.coder);
  if (v.compressor != LazVlr::kPointWiseChunked && v.compressor != LazVlr::kLayeredChunked) {
    return unimplemented("{}: laszip VLR: compressor {} is not supported (2, point-wise chunked, and 3, layered "
                         "chunked, are; 1 is LASzip 1.x without chunks)",
                         file, v.compressor);
  }
  if (v.items.empty()) return invalid_argument("{}: laszip VLR lists no items", file);
  const bool layered = v.layered();
  for (std::size_t i = 0; i < v.items.size(); ++i) {
    const Item& it = v.items[i];
    const bool ok = layered ? (it.version == 3 && ((it.type == kPoint14 && it.size == 30 && i == 0) ||
                                                   (it.type == kRgb14 && it.size == 6 && i == 1) ||
                                                   (it.type == kRgbNir14 && it.size == 8 && i == 1) ||
                                                   (it.type == kByte14 && it.size > 0 && i + 1 == v.items.size())))
                            : (it.version == 2 && ((it.type == kPoint10 && it.size == 20 && i == 0) ||
                                                   (it.type == kGpsTime11 && it.size == 8 && i > 0) ||
                                                   (it.type == kRgb12 && it.size == 6 && i > 0) ||
                                                   (it.type == kByte && it.size > 0 && i + 1 == v.items.size())));
    if (!ok) {
      return unimplemented("{}: laszip VLR item {} is {} (type {}) version {} of {} bytes: not supported (point "
                           "formats 0-3 use POINT10/GPSTIME11/RGB12/BYTE version 2, formats 6-8 use "
                           "POINT14/RGB14/RGBNIR14/BYTE14 version 3; wave packets are not supported)",
                           file, i, item_name(it.type), it.type, it.version, it.size);
    }
  }
  if ((point_format >= 6) != layered) {
    return invalid_argument("{}: point format {} does not match the laszip items ({})", file, point_format,
                            item_name(v.items[0].type));
  }
  if (v.record_length() != record_length) {
    return invalid_argument("{}: the laszip items describe {}-byte points but the header says {} bytes", file,
                            v.record_length(), record_length);
  }
  if (v.chunk_size == 0) return invalid_argument("{}: laszip VLR: chunk size 0", file);
  return {};
}

Result<std::vector<Chunk>> decode_chunk_table(std::span<const std::uint8_t> bytes, std::uint32_t count, bool variable,
                                              std::uint64_t first_offset, std::uint64_t total_points,
                                              std::uint32_t chunk_size, std::uint64_t data_bytes,
                                              const std::string& file) {
  std::vector<Chunk> chunks;
  if (count == 0) {
    if (total_points != 0) return make_status(Code::kDataLoss, "{}: the chunk table lists no chunks but the header declares {} points", file, total_points);
    return chunks;
  }
  if (count > data_bytes) {
    return make_status(Code::kDataLoss, "{}: the chunk table declares {} chunks but the point data has {} bytes: corrupt",
                       file, count, data_bytes);
  }
  chunks.resize(count);
  Decoder d(bytes.data(), bytes.size());
  IntCodec ic(32, 2);
  std::uint32_t prev_points = 0, prev_bytes = 0;
  for (std::uint32_t i = 0; i < count; ++i) {
    if (variable) prev_points = static_cast<std::uint32_t>(ic.decode(d, static_cast<std::int32_t>(prev_points), 0));
    prev_bytes = static_cast<std::uint32_t>(ic.decode(d, static_cast<std::int32_t>(prev_bytes), 1));
    chunks[i].points = variable ? prev_points : chunk_size;
    chunks[i].bytes = prev_bytes;
  }
  if (d.overrun() || d.corrupt()) {
    return make_status(Code::kDataLoss, "{}: the chunk table ({} chunks, {} bytes) is truncated or corrupt", file,
                       count, bytes.size());
  }
  std::uint64_t offset = first_offset, points = 0;
  for (std::uint32_t i = 0; i < count; ++i) {
    if (!variable && i + 1 == count) {
      if (points >= total_points) {
        return make_status(Code::kDataLoss, "{}: the chunk table lists {} chunks of {} points but the header declares {} points",
                           file, count, chunk_size, total_points);
      }
      chunks[i].points = std::min<std::uint64_t>(chunk_size, total_points - points);
    }
    if (chunks[i].bytes == 0) {
      return make_status(Code::kDataLoss, "{}: chunk {} of {} has 0 bytes in the chunk table: corrupt", file, i, count);
    }
    // Bounds that keep a damaged table from asking for absurd memory: even identical
    // points take a byte per ~150 (measured), and chunks are 50,000 points by default.
    if (chunks[i].points > kMaxChunkPoints || chunks[i].points > chunks[i].bytes * kMaxPointsPerByte) {
      return make_status(Code::kDataLoss,
                         "{}: chunk {} of {} declares {} points in {} bytes: corrupt chunk table or header (at most {} "
                         "points per chunk and {} per byte are accepted)",
                         file, i, count, chunks[i].points, chunks[i].bytes, kMaxChunkPoints, kMaxPointsPerByte);
    }
    chunks[i].offset = offset;
    offset += chunks[i].bytes;
    points += chunks[i].points;
  }
  if (offset > first_offset + data_bytes) {
    return make_status(Code::kDataLoss, "{}: the chunk table's {} chunks span {} bytes but the point data has {}: "
                       "corrupt chunk table", file, count, offset - first_offset, data_bytes);
  }
  if (points != total_points) {
    return make_status(Code::kDataLoss, "{}: the chunk table's {} chunks hold {} points but the header declares {}", file,
                       count, points, total_points);
  }
  return chunks;
}

std::vector<std::uint8_t> encode_chunk_table(const std::vector<Chunk>& chunks, bool variable) {
  std::vector<std::uint8_t> out;
  put32(out, 0);  // version
  put32(out, static_cast<std::uint32_t>(chunks.size()));
  if (chunks.empty()) return out;
  std::vector<std::uint8_t> coded;
  Encoder e(&coded);
  IntCodec ic(32, 2);
  for (std::size_t i = 0; i < chunks.size(); ++i) {
    if (variable) {
      ic.encode(e, i ? static_cast<std::int32_t>(chunks[i - 1].points) : 0, static_cast<std::int32_t>(chunks[i].points), 0);
    }
    ic.encode(e, i ? static_cast<std::int32_t>(chunks[i - 1].bytes) : 0, static_cast<std::int32_t>(chunks[i].bytes), 1);
  }
  e.done();
  out.insert(out.end(), coded.begin(), coded.end());
  return out;
}

// ---------------------------------------------------------------------------------------
// Chunk codec

struct ChunkCodec::Impl {
  bool layered = false;
  std::uint32_t rl = 0;
  // Point-wise items (formats 0-5) with their offsets in the record.
  std::unique_ptr<Point10Item> p10;
  std::unique_ptr<GpsTime11Item> gps;
  std::unique_ptr<Rgb12Item> rgb12;
  std::unique_ptr<Byte10Item> byte10;
  std::uint32_t gps_at = 0, rgb_at = 0, byte_at = 0;
  // Layered items (formats 6-8).
  std::unique_ptr<Point14Item> p14;
  std::unique_ptr<Rgb14Item> rgb14;
  std::unique_ptr<Byte14Item> byte14;

  unsigned layer_count() const {
    return Point14Item::kLayers + (rgb14 ? rgb14->layers() : 0) + (byte14 ? byte14->layers() : 0);
  }

  void init10(const std::uint8_t* r) {
    p10->init(r);
    if (gps) gps->init(r + gps_at);
    if (rgb12) rgb12->init(r + rgb_at);
    if (byte10) byte10->init(r + byte_at);
  }
};

ChunkCodec::ChunkCodec(const LazVlr& vlr) : impl_(std::make_unique<Impl>()), record_length_(vlr.record_length()) {
  Impl& m = *impl_;
  m.layered = vlr.layered();
  m.rl = record_length_;
  std::uint32_t at = 0;
  for (const Item& it : vlr.items) {
    switch (it.type) {
      case kPoint10: m.p10 = std::make_unique<Point10Item>(); break;
      case kGpsTime11: m.gps = std::make_unique<GpsTime11Item>(); m.gps_at = at; break;
      case kRgb12: m.rgb12 = std::make_unique<Rgb12Item>(); m.rgb_at = at; break;
      case kByte: m.byte10 = std::make_unique<Byte10Item>(it.size); m.byte_at = at; break;
      case kPoint14: m.p14 = std::make_unique<Point14Item>(); break;
      case kRgb14: m.rgb14 = std::make_unique<Rgb14Item>(false); m.rgb_at = at; break;
      case kRgbNir14: m.rgb14 = std::make_unique<Rgb14Item>(true); m.rgb_at = at; break;
      case kByte14: m.byte14 = std::make_unique<Byte14Item>(it.size); m.byte_at = at; break;
      default: break;  // refused by check_supported
    }
    at += it.size;
  }
}

ChunkCodec::~ChunkCodec() = default;

Status ChunkCodec::decode(std::span<const std::uint8_t> chunk, std::uint64_t points, std::uint8_t* records) {
  Impl& m = *impl_;
  const std::uint32_t rl = m.rl;
  if (points == 0) return {};
  if (chunk.size() < rl) {
    return make_status(Code::kDataLoss, "{} bytes cannot hold the chunk's first (raw) point of {} bytes", chunk.size(), rl);
  }
  std::memcpy(records, chunk.data(), rl);
  if (!m.layered) {
    if (!m.p10) return internal_error("LAZ chunk codec without a POINT10 item");
    m.init10(records);
    Decoder d(chunk.data() + rl, chunk.size() - rl);
    for (std::uint64_t i = 1; i < points; ++i) {
      std::uint8_t* r = records + i * rl;
      m.p10->decode(d, r);
      if (m.gps) m.gps->decode(d, r + m.gps_at);
      if (m.rgb12) m.rgb12->decode(d, r + m.rgb_at);
      if (m.byte10) m.byte10->decode(d, r + m.byte_at);
      if ((i & 1023u) == 0 && (d.overrun() || d.corrupt())) {
        return make_status(Code::kDataLoss, "the compressed data {} after {} of {} points (at byte {} of {})",
                           d.corrupt() ? "is corrupt" : "ends", i, points, rl + d.consumed(), chunk.size());
      }
    }
    if (d.overrun() || d.corrupt()) {
      return make_status(Code::kDataLoss, "the compressed data {} within its {} points ({} bytes)",
                         d.corrupt() ? "is corrupt" : "ends early", points, chunk.size());
    }
    return {};
  }

  // Layered: raw point, point count, one size per layer, then the layers.
  if (!m.p14) return internal_error("LAZ chunk codec without a POINT14 item");
  const unsigned layers = m.layer_count();
  std::size_t pos = rl;
  if (chunk.size() < pos + 4 + 4 * layers) {
    return make_status(Code::kDataLoss, "{} bytes cannot hold the raw point, the point count and {} layer sizes",
                       chunk.size(), layers);
  }
  const std::uint32_t count = get32(chunk.data() + pos);
  pos += 4;
  if (count != points) {
    return make_status(Code::kDataLoss, "the chunk says it holds {} points where the chunk table says {}", count, points);
  }
  std::vector<LayerBytes> lb(layers);
  std::uint64_t total = 0;
  for (unsigned i = 0; i < layers; ++i) {
    lb[i].size = get32(chunk.data() + pos + 4 * i);
    total += lb[i].size;
  }
  pos += 4 * layers;
  if (total > chunk.size() - pos) {
    return make_status(Code::kDataLoss, "its layers declare {} bytes but only {} follow the layer sizes", total,
                       chunk.size() - pos);
  }
  for (unsigned i = 0; i < layers; ++i) {
    lb[i].data = chunk.data() + pos;
    pos += lb[i].size;
  }
  m.p14->start_decode(lb.data());
  unsigned next = Point14Item::kLayers;
  if (m.rgb14) {
    m.rgb14->start_decode(lb.data() + next);
    next += m.rgb14->layers();
  }
  if (m.byte14) m.byte14->start_decode(lb.data() + next);
  unsigned context = 0;
  m.p14->init(records, context);
  if (m.rgb14) m.rgb14->init(records + m.rgb_at, context);
  if (m.byte14) m.byte14->init(records + m.byte_at, context);
  auto failed = [&] {
    return m.p14->failed() || (m.rgb14 && m.rgb14->failed()) || (m.byte14 && m.byte14->failed());
  };
  for (std::uint64_t i = 1; i < points; ++i) {
    std::uint8_t* r = records + i * rl;
    m.p14->decode(r, context);
    if (m.rgb14) m.rgb14->decode(r + m.rgb_at, context);
    if (m.byte14) m.byte14->decode(r + m.byte_at, context);
    if ((i & 1023u) == 0 && failed()) {
      return make_status(Code::kDataLoss, "a layer's compressed data is corrupt or ends after {} of {} points", i, points);
    }
  }
  if (failed()) return make_status(Code::kDataLoss, "a layer's compressed data is corrupt or ends early ({} points)", points);
  return {};
}

void ChunkCodec::encode(const std::uint8_t* records, std::uint64_t points, std::vector<std::uint8_t>& out) {
  Impl& m = *impl_;
  const std::uint32_t rl = m.rl;
  if (points == 0) return;
  out.insert(out.end(), records, records + rl);
  if (!m.layered) {
    m.init10(records);
    std::vector<std::uint8_t> coded;
    coded.reserve(static_cast<std::size_t>(points) * rl / 3);
    Encoder e(&coded);
    for (std::uint64_t i = 1; i < points; ++i) {
      const std::uint8_t* r = records + i * rl;
      m.p10->encode(e, r);
      if (m.gps) m.gps->encode(e, r + m.gps_at);
      if (m.rgb12) m.rgb12->encode(e, r + m.rgb_at);
      if (m.byte10) m.byte10->encode(e, r + m.byte_at);
    }
    e.done();
    out.insert(out.end(), coded.begin(), coded.end());
    return;
  }
  unsigned context = 0;
  m.p14->start_encode();
  if (m.rgb14) m.rgb14->start_encode();
  if (m.byte14) m.byte14->start_encode();
  m.p14->init(records, context);
  if (m.rgb14) m.rgb14->init(records + m.rgb_at, context);
  if (m.byte14) m.byte14->init(records + m.byte_at, context);
  for (std::uint64_t i = 1; i < points; ++i) {
    const std::uint8_t* r = records + i * rl;
    m.p14->encode(r, context);
    if (m.rgb14) m.rgb14->encode(r + m.rgb_at, context);
    if (m.byte14) m.byte14->encode(r + m.byte_at, context);
  }
  std::vector<std::vector<std::uint8_t>> layers(m.layer_count());
  std::array<std::vector<std::uint8_t>, Point14Item::kLayers> p14_layers;
  m.p14->finish(p14_layers);
  for (unsigned i = 0; i < Point14Item::kLayers; ++i) layers[i].swap(p14_layers[i]);
  unsigned next = Point14Item::kLayers;
  if (m.rgb14) {
    m.rgb14->finish(layers.data() + next);
    next += m.rgb14->layers();
  }
  if (m.byte14) m.byte14->finish(layers.data() + next);
  put32(out, static_cast<std::uint32_t>(points));
  for (const auto& l : layers) put32(out, static_cast<std::uint32_t>(l.size()));
  for (const auto& l : layers) out.insert(out.end(), l.begin(), l.end());
}

}  // namespace sscreg::io::laz
