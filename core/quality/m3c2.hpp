#pragma once
/// \file M3C2 distances (Lague, Brodu & Leroux 2013) between two clouds at core points.
///
/// Scales, stated once because implementations disagree: every scale here is a RADIUS.
///  - `normal_radius_m` (the paper's D/2): the normal at a core point is the smallest
///    eigenvector of the reference points within this radius;
///  - `projection_radius_m` (the paper's d/2): the cylinder along the normal holds the points
///    within this radius of its axis ...
///  - ... and within `max_depth_m` of the core point along it (both sides).
/// Distance: (mean of cloud 2 along the normal) - (mean of cloud 1 along the normal), or the
/// medians; positive when cloud 2 lies on the normal's side. Spread: standard deviation of
/// each cloud's positions along the normal. LoD95 = 1.96 (sqrt(s1^2/n1 + s2^2/n2) + reg).

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "core/fine/kdtree.hpp"

namespace sscreg::quality {

struct M3c2Options {
  double normal_radius_m = 0.5;      ///< D/2
  double projection_radius_m = 0.5;  ///< d/2 (a 1 m diameter cylinder: ~0.8 m^2 of surface)
  double max_depth_m = 0.5;          ///< half-length of the cylinder
  bool median = false;               ///< medians instead of means
  double registration_error_m = 0.0; ///< 'reg' in the LoD95
  std::size_t min_points = 5;        ///< per cloud in the cylinder, else invalid
};

struct M3c2Result {
  bool valid = false;
  double distance_m = 0.0;
  double lod95_m = 0.0;
  bool significant = false;          ///< |distance| > LoD95
  std::size_t n1 = 0, n2 = 0;
  double sigma1_m = 0.0, sigma2_m = 0.0;
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();
};

/// A cloud with its search structure (the points must outlive it).
struct IndexedCloud {
  const std::vector<Eigen::Vector3f>* points = nullptr;
  const fine::KdTree* tree = nullptr;
};

/// PCA of the cloud's points within `radius_m` of `centre`: their mean, the covariance's
/// eigenvalues (ascending, divided by the count) and eigenvectors; false with fewer than
/// `min_points`.
bool radius_pca(const Eigen::Vector3d& centre, const IndexedCloud& cloud, double radius_m, std::size_t min_points,
                Eigen::Vector3d& mean, Eigen::Vector3d& lambda, Eigen::Matrix3d& V);

/// The unit normal at `core` from cloud points within `radius_m` (zero when fewer than 3),
/// oriented to have a non-negative dot product with `towards` when given.
Eigen::Vector3d normal_at(const Eigen::Vector3d& core, const IndexedCloud& cloud, double radius_m,
                          const Eigen::Vector3d& towards = Eigen::Vector3d::Zero());

/// M3C2 at `core` along `normal` (unit) between cloud 1 and cloud 2.
M3c2Result m3c2(const Eigen::Vector3d& core, const Eigen::Vector3d& normal, const IndexedCloud& cloud1,
                const IndexedCloud& cloud2, const M3c2Options& opts = {});

/// The LoD95 of the formula above.
double lod95(double sigma1, std::size_t n1, double sigma2, std::size_t n2, double reg);

}  // namespace sscreg::quality
