#pragma once
/// \file Our Generalized-ICP engine [3.4] (Segal et al. 2009): plane-regularised per-point
/// covariances, nearest-neighbour correspondences from a kd-tree, Gauss-Newton on SE(3)
/// with a parallel, deterministic reduction. Everything runs in one job-local float frame;
/// callers convert to absolute transforms.

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/fine/kdtree.hpp"

namespace sscreg::fine {

struct CovarianceOptions {
  int num_neighbors = 20;        ///< k of the neighbourhood
  double plane_epsilon = 1e-3;   ///< smallest eigenvalue relative to the others (plane model)
};

/// Per-point covariances from the k nearest neighbours, regularised to the plane model:
/// eigenvalues replaced by (epsilon, 1, 1). Threading: parallel over points.
std::vector<Eigen::Matrix3f> estimate_covariances(const std::vector<Eigen::Vector3f>& points, const KdTree& tree,
                                                  const CovarianceOptions& opts = {});

/// Unit normals from the same k-neighbourhood PCA (smallest eigenvector; sign arbitrary).
std::vector<Eigen::Vector3f> estimate_normals(const std::vector<Eigen::Vector3f>& points, const KdTree& tree,
                                              int num_neighbors = 20);

/// Both from one PCA pass (what the reference index keeps).
void estimate_normals_and_covariances(const std::vector<Eigen::Vector3f>& points, const KdTree& tree,
                                      const CovarianceOptions& opts, std::vector<Eigen::Vector3f>& normals,
                                      std::vector<Eigen::Matrix3f>& covariances);

/// A target prepared once (points, search structure, covariances) and reused for many
/// registrations (the reference index keeps these).
struct GicpTarget {
  const std::vector<Eigen::Vector3f>* points = nullptr;
  const KdTree* tree = nullptr;
  const std::vector<Eigen::Matrix3f>* covariances = nullptr;
};

struct GicpOptions {
  int max_iterations = 50;
  double max_correspondence_distance_m = 1.0;  ///< pairs farther apart are ignored
  double rotation_eps_rad = 1e-6;              ///< converged when an update rotates less ...
  double translation_eps_m = 1e-6;             ///< ... and moves less than this
  bool parallel = true;                        ///< false: the serial twin (same result)
};

struct GicpResult {
  Eigen::Matrix4d T_target_source = Eigen::Matrix4d::Identity();  ///< local frame
  int iterations = 0;
  bool converged = false;
  std::size_t correspondences = 0;   ///< in the last iteration
  double rmse_m = 0.0;               ///< RMS point-to-point distance of the correspondences
  double fitness = 0.0;              ///< correspondences / source points
  double error = 0.0;                ///< final Mahalanobis cost
  Eigen::Matrix<double, 6, 6> hessian = Eigen::Matrix<double, 6, 6>::Zero();  ///< [rotation, translation]
  std::string reason;                ///< why it stopped
};

/// Registers `source` (with its covariances) to `target` starting from `initial`.
GicpResult gicp(const std::vector<Eigen::Vector3f>& source, const std::vector<Eigen::Matrix3f>& source_covariances,
                const GicpTarget& target, const Eigen::Matrix4d& initial, const GicpOptions& opts = {});

}  // namespace sscreg::fine
