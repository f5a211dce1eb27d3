// Which of a stop's refits is kept: of the admitted ones the one meeting its neighbours' fits
// more closely; a refit without a neighbour to meet loses to one with; none when none is admitted.
#include <gtest/gtest.h>

#include <limits>
#include <string>

#include "core/pipeline/stop_choice.hpp"

namespace sscreg::pipeline {
namespace {

constexpr double kNone = std::numeric_limits<double>::quiet_NaN();

TEST(StopRefit, TheAdmittedRefitMeetingItsNeighboursMoreCloselyIsKept) {
  EXPECT_EQ(choose_stop_refit({true, true}, {0.0207, 0.0119}), 1u) << "street seed 6: the quadratic meets them at 11.9 mm";
  EXPECT_EQ(choose_stop_refit({true, true}, {0.0050, 0.0066}), 0u) << "coarse seed 2: the cubic at 5.0 mm";
  EXPECT_EQ(choose_stop_refit({false, true}, {0.0050, 0.0092}), 1u) << "an unadmitted refit is never kept, however close";
  EXPECT_EQ(choose_stop_refit({true, false}, {0.0300, 0.0010}), 0u);
  EXPECT_FALSE(choose_stop_refit({false, false}, {0.0050, 0.0060}).has_value()) << "neither admitted: the first fit stays";
  EXPECT_EQ(choose_stop_refit({true, true}, {kNone, 0.0080}), 1u) << "one with a neighbour to meet beats one without";
  EXPECT_EQ(choose_stop_refit({true, true}, {kNone, kNone}), 0u) << "neither has a neighbour: the first slot (the cubic)";
  EXPECT_EQ(choose_stop_refit({true, true}, {0.0100, 0.0100}), 0u) << "a tie keeps the first slot";
  EXPECT_EQ(choose_stop_refit({true}, {0.0100}), 0u) << "the lower order off: one refit";
  EXPECT_FALSE(choose_stop_refit({}, {}).has_value());
}

}  // namespace
}  // namespace sscreg::pipeline

namespace sscreg::pipeline {
namespace {

constexpr double kNoJoin = std::numeric_limits<double>::quiet_NaN();

// A fit as the rule sees it: its poles (RMS of their offsets, how many) and its joins' gaps.
StopFit fit(double pole_rms_mm, std::size_t poles, double gap_begin_mm, double gap_end_mm, int order = 0) {
  StopFit f;
  f.present = true;
  f.order = order;
  f.pole_rms_m = pole_rms_mm * 1e-3;
  f.poles = poles;
  f.end_gap_m = {gap_begin_mm * 1e-3, gap_end_mm * 1e-3};
  return f;
}

bool starts_with(const std::string& s, const std::string& prefix) { return s.rfind(prefix, 0) == 0; }

// Coarse seed 7's stop (twenty-first session): the first fit's poles 14.1 mm from the
// reference's, the anchored refit's 4.0 mm, held at both joins.
TEST(StopChoice, AStopHeldAtBothEndsKeepsItsAnchoredRefitWhateverItsPolesSay) {
  const StopFit first = fit(14.1, 6, 9.0, 8.0);
  const std::array<StopFit, 2> refits = {StopFit{}, StopFit{}};  // left out: the stop could be held
  for (double anchored_poles_mm : {4.0, 30.0}) {
    const StopChoice c = choose_stop_fit(first, refits, fit(anchored_poles_mm, 6, 2.2, 1.8, 3), true, {});
    EXPECT_EQ(c.kept, StopChoice::kAnchored) << "poles " << anchored_poles_mm << " mm";
    EXPECT_TRUE(c.anchored.kept);
    EXPECT_TRUE(starts_with(c.anchored.why, "kept: held to its neighbours at both ends")) << c.anchored.why;
    EXPECT_EQ(c.anchored.compared_with, "first fit");
    EXPECT_DOUBLE_EQ(c.anchored.pole_rms_compared_m, 0.0141);
  }
  // fine.stop_anchored_always off: the poles decide, 30 mm is no improvement on 14.1.
  StopChoiceRules rules;
  rules.anchored_always = false;
  EXPECT_EQ(choose_stop_fit(first, refits, fit(30.0, 6, 2.2, 1.8, 3), true, rules).kept, StopChoice::kFirst);
  EXPECT_EQ(choose_stop_fit(first, refits, fit(4.0, 6, 2.2, 1.8, 3), true, rules).kept, StopChoice::kAnchored);
}

TEST(StopChoice, AStopHeldAtOneEndKeepsItsAnchoredRefitOnlyWhenItsPolesLieCloser) {
  const StopFit first = fit(14.1, 6, kNoJoin, 8.0);  // the stop opens the drive
  const std::array<StopFit, 2> none = {StopFit{}, StopFit{}};
  const StopChoice closer = choose_stop_fit(first, none, fit(4.0, 6, kNoJoin, 1.8, 3), false, {});
  EXPECT_EQ(closer.kept, StopChoice::kAnchored);
  EXPECT_TRUE(closer.anchored.poles_say);
  EXPECT_EQ(closer.anchored.why, "kept: poles 4.0 mm (RMS) from the reference's, the first fit's 14.1 mm (at least 20 % closer)");
  // 12.0 mm is closer, but not by the 20 % gain (11.28 mm).
  const StopChoice short_of_gain = choose_stop_fit(first, none, fit(12.0, 6, kNoJoin, 1.8, 3), false, {});
  EXPECT_EQ(short_of_gain.kept, StopChoice::kFirst);
  EXPECT_FALSE(short_of_gain.anchored.kept);
  EXPECT_EQ(short_of_gain.anchored.why, "not kept: poles 12.0 mm (RMS) from the reference's, the first fit's 14.1 mm (not 20 % closer)");
  // A fit seeing a single pole says nothing: the first fit stays.
  const StopChoice one_pole = choose_stop_fit(first, none, fit(1.0, 1, kNoJoin, 1.8, 3), false, {});
  EXPECT_EQ(one_pole.kept, StopChoice::kFirst);
  EXPECT_FALSE(one_pole.anchored.poles_seen);
  EXPECT_EQ(one_pole.anchored.why, "not kept: fewer than 2 poles seen by a fit");
}

TEST(StopChoice, ARefitIsAdmittedByItsPolesOrItsJoinsAndTheAnchoredOneIsComparedWithTheRefitTaken) {
  const StopFit first = fit(14.1, 6, 9.0, 8.0);
  // The cubic: poles 12.0 mm (not 20 % closer than 14.1), joins 6 / 7 mm (closer than 9 / 8): admitted by its joins.
  // The quadratic: poles 6.0 mm (closer), joins 10 / 12 mm: admitted by its poles.
  const std::array<StopFit, 2> refits = {fit(12.0, 6, 6.0, 7.0, 3), fit(6.0, 6, 10.0, 12.0, 2)};
  const StopChoice c = choose_stop_fit(first, refits, StopFit{}, false, {});
  EXPECT_TRUE(c.refit[0].admitted);
  EXPECT_TRUE(c.refit[0].ends_say);
  EXPECT_FALSE(c.refit[0].poles_say);
  EXPECT_TRUE(c.refit[1].admitted);
  EXPECT_FALSE(c.refit[1].ends_say);
  EXPECT_TRUE(c.refit[1].poles_say);
  EXPECT_EQ(c.kept, 0u) << "of the two admitted, the one meeting its neighbours more closely";
  EXPECT_TRUE(c.refit[0].kept);
  EXPECT_FALSE(c.refit[1].kept);
  EXPECT_TRUE(starts_with(c.refit[1].why, "admitted, not kept: the order-3 refit meets its neighbours' fits more closely (6.5 mm)"))
      << c.refit[1].why;
  // Only the poles asked: the cubic is out, the quadratic kept.
  StopChoiceRules poles_only;
  poles_only.ends_choose = false;
  const StopChoice p = choose_stop_fit(first, refits, StopFit{}, false, poles_only);
  EXPECT_FALSE(p.refit[0].admitted);
  EXPECT_EQ(p.kept, 1u);
  // Neither check asked: both admitted anyway.
  StopChoiceRules neither = poles_only;
  neither.poles_choose = false;
  const StopChoice n = choose_stop_fit(first, refits, StopFit{}, false, neither);
  EXPECT_TRUE(n.refit[0].admitted && n.refit[1].admitted);
  EXPECT_EQ(n.kept, 0u);
  // Neither better: the first fit stays.
  const std::array<StopFit, 2> worse = {fit(14.0, 6, 10.0, 9.0, 3), StopFit{}};
  const StopChoice w = choose_stop_fit(first, worse, StopFit{}, false, {});
  EXPECT_EQ(w.kept, StopChoice::kFirst);
  EXPECT_TRUE(starts_with(w.refit[0].why, "not kept: ")) << w.refit[0].why;
  EXPECT_TRUE(w.refit[1].why.empty()) << "a refit not made gets no verdict";
  // Held at one end, the anchored refit is compared with the cubic taken: 5.5 mm is more than 20 % closer than its 12.0.
  const StopChoice a = choose_stop_fit(first, refits, fit(5.5, 6, kNoJoin, 1.0, 3), false, {});
  EXPECT_EQ(a.kept, StopChoice::kAnchored);
  EXPECT_EQ(a.anchored.compared_with, "order-3 refit");
  EXPECT_DOUBLE_EQ(a.anchored.pole_rms_compared_m, 0.012);
  EXPECT_TRUE(starts_with(a.refit[0].why, "admitted, not kept: the anchored refit replaced it")) << a.refit[0].why;
  const StopChoice b = choose_stop_fit(first, refits, fit(10.5, 6, kNoJoin, 1.0, 3), false, {});
  EXPECT_EQ(b.kept, 0u) << "10.5 mm is not 20 % closer than the cubic's 12.0";
  EXPECT_FALSE(b.anchored.kept);
}

}  // namespace
}  // namespace sscreg::pipeline

namespace sscreg::pipeline {
namespace {

// A drive of three fragments, [0, 10), [10, 40) (the stop) and [40, 50) s, one point every
// 0.1 ms along a line; each neighbour fitted as a pure shift.
struct ThreeFragments {
  std::vector<fragment::Fragment> frags{3};
  std::vector<fine::PvGicpResult> fits{3};
  std::vector<Eigen::Vector3f> xyz;
  std::vector<double> time;
  ThreeFragments() {
    const double bounds[4] = {0.0, 10.0, 40.0, 50.0};
    for (std::size_t k = 0; k < 3; ++k) {
      frags[k].t_begin = bounds[k];
      frags[k].t_end = bounds[k + 1];
      fits[k].source_points = 1000;
      fits[k].gicp.T_target_source = Eigen::Matrix4d::Identity();
      fits[k].gicp.T_target_source(0, 3) = 0.01 * static_cast<double>(k + 1);  // 1, 2, 3 cm along x
    }
    for (int i = 0; i < 500000; ++i) {
      const double t = 1e-4 * i;
      const std::size_t k = t < 10.0 ? 0 : t < 40.0 ? 1 : 2;
      frags[k].indices.push_back(static_cast<std::uint32_t>(xyz.size()));
      xyz.emplace_back(static_cast<float>(t), 1.0f, 2.0f);
      time.push_back(t);
    }
  }
};

TEST(StopAnchors, EachFittedNeighbourHoldsTheStopsSecondAtItsJoinWhereItsFitPutsIt) {
  const ThreeFragments d;
  const StopAnchors a = stop_anchors(1, d.frags, d.fits, d.xyz, d.time, 1000.0, false);
  EXPECT_EQ(a.joins_held, 2);
  std::size_t at_start = 0, at_end = 0;
  for (const auto& p : a.anchors) {
    const bool start = p.time < 25.0;
    (start ? at_start : at_end)++;
    // The stop's own points within 1 s of each join.
    EXPECT_TRUE(start ? (p.time >= 10.0 && p.time <= 11.0) : (p.time >= 39.0 && p.time < 40.0)) << p.time;
    // Held where the neighbour's fit puts them: [0, 10) shifts by 1 cm, [40, 50) by 3 cm.
    EXPECT_NEAR(p.target.x() - p.point.x(), start ? 0.01 : 0.03, 1e-6);
    EXPECT_EQ(p.weight, 1000.0);
  }
  // 10,000 points in each second, thinned evenly to about 2,000.
  EXPECT_NEAR(static_cast<double>(at_start), 2000.0, 100.0);
  EXPECT_NEAR(static_cast<double>(at_end), 2000.0, 100.0);

  // On the neighbours' side: their own points of the second before and after the stop.
  for (const auto& p : stop_anchors(1, d.frags, d.fits, d.xyz, d.time, 1000.0, true).anchors)
    EXPECT_TRUE(p.time < 25.0 ? (p.time >= 9.0 && p.time < 10.0) : (p.time >= 40.0 && p.time <= 41.0)) << p.time;
}

TEST(StopAnchors, ANeighbourWithoutAUsableFitHoldsNothing) {
  ThreeFragments d;
  d.fits[2].gicp.T_target_source(0, 0) = std::numeric_limits<double>::quiet_NaN();  // the fit after the stop failed
  StopAnchors a = stop_anchors(1, d.frags, d.fits, d.xyz, d.time, 1000.0, false);
  EXPECT_EQ(a.joins_held, 1);
  ASSERT_FALSE(a.anchors.empty());
  for (const auto& p : a.anchors) EXPECT_LT(p.time, 25.0);
  d.fits[0].source_points = 0;  // and the one before had nothing to fit
  a = stop_anchors(1, d.frags, d.fits, d.xyz, d.time, 1000.0, false);
  EXPECT_EQ(a.joins_held, 0);
  EXPECT_TRUE(a.anchors.empty());
  // A stop opening the drive is held at its end only.
  const ThreeFragments e;
  const StopAnchors first = stop_anchors(0, e.frags, e.fits, e.xyz, e.time, 1000.0, false);
  EXPECT_EQ(first.joins_held, 1);
  for (const auto& p : first.anchors) EXPECT_GE(p.time, 9.0);
}

}  // namespace
}  // namespace sscreg::pipeline
