#pragma once
/// \file Where a failed fragment's transform comes from: the registered fragments nearest in time
/// within its stretch of the recording (no recording gap between them), interpolated when there
/// is one on each side; from beyond a gap only when its stretch has none registered, since the
/// drift did not run on from one stretch into the next while nobody recorded.

#include <cstddef>
#include <string>
#include <vector>

#include "core/fragment/fragmenter.hpp"

namespace sscreg::pipeline {

struct StandIn {
  std::ptrdiff_t before = -1, after = -1;  ///< the registered fragments taken (-1: none)
  bool across_gap = false;                 ///< from beyond a recording gap: none in its own stretch
  /// How the report says it ("transform interpolated in time between fragments 2 and 4", ...).
  std::string describe() const;
};

/// For failed fragment k, given which fragments registered (`ok`).
StandIn stand_in(std::size_t k, const std::vector<bool>& ok, const std::vector<fragment::Fragment>& frags);

}  // namespace sscreg::pipeline
