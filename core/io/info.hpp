#pragma once
/// \file A JSON summary of a point cloud file (`sscreg info`): header facts plus figures
/// recomputed from every point, read in batches.

#include <cstdint>
#include <functional>
#include <string>

#include <nlohmann/json.hpp>

#include "core/base/status.hpp"
#include "core/io/point_io.hpp"

namespace sscreg::io {

/// Reads `path` completely and summarises it: format, version, point format, count, scale,
/// offset, bounds from the points and from the header (and whether they agree), GPS time
/// range, attributes present, CRS. Fails on unreadable or malformed input.
/// `progress(points_read, points_declared)` is called after each batch (declared is 0
/// when the format does not say).
Result<nlohmann::json> file_info(const std::string& path, const ReadOptions& opts = {},
                                 const std::function<void(std::uint64_t, std::uint64_t)>& progress = {});

}  // namespace sscreg::io
