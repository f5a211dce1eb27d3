#pragma once
/// \file Planar voxel selection of PV-GICP [3.4]: voxels of the joint AABB of source and
/// target with enough points of both, whose normals agree (ratio C of normals within the
/// angle threshold of the voxel's mean normal), keep their points for GICP.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace sscreg::fine {

struct PlanarVoxelOptions {
  double voxel_size_m = 1.0;      ///< edge length of the joint voxels, m (paper: 1 m)
  std::size_t min_points = 100;   ///< points of both clouds together (paper: 100), both present
  double max_angle_deg = 10.0;    ///< a normal within this angle of the mean is consistent
  double min_consistency = 0.7;   ///< C >= this makes a voxel planar (paper: 70 %)
};

struct PlanarVoxelResult {
  std::vector<std::uint32_t> source_indices;  ///< points kept for GICP
  std::vector<std::uint32_t> target_indices;
  std::size_t voxels_occupied = 0;   ///< voxels with source points (only those can be selected)
  std::size_t voxels_considered = 0; ///< enough points, both clouds present
  std::size_t voxels_planar = 0;
  double planar_share() const {
    return voxels_considered ? static_cast<double>(voxels_planar) / static_cast<double>(voxels_considered) : 0.0;
  }
};

/// Selects the planar voxels: voxel k spans [k s, (k+1) s) of the (whole-metre) local frame
/// and the voxels cover the joint AABB. Both clouds are in the same local frame; normals are unit
/// (sign arbitrary: made to agree within each voxel before averaging), zero when unknown.
PlanarVoxelResult select_planar_voxels(const std::vector<Eigen::Vector3f>& source,
                                       const std::vector<Eigen::Vector3f>& source_normals,
                                       const std::vector<Eigen::Vector3f>& target,
                                       const std::vector<Eigen::Vector3f>& target_normals,
                                       const PlanarVoxelOptions& opts = {});

}  // namespace sscreg::fine
