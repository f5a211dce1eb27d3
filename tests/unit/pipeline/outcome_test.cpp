// What a finished registration tells its user besides the report: pipeline::outcome_warnings
// and nothing_registered, as `sscreg register`, the daemon's Job.warning and both clients use them.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "core/pipeline/register.hpp"

namespace sscreg {
namespace {

nlohmann::json report(std::size_t fragments, std::size_t ok, std::size_t bad_quality = 0, const char* crs_warning = nullptr) {
  nlohmann::json s = {{"fragments", fragments},
                      {"ok", ok},
                      {"failed", fragments - ok},
                      {"quality", {{"computed", true}, {"fragments_bad", bad_quality}}},
                      {"crs", {{"written", "the drive's"}}}};
  if (crs_warning) s["crs"]["warning"] = crs_warning;
  return {{"summary", s}};
}

TEST(Outcome, EachCaveatIsSaidOnceAndAGoodRunSaysNothing) {
  EXPECT_TRUE(pipeline::outcome_warnings(report(12, 12)).empty());
  EXPECT_FALSE(pipeline::nothing_registered(report(12, 12)));

  const auto none = pipeline::outcome_warnings(report(3, 0));
  ASSERT_EQ(none.size(), 1u);
  EXPECT_EQ(none[0], "no fragment of the drive was registered (3 failed; their reasons in report.json): the drive is written as delivered");
  EXPECT_TRUE(pipeline::nothing_registered(report(3, 0)));

  const auto some = pipeline::outcome_warnings(report(12, 10, 1, "registered.las is written declaring no CRS: ..."));
  ASSERT_EQ(some.size(), 3u);
  EXPECT_EQ(some[0].rfind("2 of 12 fragments were not registered", 0), 0u) << some[0];
  EXPECT_EQ(some[1].rfind("1 of 12 fragments fail the quality check", 0), 0u) << some[1];
  EXPECT_EQ(some[2], "registered.las is written declaring no CRS: ...");
  EXPECT_FALSE(pipeline::nothing_registered(report(12, 10)));

  // A drive without fragments registered nothing, but nothing failed either.
  EXPECT_FALSE(pipeline::nothing_registered(report(0, 0)));
  EXPECT_TRUE(pipeline::outcome_warnings(report(0, 0)).empty());
  // Without quality (quality.enabled false) there is no quality caveat.
  nlohmann::json no_quality = report(5, 5);
  no_quality["summary"]["quality"] = {{"computed", false}};
  EXPECT_TRUE(pipeline::outcome_warnings(no_quality).empty());
}

}  // namespace
}  // namespace sscreg
