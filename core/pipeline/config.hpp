#pragma once
/// \file The registration's settings as a file (`sscreg register --config FILE`): YAML (or
/// JSON, a subset of it) with the job flags at the top level and the method's parameters in
/// sections named after the stages, e.g.
///
///     fragmentation: ssc          # or fixed:SECONDS
///     ssc: {axis_band: true}
///     fine: {source_voxel_m: 0.05}
///     gicp: {max_iterations: 30}
///
/// Every key and its default: `sscreg config` (also docs/CONFIG.md). Unknown
/// sections or keys, values of the wrong type and values out of range are refused, naming the
/// file, the key and its line, and what it accepts; nothing is half-applied.

#include <string>

#include <nlohmann/json.hpp>

#include "core/base/status.hpp"
#include "core/pipeline/register.hpp"

namespace sscreg::pipeline {

/// Settings as users give them: the job flags (strings, "" keeps the default) and the
/// parameters. `flags` are only read by apply_job_flags(), so command-line flags can override
/// them first.
struct RegisterConfig {
  JobFlags flags;
  std::string apply;  ///< "smooth" | "piecewise" | "" (default)
};

/// Reads `path` onto `opts` (parameters) and `config` (flags): opts are applied in full or
/// not at all.
Status load_register_config(const std::string& path, RegisterOptions& opts, RegisterConfig& config);

/// The same from text already read (`name` names it in errors).
Status parse_register_config(const std::string& text, const std::string& name, RegisterOptions& opts, RegisterConfig& config);

/// A job's settings (`job`, read over the daemon's `daemon`) against what the daemon's
/// reference was indexed with: the `reference` section and `gicp.plane_epsilon` (both clouds'
/// covariances are regularised alike) cannot change per job. INVALID_ARGUMENT naming `name`, the
/// key, both values and where to set it.
Status check_reference_settings(const RegisterOptions& daemon, const RegisterOptions& job, const std::string& name);

/// The parameters of `opts` in the file's layout (sections and keys, current values): what
/// --print-config prints and the report records under "options".
nlohmann::json register_parameters_json(const RegisterOptions& opts);

}  // namespace sscreg::pipeline
