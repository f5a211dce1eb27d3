#pragma once
/// \file XYZ / CSV / TXT point files: comma, semicolon, tab or blank separated, with or
/// without a header line naming the columns, or with a column spec (TextOptions).
#include "core/io/point_io.hpp"

namespace sscreg::io::text {
Result<std::unique_ptr<PointReader>> open_reader(std::unique_ptr<ByteSource> src, const TextOptions& opts);
Result<std::unique_ptr<PointWriter>> open_writer(const std::string& path, const WriteOptions& opts);
}  // namespace sscreg::io::text
