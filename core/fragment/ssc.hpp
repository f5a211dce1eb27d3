#pragma once
/// \file Semi-sphere Check [3.2]: does a fragment hold surfaces in all three orthogonal
/// directions? Normals, oriented towards the fragment centroid and folded onto the upper
/// semi-sphere, are clustered by K-means from the seeds (+-1,0,0), (0,+-1,0), (0,0,1)
/// after the fragment's longest horizontal axis has been turned onto x.

#include <array>
#include <cstddef>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace sscreg::fragment {

struct SscOptions {
  double voxel_size_m = 0.1;         ///< thinning before normal estimation (speed; density-neutral)
  int normal_neighbors = 20;
  int max_iterations = 50;           ///< K-means
  double max_mean_displacement = 0.25;  ///< accepted when the seeds moved less than this on average
  /// Minimum population of a seed [5.2], density-aware: normals come from points thinned to
  /// `voxel_size_m`, so a count is a surface area whatever the scan density. A seed needs
  /// this much surface ...
  double min_seed_area_m2 = 10.0;
  /// ... and this share of all normals (so that a huge fragment still needs real facades) ...
  double min_seed_share = 0.005;
  std::size_t min_seed_points = 30;  ///< ... and at least this many normals
  /// Axis-band variant: instead of K-means, count normals within `band_angle_deg` of +-X,
  /// +-Y and +Z (same population test, displacement not used).
  bool axis_band = false;
  double band_angle_deg = 30.0;
};

struct SscSeed {
  Eigen::Vector3d initial = Eigen::Vector3d::Zero();
  Eigen::Vector3d converged = Eigen::Vector3d::Zero();
  std::size_t population = 0;
  double displacement = 0.0;  ///< |converged - initial|
  bool populated = false;
};

struct SscResult {
  bool accepted = false;
  std::array<SscSeed, 5> seeds;   ///< +X, -X, +Y, -Y, +Z
  double mean_displacement = 0.0; ///< over populated seeds
  double std_displacement = 0.0;
  std::size_t normals = 0;
  int iterations = 0;
  double yaw_rad = 0.0;           ///< direction of the longest horizontal axis (2D PCA), turned onto x
  std::string reason;             ///< why it was rejected (or "accepted")
};

/// Runs the check on a fragment's points (any local frame, z up).
/// Threading: parallel inside (normal estimation).
SscResult semi_sphere_check(const std::vector<Eigen::Vector3f>& points, const SscOptions& opts = {});

/// The same check on the fragment's points already thinned on the absolute lattice of
/// opts.voxel_size_m (one centroid per voxel, ordered by voxel: what semi_sphere_check does
/// first); `recorded` is how many points they stand for.
SscResult semi_sphere_check_thinned(const std::vector<Eigen::Vector3f>& thinned, std::size_t recorded, const SscOptions& opts = {});

}  // namespace sscreg::fragment
