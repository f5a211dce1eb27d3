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

TEST(Outcome, FragmentsThatMostlyStoodAreNamedWithHowLongTheyStood) {
  // fine.long_fit.standing_s: a registered fragment that stood 30 s or more is named, the
  // longest stand said; a shorter stand, a failed fragment or one without the long fit is not.
  nlohmann::json r = report(5, 4);
  auto frag = [](std::size_t index, const char* status, double standing) {
    nlohmann::json f = {{"index", index}, {"status", status}, {"fine", nlohmann::json::object()}};
    if (standing >= 0) f["fine"]["long_fit"] = {{"standing_s", standing}};
    return f;
  };
  r["fragments"] = {frag(0, "ok", 118.5), frag(1, "ok", -1), frag(2, "ok", 55.0), frag(3, "failed", 90.0), frag(4, "ok", 12.0)};
  const auto w = pipeline::outcome_warnings(r);
  ASSERT_EQ(w.size(), 2u);
  EXPECT_EQ(w[0].rfind("1 of 5 fragments were not registered", 0), 0u) << w[0];
  EXPECT_EQ(w[1].rfind("fragments 0, 2 stood for 30 s or more (up to 118 s; fine.long_fit in report.json): a standing scanner sees "
                       "little along the street",
                       0),
            0u)
      << w[1];
  r["fragments"] = {frag(2, "ok", 55.0)};
  const auto one = pipeline::outcome_warnings(r);
  ASSERT_EQ(one.size(), 2u);
  EXPECT_EQ(one[1].rfind("fragment 2 stood for 30 s or more (up to 55 s;", 0), 0u) << one[1];
  r["fragments"] = {frag(4, "ok", 12.0)};
  EXPECT_EQ(pipeline::outcome_warnings(r).size(), 1u) << "a short stand says nothing";
}

}  // namespace
}  // namespace sscreg
