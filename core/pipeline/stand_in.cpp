#include "core/pipeline/stand_in.hpp"

#include <fmt/format.h>

namespace sscreg::pipeline {

std::string StandIn::describe() const {
  const std::string gap = across_gap ? " (across a recording gap: none registered in its stretch of the recording)" : "";
  if (before >= 0 && after >= 0) return fmt::format("transform interpolated in time between fragments {} and {}{}", before, after, gap);
  if (before >= 0) return fmt::format("transform of fragment {}, the last registered one before it (none after){}", before, gap);
  if (after >= 0) return fmt::format("transform of fragment {}, the first registered one after it (none before){}", after, gap);
  return "no fragment of the drive was registered: left as delivered (identity)";
}

StandIn stand_in(std::size_t k, const std::vector<bool>& ok, const std::vector<fragment::Fragment>& frags) {
  const auto n = static_cast<std::ptrdiff_t>(frags.size());
  const auto at = static_cast<std::ptrdiff_t>(k);
  auto search = [&](bool within_stretch) {
    StandIn s;
    for (std::ptrdiff_t j = at - 1; j >= 0; --j) {
      if (within_stretch && frags[static_cast<std::size_t>(j)].ends_at_gap) break;  // a gap between j and j + 1
      if (ok[static_cast<std::size_t>(j)]) {
        s.before = j;
        break;
      }
    }
    for (std::ptrdiff_t j = at + 1; j < n; ++j) {
      if (within_stretch && frags[static_cast<std::size_t>(j - 1)].ends_at_gap) break;  // a gap between j - 1 and j
      if (ok[static_cast<std::size_t>(j)]) {
        s.after = j;
        break;
      }
    }
    return s;
  };
  StandIn s = search(true);
  if (s.before < 0 && s.after < 0) {
    s = search(false);
    s.across_gap = s.before >= 0 || s.after >= 0;
  }
  return s;
}

}  // namespace sscreg::pipeline
