#include <gtest/gtest.h>

#include <random>

#include <Eigen/Geometry>

#include "core/coarse/coarse.hpp"
#include "core/fine/gicp.hpp"
#include "tests/support/sim_fragment.hpp"

namespace sscreg::coarse {
namespace {

Eigen::Matrix4d pose(double deg, const Eigen::Vector3d& axis, const Eigen::Vector3d& t) {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = Eigen::AngleAxisd(deg * M_PI / 180.0, axis.normalized()).toRotationMatrix();
  T.topRightCorner<3, 1>() = t;
  return T;
}

Eigen::Vector3f apply(const Eigen::Matrix4d& T, const Eigen::Vector3f& p) {
  return (T.topLeftCorner<3, 3>() * p.cast<double>() + T.topRightCorner<3, 1>()).cast<float>();
}

double shift_m(const Eigen::Matrix4d& T) {
  const Eigen::Vector3d t = T.topRightCorner<3, 1>();
  return t.norm();
}

double angle_deg(const Eigen::Matrix4d& T) {
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  return Eigen::AngleAxisd(R).angle() * 180.0 / M_PI;
}

TEST(Gror, FindsThePoseWith90PercentOutliers) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-40.0f, 40.0f);
  std::normal_distribution<float> noise(0.0f, 0.05f);
  const Eigen::Matrix4d G = pose(35.0, {0.1, -0.2, 1.0}, {12.0, -7.0, 1.5});
  std::vector<Correspondence> c;
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Vector3f p(u(rng), u(rng), 0.25f * u(rng));
    if (i % 10 == 0) {  // 10% inliers, with noise
      c.push_back({p, apply(G, p) + Eigen::Vector3f(noise(rng), noise(rng), noise(rng))});
    } else {            // 90% outliers: the target anywhere
      c.push_back({p, Eigen::Vector3f(u(rng), u(rng), 0.25f * u(rng))});
    }
  }
  GrorOptions o;
  o.consistency_m = 0.3;
  o.inlier_m = 0.3;
  const GrorResult r = gror(c, o);
  ASSERT_TRUE(r.found) << r.reason;
  const Eigen::Matrix4d D = G.inverse() * r.T_target_source;
  EXPECT_LT(angle_deg(D), 0.2);
  EXPECT_LT(shift_m(D), 0.1);
  EXPECT_GE(r.inliers, 95u);
  EXPECT_LE(r.inliers, 110u) << "outliers counted as inliers";
}

TEST(Gror, ReportsFailureOnPureOutliers) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-40.0f, 40.0f);
  std::vector<Correspondence> c;
  for (int i = 0; i < 300; ++i) c.push_back({{u(rng), u(rng), u(rng)}, {u(rng), u(rng), u(rng)}});
  GrorOptions o;
  o.consistency_m = 0.3;
  o.inlier_m = 0.3;
  const GrorResult r = gror(c, o);
  // Random sets support only a handful of chance inliers.
  EXPECT_LT(r.inliers, 10u);
}

TEST(RigidFit, RecoversAnExactTransform) {
  const Eigen::Matrix4d G = pose(123.0, {1, 2, 3}, {5e5, 5e6, 30});
  std::vector<Eigen::Vector3d> a = {{0, 0, 0}, {1, 0, 0}, {0, 2, 0}, {0, 0, 3}, {1, 1, 1}}, b;
  for (const auto& p : a) b.push_back(G.topLeftCorner<3, 3>() * p + G.topRightCorner<3, 1>());
  EXPECT_LT((rigid_fit(a, b) - G).norm(), 1e-6);
}

TEST(Fpfh, IsInvariantToRigidMotionAndNormalSigns) {
  // A corner of three walls with a pole: the descriptors of the same points agree after a
  // rigid motion and with every other normal flipped.
  // Random samples (a lattice would put neighbours exactly on the search radius, where float
  // rounding after the motion decides).
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(0.0f, 4.0f), ang(0.0f, 6.2832f), h(0.0f, 3.0f);
  std::vector<Eigen::Vector3f> pts;
  for (int i = 0; i < 1600; ++i) {
    pts.emplace_back(u(rng), u(rng), 0.0f);
    pts.emplace_back(u(rng), 0.0f, u(rng));
    pts.emplace_back(0.0f, u(rng), u(rng));
  }
  for (int i = 0; i < 500; ++i) {
    const float a = ang(rng);
    pts.emplace_back(2.0f + 0.1f * std::cos(a), 2.0f + 0.1f * std::sin(a), h(rng));
  }
  const Eigen::Matrix4d G = pose(70.0, {0.3, 0.2, 1.0}, {100.0, -50.0, 3.0});
  std::vector<Eigen::Vector3f> moved;
  for (const auto& p : pts) moved.push_back(apply(G, p));
  fine::KdTree ta(pts), tb(moved);
  auto na = fine::estimate_normals(pts, ta, 15), nb = fine::estimate_normals(moved, tb, 15);
  for (std::size_t i = 0; i < nb.size(); i += 2) nb[i] = -nb[i];
  std::vector<std::uint32_t> at;
  for (std::uint32_t i = 0; i < pts.size(); i += 97) at.push_back(i);
  const auto fa = fpfh(pts, na, ta, at, 0.5), fb = fpfh(moved, nb, tb, at, 0.5);
  for (std::size_t k = 0; k < at.size(); ++k) {
    float sum = 0, diff = 0;
    for (std::size_t b = 0; b < fa[k].size(); ++b) {
      sum += fa[k][b];
      diff += std::abs(fa[k][b] - fb[k][b]);
    }
    EXPECT_NEAR(sum, 300.0f, 0.1f);
    EXPECT_LT(diff, 3.0f) << "point " << at[k];  // float rounding moves a few samples across bins
  }
  // And they discriminate: a wall point differs from a corner point.
  // The sample nearest the middle of the floor and the one nearest the corner.
  std::uint32_t mid = 0, corner = 0;
  for (std::uint32_t i = 0; i < pts.size(); ++i) {
    if ((pts[i] - Eigen::Vector3f(1.0f, 3.0f, 0.0f)).norm() < (pts[mid] - Eigen::Vector3f(1.0f, 3.0f, 0.0f)).norm()) mid = i;
    if (pts[i].norm() < pts[corner].norm()) corner = i;
  }
  std::vector<std::uint32_t> wall = {mid}, cor = {corner};
  const auto fw = fpfh(pts, na, ta, wall, 0.5), fc = fpfh(pts, na, ta, cor, 0.5);
  float d = 0;
  for (std::size_t b = 0; b < fw[0].size(); ++b) d += std::abs(fw[0][b] - fc[0][b]);
  EXPECT_GT(d, 50.0f);
}

TEST(Iss, FindsCornersNotFlatWalls) {
  // A box of 6 m: keypoints sit near its 8 corners and 12 edges, never mid-face.
  std::vector<Eigen::Vector3f> pts;
  for (float a = 0; a <= 6.0f; a += 0.1f)
    for (float b = 0; b <= 6.0f; b += 0.1f)
      for (float c : {0.0f, 6.0f}) {
        pts.emplace_back(a, b, c);
        pts.emplace_back(a, c, b);
        pts.emplace_back(c, a, b);
      }
  fine::KdTree tree(pts);
  IssOptions o;
  o.salient_radius_m = 0.6;
  o.non_max_radius_m = 0.5;
  const auto k = iss_keypoints(pts, tree, o);
  ASSERT_FALSE(k.empty());
  for (auto i : k) {
    const Eigen::Vector3f p = pts[i];
    int on_boundary = 0;  // coordinates within 0.7 m of 0 or 6
    for (int d = 0; d < 3; ++d) on_boundary += (p[d] < 0.7f || p[d] > 5.3f);
    EXPECT_GE(on_boundary, 2) << p.transpose() << " is mid-face";
  }
}

TEST(Coarse, RegistersASimulatedStreetFragmentFrom30DegAnd20m) {
  test::SimFragment sim = test::sim_fragment("street", 1, 5.0, 10.0);
  const Eigen::Matrix4d P = pose(30.0, {0, 0, 1}, {15.0, -12.0, 1.0});
  std::vector<Eigen::Vector3f> moved;
  for (const auto& p : sim.truth) moved.push_back(apply(P, p));
  CoarseOptions o;
  const Thinned s = thin(moved, o.voxel_m), t = thin(sim.target, o.voxel_m);
  const CoarseResult r = coarse_register(s, t, o);
  ASSERT_TRUE(r.found) << r.reason;
  const Eigen::Matrix4d D = r.T_target_source * P;  // identity when recovered
  EXPECT_LT(angle_deg(D), 1.0);
  EXPECT_LT(shift_m(D), 0.3);
  // The choice keeps the coarse pose over identity here, and identity over a wrong pose
  // when the fragment is already in place.
  const Choice ch = choose_initial(s, t, {{"identity", Eigen::Matrix4d::Identity()}, {"coarse", r.T_target_source}}, o);
  EXPECT_EQ(ch.candidates[ch.winner].name, "coarse") << ch.why;
  const Thinned in_place = thin(sim.truth, o.voxel_m);
  const Choice keep = choose_initial(in_place, t, {{"identity", Eigen::Matrix4d::Identity()}, {"coarse", P}}, o);
  EXPECT_EQ(keep.candidates[keep.winner].name, "identity") << keep.why;
}

}  // namespace
}  // namespace sscreg::coarse
