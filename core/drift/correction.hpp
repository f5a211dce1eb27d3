#pragma once
/// \file Applying per-fragment corrections to a drive [4.5]: piecewise (each point by its
/// fragment's transform) or smooth (the transform interpolated in time between fragment
/// centres: rotation by slerp, translation linearly), so the corrected cloud has no steps at
/// fragment boundaries. All interpolation happens in a local frame near the data: blending
/// absolute transforms at UTM magnitudes (|p| ~ 5e6 m) turns milliradian rotation
/// differences into metre errors.

#include <vector>

#include <Eigen/Core>

#include "core/cloud/cloud.hpp"

namespace sscreg::drift {

/// (1 - w) a + w b on SE(3) as slerp(R) and lerp(t), both transforms in the same local frame.
Eigen::Matrix4d interpolate(const Eigen::Matrix4d& a, const Eigen::Matrix4d& b, double w);

enum class ApplyMode { kPiecewise, kSmooth };

/// Threading: immutable after construction; apply() from any thread.
class Correction {
 public:
  /// Fragments k = 0..n-1 covering [begin_k, end_k) in time, with their absolute transforms
  /// (source absolute -> reference absolute). `frame` is a local origin near the data.
  Correction(std::vector<double> begin, std::vector<double> end, const std::vector<Eigen::Matrix4d>& T_abs,
             const Eigen::Vector3d& frame, ApplyMode mode);

  /// The fragment holding time t.
  std::size_t fragment_of(double t) const;
  /// The transform at time t, in the local frame.
  Eigen::Matrix4d local_at(double t) const;
  /// Corrects a batch in place (needs GPS time).
  void apply(cloud::Cloud& batch) const;

 private:
  std::vector<double> begin_, end_, centre_;
  std::vector<Eigen::Matrix4d> T_local_;
  Eigen::Vector3d frame_;
  ApplyMode mode_;
};

}  // namespace sscreg::drift
