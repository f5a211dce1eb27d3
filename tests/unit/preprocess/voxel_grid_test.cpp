#include <gtest/gtest.h>

#include <random>

#include "core/preprocess/voxel_grid.hpp"

namespace sscreg::preprocess {
namespace {

using cloud::Cloud;

TEST(VoxelGrid, ExactCentroidsAtUtmMagnitudes) {
  // Two points per 2 cm voxel, placed symmetrically about known centres.
  Cloud c;
  c.origin = {691000.0, 5334000.0, 520.0};
  c.resize(0, cloud::kGpsTime);
  std::vector<Eigen::Vector3d> centres;
  for (int i = 0; i < 50; ++i) {
    const Eigen::Vector3d centre = Eigen::Vector3d(i * 0.02 + 0.01, 0.31, -0.45);
    centres.push_back(centre);
    for (double s : {-0.004, 0.004}) {
      c.xyz.push_back((centre + Eigen::Vector3d(s, -s, 0.5 * s)).cast<float>());
      c.gps_time.push_back(302400.0 + i + s);
    }
  }
  const auto r = voxel_downsample(c, {0.02, 1});
  ASSERT_EQ(r.cloud.size(), 50u);
  for (std::size_t v = 0; v < 50; ++v) {
    EXPECT_LT((r.cloud.xyz[v].cast<double>() - centres[v]).norm(), 2e-6) << v;
    EXPECT_EQ(r.count[v], 2u);
    EXPECT_NEAR(r.cloud.gps_time[v], 302400.0 + static_cast<double>(v), 1e-9);
  }
  EXPECT_EQ(r.cloud.origin, c.origin);
}

TEST(VoxelGrid, TwoCentimetresOverAHundredMetresReallyFilters) {
  // pcl::VoxelGrid gives up here (index overflow) and returns its input.
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u(-50.0f, 50.0f);
  Cloud c;
  c.origin = {691000.0, 5334000.0, 520.0};
  c.resize(0, cloud::kNone);
  for (int i = 0; i < 400000; ++i) c.xyz.emplace_back(u(rng), u(rng), 0.01f * u(rng));
  // And a dense 1 m^2 patch at 1 mm spacing: 2500 voxels of 2 cm.
  for (int x = 0; x < 1000; ++x)
    for (int y = 0; y < 1000; y += 4) c.xyz.emplace_back(60.0f + x * 0.001f, 60.0f + y * 0.001f, 0.0f);
  const auto r = voxel_downsample(c, {0.02, 1});
  EXPECT_LT(r.cloud.size(), c.size());
  std::size_t patch = 0;
  for (const auto& p : r.cloud.xyz)
    if (p.x() >= 59.99f) ++patch;
  EXPECT_NEAR(static_cast<double>(patch), 2500.0, 60.0);
  // min_points drops sparse voxels.
  const auto dense = voxel_downsample(c, {0.02, 5});
  for (auto n : dense.count) EXPECT_GE(n, 5u);
  EXPECT_LT(dense.cloud.size(), r.cloud.size());
}

TEST(VoxelGrid, DeterministicAndRepresentativeIsAMember) {
  std::mt19937 rng(2);
  std::uniform_real_distribution<float> u(0.0f, 3.0f);
  Cloud c;
  c.resize(0, cloud::kNone);
  for (int i = 0; i < 20000; ++i) c.xyz.emplace_back(u(rng), u(rng), u(rng));
  const auto a = voxel_downsample(c, {0.25, 1}), b = voxel_downsample(c, {0.25, 1});
  ASSERT_EQ(a.cloud.size(), b.cloud.size());
  for (std::size_t v = 0; v < a.cloud.size(); ++v) {
    ASSERT_EQ(a.cloud.xyz[v], b.cloud.xyz[v]);
    const Eigen::Vector3f p = c.xyz[a.representative[v]];
    ASSERT_LT((p - a.cloud.xyz[v]).norm(), 0.25f * std::sqrt(3.0f));
  }
  EXPECT_TRUE(voxel_downsample(Cloud(), {}).cloud.empty());
}

// Clouds within 2^21 voxels per axis sort 64-bit keys, wider ones 128-bit keys: the same
// voxels in the same order either way (a cluster alone, then with a second one 45 km away,
// beyond the narrow keys' 42 km at 2 cm).
TEST(VoxelGrid, NarrowAndWideKeysGiveTheSameVoxelsInTheSameOrder) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-20.0f, 20.0f);
  Cloud near;
  near.origin = {691000.0, 5334000.0, 520.0};
  near.resize(0, cloud::kGpsTime);
  for (int i = 0; i < 50000; ++i) {
    near.xyz.emplace_back(u(rng), u(rng), 0.1f * u(rng));
    near.gps_time.push_back(302400.0 + 1e-4 * i);
  }
  Cloud both = near;
  for (int i = 0; i < 5000; ++i) {
    both.xyz.emplace_back(45000.0f + u(rng), u(rng), 0.1f * u(rng));
    both.gps_time.push_back(302500.0);
  }
  const auto a = voxel_downsample(near, {0.02, 1, true}), b = voxel_downsample(both, {0.02, 1, true});
  ASSERT_GT(b.cloud.size(), a.cloud.size());
  for (std::size_t v = 0; v < a.cloud.size(); ++v) {
    ASSERT_EQ(a.cloud.xyz[v], b.cloud.xyz[v]) << v;
    ASSERT_EQ(a.count[v], b.count[v]);
    ASSERT_EQ(a.cloud.gps_time[v], b.cloud.gps_time[v]);
  }
  for (std::size_t i = 0; i < near.size(); ++i) ASSERT_EQ(a.voxel_of[i], b.voxel_of[i]);
  for (std::size_t v = a.cloud.size(); v < b.cloud.size(); ++v) EXPECT_GT(b.cloud.xyz[v].x(), 40000.0f);
}

}  // namespace
}  // namespace sscreg::preprocess

namespace sscreg::preprocess {
namespace {

// A cloud thinned a chunk at a time (what a 10^8 point drive gets) has the voxels and the
// order of one pass, each centroid to float rounding (the sums are added in another order).
TEST(VoxelGrid, CentroidsInChunksAreThoseOfOnePass) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> x(-400.0f, 600.0f), y(-50.0f, 50.0f), z(0.0f, 3.0f);
  std::vector<Eigen::Vector3f> pts(200000);
  for (auto& p : pts) p = {x(rng), y(rng), z(rng)};
  for (std::size_t i = 0; i < 20000; ++i) pts.push_back(pts[i * 7] + Eigen::Vector3f(0.001f, 0.0f, 0.0f));  // voxels across chunks
  const auto whole = voxel_centroids(pts, 0.5);
  const auto chunked = voxel_centroids(pts, 0.5, 1000);
  ASSERT_EQ(chunked.size(), whole.size());
  ASSERT_LT(whole.size(), pts.size() * 9 / 10) << "voxels shared by several points";
  for (std::size_t v = 0; v < whole.size(); ++v) ASSERT_LT((chunked[v] - whole[v]).norm(), 1e-4f) << v;
}

}  // namespace
}  // namespace sscreg::preprocess
