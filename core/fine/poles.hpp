#pragma once
/// \file Poles as explicit features: street lights, sign posts and the like, seen by both clouds.
/// A fragment held along the street only by window reveals and edges is off along it by
/// centimetres whichever reference points exist (docs/BENCHMARKS.md, "The fits creep"); a pole's
/// axis, fitted as a circle to each cloud's points, is a point both clouds agree on to about a
/// millimetre, and says how far.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace sscreg::fine {

struct PoleOptions {
  double voxel_size_m = 1.0;        ///< the joint voxels the poles are found in
  std::size_t min_points = 40;      ///< per voxel, both clouds together, both present
  double max_footprint_m = 0.35;    ///< both clouds' points of a pole voxel fit in this square
  int min_voxels = 3;               ///< a pole stands in a column of at least this many (a trunk ends in its crown)
  double min_radius_m = 0.03, max_radius_m = 0.25;
  double max_rms_m = 0.01;          ///< of the circle fit, per cloud
  std::size_t min_cloud_points = 20;  ///< per cloud and pole
};

/// One pole: its axis where each cloud puts it (xy, same frame), the shared radius.
struct Pole {
  Eigen::Vector2d source_centre = Eigen::Vector2d::Zero();
  Eigen::Vector2d target_centre = Eigen::Vector2d::Zero();
  double radius = 0.0;
  double rms_m = 0.0;
  std::size_t source_points = 0, target_points = 0;
};

/// The poles both clouds see: joint voxels whose normals lie round a vertical axis (the smallest
/// eigenvector of the mean n n^T vertical, its eigenvalue near zero, the others not one plane),
/// whose points of both clouds fit in a small footprint, in a column of at least min_voxels;
/// per column one circle of a shared radius and a centre per cloud, fitted to the points'
/// x, y by Gauss-Newton. Normals unit, sign arbitrary, zero when unknown.
std::vector<Pole> find_poles(const std::vector<Eigen::Vector3f>& source, const std::vector<Eigen::Vector3f>& source_normals,
                             const std::vector<Eigen::Vector3f>& target, const std::vector<Eigen::Vector3f>& target_normals,
                             const PoleOptions& opts = {});

}  // namespace sscreg::fine
