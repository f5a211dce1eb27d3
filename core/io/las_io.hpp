#pragma once
/// \file LAS point readers and writers (internal to core/io; use point_io.hpp).

#include <memory>
#include <string>

#include "core/io/point_io.hpp"

namespace sscreg::io::las {

/// Opens a LAS reader over `src` (LAZ is refused with a message naming the file).
Result<std::unique_ptr<PointReader>> open_reader(std::unique_ptr<ByteSource> src);

/// Opens a LAS writer with `layout` (version 1.2 with formats 0-3, or 1.4 with 0-3 and
/// 6-8); counts, bounds and point offsets are recomputed as points are written.
Result<std::unique_ptr<PointWriter>> open_writer(const std::string& path, LasHeader layout);

}  // namespace sscreg::io::las
