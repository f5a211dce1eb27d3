#pragma once
/// \file LAS point readers and writers (internal to core/io; use point_io.hpp).

#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "core/io/point_io.hpp"

namespace sscreg::io::las {

/// Opens a LAS or LAZ reader over `src`.
Result<std::unique_ptr<PointReader>> open_reader(std::unique_ptr<ByteSource> src);

/// Opens a LAS writer with `layout` (version 1.2 with formats 0-3, or 1.4 with 0-3 and
/// 6-8); counts, bounds and point offsets are recomputed as points are written.
Result<std::unique_ptr<PointWriter>> open_writer(const std::string& path, LasHeader layout);

struct CopyStats {
  std::uint64_t points = 0, bytes_in = 0, bytes_out = 0;
};

/// Copies a LAS/LAZ file's point records unchanged, bit for bit, into a LAS (or, when
/// `compressed`, LAZ) file with the same header (version 1.0-1.3 written as 1.2; counts,
/// bounds and returns recomputed). Waveform formats 4, 5, 9, 10 cannot be copied this way.
/// `progress(done, total)` is called after each batch.
Result<CopyStats> copy_records(const std::string& in, const std::string& out, bool compressed,
                               const std::function<void(std::uint64_t, std::uint64_t)>& progress = {});

}  // namespace sscreg::io::las
