// Poles as features: found where both clouds see one, their axes compared, and nothing else
// (walls, a short trunk) taken for one.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/fine/gicp.hpp"
#include "core/fine/poles.hpp"

namespace sscreg::fine {
namespace {

// The side of a vertical cylinder facing `from` (an arc of 160 degrees), heights [z0, z1), about
// 5 cm apart, 3 mm noise along the radius.
void add_pole_side(std::vector<Eigen::Vector3f>& p, std::mt19937& rng, Eigen::Vector2d axis, double r, double z0, double z1,
                   Eigen::Vector2d from) {
  std::normal_distribution<double> noise(0.0, 0.003);
  const double facing = std::atan2(from.y() - axis.y(), from.x() - axis.x());
  for (double z = z0; z < z1; z += 0.05)
    for (double a = -80.0; a <= 80.0; a += 8.0) {
      const double ang = facing + a * M_PI / 180.0, rr = r + noise(rng);
      p.emplace_back(static_cast<float>(axis.x() + rr * std::cos(ang)), static_cast<float>(axis.y() + rr * std::sin(ang)),
                     static_cast<float>(z));
    }
}

// A wall along x at y = y0 (a facade), x in [x0, x1), z in [0, 8).
void add_wall(std::vector<Eigen::Vector3f>& p, std::mt19937& rng, double y0, double x0, double x1) {
  std::normal_distribution<double> noise(0.0, 0.003);
  for (double x = x0; x < x1; x += 0.05)
    for (double z = 0.0; z < 8.0; z += 0.05) p.emplace_back(static_cast<float>(x), static_cast<float>(y0 + noise(rng)), static_cast<float>(z));
}

std::vector<Eigen::Vector3f> normals_of(const std::vector<Eigen::Vector3f>& p) {
  KdTree tree(p);
  return estimate_normals(p, tree, 20);
}

TEST(Poles, TheAxisOfAPoleSeenFromOppositeSidesGivesTheCloudsOffset) {
  std::mt19937 rng(3);
  std::vector<Eigen::Vector3f> src, tgt;
  const Eigen::Vector2d axis(12.3, 4.6), offset(0.006, -0.004);  // the target sees it 6 mm / -4 mm away
  add_pole_side(src, rng, axis, 0.09, 0.2, 6.0, {12.3, 0.0});      // the drive from one lane ...
  add_pole_side(tgt, rng, axis + offset, 0.09, 0.2, 6.0, {12.3, 9.0});  // ... the reference from the other side
  add_wall(src, rng, 9.0, 5.0, 20.0);
  add_wall(tgt, rng, 9.0, 5.0, 20.0);
  const auto poles = find_poles(src, normals_of(src), tgt, normals_of(tgt));
  ASSERT_EQ(poles.size(), 1u) << "one pole; the wall is not one";
  const Pole& p = poles[0];
  EXPECT_NEAR(p.radius, 0.09, 0.003);
  EXPECT_LT((p.source_centre - axis).norm(), 0.002) << p.source_centre.transpose();
  EXPECT_LT((p.target_centre - p.source_centre - offset).norm(), 0.0015)
      << "each cloud's own arc; the centroids of the two arcs lie 11 cm apart";
  EXPECT_GT(p.source_points, 100u);
  EXPECT_GT(p.target_points, 100u);
}

TEST(Poles, AShortTrunkAndAPoleOnlyOneCloudSeesAreNotTaken) {
  std::mt19937 rng(4);
  std::vector<Eigen::Vector3f> src, tgt;
  // 1.5 m of trunk: two voxels, fewer than a pole's three.
  add_pole_side(src, rng, {3.5, 3.5}, 0.15, 0.1, 1.6, {3.5, 0.0});
  add_pole_side(tgt, rng, {3.5, 3.5}, 0.15, 0.1, 1.6, {3.5, 9.0});
  // A pole in the drive only (the reference was scanned before it stood there).
  add_pole_side(src, rng, {8.5, 3.5}, 0.09, 0.2, 6.0, {8.5, 0.0});
  add_wall(tgt, rng, 9.0, 0.0, 12.0);
  add_wall(src, rng, 9.0, 0.0, 12.0);
  EXPECT_TRUE(find_poles(src, normals_of(src), tgt, normals_of(tgt)).empty());
}

}  // namespace
}  // namespace sscreg::fine
