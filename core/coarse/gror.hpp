#pragma once
/// \file GROR-style correspondence selection [3.3] (Yan et al. 2022, "guaranteed outlier
/// removal with ordinal ... reliability"): correspondences are nodes of a graph whose edges
/// join pairs that preserve their mutual distance (rigid motions do); a node's reliability is
/// its number of consistent partners; the top K by reliability are kept, and the pose is the
/// one supported by the largest mutually consistent subset among them, scored by its inliers
/// over all correspondences.

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace sscreg::coarse {

struct Correspondence {
  Eigen::Vector3f source, target;
};

struct GrorOptions {
  double consistency_m = 0.6;     ///< | |p_i - p_j| - |q_i - q_j| | below this: an edge
  double min_pair_distance_m = 1.0;  ///< pairs closer than this carry no rotation information
  std::size_t top_k = 800;        ///< nodes kept by reliability (paper default)
  std::size_t seeds = 64;         ///< most reliable nodes tried as hypothesis seeds
  double inlier_m = 0.6;          ///< residual under this: the correspondence supports a pose
};

struct GrorResult {
  Eigen::Matrix4d T_target_source = Eigen::Matrix4d::Identity();
  bool found = false;
  std::size_t correspondences = 0;
  std::size_t kept = 0;            ///< after top-K
  std::size_t clique = 0;          ///< size of the consistent subset that seeded the pose
  std::size_t inliers = 0;         ///< over all correspondences, after refinement
  std::size_t max_reliability = 0;
  std::string reason;              ///< when not found
};

/// The rigid transform (least squares, Kabsch/Umeyama without scale) mapping `src` onto `dst`.
Eigen::Matrix4d rigid_fit(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst);

/// Selects inliers among `c` and estimates the pose. Threading: parallel over nodes.
GrorResult gror(const std::vector<Correspondence>& c, const GrorOptions& opts = {});

}  // namespace sscreg::coarse
