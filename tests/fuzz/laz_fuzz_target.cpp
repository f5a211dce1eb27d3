// Fuzz entry for the LAZ chunk codec. The first byte picks a point layout (formats 0-3,
// 6-8, with 0-3 extra bytes) and a mode:
//   decode: the rest is one compressed chunk of up to 4096 points; errors are expected,
//           crashes, sanitizer reports and hangs are bugs;
//   round trip: the rest is raw point records; encode then decode must give them back
//           bit for bit (a trap otherwise).
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <map>
#include <memory>
#include <vector>

#include "core/io/laz/laz.hpp"

extern "C" int sscreg_fuzz_laz(const std::uint8_t* data, std::size_t size) {
  using namespace sscreg::io;
  if (size < 3) return 0;
  static const unsigned kFormats[] = {0, 1, 2, 3, 6, 7, 8};
  const unsigned format = kFormats[(data[0] & 7u) % 7u];
  const unsigned extra = (data[0] >> 3) & 3u;
  const bool round_trip = (data[0] & 0x20u) != 0;
  const laz::LazVlr vlr = laz::vlr_for(format, extra);
  // Codecs are reused across inputs, as the reader reuses one per thread: every chunk must
  // start from freshly reset models whatever the previous chunk left behind.
  static std::map<unsigned, std::pair<std::unique_ptr<laz::ChunkCodec>, std::unique_ptr<laz::ChunkCodec>>> cache;
  auto& slot = cache[format * 8 + extra];
  if (!slot.first) {
    slot.first = std::make_unique<laz::ChunkCodec>(vlr);
    slot.second = std::make_unique<laz::ChunkCodec>(vlr);
  }
  laz::ChunkCodec& codec = *slot.first;
  laz::ChunkCodec& decoder = *slot.second;
  const std::size_t rl = codec.record_length();
  data += 1;
  size -= 1;
  if (!round_trip) {
    const std::uint64_t points = 1 + (static_cast<std::uint64_t>(data[0]) | (static_cast<std::uint64_t>(data[1] & 0x0Fu) << 8));
    std::vector<std::uint8_t> records(points * rl);
    (void)decoder.decode(std::span<const std::uint8_t>(data + 2, size - 2), points, records.data());
    return 0;
  }
  const std::size_t points = size / rl;
  if (points == 0) return 0;
  std::vector<std::uint8_t> in(data, data + points * rl);
  std::vector<std::uint8_t> chunk;
  codec.encode(in.data(), points, chunk);
  std::vector<std::uint8_t> out(in.size());
  const auto status = decoder.decode(chunk, points, out.data());
  if (!status.ok() || out != in) __builtin_trap();
  return 0;
}
