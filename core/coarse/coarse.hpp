#pragma once
/// \file Coarse registration [3.3]: both clouds thinned to a coarse working resolution, ISS
/// keypoints, FPFH descriptors, nearest neighbours in feature space (both directions), GROR
/// selection and pose, verified by overlap. And the choice between initial poses (identity,
/// the coarse pose, a prior): each is refined by a short GICP at the coarse resolution and
/// the one leaving the most source points on the target wins; identity keeps its place
/// unless beaten by a clear margin, so a wrong coarse pose never replaces a good
/// georeference.

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/coarse/features.hpp"
#include "core/coarse/gror.hpp"
#include "core/fine/kdtree.hpp"

namespace sscreg::coarse {

struct CoarseOptions {
  double voxel_m = 0.3;            ///< coarse working resolution (density-aware callers raise it)
  int normal_neighbors = 15;
  double fpfh_radius_voxels = 5.0;     ///< FPFH radius in voxels
  double salient_radius_voxels = 3.0;  ///< ISS radii in voxels
  double non_max_radius_voxels = 2.0;
  std::size_t max_keypoints = 3000;    ///< per cloud, most salient first
  std::size_t top_k = 800;             ///< GROR
  double consistency_voxels = 2.0;     ///< GROR edge tolerance and inlier distance, in voxels
  double overlap_voxels = 1.5;         ///< verification: a source point within this of the target overlaps
  double min_overlap = 0.3;            ///< verification threshold of the coarse pose
};

/// A cloud thinned to a resolution with what the coarse stage and the choice need.
struct Thinned {
  std::vector<Eigen::Vector3f> points;
  std::unique_ptr<fine::KdTree> tree;
  std::vector<Eigen::Vector3f> normals;
  std::vector<Eigen::Matrix3f> covariances;
};
/// Voxel centroids of `points` at `voxel_m` (a local-frame lattice) with tree, normals, covariances.
Thinned thin(const std::vector<Eigen::Vector3f>& points, double voxel_m, int normal_neighbors = 15);
/// Points already thinned (preprocess::voxel_centroids) prepared as thin() prepares them: for a
/// caller that checks the centroids first and needs the tree and normals only sometimes.
Thinned prepare(std::vector<Eigen::Vector3f> points, int normal_neighbors = 15);

/// The part of `from` inside the box [lo, hi] (normals and covariances carried, a new tree).
Thinned crop(const Thinned& from, const Eigen::Vector3f& lo, const Eigen::Vector3f& hi);

/// The axis-aligned box of `points` under T.
void placed_bounds(const std::vector<Eigen::Vector3f>& points, const Eigen::Matrix4d& T, Eigen::Vector3f& lo, Eigen::Vector3f& hi);

struct CoarseResult {
  Eigen::Matrix4d T_target_source = Eigen::Matrix4d::Identity();
  bool found = false;       ///< GROR found a pose and it passed verification
  std::string reason;       ///< why not
  double voxel_m = 0.0;
  std::size_t source_points = 0, target_points = 0;
  std::size_t source_keypoints = 0, target_keypoints = 0;
  GrorResult gror;
  double overlap = 0.0;     ///< share of thinned source points on the target at the pose
  double seconds = 0.0;
};

/// Registers `source` onto `target` (thinned clouds in one local frame), no initial guess.
CoarseResult coarse_register(const Thinned& source, const Thinned& target, const CoarseOptions& opts = {});

/// Share of `source` points (under T) with a target point within `distance_m`.
double overlap(const std::vector<Eigen::Vector3f>& source, const fine::KdTree& target, const Eigen::Matrix4d& T,
               double distance_m);

struct Candidate {
  std::string name;                 ///< "identity", "coarse", "prior", ...
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  double overlap_initial = 0.0;     ///< at T
  double overlap_refined = 0.0;     ///< after the short coarse-resolution GICP
  Eigen::Matrix4d refined = Eigen::Matrix4d::Identity();
};

struct Choice {
  std::size_t winner = 0;
  std::vector<Candidate> candidates;
  std::string why;
};

/// Refines each candidate briefly at the coarse resolution and picks the best by overlap;
/// the first candidate (by convention identity or the georeference) wins ties within `margin`.
Choice choose_initial(const Thinned& source, const Thinned& target, std::vector<Candidate> candidates,
                      const CoarseOptions& opts = {}, double margin = 0.02);

}  // namespace sscreg::coarse
