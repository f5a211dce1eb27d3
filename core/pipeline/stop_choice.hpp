#pragma once
/// \file A stop's fragment: where its neighbours hold its ends (stage 4a') and which fit it keeps
/// (stage 4a of register_drive): its first fit, one of its
/// unanchored refits (a drift of fine.stop_drift_order and one order lower) or its refit held to
/// its neighbours' fits at its joins. The rule sees each fit only through what it measured (its
/// poles' offsets from the reference's, how far it lies from its neighbours' fits where their
/// times join), so it is tested on those numbers alone (tests/unit/pipeline/stop_refit_test.cpp).

#include <array>
#include <cstdint>
#include <initializer_list>
#include <cstddef>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/fine/pv_gicp.hpp"
#include "core/fragment/fragmenter.hpp"

namespace sscreg::pipeline {

/// The pose a fit gives a point recorded at time t: a drifting fit's pose at t, held at the ends
/// of its span; a rigid fit's transform.
Eigen::Matrix4d pose_at_time(const fine::PvGicpResult& r, double t);

/// A fit a neighbour can lean on: a finite transform from some points (its stop's anchors, its
/// joins' gaps).
inline bool usable_fit(const fine::PvGicpResult& r) { return r.gicp.T_target_source.allFinite() && r.source_points > 0; }

/// The points of `lists` (drive indices, in order) recorded within window_s of time t, thinned
/// evenly to about `about` of them (every (count / about)-th).
std::vector<std::uint32_t> recorded_near(std::initializer_list<const std::vector<std::uint32_t>*> lists, const std::vector<double>& time,
                                         double t, double window_s, std::size_t about);

/// Where fragment k's fitted neighbours hold its ends: at each join with a neighbour whose fit
/// is usable (finite, with points), the points recorded within `window_s` of the join (the
/// stop's own, or with `neighbour_side` the neighbour's), thinned to about `per_join`, each held
/// where the neighbour's fit puts it at its time, with `weight`.
struct StopAnchors {
  std::vector<fine::PoseAnchor> anchors;
  int joins_held = 0;  ///< joins with a fitted neighbour (0, 1 or 2)
};
StopAnchors stop_anchors(std::size_t k, const std::vector<fragment::Fragment>& frags, const std::vector<fine::PvGicpResult>& fits,
                         const std::vector<Eigen::Vector3f>& xyz, const std::vector<double>& time, double weight, bool neighbour_side,
                         double window_s = 1.0, std::size_t per_join = 2000);

/// What the rule knows of one fit of a stop's fragment.
struct StopFit {
  bool present = false;      ///< made, and (a refit) drifting on its curve: a candidate
  int order = 0;             ///< a refit's drift order (3: cubic, 2: quadratic)
  double pole_rms_m = 0.0;   ///< RMS of its poles' offsets from the reference's (0 without poles)
  std::size_t poles = 0;     ///< poles it sees
  /// Per join (start, end): RMS distance from the neighbour's fit over the points recorded
  /// near the join; NaN without a fitted neighbour there.
  std::array<double, 2> end_gap_m{std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN()};
};

/// The rule's settings, from fine.stop_* (PvGicpOptions).
struct StopChoiceRules {
  bool poles_choose = true;
  bool ends_choose = true;
  double pole_gain = 0.2;
  bool anchored_always = true;
  static StopChoiceRules from(const fine::PvGicpOptions& o) {
    return {o.stop_poles_choose, o.stop_ends_choose, o.stop_pole_gain, o.stop_anchored_always};
  }
};

/// Both fits see at least two poles.
bool poles_seen(const StopFit& than, const StopFit& fit);
/// `fit`'s poles lie closer to the reference's than `than`'s by at least `gain` of them (both
/// seeing at least two).
bool poles_closer(const StopFit& than, const StopFit& fit, double gain);
/// RMS over the joins that have a neighbour; NaN when none has.
double end_gap_rms(const std::array<double, 2>& end_gap_m);

/// Which of a stop's refits is kept (fine.stop_refit_lower_order): of the admitted ones, the one
/// whose fit meets its neighbours' more closely (`gap_m`, RMS over its joins; NaN without a
/// neighbour, then the lower slot); none when none is admitted.
std::optional<std::size_t> choose_stop_refit(const std::vector<bool>& admitted, const std::vector<double>& gap_m);

/// What the rule said of one candidate, as the report records it.
struct StopVerdict {
  bool ends_say = false;   ///< a refit: it meets its neighbours' fits more closely than the first fit
  bool poles_seen = false; ///< the anchored refit: both it and the fit it is compared with see >= 2 poles
  bool poles_say = false;  ///< the anchored refit: its poles closer than the fit compared with, by the gain
  bool admitted = false;   ///< a refit: a check says it is the better fit than the first
  bool kept = false;
  double pole_rms_compared_m = 0.0;  ///< the anchored refit: the pole RMS of the fit compared with
  std::string compared_with;         ///< the anchored refit: "first fit" or "order-N refit"
  std::string why;
};

struct StopChoice {
  static constexpr std::size_t kFirst = 3, kAnchored = 2;
  std::size_t kept = kFirst;  ///< 0 or 1 (an unanchored refit's slot), kAnchored or kFirst
  std::array<StopVerdict, 2> refit;  ///< for the present refits
  StopVerdict anchored;              ///< when the anchored refit is present
};

/// The rule:
/// - a present refit is admitted when its poles lie closer to the reference's than the first
///   fit's by the gain (rules.poles_choose) or it meets its neighbours' fits more closely
///   (rules.ends_choose), or always when neither check is asked; of the admitted refits, the one
///   meeting its neighbours more closely is taken;
/// - the anchored refit replaces the fit taken so far (the first, or the refit taken) when it is
///   held at both ends (`held_both`) and rules.anchored_always, or when the poles both see lie
///   closer to the reference's by the gain (its joins say nothing: they were held).
StopChoice choose_stop_fit(const StopFit& first, const std::array<StopFit, 2>& refits, const StopFit& anchored, bool held_both,
                           const StopChoiceRules& rules);

}  // namespace sscreg::pipeline
