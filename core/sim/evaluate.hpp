#pragma once
/// \file Accuracy of a registration report against the simulator's truth: per fragment the
/// floor (RMS residual of the best rigid transform for its recorded points: drift varies
/// inside a fragment, so no rigid transform reaches zero) and our error (RMS distance of
/// the recorded points moved by the reported transform to their true positions).

#include <string>

#include <nlohmann/json.hpp>

#include "core/base/status.hpp"
#include "core/cloud/cloud.hpp"

namespace sscreg::sim {

/// A simulated drive's recorded points and their true positions (same points, same order).
struct SimTruth {
  cloud::Cloud recorded, truth;
};
/// Reads `sim_dir`/source.las and truth.las once, for several evaluations.
Result<SimTruth> load_truth(const std::string& sim_dir);

/// `sim_dir` holds source.las and truth.las (same points, same order); `report` is a
/// report.json of a registration of source.las. Static surfaces only (truth classes). Each
/// fragment's `quality_check` (the report's M3C2 beside the true error at its patches) only
/// when the report applied each fragment's transform as it is (`apply` piecewise): otherwise
/// the quality describes the delivered cloud, and evaluate_corrected checks it.
Result<nlohmann::json> evaluate_report(const std::string& sim_dir, const nlohmann::json& report);
Result<nlohmann::json> evaluate_report(const SimTruth& sim, const nlohmann::json& report);

/// The corrected cloud itself (`registered`, same points and order as source.las) against
/// the truth: RMS / mean / p90 / max of the static points' errors, per fragment RMS, and the
/// largest step of the corrected cloud at a fragment boundary (the mean error, corrected minus
/// true position, of the points recorded in the 0.05 s before the boundary against that of the
/// 0.05 s after). Per fragment `fragment_quality_check` (null without patches): the report's
/// M3C2 beside the true error of the delivered points at its patches, with
/// `quality_agreement_max_m` and `quality_agreement_mean_m` over the fragments.
Result<nlohmann::json> evaluate_corrected(const std::string& sim_dir, const std::string& registered, const nlohmann::json& report);
Result<nlohmann::json> evaluate_corrected(const SimTruth& sim, const std::string& registered, const nlohmann::json& report);

}  // namespace sscreg::sim
