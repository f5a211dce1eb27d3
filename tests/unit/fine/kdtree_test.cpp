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

// k nearest and radius against brute force, on a cloud with duplicates and a plane (the
// splits then meet equal coordinates), on clouds smaller than k and on one of a single
// repeated point; the bounded k nearest equals the unbounded one whenever k lie within its
// bound (the PCA's guessed bound relies on it).
TEST(KdTree, KnnAndRadiusAreTheBruteForceOnesOnDuplicatesPlanesAndTinyClouds) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(0.0f, 4.0f);
  std::vector<Eigen::Vector3f> pts;
  for (int i = 0; i < 3000; ++i) pts.push_back({u(rng), u(rng), u(rng)});
  for (int i = 0; i < 3000; ++i) pts.push_back({u(rng), u(rng), 2.0f});  // a plane: equal z
  for (int i = 0; i < 200; ++i) pts.push_back(pts[static_cast<std::size_t>(i) * 7]);  // duplicates
  const KdTree tree(pts, 16);
  ASSERT_EQ(tree.size(), pts.size());
  constexpr std::size_t k = 20;
  std::vector<std::uint32_t> idx(k), idx_b(k), within;
  std::vector<float> d2(k), d2_b(k);
  for (int q = 0; q < 300; ++q) {
    const Eigen::Vector3f x = q % 3 == 0 ? pts[static_cast<std::size_t>(q) * 13] : Eigen::Vector3f(u(rng), u(rng), u(rng));
    std::vector<float> all(pts.size());
    for (std::size_t i = 0; i < pts.size(); ++i) all[i] = (pts[i] - x).squaredNorm();
    std::vector<float> sorted = all;
    std::sort(sorted.begin(), sorted.end());
    ASSERT_EQ(tree.knn(x, k, idx.data(), d2.data()), k);
    for (std::size_t m = 0; m < k; ++m) {
      EXPECT_FLOAT_EQ(d2[m], sorted[m]) << "query " << q << " rank " << m;
      EXPECT_FLOAT_EQ(all[idx[m]], d2[m]) << "the index is the point at that distance";
      if (m > 0) {
        EXPECT_NE(idx[m], idx[m - 1]);
        EXPECT_LE(d2[m - 1], d2[m]);
      }
    }
    // Bounded: above the k-th distance, the same neighbours; below it, only those closer.
    ASSERT_EQ(tree.knn(x, k, 2.0f * sorted[k - 1] + 1e-6f, idx_b.data(), d2_b.data()), k);
    EXPECT_EQ(d2_b, d2);
    const float tight = d2[k / 2];
    const std::size_t closer = static_cast<std::size_t>(std::lower_bound(d2.begin(), d2.end(), tight) - d2.begin());
    EXPECT_EQ(tree.knn(x, k, tight, idx_b.data(), d2_b.data()), closer);
    // Radius: every point strictly inside.
    const float r = 0.3f;
    tree.radius(x, r, within);
    std::size_t inside = 0;
    for (float d : all) inside += d < r * r;
    EXPECT_EQ(within.size(), inside);
    for (auto i : within) EXPECT_LT(all[i], r * r);
  }
  // Smaller than k, a single repeated point, empty.
  const std::vector<Eigen::Vector3f> few = {{0, 0, 0}, {1, 0, 0}, {0, 2, 0}};
  const KdTree t3(few);
  EXPECT_EQ(t3.knn({0.9f, 0, 0}, k, idx.data(), d2.data()), 3u);
  EXPECT_EQ(idx[0], 1u);
  EXPECT_EQ(idx[1], 0u);
  EXPECT_EQ(idx[2], 2u);
  const std::vector<Eigen::Vector3f> same(100, Eigen::Vector3f(3, 3, 3));
  const KdTree ts(same);
  ASSERT_EQ(ts.knn({3, 3, 3}, k, idx.data(), d2.data()), k);
  EXPECT_EQ(d2[k - 1], 0.0f);
  EXPECT_EQ(ts.radius({3, 3, 3.5f}, 1.0f, within), 100u);
  const std::vector<Eigen::Vector3f> none;
  const KdTree te(none);
  EXPECT_EQ(te.knn({0, 0, 0}, k, idx.data(), d2.data()), 0u);
  std::uint32_t j = 0;
  float dd = 0.0f;
  EXPECT_FALSE(te.nearest({0, 0, 0}, 1e9f, j, dd));
}

// The nearest among marked points, searched in the whole cloud's tree (PV-GICP's planar
// subset in the reference index's tree): the brute-force nearest among the marked ones, also
// where the nearest of all is unmarked; none when nothing marked lies within the limit.
TEST(KdTree, NearestAmongMarkedPointsIsTheBruteForceOneAmongThem) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(0.0f, 10.0f);
  std::vector<Eigen::Vector3f> pts(8000);
  for (auto& p : pts) p = {u(rng), u(rng), u(rng)};
  std::vector<std::uint8_t> allowed(pts.size(), 0);
  for (std::size_t i = 0; i < pts.size(); ++i) allowed[i] = (pts[i].x() < 5.0f) ? (i % 3 != 0) : (i % 10 == 0);
  const KdTree tree(pts);
  std::size_t differs_from_all = 0, none = 0;
  for (const float limit : {1e6f, 0.3f}) {
    for (int q = 0; q < 600; ++q) {
      const Eigen::Vector3f x(u(rng), u(rng), u(rng));
      float best = std::numeric_limits<float>::infinity(), best_all = best;
      for (std::size_t i = 0; i < pts.size(); ++i) {
        const float d = (pts[i] - x).squaredNorm();
        best_all = std::min(best_all, d);
        if (allowed[i]) best = std::min(best, d);
      }
      std::uint32_t j = 0;
      float d2 = 0.0f;
      const bool found = tree.nearest(x, limit, allowed.data(), j, d2);
      ASSERT_EQ(found, best <= limit) << "limit " << limit << " query " << q;
      if (!found) {
        ++none;
        continue;
      }
      EXPECT_TRUE(allowed[j]);
      EXPECT_NEAR(d2, best, 1e-6f * std::max(1.0f, best));
      EXPECT_NEAR((pts[j] - x).squaredNorm(), best, 1e-6f * std::max(1.0f, best));
      if (best > best_all) ++differs_from_all;
    }
  }
  EXPECT_GT(differs_from_all, 200u) << "the nearest of all is often unmarked";
  EXPECT_GT(none, 20u);
  // No mask: every point.
  std::uint32_t j = 0, k = 0;
  float a = 0.0f, b = 0.0f;
  ASSERT_TRUE(tree.nearest({7, 7, 7}, 1e6f, nullptr, j, a));
  ASSERT_TRUE(tree.nearest({7, 7, 7}, 1e6f, k, b));
  EXPECT_EQ(j, k);
}

// The nearest two (GICP's remembered searches): the nearest as nearest() finds it, and the second
// the brute-force second among the same points, or the limit itself when no other lies within it
// (a lower bound on every other point, which is what the memo's reach rests on).
TEST(KdTree, NearestTwoGivesTheBruteForceSecondOrTheLimit) {
  std::mt19937 rng(8);
  std::uniform_real_distribution<float> u(0.0f, 10.0f);
  std::vector<Eigen::Vector3f> pts(6000);
  for (auto& p : pts) p = {u(rng), u(rng), u(rng)};
  pts[17] = pts[18];  // a duplicate: the second at the nearest's own distance
  std::vector<std::uint8_t> allowed(pts.size(), 0);
  for (std::size_t i = 0; i < pts.size(); ++i) allowed[i] = i % 4 != 0;
  const KdTree tree(pts);
  std::size_t limited = 0;
  for (const std::uint8_t* mask : {static_cast<const std::uint8_t*>(nullptr), static_cast<const std::uint8_t*>(allowed.data())}) {
    for (const float limit : {1e6f, 0.2f}) {
      for (int q = 0; q < 400; ++q) {
        const Eigen::Vector3f x = q == 0 ? pts[18] : Eigen::Vector3f(u(rng), u(rng), u(rng));
        float first = std::numeric_limits<float>::infinity(), second = first;
        for (std::size_t i = 0; i < pts.size(); ++i) {
          if (mask && !mask[i]) continue;
          const float d = (pts[i] - x).squaredNorm();
          if (d < first) {
            second = first;
            first = d;
          } else if (d < second) {
            second = d;
          }
        }
        std::uint32_t j = 0, k = 0;
        float d2 = 0.0f, s2 = 0.0f, n2 = 0.0f;
        const bool found = tree.nearest_two(x, limit, mask, j, d2, s2);
        ASSERT_EQ(found, first <= limit) << "query " << q;
        ASSERT_EQ(found, tree.nearest(x, limit, mask, k, n2));
        if (!found) continue;
        EXPECT_EQ(j, k);
        EXPECT_NEAR(d2, first, 1e-6f * std::max(1.0f, first));
        if (second <= limit) {
          EXPECT_NEAR(s2, second, 1e-6f * std::max(1.0f, second)) << "query " << q;
        } else {
          EXPECT_EQ(s2, limit) << "query " << q;
          ++limited;
        }
        if (q == 0 && !mask) {
          EXPECT_EQ(s2, 0.0f) << "the duplicate is the second, at distance 0";
        }
      }
    }
  }
  EXPECT_GT(limited, 20u) << "some queries have no second within the limit";
}

}  // namespace
}  // namespace sscreg::fine
