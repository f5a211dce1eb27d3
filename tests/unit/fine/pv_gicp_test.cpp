#include <gtest/gtest.h>

#include <cstdio>

#include <Eigen/Geometry>

#include "core/fine/pv_gicp.hpp"
#include "tests/support/sim_fragment.hpp"

namespace sscreg::fine {
namespace {

// A 10 s street fragment at true positions (static surfaces) and the reference near it.
struct Fragment {
  std::vector<Eigen::Vector3f> source, target, target_normals;
};

Fragment make_fragment() {
  test::SimFragment sim = test::sim_fragment("street", 1, 5.0, 10.0);
  Fragment f{std::move(sim.truth), std::move(sim.target), {}};
  KdTree tree(f.target);
  f.target_normals = estimate_normals(f.target, tree);
  return f;
}

TEST(PvGicp, RecoversAKnownTransformWithFewerPointsThanPlainGicp) {
  const Fragment f = make_fragment();
  Eigen::Matrix4d T_err = Eigen::Matrix4d::Identity();
  T_err.topLeftCorner<3, 3>() = Eigen::AngleAxisd(0.15 * M_PI / 180.0, Eigen::Vector3d(0.2, 0.1, 1.0).normalized()).toRotationMatrix();
  T_err.topRightCorner<3, 1>() = Eigen::Vector3d(0.10, -0.07, 0.03);
  std::vector<Eigen::Vector3f> moved(f.source.size());
  for (std::size_t i = 0; i < moved.size(); ++i)
    moved[i] = (T_err.topLeftCorner<3, 3>() * f.source[i].cast<double>() + T_err.topRightCorner<3, 1>()).cast<float>();
  const PvGicpResult pv = pv_gicp(moved, f.target, f.target_normals, Eigen::Matrix4d::Identity());
  PvGicpOptions all;
  all.planar_only = false;
  const PvGicpResult plain = pv_gicp(moved, f.target, f.target_normals, Eigen::Matrix4d::Identity(), all);
  for (const auto* r : {&pv, &plain}) {
    const Eigen::Matrix4d D = r->gicp.T_target_source * T_err;  // identity when recovered
    EXPECT_LT(Eigen::AngleAxisd(Eigen::Matrix3d(D.topLeftCorner<3, 3>())).angle() * 180.0 / M_PI, 0.01);
    const Eigen::Vector3d residual = D.topRightCorner<3, 1>();
    EXPECT_LT(residual.norm(), 0.004);
  }
  EXPECT_GT(pv.voxels.voxels_planar, 100u);
  EXPECT_LT(pv.voxels.voxels_planar, pv.voxels.voxels_considered) << "some voxels are not planar";
  EXPECT_LT(pv.source_points, plain.source_points);
  EXPECT_LT(pv.target_points, plain.target_points);
}

// The simulator's drift over 20 s of street: the fragment's best rigid transform (from the
// truth) leaves a floor; the drifting fit's rigid summary comes closer to it than a rigid fit.
TEST(PvGicp, TheLinearMotionModelComesCloserToTheFloorThanARigidFit) {
  const test::SimFragment sim = test::sim_fragment("street", 1, 60.0, 20.0);
  KdTree tree(sim.target);
  const auto tn = estimate_normals(sim.target, tree);
  Eigen::Matrix3Xd A(3, sim.recorded.size()), B(3, sim.truth.size());
  for (std::size_t i = 0; i < sim.truth.size(); ++i) {
    A.col(static_cast<Eigen::Index>(i)) = sim.recorded[i].cast<double>();
    B.col(static_cast<Eigen::Index>(i)) = sim.truth[i].cast<double>();
  }
  auto rms = [&](const Eigen::Matrix4d& T) {
    return std::sqrt(((T.topLeftCorner<3, 3>() * A).colwise() + T.topRightCorner<3, 1>() - B).colwise().squaredNorm().mean());
  };
  const double floor = rms(Eigen::umeyama(A, B, false));
  PvGicpOptions rigid_opts;
  rigid_opts.motion = PvGicpOptions::Motion::kRigid;
  const PvGicpResult rigid = pv_gicp(sim.recorded, sim.target, tn, Eigen::Matrix4d::Identity(), rigid_opts, nullptr, &sim.times);
  const PvGicpResult linear = pv_gicp(sim.recorded, sim.target, tn, Eigen::Matrix4d::Identity(), {}, nullptr, &sim.times);
  EXPECT_FALSE(rigid.drifting);
  ASSERT_TRUE(linear.drifting) << linear.motion_note;
  EXPECT_NEAR(linear.half_duration_s, 10.0, 0.1);
  const double e_rigid = rms(rigid.gicp.T_target_source) - floor, e_linear = rms(linear.gicp.T_target_source) - floor;
  std::printf("floor %.2f mm, above it: rigid %.2f mm, linear %.2f mm\n", 1e3 * floor, 1e3 * e_rigid, 1e3 * e_linear);
  EXPECT_GT(floor, 0.005) << "the drift must vary within the fragment for this test to mean anything";
  EXPECT_LT(e_linear, e_rigid);
  EXPECT_LT(e_linear, 0.002);
  // Without times the model falls back to rigid.
  EXPECT_FALSE(pv_gicp(sim.recorded, sim.target, tn, Eigen::Matrix4d::Identity()).drifting);
}

}  // namespace
}  // namespace sscreg::fine
