// Statistical outlier removal: isolated returns found, surfaces kept, and the density-aware
// test keeps a sparse far surface that PCL's global test takes.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "core/preprocess/outliers.hpp"

namespace sscreg::preprocess {
namespace {

// A 5 m x 5 m plane at 5 cm (UTM-magnitude offsets are irrelevant: float locals).
std::vector<Eigen::Vector3f> plane(double spacing, double size, double x0 = 0.0, double z = 0.0) {
  std::vector<Eigen::Vector3f> p;
  for (double x = 0; x < size; x += spacing)
    for (double y = 0; y < size; y += spacing) p.emplace_back(static_cast<float>(x0 + x), static_cast<float>(y), static_cast<float>(z));
  return p;
}

TEST(Outliers, IsolatedReturnsAboveAPlaneAreRemovedAndThePlaneKept) {
  std::vector<Eigen::Vector3f> pts = plane(0.05, 5.0);
  const std::size_t surface = pts.size();
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0.0f, 5.0f), h(0.5f, 3.0f);
  for (int i = 0; i < 50; ++i) pts.emplace_back(u(rng), u(rng), h(rng));
  for (auto method : {OutlierOptions::Method::kLocal, OutlierOptions::Method::kGlobal}) {
    OutlierOptions o;
    o.method = method;
    OutlierStats st;
    const auto keep = outlier_mask(pts, o, &st);
    std::size_t found = 0, surface_removed = 0;
    for (std::size_t i = 0; i < pts.size(); ++i) {
      if (keep[i]) continue;
      if (i >= surface) ++found;
      else ++surface_removed;
    }
    // The global test takes every one; the local one those with a surface or each other round
    // them (a return with eight plane points below it can pass as a bump of that plane).
    EXPECT_GE(found, method == OutlierOptions::Method::kGlobal ? 50u : 45u) << outlier_method_name(method);
    EXPECT_LE(surface_removed, surface / 200) << outlier_method_name(method);
    EXPECT_EQ(st.removed, found + surface_removed);
    EXPECT_EQ(st.input, pts.size());
    EXPECT_NEAR(st.mean_distance_m, 0.07, 0.03) << "the plane's spacing dominates";
  }
}

TEST(Outliers, TheDensityAwareTestKeepsASparseFarSurfaceThatTheGlobalOneRemoves) {
  // A dense near facade (2 cm) and a far one seen at 25 cm spacing: both are surfaces.
  std::vector<Eigen::Vector3f> pts = plane(0.02, 4.0);
  const std::size_t dense = pts.size();
  for (const auto& p : plane(0.25, 10.0, 30.0, 5.0)) pts.push_back(p);
  auto removed_sparse = [&](OutlierOptions::Method m) {
    OutlierOptions o;
    o.method = m;
    const auto keep = outlier_mask(pts, o);
    std::size_t n = 0;
    for (std::size_t i = dense; i < pts.size(); ++i) n += !keep[i];
    return n;
  };
  EXPECT_EQ(removed_sparse(OutlierOptions::Method::kLocal), 0u);
  EXPECT_GT(removed_sparse(OutlierOptions::Method::kGlobal), (pts.size() - dense) / 2) << "d far above the cloud's mean + 3 sd";
}

TEST(Outliers, ACloudSmallerThanTheNeighbourhoodKeepsEveryPoint) {
  const std::vector<Eigen::Vector3f> few = {{0, 0, 0}, {0.1f, 0, 0}, {0, 0.1f, 0}, {50, 50, 50}, {0, 0, 0.1f}};
  OutlierStats st;
  const auto keep = outlier_mask(few, {}, &st);
  EXPECT_EQ(std::count(keep.begin(), keep.end(), true), 5) << "fewer points than neighbours: nothing to compare";
  EXPECT_EQ(st.removed, 0u);
  EXPECT_EQ(st.input, 5u);
}

}  // namespace
}  // namespace sscreg::preprocess
