#pragma once
/// \file The static-structure filter [3.1]: keeps buildings and ground, drops dynamic
/// objects and vegetation. The paper classifies with RandLA-Net; we cannot ship its weights,
/// so: ASPRS classes when the file has them (preferred), else geometry — points with no
/// reference surface near them (cars, pedestrians: not in the reference) and points whose
/// neighbourhood is volumetric scatter (foliage).

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "core/cloud/cloud.hpp"
#include "core/fine/kdtree.hpp"

namespace sscreg::preprocess {

struct StaticFilterOptions {
  /// A point farther than this from every reference point is not part of the static scene
  /// (the drive is georeferenced to within decimetres).
  double max_reference_distance_m = 0.5;
  /// Scattering lambda_min / lambda_max of the k-neighbourhood above this is foliage.
  double max_scattering = 0.15;
  int neighbors = 20;
  /// Eigen-features on a copy thinned to this voxel, mapped back: at 20 cm (k = 20: about
  /// 0.5 m across) a window reveal or a facade's corner stays a surface while a crown does not;
  /// at 10 cm the filter took 31 % of a street's building points
  /// (docs/BENCHMARKS.md "The static-structure filter against the truth").
  double thinning_voxel_m = 0.2;
};

struct StaticFilterStats {
  std::size_t input = 0, kept = 0, far_from_reference = 0, scattered = 0, by_class = 0;
};

/// ASPRS classes kept as static: unclassified 0/1, ground 2, building 6, road 11.
bool static_asprs_class(std::uint8_t c);

/// Mask (true = static) over `points` (local frame of the reference tree's points).
std::vector<bool> geometric_static_mask(const std::vector<Eigen::Vector3f>& points, const fine::KdTree& reference,
                                        const StaticFilterOptions& opts, StaticFilterStats* stats = nullptr);

}  // namespace sscreg::preprocess
