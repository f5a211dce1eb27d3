#pragma once
/// \file Keypoints and descriptors for coarse registration [3.3]: ISS keypoints (Zhong 2009)
/// and FPFH descriptors (Rusu et al. 2009), both on a cloud at the coarse working
/// resolution. Our FPFH is sign-free: normals from a PCA have no reliable orientation on
/// facades seen from either side (and a drive and its reference see them from different
/// sensors), so the three Darboux-frame angles are folded to be invariant under flipping
/// either normal: |alpha|, |phi| and theta = atan2(|w.n_t|, |u.n_t|) in [0, pi/2].

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "core/fine/kdtree.hpp"

namespace sscreg::coarse {

struct IssOptions {
  double salient_radius_m = 1.0;   ///< neighbourhood of the scatter matrix (a radius)
  double non_max_radius_m = 0.8;   ///< non-maximum suppression of the saliency (a radius)
  double gamma21 = 0.975;          ///< keep when lambda2/lambda1 < gamma21 ...
  double gamma32 = 0.975;          ///< ... and lambda3/lambda2 < gamma32 (eigenvalues descending)
  double min_l3_ratio = 0.01;      ///< lambda3/lambda1 at least this: flat neighbourhoods are never salient
  int min_neighbors = 5;           ///< within the salient radius
  std::size_t max_keypoints = 5000;  ///< the most salient are kept
};

/// ISS keypoints of `points` (indices, most salient first). Threading: parallel over points.
std::vector<std::uint32_t> iss_keypoints(const std::vector<Eigen::Vector3f>& points, const fine::KdTree& tree,
                                         const IssOptions& opts = {});

constexpr int kFpfhBins = 11;
using Fpfh = std::array<float, 3 * kFpfhBins>;

/// FPFH descriptors of the points `at` (indices into `points`) from neighbours within
/// `radius_m` (a radius), using unit `normals` (any sign). Each descriptor sums to 300
/// (three histograms of 100). Points with fewer than 3 neighbours get an all-zero descriptor.
/// Threading: parallel over points.
std::vector<Fpfh> fpfh(const std::vector<Eigen::Vector3f>& points, const std::vector<Eigen::Vector3f>& normals,
                       const fine::KdTree& tree, const std::vector<std::uint32_t>& at, double radius_m);

/// For each descriptor in `a`, the index of its nearest descriptor in `b` (L2) and the
/// squared distance. Threading: parallel over `a`.
void nearest_descriptors(const std::vector<Fpfh>& a, const std::vector<Fpfh>& b, std::vector<std::uint32_t>& index,
                         std::vector<float>& sq_dist);

}  // namespace sscreg::coarse
