#pragma once
/// \file The simulator's drift: a smooth, time-varying rigid error of the platform pose,
/// applied about the platform position. Its parameters are written to truth.json so the
/// error of every recorded point can be recomputed exactly.

#include <array>
#include <cstdint>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

namespace sscreg::sim {

/// Six components (tx, ty, tz in m; rx, ry, rz in rad), each
///   amp * (1 - exp(-tau / grow_s)) * (w_sin1 sin(2 pi tau / P1 + phi1) + w_sin2 sin(2 pi tau / P2 + phi2) + w_lin tau / T)
/// with tau = t - t_start; after `t_reset` a share `reset_ratio` of the value reached then
/// is removed, blended in over `reset_blend_s` (a loop closure after the U-turn).
struct DriftModel {
  double t_start = 0.0;
  double duration = 1.0;       ///< T, s
  double grow_s = 20.0;
  double t_reset = 1e300;
  double reset_ratio = 0.0;
  double reset_blend_s = 5.0;
  std::array<double, 6> amp{};
  std::array<double, 6> w_sin1{}, w_sin2{}, w_lin{};
  std::array<double, 6> period1{}, period2{}, phase1{}, phase2{};
  /// A constant error of the translation from the start on (tx, ty, tz, m), e.g. a GNSS bias;
  /// the drift grows on top of it and the reset leaves it.
  std::array<double, 3> offset{};

  /// Random smooth drift for [t_start, t_start + duration]: translations up to about
  /// `max_translation_m` per axis, rotations up to about `max_rotation_deg`.
  static DriftModel random(std::uint64_t seed, double t_start, double duration, double max_translation_m,
                           double max_rotation_deg, double t_reset, double reset_ratio);

  /// (tx, ty, tz, rx, ry, rz) at time t.
  Eigen::Matrix<double, 6, 1> at(double t) const;
  /// The error as a rotation and translation: recorded = c + t_err + R_err (true - c).
  void error(double t, Eigen::Matrix3d& R, Eigen::Vector3d& t_err) const;
  /// Recorded position of a true point p seen from platform position c at time t.
  Eigen::Vector3d apply(const Eigen::Vector3d& p, const Eigen::Vector3d& c, double t) const;
  /// True position of a recorded point (exact inverse of apply).
  Eigen::Vector3d invert(const Eigen::Vector3d& recorded, const Eigen::Vector3d& c, double t) const;

  nlohmann::json to_json() const;
  static DriftModel from_json(const nlohmann::json& j);
};

/// Rotation from small angles (rx about x, then ry, then rz): R = Rz Ry Rx.
Eigen::Matrix3d rotation_rpy(double rx, double ry, double rz);

}  // namespace sscreg::sim
