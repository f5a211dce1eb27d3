#pragma once
/// \file A drive's stops fitted again (stages 4, 4a' and 4a of register_drive). A fragment that
/// holds a stop (fragment::Fragment::holds_stop) is refitted on its points without trees and
/// cars with a drift on a curve: unanchored (fine.stop_drift_order, and an order lower), and,
/// once every fragment has its first fit, with its ends held where its neighbours' fits put
/// them (anchored, fine.stop_anchor_weight). The rule (stop_choice.hpp) then picks the fit each
/// stop keeps. The refits, the choice and their records for the report live here; register_drive
/// calls in at three points.

#include <array>
#include <cstddef>
#include <memory>
#include <optional>
#include <stop_token>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "core/cloud/cloud.hpp"
#include "core/fine/pv_gicp.hpp"
#include "core/fragment/fragmenter.hpp"
#include "core/pipeline/register.hpp"
#include "core/preprocess/static_filter.hpp"
#include "core/reference/reference_index.hpp"

namespace sscreg::pipeline {

/// A fragment's points (and their times) without what the geometric static filter removes
/// where `placed` puts them: trees and cars, which a standing scanner records for many seconds
/// (a stop's refits; a long fragment's fit, fine.long_static_filter).
struct StaticPoints {
  std::vector<Eigen::Vector3f> points;
  std::vector<double> times;
  preprocess::StaticFilterStats stats;
};
StaticPoints static_points(const std::vector<Eigen::Vector3f>& pts, const std::vector<double>& times, const Eigen::Matrix4d& placed,
                           const reference::ReferenceIndex& ref, const preprocess::StaticFilterOptions& opts);

class StopRefits {
 public:
  /// `fits`: the drive's first fits, one per fragment, filled by the caller's first pass; the
  /// kept refits replace them in finish(). `work`: the drive's points (local frame, GPS times)
  /// the fragments index. `filter`: the refits' points without trees and cars (the geometric
  /// static filter, for a drive without classes that was not filtered whole). All must outlive
  /// this object.
  StopRefits(const RegisterOptions& opts, const std::vector<fragment::Fragment>& frags, const cloud::Cloud& work,
             const reference::ReferenceIndex& ref, std::vector<fine::PvGicpResult>& fits, bool filter);

  /// Whether fragment k is refitted: it holds a stop, refits are asked for (fine.stop_drift_order
  /// > 1) and its first fit, in fits[k], is usable.
  bool wants(std::size_t k) const;
  /// In the first pass, once fragment k's first fit is in fits[k] and wants(k): its unanchored
  /// refits from `initial` on `pts` / `times` (its own points) and what its neighbours recorded
  /// within fine.stop_neighbour_window_s of its joins; its points are kept for the anchored
  /// refit. Safe to call for different k at once.
  void refit(std::size_t k, std::vector<Eigen::Vector3f> pts, std::vector<double> times, const Eigen::Matrix4d& initial);
  /// After the first pass: the anchored refits (in parallel), then each stop's choice; the kept
  /// fits are moved into `fits`. False when `stop` asked to stop first (`fits` unchanged).
  bool finish(const std::stop_token& stop);
  /// Fragment k's records ("stop_refit", "stop_refit_lower_order", "stop_refit_anchored"; those
  /// made), added to its report's "fine" object.
  void add_records(std::size_t k, nlohmann::json& fine_json) const;

 private:
  // Slot 0: the refit of fine.stop_drift_order; slot 1 (fine.stop_refit_lower_order): an order lower.
  static constexpr std::size_t kRefits = 2;
  // A stop's (filtered) points, kept for its anchored refit.
  struct Input {
    std::vector<Eigen::Vector3f> kept;
    std::vector<double> times;
    Eigen::Matrix4d initial = Eigen::Matrix4d::Identity();
    preprocess::StaticFilterStats fs;
    bool filter = false;
    std::shared_ptr<fine::PvGicpPrepared> prepared;  // the refits' working points, normals and covariances
  };

  // One refit of fragment k on its (filtered) points with a drift of `order` (held by `anchors`
  // when given); a usable one goes to `into`. Its record.
  nlohmann::json refit_at(std::size_t k, Input& in, int order, std::optional<fine::PvGicpResult>& into,
                          const std::vector<fine::PoseAnchor>* anchors = nullptr) const;
  // The unanchored refits of fragment k (both slots).
  void refit_unanchored(std::size_t k, Input& in);
  // The anchored refit of fragment k (4a'), and the unanchored ones when it cannot be held at
  // both ends and they were left out.
  void refit_anchored(std::size_t k);
  // The choice of each stop (4a), the kept fits moved into fits_.
  void choose();
  // Per join (start, end), how far `r` lies from the neighbour's first fit: NaN without one.
  std::array<double, 2> end_gaps(std::size_t k, const fine::PvGicpResult& r) const;

  const RegisterOptions& opts_;
  const std::vector<fragment::Fragment>& frags_;
  const cloud::Cloud& work_;
  const reference::ReferenceIndex& ref_;
  std::vector<fine::PvGicpResult>& fits_;
  const bool filter_;
  const bool anchoring_;       // fine.stop_anchor_weight > 0
  const bool anchored_first_;  // ... and fine.stop_anchored_always: a stop between neighbours is refitted unanchored only when it cannot be held
  std::vector<Input> input_;
  std::vector<std::array<nlohmann::json, kRefits>> refit_json_;
  std::vector<std::array<std::optional<fine::PvGicpResult>, kRefits>> refits_;  // usable unanchored refits
  std::vector<nlohmann::json> anchored_json_;
  std::vector<std::optional<fine::PvGicpResult>> anchored_;
  std::vector<char> held_both_;
};

}  // namespace sscreg::pipeline
