#pragma once
/// \file Stable patches and per-fragment quality [4.2]: about 1 m^2 planar patches present in
/// both the registered fragment and the reference, on three mutually orthogonal kinds of
/// surface, and the M3C2 distance at each.
///
/// Axes (the street direction s comes from the fragment: its trajectory, else the main
/// horizontal axis of its points; a = up x s):
///  - X: facades along the street (normal ~ +-a): they measure the across-street error;
///  - Y: facades across the street, e.g. at side streets (normal ~ +-s): along-street error;
///  - Z: ground (normal ~ up): height error.

#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "core/quality/m3c2.hpp"

namespace sscreg::quality {

enum class PatchAxis { kX = 0, kY = 1, kZ = 2 };
const char* axis_name(PatchAxis a);

struct StablePatchOptions {
  double patch_radius_m = 0.56;      ///< 1 m^2 disc
  std::size_t per_axis = 20;         ///< patches kept per axis, spread over the fragment
  double candidate_spacing_m = 1.0;  ///< candidate centres: fragment voxel centroids at this size
  double max_roughness_m = 0.01;     ///< RMS off the plane (reference), else rough
  double min_coverage = 0.6;         ///< in-plane variances >= this x that of a full disc, else partial
  double axis_tolerance_deg = 15.0;  ///< normal within this of its axis
  std::size_t min_points = 20;       ///< per cloud on the disc
  std::size_t min_per_axis = 5;      ///< fewer: the report says the axis is short of patches
};

struct StablePatch {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();  ///< local frame, on the reference plane
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();
  PatchAxis axis = PatchAxis::kZ;
  double roughness_m = 0.0;
};

/// Patches of `fragment` (registered) that the reference also holds. `street` is the unit
/// horizontal street direction. Deterministic. Threading: parallel over candidates.
std::vector<StablePatch> select_stable_patches(const IndexedCloud& fragment, const IndexedCloud& reference,
                                               const Eigen::Vector3d& street, const StablePatchOptions& opts = {});

/// The main horizontal direction of `points` (PCA of x, y), unit.
Eigen::Vector3d main_horizontal_direction(const std::vector<Eigen::Vector3f>& points);

struct QualityOptions {
  StablePatchOptions patches;
  M3c2Options m3c2;
  /// Mean |M3C2| above this: the fragment fits badly. (The share of patches beyond their
  /// LoD95 is reported but not used: on dense clouds a few millimetres are significant.)
  /// 1 cm: the accuracy the paper reports for registered fragments (mean < 0.01 m).
  double bad_mean_abs_m = 0.01;
};

/// Per-fragment quality: patches with their M3C2, per-axis and overall means, LoD95 share,
/// warnings, and a verdict. `origin` turns patch centres into absolute coordinates.
nlohmann::json fragment_quality(const IndexedCloud& fragment, const IndexedCloud& reference, const Eigen::Vector3d& street,
                                const Eigen::Vector3d& origin, const QualityOptions& opts = {});

}  // namespace sscreg::quality
