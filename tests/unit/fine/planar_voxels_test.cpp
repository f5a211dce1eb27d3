#include <gtest/gtest.h>

#include <random>

#include "core/fine/gicp.hpp"
#include "core/fine/planar_voxels.hpp"

namespace sscreg::fine {
namespace {

struct Scene {
  std::vector<Eigen::Vector3f> src, tgt;
};

// Points of a vertical wall (x = 0.5 in the voxel [0,1)^3), with signs of the normals
// deliberately random so that the sign handling is exercised.
void add_wall(std::vector<Eigen::Vector3f>& p, std::mt19937& rng, int n, Eigen::Vector3f offset) {
  std::uniform_real_distribution<float> u(0.02f, 0.98f);
  std::normal_distribution<float> noise(0.0f, 0.003f);
  for (int i = 0; i < n; ++i) p.push_back(offset + Eigen::Vector3f(0.5f + noise(rng), u(rng), u(rng)));
}

// Volumetric scatter, like foliage.
void add_tree(std::vector<Eigen::Vector3f>& p, std::mt19937& rng, int n, Eigen::Vector3f offset) {
  std::uniform_real_distribution<float> u(0.02f, 0.98f);
  for (int i = 0; i < n; ++i) p.push_back(offset + Eigen::Vector3f(u(rng), u(rng), u(rng)));
}

std::vector<Eigen::Vector3f> normals_of(const std::vector<Eigen::Vector3f>& p, unsigned seed) {
  KdTree tree(p);
  auto n = estimate_normals(p, tree, 20);
  std::mt19937 rng(seed);
  for (auto& v : n)
    if (rng() % 2) v = -v;  // sign is arbitrary
  return n;
}

PlanarVoxelResult run(const Scene& s, const PlanarVoxelOptions& o = {}) {
  return select_planar_voxels(s.src, normals_of(s.src, 1), s.tgt, normals_of(s.tgt, 2), o);
}

TEST(PlanarVoxels, AcceptsAWallAndRejectsATree) {
  std::mt19937 rng(5);
  Scene s;
  add_wall(s.src, rng, 300, {0, 0, 0});
  add_wall(s.tgt, rng, 500, {0, 0, 0});
  add_tree(s.src, rng, 300, {3, 0, 0});
  add_tree(s.tgt, rng, 500, {3, 0, 0});
  const auto r = run(s);
  EXPECT_EQ(r.voxels_considered, 2u);
  EXPECT_EQ(r.voxels_planar, 1u);
  // Exactly the wall's points are kept.
  ASSERT_EQ(r.source_indices.size(), 300u);
  ASSERT_EQ(r.target_indices.size(), 500u);
  for (auto i : r.source_indices) EXPECT_LT(s.src[i].x(), 1.0f);
  EXPECT_DOUBLE_EQ(r.planar_share(), 0.5);
}

TEST(PlanarVoxels, NeedsBothCloudsAndEnoughPoints) {
  std::mt19937 rng(6);
  Scene s;
  add_wall(s.src, rng, 400, {0, 0, 0});   // source only
  add_wall(s.tgt, rng, 400, {5, 0, 0});   // target only
  add_wall(s.src, rng, 40, {10, 0, 0});   // both, but 80 points < 100
  add_wall(s.tgt, rng, 40, {10, 0, 0});
  const auto r = run(s);
  EXPECT_EQ(r.voxels_occupied, 2u);  // the voxels with source points: the target-only wall has none
  EXPECT_EQ(r.voxels_considered, 0u);
  EXPECT_TRUE(r.source_indices.empty());
  PlanarVoxelOptions loose;
  loose.min_points = 50;
  EXPECT_EQ(run(s, loose).voxels_planar, 1u);
}

Scene two_walls(int share_of_first_in_20) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.02f, 0.98f);
  Scene s;
  for (auto* p : {&s.src, &s.tgt})
    for (int i = 0; i < 600; ++i)
      p->push_back(i % 20 < share_of_first_in_20 ? Eigen::Vector3f(0.5f, u(rng), u(rng)) : Eigen::Vector3f(u(rng), 0.5f, u(rng)));
  return s;
}

TEST(PlanarVoxels, ACornerIsNotAPlaneButAWallWithASmallPartIs) {
  // 65/35 corner: the mean normal leans ~28 deg off both walls, hardly any normal within 10 deg.
  const auto corner = run(two_walls(13));
  EXPECT_EQ(corner.voxels_considered, 1u);
  EXPECT_EQ(corner.voxels_planar, 0u);
  // 95/5: the mean stays within 3 deg of the wall, C ~ 90 %: planar.
  EXPECT_EQ(run(two_walls(19)).voxels_planar, 1u);
  // ... unless the threshold asks for more than the wall provides.
  PlanarVoxelOptions strict;
  strict.min_consistency = 0.99;
  EXPECT_EQ(run(two_walls(19), strict).voxels_planar, 0u);
}

}  // namespace
}  // namespace sscreg::fine
