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
  // 1.5 m of trunk: less than a pole's 2 m.
  add_pole_side(src, rng, {3.5, 3.5}, 0.15, 0.1, 1.6, {3.5, 0.0});
  add_pole_side(tgt, rng, {3.5, 3.5}, 0.15, 0.1, 1.6, {3.5, 9.0});
  // A pole in the drive only (the reference was scanned before it stood there).
  add_pole_side(src, rng, {8.5, 3.5}, 0.09, 0.2, 6.0, {8.5, 0.0});
  add_wall(tgt, rng, 9.0, 0.0, 12.0);
  add_wall(src, rng, 9.0, 0.0, 12.0);
  EXPECT_TRUE(find_poles(src, normals_of(src), tgt, normals_of(tgt)).empty());
}

// Seen on a thin arc, a pole's normals all follow the line of sight (the points' neighbourhood is
// a strip along the axis); and a pole stands where it stands, across any cell boundary. Neither
// hides it: the slices' clusters find it, both clouds' circles place it.
TEST(Poles, APoleIsFoundWhateverItsNormalsSayAndAcrossCellBoundaries) {
  std::mt19937 rng(5);
  std::vector<Eigen::Vector3f> src, tgt;
  const Eigen::Vector2d on_boundary(10.0, 5.0), near_boundary(13.97, 5.02), offset(-0.003, 0.005);
  for (const auto& axis : {on_boundary, near_boundary}) {
    add_pole_side(src, rng, axis, 0.1, 0.2, 5.0, {axis.x(), 0.0});
    add_pole_side(tgt, rng, axis + offset, 0.1, 0.2, 5.0, {axis.x(), 9.0});
  }
  add_wall(src, rng, 9.0, 5.0, 20.0);
  add_wall(tgt, rng, 9.0, 5.0, 20.0);
  const std::vector<Eigen::Vector3f> same_way_src(src.size(), Eigen::Vector3f(0.0f, 1.0f, 0.0f));
  const std::vector<Eigen::Vector3f> same_way_tgt(tgt.size(), Eigen::Vector3f(0.0f, 1.0f, 0.0f));
  const auto poles = find_poles(src, same_way_src, tgt, same_way_tgt);
  ASSERT_EQ(poles.size(), 2u);
  for (const Pole& p : poles) {
    const Eigen::Vector2d axis = (p.source_centre - on_boundary).norm() < 0.1 ? on_boundary : near_boundary;
    EXPECT_LT((p.source_centre - axis).norm(), 0.002) << p.source_centre.transpose();
    EXPECT_LT((p.target_centre - p.source_centre - offset).norm(), 0.0015);
    EXPECT_NEAR(p.height_m, 5.0, 0.6);
  }
}

// A pole a hand's width from a wall is part of the wall's slice (no clearance round it): not
// taken, whatever its circle would say.
TEST(Poles, APoleTouchingAWallIsNotTaken) {
  std::mt19937 rng(6);
  std::vector<Eigen::Vector3f> src, tgt;
  add_pole_side(src, rng, {12.0, 8.8}, 0.09, 0.2, 6.0, {12.0, 0.0});
  add_pole_side(tgt, rng, {12.0, 8.8}, 0.09, 0.2, 6.0, {12.0, 0.0});
  add_wall(src, rng, 9.0, 5.0, 20.0);
  add_wall(tgt, rng, 9.0, 5.0, 20.0);
  EXPECT_TRUE(find_poles(src, normals_of(src), tgt, normals_of(tgt)).empty());
}

// The offsets of poles seen while a drift rate is wrong lie on a line in time: its level at the
// fragment's middle and its slope survive a pole that is something else; without a slope, or
// with the poles seen too close together for one, the level is their median.
TEST(PoleOffsets, ALineInTimeSurvivesAnOutlier) {
  std::vector<double> offsets, times;
  for (double t = 95.0; t <= 105.0; t += 1.5) {
    times.push_back(t);
    offsets.push_back(0.004 + 0.0012 * (t - 100.0));
  }
  offsets[2] = 0.08;  // a sign beside the pole
  const OffsetLine l = fit_offset_line(offsets, times, 100.0, true, 1.0);
  EXPECT_NEAR(l.level, 0.004, 0.0003);
  EXPECT_NEAR(l.slope, 0.0012, 0.0001);
  EXPECT_LT(l.mad, 0.0002);
  const OffsetLine flat = fit_offset_line(offsets, times, 100.0, false, 1.0);
  EXPECT_EQ(flat.slope, 0.0);
  EXPECT_NEAR(flat.level, 0.0052, 0.0001) << "the median of the offsets";
  EXPECT_GT(flat.mad, 0.002) << "the slope left in them";
  EXPECT_EQ(fit_offset_line(offsets, times, 100.0, true, 20.0).slope, 0.0) << "no pair far enough apart";
}

// A drift that bends within the fragment puts the offsets on a parabola in time: its curvature,
// slope and level survive a pole that is something else; on a line the curvature is zero; with
// no three poles far enough apart it is a line.
TEST(PoleOffsets, AParabolaInTimeSurvivesAnOutlier) {
  std::vector<double> offsets, times, line;
  for (double t = 90.0; t <= 110.0; t += 1.7) {
    times.push_back(t);
    const double dt = t - 100.0;
    offsets.push_back(-0.006 + 0.0004 * dt - 0.0003 * dt * dt);
    line.push_back(0.002 - 0.001 * dt);
  }
  offsets[3] = 0.09;  // a sign beside the pole
  const OffsetCurve c = fit_offset_curve(offsets, times, 100.0, 1.0);
  EXPECT_NEAR(c.curve, -0.0003, 0.00002);
  EXPECT_NEAR(c.slope, 0.0004, 0.0001);
  EXPECT_NEAR(c.level, -0.006, 0.0005);
  EXPECT_LT(c.mad, 0.0003);
  EXPECT_GT(fit_offset_line(offsets, times, 100.0, true, 1.0).mad, 0.005) << "no line through them";
  const OffsetCurve l = fit_offset_curve(line, times, 100.0, 1.0);
  EXPECT_NEAR(l.curve, 0.0, 1e-9);
  EXPECT_NEAR(l.slope, -0.001, 1e-9);
  EXPECT_NEAR(l.level, 0.002, 1e-9);
  EXPECT_EQ(fit_offset_curve(offsets, times, 100.0, 15.0).curve, 0.0) << "no three poles far enough apart";
}

// A fragment's points are what its fit averages: poles seen before and after a stop say nothing
// about the points recorded while standing, which are most of them.
TEST(PoleOffsets, CoverageIsTheShareOfPointsRecordedNearAPole) {
  std::vector<double> times;
  std::vector<std::uint32_t> counts, driven;
  for (double t = 0.0; t < 30.0; t += 0.1) {
    times.push_back(t);
    const bool standing = t > 5.0 && t < 25.0;
    counts.push_back(standing ? 10 : 1);
    driven.push_back(1);
  }
  const std::vector<double> around_the_stop = {1.0, 3.0, 27.0, 29.0};
  EXPECT_LT(time_coverage(around_the_stop, times, counts, 2.0), 0.06);
  EXPECT_NEAR(time_coverage(around_the_stop, times, driven, 2.0), 1.0 / 3.0, 0.02);
  std::vector<double> every_two_seconds;
  for (double t = 1.0; t < 30.0; t += 2.0) every_two_seconds.push_back(t);
  EXPECT_DOUBLE_EQ(time_coverage(every_two_seconds, times, counts, 2.0), 1.0);
}

}  // namespace
}  // namespace sscreg::fine
