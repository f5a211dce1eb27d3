#pragma once
/// \file PV-GICP [3.4]: planar voxel selection on the joint AABB of a fragment and its
/// reference crop, then our GICP on the planar points only. Also runs on all points (plain
/// GICP) for comparison.

#include <vector>

#include <Eigen/Core>

#include "core/fine/gicp.hpp"
#include "core/fine/planar_voxels.hpp"

namespace sscreg::fine {

struct PvGicpOptions {
  double source_voxel_m = 0.05;   ///< working resolution of the fragment (centroids)
  double target_margin_m = 2.0;   ///< reference crop: fragment AABB grown by this
  int normal_neighbors = 20;
  bool planar_only = true;        ///< false: plain GICP on all points
  PlanarVoxelOptions voxels;
  CovarianceOptions covariance;
  GicpOptions gicp;
};

struct PvGicpResult {
  GicpResult gicp;                ///< T_target_source in the shared local frame
  PlanarVoxelResult voxels;
  std::size_t source_points = 0;  ///< used by GICP
  std::size_t target_points = 0;
  double seconds_selection = 0.0;
  double seconds_gicp = 0.0;
};

/// Registers `source` to `target` (same local frame; target normals precomputed, e.g. by
/// the reference index, and its covariances too when `target_covariances` is given) from
/// `initial`.
PvGicpResult pv_gicp(const std::vector<Eigen::Vector3f>& source, const std::vector<Eigen::Vector3f>& target,
                     const std::vector<Eigen::Vector3f>& target_normals, const Eigen::Matrix4d& initial,
                     const PvGicpOptions& opts = {}, const std::vector<Eigen::Matrix3f>* target_covariances = nullptr);

}  // namespace sscreg::fine
