#pragma once
/// \file Applying per-fragment corrections to a drive [4.5]: piecewise (each point by its
/// fragment's transform) or smooth (the transform interpolated in time between fragment
/// centres: rotation by slerp, translation linearly), so the corrected cloud has no steps at
/// fragment boundaries. All interpolation happens in a local frame near the data: blending
/// absolute transforms at UTM magnitudes (|p| ~ 5e6 m) turns milliradian rotation
/// differences into metre errors.

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/cloud/cloud.hpp"

namespace sscreg::drift {

/// (1 - w) a + w b on SE(3) as slerp(R) and lerp(t), both transforms in the same local frame.
Eigen::Matrix4d interpolate(const Eigen::Matrix4d& a, const Eigen::Matrix4d& b, double w);

/// kPiecewise: each point by its fragment's transform. kSmooth: the transforms interpolated in
/// time between fragment centres. kDrift: each point by its fragment's fitted pose at its own
/// time (the drifting fit's, PoseInTime; the smooth correction where it has none), blended with
/// the neighbour's over the last and first blend_s of a fragment, so the drift within a
/// fragment is followed and no step is left.
enum class ApplyMode { kPiecewise, kSmooth, kDrift };

/// "piecewise" | "smooth" | "drift"; and back (nullopt for any other name).
const char* apply_mode_name(ApplyMode m);
std::optional<ApplyMode> apply_mode_from(const std::string& name);

/// Fragment k's pose at time t, in the correction's local frame (kDrift); nullopt for a fragment
/// without one (a rigid fit), which then takes the smooth correction.
using PoseInTime = std::function<std::optional<Eigen::Matrix4d>(std::size_t k, double t)>;

/// Threading: immutable after construction; apply() from any thread.
class Correction {
 public:
  /// Fragments k = 0..n-1 covering [begin_k, end_k) in time, with their absolute transforms
  /// (source absolute -> reference absolute); kDrift blends two fragments only where they meet
  /// (end_k = begin_k+1), not across a hole between them (a recording gap). `frame` is a local origin near the data.
  /// kDrift needs `pose_in_time` (without it, kSmooth).
  Correction(std::vector<double> begin, std::vector<double> end, const std::vector<Eigen::Matrix4d>& T_abs,
             const Eigen::Vector3d& frame, ApplyMode mode, PoseInTime pose_in_time = {}, double blend_s = 1.0);

  /// The fragment holding time t.
  std::size_t fragment_of(double t) const;
  /// The transform at time t, in the local frame.
  Eigen::Matrix4d local_at(double t) const;
  /// The same, as every point is corrected: for kDrift and kSmooth read off poses sampled every
  /// kSampleStepS within each fragment and interpolated linearly, without evaluating a drifting
  /// pose per point; exactly local_at for kPiecewise. Off local_at most at a corner of a blend
  /// (its start or end between two samples), by up to a quarter of the blend's rate times a step:
  /// micrometres where neighbouring fits meet within a centimetre.
  Eigen::Matrix<double, 3, 4> point_transform(double t) const;
  /// Corrects a batch in place (needs GPS time), by point_transform.
  void apply(cloud::Cloud& batch) const;

  static constexpr double kSampleStepS = 0.01;

 private:
  Eigen::Matrix4d smooth_at(double t) const;
  Eigen::Matrix4d pose_at(std::size_t k, double t) const;  // kDrift: fragment k's own
  Eigen::Matrix4d in_fragment(std::size_t k, double t) const;  // local_at as if t lay in fragment k

  // Per fragment: poses at first, first + step, ... covering [begin, end] (kDrift, kSmooth).
  struct Samples {
    double first = 0.0;
    std::vector<Eigen::Matrix<double, 3, 4>> poses;
  };
  std::vector<Samples> samples_;

  std::vector<double> begin_, end_, centre_;
  std::vector<Eigen::Matrix4d> T_local_;
  Eigen::Vector3d frame_;
  ApplyMode mode_;
  PoseInTime pose_in_time_;
  double blend_s_;
};

}  // namespace sscreg::drift
