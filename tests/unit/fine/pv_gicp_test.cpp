#include <gtest/gtest.h>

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

}  // namespace
}  // namespace sscreg::fine
