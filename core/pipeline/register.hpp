#pragma once
/// \file One registration job from files: read the drive, fragment it (SSC), register every
/// fragment to the reference (PV-GICP), write report.json and registered.las. The coarse
/// stage is not in yet: every fragment starts from identity (the drive is georeferenced).

#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/base/status.hpp"
#include "core/fine/pv_gicp.hpp"
#include "core/fragment/fragmenter.hpp"
#include "core/preprocess/static_filter.hpp"
#include "core/reference/reference_index.hpp"

namespace sscreg::pipeline {

struct RegisterOptions {
  fragment::FragmenterOptions fragmenter;
  fine::PvGicpOptions fine;
  reference::ReferenceOptions reference;
  /// Use the ASPRS classification, when the file has one, to keep only static classes
  /// (ground 2, building 6, road 11, and unclassified 0/1).
  bool use_classification = true;
  /// Without usable classes: drop points far from the reference and foliage scatter. Off by
  /// default: it lowers the error above the floor but makes SSC grow longer fragments, and
  /// the absolute error rises (docs/BENCHMARKS.md).
  bool geometric_filter = false;
  preprocess::StaticFilterOptions static_filter;
  double min_fitness = 0.3;  ///< below: the fragment failed
  /// A fragment whose translation information (rotation marginalised) has min/max eigenvalue
  /// below this is flagged `weak_translation` (e.g. a park: nothing constrains across the street).
  double weak_translation_ratio = 0.005;
};

struct RegisterInput {
  std::string source;
  std::vector<std::string> references;
  std::string trajectory;  ///< optional
  std::string out_dir;
};

/// Progress: (stage, done, total).
using Progress = std::function<void(const std::string&, std::size_t, std::size_t)>;

/// Runs the job; returns the report (also written to out_dir/report.json).
Result<nlohmann::json> register_drive(const RegisterInput& in, const RegisterOptions& opts = {},
                                      const Progress& progress = {});

}  // namespace sscreg::pipeline
