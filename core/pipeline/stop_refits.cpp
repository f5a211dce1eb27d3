#include "core/pipeline/stop_refits.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <utility>

#include <tbb/parallel_for.h>

#include "core/pipeline/stop_choice.hpp"

namespace sscreg::pipeline {

namespace {

// The RMS of a fit's pole offsets (0 without poles).
double pole_rms(const fine::PvGicpResult& x) {
  double s2 = 0.0;
  for (double o : x.pole_offsets_m) s2 += o * o;
  return x.pole_offsets_m.empty() ? 0.0 : std::sqrt(s2 / static_cast<double>(x.pole_offsets_m.size()));
}

// What the stop rule (stop_choice.hpp) knows of a fit: its poles (the joins added by the caller).
StopFit stop_fit(const fine::PvGicpResult& x, int order = 0) {
  StopFit f;
  f.present = true;
  f.order = order;
  f.pole_rms_m = pole_rms(x);
  f.poles = x.pole_offsets_m.size();
  return f;
}

// How far apart fits a and b put the points of `a_points` and `b_points` (drive indices)
// recorded within window_s of time t (RMS, m; NaN without such points): where a fragment meets
// its neighbour the drift is continuous, so the two fits should agree there.
double disagreement_at(const fine::PvGicpResult& a, const fine::PvGicpResult& b, const std::vector<std::uint32_t>& a_points,
                       const std::vector<std::uint32_t>& b_points, const std::vector<Eigen::Vector3f>& xyz,
                       const std::vector<double>& time, double t, double window_s) {
  const std::vector<std::uint32_t> near = recorded_near({&a_points, &b_points}, time, t, window_s, 4000);  // a few thousand do
  if (near.empty()) return std::numeric_limits<double>::quiet_NaN();
  double s2 = 0.0;
  for (const auto i : near)
    s2 += ((pose_at_time(a, time[i]) - pose_at_time(b, time[i])) * xyz[i].cast<double>().homogeneous()).squaredNorm();
  return std::sqrt(s2 / static_cast<double>(near.size()));
}

nlohmann::json gaps_json(const std::array<double, 2>& e) {
  nlohmann::json j = nlohmann::json::array();
  for (double g : e) j.push_back(std::isfinite(g) ? nlohmann::json(g) : nlohmann::json(nullptr));
  return j;
}

// The report's record of a refit's blind spans (fine.stop_blind_heading): each stand and
// heading, and how many of the fit's working points lay within them.
nlohmann::json stands_json(const std::vector<fine::BlindSpan>& spans, std::size_t points) {
  nlohmann::json stands = nlohmann::json::array();
  for (const auto& b : spans)
    stands.push_back({{"gps_time", {b.t_begin, b.t_end}}, {"heading", {b.direction.x(), b.direction.y()}}});
  return {{"stands", std::move(stands)}, {"points", points}};
}

}  // namespace

StaticPoints static_points(const std::vector<Eigen::Vector3f>& pts, const std::vector<double>& times, const Eigen::Matrix4d& placed,
                           const reference::ReferenceIndex& ref, const preprocess::StaticFilterOptions& opts) {
  StaticPoints out;
  const std::vector<bool> mask = preprocess::geometric_static_mask(cloud::placed_by(placed, pts), ref.tree(), opts, &out.stats);
  for (std::size_t i = 0; i < pts.size(); ++i)
    if (mask[i]) {
      out.points.push_back(pts[i]);
      out.times.push_back(times[i]);
    }
  return out;
}

StopRefits::StopRefits(const RegisterOptions& opts, const std::vector<fragment::Fragment>& frags, const cloud::Cloud& work,
                       const reference::ReferenceIndex& ref, std::vector<fine::PvGicpResult>& fits, bool filter)
    : opts_(opts),
      frags_(frags),
      work_(work),
      ref_(ref),
      fits_(fits),
      filter_(filter),
      anchoring_(opts.fine.stop_anchor_weight > 0),
      anchored_first_(anchoring_ && opts.fine.stop_anchored_always),
      input_(frags.size()),
      refit_json_(frags.size()),
      refits_(frags.size()),
      anchored_json_(frags.size()),
      anchored_(frags.size()),
      held_both_(frags.size(), 0) {}

bool StopRefits::wants(std::size_t k) const {
  return frags_[k].holds_stop && opts_.fine.stop_drift_order > 1 && usable_fit(fits_[k]);
}

nlohmann::json StopRefits::refit_at(std::size_t k, Input& in, int order, std::optional<fine::PvGicpResult>& into,
                                    const std::vector<fine::PoseAnchor>* anchors) const {
  const fine::PvGicpResult& r = fits_[k];
  fine::PvGicpOptions fo = opts_.fine;
  fo.drift_order = order;
  fo.drift_knot_s = fo.stop_knot_s;
  fo.drift_knot_smoothing = fo.stop_knot_smoothing;
  if (fo.stop_blind_heading) {  // the stands of the stop and of the neighbours' seconds it fits
    for (std::size_t n = k == 0 ? 0 : k - 1; n <= k + 1 && n < frags_.size(); ++n)
      for (const auto& st : frags_[n].stands)
        if (st.t_end > frags_[k].t_begin - fo.stop_neighbour_window_s && st.t_begin < frags_[k].t_end + fo.stop_neighbour_window_s)
          fo.blind.push_back({st.t_begin, st.t_end, st.heading});
  }
  // A curve models the drift over a fragment as long as SSC grows one (a straight drift only
  // over max_drift_span_s), and over the neighbours' seconds the refit also fits.
  fo.max_drift_span_s = std::max(fo.max_drift_span_s, opts_.fragmenter.max_duration_s) + 2.0 * fo.stop_neighbour_window_s;
  if (fo.stop_neighbour_window_s > 0) {
    fo.summary_from_s = frags_[k].t_begin;
    fo.summary_to_s = frags_[k].t_end;
  }
  fine::PvGicpResult alt = fine::pv_gicp(in.kept, ref_.points(), ref_.normals(), in.initial, fo, &ref_.covariances(), &in.times,
                                         &ref_.tree(), anchors, &in.prepared);
  const StopFit first = stop_fit(r), refit = stop_fit(alt);
  const bool drifts = alt.drifting && alt.drift_order > 1 && alt.gicp.T_target_source.allFinite();
  nlohmann::json j = {{"refit_order", order},
                      {"first_model", r.drifting ? "linear" : "rigid"},
                      {"filtered", in.filter},
                      {"points", in.kept.size()},
                      {"neighbour_window_s", fo.stop_neighbour_window_s},
                      {"removed_far_from_reference", in.fs.far_from_reference},
                      {"removed_scattered", in.fs.scattered},
                      {"pole_rms_m", {first.pole_rms_m, refit.pole_rms_m}},
                      {"poles_seen", poles_seen(first, refit)},
                      {"poles_say", poles_closer(first, refit, opts_.fine.stop_pole_gain)},
                      {"kept", false},
                      {"why", drifts ? "" : "the refit did not drift on a curve (" + alt.motion_note + ")"}};
  if (fo.stop_blind_heading) j["blind_along_heading"] = stands_json(fo.blind, alt.blind_points);
  if (drifts) into = std::move(alt);
  return j;
}

void StopRefits::refit_unanchored(std::size_t k, Input& in) {
  const int order = opts_.fine.stop_drift_order;
  for (std::size_t slot = 0; slot < kRefits; ++slot) {
    // (on knots, no lower order)
    if (slot == 1 && !(opts_.fine.stop_refit_lower_order && order > 2 && !(opts_.fine.stop_knot_s > 0))) break;
    refit_json_[k][slot] = refit_at(k, in, slot == 0 ? order : order - 1, refits_[k][slot]);
  }
}

void StopRefits::refit(std::size_t k, std::vector<Eigen::Vector3f> pts, std::vector<double> times, const Eigen::Matrix4d& initial) {
  // With fine.stop_neighbour_window_s, the refits also fit what the neighbours recorded within
  // that window of each join.
  const double w = opts_.fine.stop_neighbour_window_s;
  auto add_recorded = [&](std::size_t n, double from, double to) {
    for (auto i : frags_[n].indices)
      if (work_.gps_time[i] >= from && work_.gps_time[i] < to) {
        pts.push_back(work_.xyz[i]);
        times.push_back(work_.gps_time[i]);
      }
  };
  if (w > 0 && fragment::meets_neighbour(frags_, k, 0)) add_recorded(k - 1, frags_[k].t_begin - w, frags_[k].t_begin);
  if (w > 0 && fragment::meets_neighbour(frags_, k, 1)) add_recorded(k + 1, frags_[k].t_end, frags_[k].t_end + w);
  Input in;
  in.initial = initial;
  in.filter = filter_;
  if (filter_) {
    StaticPoints kept = static_points(pts, times, initial, ref_, opts_.static_filter);
    in.kept = std::move(kept.points);
    in.times = std::move(kept.times);
    in.fs = kept.stats;
  } else {
    in.kept = std::move(pts);
    in.times = std::move(times);
  }
  // Held at both ends, the anchored refit is kept (anchored_first_): the unanchored ones are left
  // for when it cannot be held. Held at one end only, its other end is free (extrapolated): the
  // poles choose.
  const bool between = fragment::meets_neighbour(frags_, k, 0) && fragment::meets_neighbour(frags_, k, 1);
  if (!(anchored_first_ && between)) refit_unanchored(k, in);
  if (anchoring_) input_[k] = std::move(in);
}

// 4a'. The refit of each stop anchored to its neighbours' first fits (fine.stop_anchor_weight):
// the points recorded within 1 s of a join with a fitted neighbour (the neighbour's, with
// fine.stop_anchor_neighbour_side, else the stop's own; 2,000 per join, thinned evenly) are
// held, with that information, where the neighbour's fit puts them (stop_anchors). Standing,
// the scanner sees too little along the street to place its drift there; the drift is
// continuous, so its neighbours, which moved, know where the stop's ends lie. A stop that
// cannot be held (no fitted neighbour, or the held refit does not drift on its curve) gets the
// unanchored refits here when fine.stop_anchored_always left them out.
void StopRefits::refit_anchored(std::size_t k) {
  Input& in = input_[k];
  const bool unanchored_done = !refit_json_[k][0].is_null();  // made in the fragment's first pass
  auto [anchors, joins_held] = stop_anchors(k, frags_, fits_, work_.xyz, work_.gps_time, opts_.fine.stop_anchor_weight,
                                            opts_.fine.stop_anchor_neighbour_side);
  if (!anchors.empty()) {
    nlohmann::json& j = anchored_json_[k];
    j = refit_at(k, in, opts_.fine.stop_drift_order, anchored_[k], &anchors);
    j["anchors"] = anchors.size();
    j["anchor_weight"] = opts_.fine.stop_anchor_weight;
    j["anchors_on"] = opts_.fine.stop_anchor_neighbour_side ? "the neighbours' points" : "the stop's points";
    if (!anchored_[k]) j["poles_say"] = false;  // not a candidate (its `why` says so)
  }
  held_both_[k] = anchored_[k] && joins_held == 2;
  if (!held_both_[k] && !unanchored_done) refit_unanchored(k, in);
  in = {};  // done with its points
}

std::array<double, 2> StopRefits::end_gaps(std::size_t k, const fine::PvGicpResult& r) const {
  constexpr double kWindowS = 1.0;
  std::array<double, 2> e{std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN()};
  for (std::size_t side = 0; side < 2; ++side) {
    if (!fragment::meets_neighbour(frags_, k, static_cast<int>(side))) continue;
    const std::size_t n = side == 0 ? k - 1 : k + 1;
    if (usable_fit(fits_[n]))
      e[side] = disagreement_at(r, fits_[n], frags_[k].indices, frags_[n].indices, work_.xyz, work_.gps_time,
                                side == 0 ? frags_[k].t_begin : frags_[k].t_end, kWindowS);
  }
  return e;
}

// 4a. How far each fit lies from its neighbours' where they meet (the drift is continuous in
// time), then the choice (stop_choice.hpp).
void StopRefits::choose() {
  const StopChoiceRules rules = StopChoiceRules::from(opts_.fine);
  // (fragment, choice) of the kept refits, applied after every choice is made: each measures its
  // joins against the neighbours' first fits.
  std::vector<std::pair<std::size_t, std::size_t>> take_all;
  for (std::size_t k = 0; k < frags_.size(); ++k) {
    if (!refits_[k][0] && !refits_[k][1] && !anchored_[k]) continue;
    StopFit first = stop_fit(fits_[k]), anchor_fit;
    first.end_gap_m = end_gaps(k, fits_[k]);
    std::array<StopFit, kRefits> refits;
    for (std::size_t slot = 0; slot < kRefits; ++slot)
      if (refits_[k][slot]) {
        refits[slot] = stop_fit(*refits_[k][slot], refit_json_[k][slot]["refit_order"].get<int>());
        refits[slot].end_gap_m = end_gaps(k, *refits_[k][slot]);
      }
    if (anchored_[k]) {
      anchor_fit = stop_fit(*anchored_[k], opts_.fine.stop_drift_order);
      anchor_fit.end_gap_m = end_gaps(k, *anchored_[k]);
    }
    const StopChoice c = choose_stop_fit(first, refits, anchor_fit, held_both_[k], rules);
    for (std::size_t slot = 0; slot < kRefits; ++slot) {
      if (!refits[slot].present) continue;
      nlohmann::json& j = refit_json_[k][slot];
      const StopVerdict& v = c.refit[slot];
      j["end_gap_m"] = {{"first", gaps_json(first.end_gap_m)}, {"refit", gaps_json(refits[slot].end_gap_m)}};
      j["ends_say"] = v.ends_say;
      j["admitted"] = v.admitted;
      j["kept"] = v.kept;
      j["why"] = v.why;
    }
    if (anchored_[k]) {
      nlohmann::json& j = anchored_json_[k];
      const StopVerdict& v = c.anchored;
      j["end_gap_m"] = gaps_json(anchor_fit.end_gap_m);
      j["compared_with"] = v.compared_with;
      j["pole_rms_m"] = {v.pole_rms_compared_m, anchor_fit.pole_rms_m};
      j["poles_seen"] = v.poles_seen;
      j["poles_say"] = v.poles_say;
      j["kept"] = v.kept;
      j["why"] = v.why;
    }
    if (c.kept != StopChoice::kFirst) take_all.emplace_back(k, c.kept);
  }
  for (const auto& [k, slot] : take_all) fits_[k] = std::move(slot == StopChoice::kAnchored ? *anchored_[k] : *refits_[k][slot]);
}

bool StopRefits::finish(const std::stop_token& stop) {
  if (stop.stop_requested()) return false;
  if (anchoring_) {
    tbb::parallel_for(std::size_t(0), frags_.size(), [&](std::size_t k) {
      if (!stop.stop_requested() && !input_[k].kept.empty()) refit_anchored(k);
    });
    if (stop.stop_requested()) return false;
  }
  choose();
  return true;
}

void StopRefits::add_records(std::size_t k, nlohmann::json& fine_json) const {
  if (!refit_json_[k][0].is_null()) fine_json["stop_refit"] = refit_json_[k][0];
  if (!refit_json_[k][1].is_null()) fine_json["stop_refit_lower_order"] = refit_json_[k][1];
  if (!anchored_json_[k].is_null()) fine_json["stop_refit_anchored"] = anchored_json_[k];
}

}  // namespace sscreg::pipeline
