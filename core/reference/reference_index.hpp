#pragma once
/// \file The reference index: the reference cloud(s) at the working resolution in one local
/// frame, with a kd-tree, per-point normals and GICP covariances, built once and shared read-only by every
/// fragment of a job (the daemon will keep it in memory across jobs).

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/base/status.hpp"
#include "core/cloud/cloud.hpp"
#include "core/fine/kdtree.hpp"

namespace sscreg::reference {

struct ReferenceOptions {
  double voxel_size_m = 0.05;  ///< working resolution (centroids)
  int normal_neighbors = 20;
};

/// Threading: immutable after build(); shared by const pointer.
class ReferenceIndex {
 public:
  /// Reads `files` (any readable format) into the frame of `origin`, thins and indexes them.
  static Result<std::shared_ptr<const ReferenceIndex>> build(const std::vector<std::string>& files,
                                                             const Eigen::Vector3d& origin,
                                                             const ReferenceOptions& opts = {});

  const Eigen::Vector3d& origin() const { return origin_; }
  const std::vector<Eigen::Vector3f>& points() const { return points_; }
  const std::vector<Eigen::Vector3f>& normals() const { return normals_; }
  const std::vector<Eigen::Matrix3f>& covariances() const { return covariances_; }
  const fine::KdTree& tree() const { return *tree_; }
  std::uint64_t input_points() const { return input_points_; }
  double build_seconds() const { return build_seconds_; }

 private:
  Eigen::Vector3d origin_ = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3f> points_, normals_;
  std::vector<Eigen::Matrix3f> covariances_;
  std::unique_ptr<fine::KdTree> tree_;
  std::uint64_t input_points_ = 0;
  double build_seconds_ = 0.0;
};

}  // namespace sscreg::reference
