// Open3D 0.16 (Debian's libopen3d-dev) Generalized-ICP on the same fragment, parameters and
// known error as bench_gicp_peers: k = 20 covariances (Open3D's default for GICP), at most 50
// iterations, 1 m correspondence distance. Threads via OMP_NUM_THREADS (Open3D uses OpenMP).
// Usage: OMP_NUM_THREADS=N bench_gicp_open3d
#include <chrono>
#include <cstdio>

#include <Eigen/Geometry>
#include <open3d/geometry/PointCloud.h>
#include <open3d/pipelines/registration/GeneralizedICP.h>
#include <open3d/pipelines/registration/Registration.h>

#include "core/preprocess/voxel_grid.hpp"
#include "tests/support/sim_fragment.hpp"

int main() {
  using namespace sscreg;
  using Clock = std::chrono::steady_clock;
  const test::SimFragment f = test::sim_fragment("street", 1, 5.0, 10.0);
  const auto src0 = preprocess::voxel_centroids(f.truth, 0.05), tgt = preprocess::voxel_centroids(f.target, 0.05);
  Eigen::Matrix4d T_err = Eigen::Matrix4d::Identity();
  T_err.topLeftCorner<3, 3>() = Eigen::AngleAxisd(0.15 * M_PI / 180.0, Eigen::Vector3d(0.2, 0.1, 1.0).normalized()).toRotationMatrix();
  T_err.topRightCorner<3, 1>() = Eigen::Vector3d(0.10, -0.07, 0.03);
  open3d::geometry::PointCloud s, t;
  for (const auto& p : src0) s.points_.push_back(T_err.topLeftCorner<3, 3>() * p.cast<double>() + T_err.topRightCorner<3, 1>());
  for (const auto& p : tgt) t.points_.push_back(p.cast<double>());
  std::printf("fragment: %zu source / %zu reference points at 5 cm (street preset, seed 1, t = 5-15 s)\n", s.points_.size(),
              t.points_.size());
  namespace reg = open3d::pipelines::registration;
  const auto t0 = Clock::now();
  const auto r = reg::RegistrationGeneralizedICP(s, t, 1.0, Eigen::Matrix4d::Identity(),
                                                 reg::TransformationEstimationForGeneralizedICP(),
                                                 reg::ICPConvergenceCriteria(1e-6, 1e-6, 50));
  const double secs = std::chrono::duration<double>(Clock::now() - t0).count();
  const Eigen::Matrix4d D = r.transformation_ * T_err;
  const double deg = Eigen::AngleAxisd(Eigen::Matrix3d(D.topLeftCorner<3, 3>())).angle() * 180.0 / M_PI;
  const double mm = 1000.0 * D.topRightCorner<3, 1>().norm();
  const char* thr = std::getenv("OMP_NUM_THREADS");
  std::printf("Open3D 0.16 GICP (%s thread(s)), covariances inside: %.3f s, fitness %.3f, residual %.4f deg %.2f mm\n",
              thr ? thr : "default", secs, r.fitness_, deg, mm);
  return 0;
}
