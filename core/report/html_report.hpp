#pragma once
/// \file report.html: one self-contained page (inline SVG and CSS, no scripts, no network)
/// rendered from report.json alone, so `sscreg report DIR` can re-render it: the fragment
/// layout on a plan view, per-axis M3C2 bars per fragment with the per-fragment and overall
/// means, the six drift parameters along time for SSC and fixed intervals (failures
/// crossed), the path coloured by each drift component, translation magnitudes, and the
/// fragment table with status and reasons.

#include <string>

#include <nlohmann/json.hpp>

#include "core/base/status.hpp"

namespace sscreg::report {

std::string render_html(const nlohmann::json& report);

/// Renders and writes `path` atomically.
Status write_html(const nlohmann::json& report, const std::string& path);

}  // namespace sscreg::report
