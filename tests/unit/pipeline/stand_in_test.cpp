// Where a failed fragment's transform comes from (core/pipeline/stand_in): its nearest registered
// neighbours within its stretch of the recording, from beyond a recording gap only when its
// stretch has none.
#include <gtest/gtest.h>

#include "core/pipeline/stand_in.hpp"

namespace sscreg::pipeline {
namespace {

// n fragments of 10 s; a recording gap after each fragment listed in `gaps_after`.
std::vector<fragment::Fragment> fragments(std::size_t n, std::initializer_list<std::size_t> gaps_after = {}) {
  std::vector<fragment::Fragment> f(n);
  for (std::size_t k = 0; k < n; ++k) {
    f[k].t_begin = 10.0 * static_cast<double>(k);
    f[k].t_end = f[k].t_begin + 10.0;
  }
  for (auto k : gaps_after) f[k].ends_at_gap = true;
  return f;
}

TEST(StandIn, TheNearestRegisteredOnEachSideAndWhatTheReportSays) {
  const auto f = fragments(6);
  const std::vector<bool> ok = {true, false, false, true, false, false};
  const StandIn mid = stand_in(1, ok, f);
  EXPECT_EQ(mid.before, 0);
  EXPECT_EQ(mid.after, 3);
  EXPECT_FALSE(mid.across_gap);
  EXPECT_EQ(mid.describe(), "transform interpolated in time between fragments 0 and 3");
  const StandIn end = stand_in(5, ok, f);
  EXPECT_EQ(end.before, 3);
  EXPECT_EQ(end.after, -1);
  EXPECT_EQ(end.describe(), "transform of fragment 3, the last registered one before it (none after)");
  const StandIn none = stand_in(2, std::vector<bool>(6, false), f);
  EXPECT_EQ(none.before, -1);
  EXPECT_EQ(none.after, -1);
  EXPECT_EQ(none.describe(), "no fragment of the drive was registered: left as delivered (identity)");
}

TEST(StandIn, ARecordingGapIsCrossedOnlyWhenTheFragmentsStretchHasNoneRegistered) {
  // Stretches {0, 1, 2} | {3, 4} | {5}: gaps after fragments 2 and 4.
  const auto f = fragments(6, {2, 4});
  // Fragment 2 failed: 1 before it in its stretch, nothing after it within it (3 lies beyond the gap).
  std::vector<bool> ok = {true, true, false, true, true, true};
  StandIn s = stand_in(2, ok, f);
  EXPECT_EQ(s.before, 1);
  EXPECT_EQ(s.after, -1);
  EXPECT_FALSE(s.across_gap);
  // Fragment 3 failed: 4 after it, not 2 before the gap.
  ok = {true, true, true, false, true, true};
  s = stand_in(3, ok, f);
  EXPECT_EQ(s.before, -1);
  EXPECT_EQ(s.after, 4);
  // The stretch {3, 4} wholly failed: both sides from beyond the gaps, and said so.
  ok = {true, true, true, false, false, true};
  s = stand_in(4, ok, f);
  EXPECT_EQ(s.before, 2);
  EXPECT_EQ(s.after, 5);
  EXPECT_TRUE(s.across_gap);
  EXPECT_NE(s.describe().find("between fragments 2 and 5 (across a recording gap"), std::string::npos) << s.describe();
}

}  // namespace
}  // namespace sscreg::pipeline
