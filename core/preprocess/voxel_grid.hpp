#pragma once
/// \file Voxel grid downsampling [3.1] that works at UTM magnitudes and over kilometres:
/// voxels are keyed by 64-bit integer indices (no dense index space to overflow, unlike
/// pcl::VoxelGrid at 2 cm over 100 m) and each output point is the exact centroid of its
/// voxel, accumulated in double.

#include <cstdint>
#include <vector>

#include "core/cloud/cloud.hpp"

namespace sscreg::preprocess {

struct VoxelGridOptions {
  double voxel_size_m = 0.02;  ///< edge length, m (paper: 0.02)
  std::size_t min_points = 1;  ///< voxels with fewer points are dropped
  bool record_membership = false;  ///< fill VoxelGridResult::voxel_of
};

struct VoxelGridResult {
  cloud::Cloud cloud;                 ///< one point per kept voxel, xyz only (+ gps_time mean)
  std::vector<std::uint32_t> count;   ///< points per output voxel
  /// For each output point, the input index of the point nearest the centroid (to carry
  /// attributes when needed).
  std::vector<std::uint32_t> representative;
  /// With record_membership: the output index of each input point's voxel (UINT32_MAX
  /// when its voxel was dropped by min_points).
  std::vector<std::uint32_t> voxel_of;
};

/// Downsamples `in` (any size, any magnitude) on the absolute lattice of `voxel_size_m`
/// (voxel k spans [k s, (k+1) s) in absolute coordinates). Deterministic: output sorted
/// by voxel index.
/// Threading: uses the calling task arena (parallel sort and reduction).
VoxelGridResult voxel_downsample(const cloud::Cloud& in, const VoxelGridOptions& opts = {});

/// The voxel centroids of points already in one local frame (the lattice of that frame), in
/// voxel_downsample's order. A cloud of more than `chunk_points` is thinned a chunk at a time
/// and the chunks' voxels (sum and count) merged: the same voxels without a sort key per
/// point of the whole cloud (a 10^8 point drive: 2.9 GB less at its peak).
std::vector<Eigen::Vector3f> voxel_centroids(const std::vector<Eigen::Vector3f>& points, double voxel_size_m,
                                             std::size_t chunk_points = std::size_t(1) << 22);

/// Thinning in parts: the parts of a cloud (chunks, frames) summed voxel by voxel on one
/// lattice, and any set of parts merged into the centroids thinning their points together
/// gives (voxel_downsample's voxels and order; the sums in double, part after part).
class VoxelSums {
 public:
  struct Voxel {
    std::uint64_t key;   ///< (x, y, z) cell from the lattice's lowest, 21 bits each
    std::uint32_t part;  ///< which part it was summed in (merging adds parts in this order)
    std::uint32_t count;
    Eigen::Vector3d sum;
  };
  /// The lattice of `voxel_size_m` (local frame) over `points`' bounds; false when it spans
  /// 2^21 voxels or more along an axis (or there are no points).
  bool set_lattice(const std::vector<Eigen::Vector3f>& points, double voxel_size_m);
  /// The voxels of points[i] for i in [begin, end), or of points[order[i]] when `order` is
  /// given, ordered by voxel. Threading: parallel inside when `parallel`.
  std::vector<Voxel> sum(const std::vector<Eigen::Vector3f>& points, std::size_t begin, std::size_t end,
                         const std::uint32_t* order, std::uint32_t part, bool parallel) const;
  /// The centroids of the parts' voxels (any order in), ordered by voxel.
  static std::vector<Eigen::Vector3f> centroids(std::vector<Voxel> voxels);

 private:
  double inv_ = 1.0;
  Eigen::Vector3d first_ = Eigen::Vector3d::Zero();
};

}  // namespace sscreg::preprocess
