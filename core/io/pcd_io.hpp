#pragma once
/// \file PCD (PCL's format: versions 0.5-0.7, DATA ascii, binary and binary_compressed).
#include "core/io/point_io.hpp"

namespace sscreg::io::pcd {
Result<std::unique_ptr<PointReader>> open_reader(std::unique_ptr<ByteSource> src);
Result<std::unique_ptr<PointWriter>> open_writer(const std::string& path, const WriteOptions& opts);

/// LZF decompression as PCD's binary_compressed uses it; fails on malformed input.
Status lzf_decompress(std::span<const std::byte> in, std::span<std::byte> out, const std::string& what);
}  // namespace sscreg::io::pcd
