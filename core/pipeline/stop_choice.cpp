#include "core/pipeline/stop_choice.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

namespace sscreg::pipeline {

Eigen::Matrix4d pose_at_time(const fine::PvGicpResult& r, double t) {
  if (!r.drifting || !(r.half_duration_s > 0)) return r.gicp.T_target_source;
  return r.drift.at(std::clamp((t - r.t_mid) / r.half_duration_s, -1.0, 1.0));
}

std::vector<std::uint32_t> recorded_near(std::initializer_list<const std::vector<std::uint32_t>*> lists, const std::vector<double>& time,
                                         double t, double window_s, std::size_t about) {
  std::vector<std::uint32_t> near;
  for (const auto* list : lists)
    for (auto i : *list)
      if (std::abs(time[i] - t) <= window_s) near.push_back(i);
  const std::size_t step = std::max<std::size_t>(1, near.size() / about);
  if (step == 1) return near;
  std::vector<std::uint32_t> thinned;
  for (std::size_t j = 0; j < near.size(); j += step) thinned.push_back(near[j]);
  return thinned;
}

StopAnchors stop_anchors(std::size_t k, const std::vector<fragment::Fragment>& frags, const std::vector<fine::PvGicpResult>& fits,
                         const std::vector<Eigen::Vector3f>& xyz, const std::vector<double>& time, double weight, bool neighbour_side,
                         double window_s, std::size_t per_join) {
  StopAnchors out;
  for (std::size_t side = 0; side < 2; ++side) {
    if (!fragment::meets_neighbour(frags, k, static_cast<int>(side))) continue;
    const std::size_t n = side == 0 ? k - 1 : k + 1;
    if (!usable_fit(fits[n])) continue;
    ++out.joins_held;
    const double join = side == 0 ? frags[k].t_begin : frags[k].t_end;
    const auto& held = neighbour_side ? frags[n].indices : frags[k].indices;
    for (const auto i : recorded_near({&held}, time, join, window_s, per_join))
      out.anchors.push_back({xyz[i], time[i], (pose_at_time(fits[n], time[i]) * xyz[i].cast<double>().homogeneous()).head<3>(), weight});
  }
  return out;
}

bool poles_seen(const StopFit& than, const StopFit& fit) { return than.poles >= 2 && fit.poles >= 2; }

bool poles_closer(const StopFit& than, const StopFit& fit, double gain) {
  return poles_seen(than, fit) && fit.pole_rms_m < (1.0 - gain) * than.pole_rms_m;
}

double end_gap_rms(const std::array<double, 2>& end_gap_m) {
  double s2 = 0.0;
  int n = 0;
  for (double g : end_gap_m)
    if (std::isfinite(g)) {
      s2 += g * g;
      ++n;
    }
  return n == 0 ? std::numeric_limits<double>::quiet_NaN() : std::sqrt(s2 / n);
}

std::optional<std::size_t> choose_stop_refit(const std::vector<bool>& admitted, const std::vector<double>& gap_m) {
  std::optional<std::size_t> take;
  const auto closer = [](double x, double y) { return std::isfinite(x) && (!std::isfinite(y) || x < y); };
  for (std::size_t slot = 0; slot < admitted.size() && slot < gap_m.size(); ++slot)
    if (admitted[slot] && (!take || closer(gap_m[slot], gap_m[*take]))) take = slot;
  return take;
}

StopChoice choose_stop_fit(const StopFit& first, const std::array<StopFit, 2>& refits, const StopFit& anchored, bool held_both,
                           const StopChoiceRules& rules) {
  StopChoice c;
  const double gf = end_gap_rms(first.end_gap_m);
  std::vector<bool> admitted(refits.size(), false);
  std::vector<double> gap(refits.size(), std::numeric_limits<double>::quiet_NaN());
  // Each present refit: admitted when a check says it is the better fit than the first.
  for (std::size_t slot = 0; slot < refits.size(); ++slot) {
    const StopFit& r = refits[slot];
    if (!r.present) continue;
    StopVerdict& v = c.refit[slot];
    gap[slot] = end_gap_rms(r.end_gap_m);
    v.ends_say = gap[slot] < gf;  // false without a neighbour (NaN)
    v.poles_seen = poles_seen(first, r);
    v.poles_say = poles_closer(first, r, rules.pole_gain);
    const bool by_poles = rules.poles_choose && v.poles_say;
    const bool by_ends = rules.ends_choose && v.ends_say;
    const bool anyway = !rules.poles_choose && !rules.ends_choose;
    v.admitted = admitted[slot] = by_poles || by_ends || anyway;
    const std::string poles = v.poles_seen ? fmt::format("poles {:.1f} mm (RMS) from the reference's, the first fit's {:.1f} mm",
                                                         1e3 * r.pole_rms_m, 1e3 * first.pole_rms_m)
                                           : std::string("fewer than 2 poles seen by a fit");
    const std::string meets = std::isfinite(gf) ? fmt::format("{:.1f} mm from its neighbours' fits where they meet, the first fit {:.1f} mm",
                                                              1e3 * gap[slot], 1e3 * gf)
                                                : std::string("no neighbour fit to meet");
    v.why = fmt::format("{}: {}{}; {}{}", v.admitted ? "admitted" : "not kept", poles,
                        rules.poles_choose ? (by_poles ? " (closer)" : fmt::format(" (not {:.0f} % closer)", 100.0 * rules.pole_gain))
                                           : " (not asked)",
                        meets, rules.ends_choose ? (by_ends ? " (closer)" : " (not closer)") : " (not asked)");
  }
  // Of the admitted refits, the one that meets its neighbours' fits more closely.
  const std::optional<std::size_t> take = choose_stop_refit(admitted, gap);
  // What follows "admitted" in an admitted refit's why.
  auto rest = [&](std::size_t slot) { return c.refit[slot].why.substr(std::string("admitted").size()); };
  if (anchored.present) {
    StopVerdict& v = c.anchored;
    const StopFit& so_far = take ? refits[*take] : first;
    v.poles_seen = poles_seen(so_far, anchored);
    v.poles_say = poles_closer(so_far, anchored, rules.pole_gain);
    v.pole_rms_compared_m = so_far.pole_rms_m;
    const bool always = rules.anchored_always && held_both;
    v.kept = always || v.poles_say;
    const std::string against = take ? fmt::format("the order-{} refit's", refits[*take].order) : "the first fit's";
    v.compared_with = take ? fmt::format("order-{} refit", refits[*take].order) : "first fit";
    const std::string poles = v.poles_seen ? fmt::format("poles {:.1f} mm (RMS) from the reference's, {} {:.1f} mm", 1e3 * anchored.pole_rms_m,
                                                         against, 1e3 * so_far.pole_rms_m)
                                           : std::string("fewer than 2 poles seen by a fit");
    v.why = always        ? fmt::format("kept: held to its neighbours at both ends (fine.stop_anchored_always; {})", poles)
            : v.poles_seen ? fmt::format("{}: {} ({}{:.0f} % closer)", v.kept ? "kept" : "not kept", poles, v.kept ? "at least " : "not ",
                                         100.0 * rules.pole_gain)
                           : "not kept: " + poles;
    if (v.kept) {
      for (std::size_t slot = 0; slot < refits.size(); ++slot)
        if (admitted[slot]) c.refit[slot].why = "admitted, not kept: the anchored refit replaced it" + rest(slot);
      c.kept = StopChoice::kAnchored;
      return c;
    }
  }
  if (!take) return c;
  for (std::size_t slot = 0; slot < refits.size(); ++slot) {
    if (!admitted[slot]) continue;
    StopVerdict& v = c.refit[slot];
    if (slot == *take) {
      v.kept = true;
      v.why = "kept" + rest(slot);
    } else {
      v.why = fmt::format("admitted, not kept: the order-{} refit meets its neighbours' fits more closely ({:.1f} mm){}", refits[*take].order,
                          1e3 * gap[*take], rest(slot));
    }
  }
  c.kept = *take;
  return c;
}

}  // namespace sscreg::pipeline
