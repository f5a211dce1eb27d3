// Which of a stop's refits is kept: of the admitted ones the one meeting its neighbours' fits
// more closely; a refit without a neighbour to meet loses to one with; none when none is admitted.
#include <gtest/gtest.h>

#include <limits>

#include "core/pipeline/register.hpp"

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
