// The kd-tree's nearest neighbour within a limit against brute force: the bound it prunes
// with must not change the answer, and a point exactly at the limit counts (GICP's
// correspondences depend on both).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "core/fine/kdtree.hpp"

namespace sscreg::fine {
namespace {

TEST(KdTree, NearestWithinALimitIsTheBruteForceOneAndThePointOnTheLimitCounts) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(0.0f, 10.0f);
  std::vector<Eigen::Vector3f> pts(5000);
  for (auto& p : pts) p = {u(rng), u(rng), u(rng)};
  const KdTree tree(pts);
  std::size_t found_some = 0, missed_some = 0;
  for (const float limit : {1e6f, 0.25f, 0.01f}) {
    for (int q = 0; q < 500; ++q) {
      const Eigen::Vector3f x(u(rng), u(rng), u(rng));
      float best = std::numeric_limits<float>::infinity();
      for (const auto& p : pts) best = std::min(best, (p - x).squaredNorm());
      std::uint32_t j = 0;
      float d2 = 0.0f;
      const bool found = tree.nearest(x, limit, j, d2);
      ASSERT_EQ(found, best <= limit) << "limit " << limit << " query " << q;
      if (!found) {
        ++missed_some;
        continue;
      }
      ++found_some;
      EXPECT_NEAR(d2, best, 1e-6f * std::max(1.0f, best));
      EXPECT_NEAR((pts[j] - x).squaredNorm(), best, 1e-6f * std::max(1.0f, best));
    }
  }
  EXPECT_GT(found_some, 500u);
  EXPECT_GT(missed_some, 100u) << "the small limit leaves some queries without a neighbour";
  // Exactly on the limit: found.
  const std::vector<Eigen::Vector3f> two = {{0, 0, 0}, {5, 0, 0}};
  const KdTree t2(two);
  std::uint32_t j = 9;
  float d2 = 0.0f;
  ASSERT_TRUE(t2.nearest({1, 0, 0}, 1.0f, j, d2));
  EXPECT_EQ(j, 0u);
  EXPECT_EQ(d2, 1.0f);
  EXPECT_FALSE(t2.nearest({1, 0, 0}, std::nextafter(1.0f, 0.0f), j, d2));
}

}  // namespace
}  // namespace sscreg::fine
