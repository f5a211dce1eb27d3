#pragma once
/// \file PLY (ascii, binary little and big endian) vertex reading and writing.
#include "core/io/point_io.hpp"

namespace sscreg::io::ply {
Result<std::unique_ptr<PointReader>> open_reader(std::unique_ptr<ByteSource> src);
Result<std::unique_ptr<PointWriter>> open_writer(const std::string& path, const WriteOptions& opts);
}  // namespace sscreg::io::ply
