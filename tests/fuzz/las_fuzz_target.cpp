// Fuzz entry for the LAS reader: parse header, VLRs, EVLRs and every point of arbitrary
// bytes; errors are expected, crashes and sanitizer reports are bugs.
#include <cstddef>
#include <cstdint>

#include "core/cloud/cloud.hpp"
#include "core/io/point_io.hpp"

extern "C" int sscreg_fuzz_las(const std::uint8_t* data, std::size_t size) {
  using namespace sscreg;
  auto src = io::borrowed_memory_source(std::span<const std::byte>(reinterpret_cast<const std::byte*>(data), size),
                                        "fuzz.las");
  auto reader = io::open_reader(std::move(src));
  if (!reader.ok()) return 0;
  cloud::Cloud batch;
  for (int guard = 0; guard < 1000; ++guard) {
    auto n = (*reader)->read(batch, 4096);
    if (!n.ok() || *n == 0) break;
    if (!batch.consistent()) __builtin_trap();
  }
  return 0;
}
