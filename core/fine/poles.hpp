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
  double cell_m = 0.1;              ///< the cells of the horizontal slices the clusters are found in
  double slice_m = 0.5;             ///< the slices' height
  double max_footprint_m = 0.35;    ///< a cluster (both clouds) fits in this square ...
  double clearance_m = 0.3;         ///< ... with nothing else of the slice this close round it
  std::size_t min_slice_points = 6;  ///< and at least this many points (both clouds)
  double min_height_m = 2.0;        ///< clusters stacked slice on slice this high make a pole (a trunk ends in its crown)
  double max_normal_z = 0.5;        ///< points with normals steeper than this (ground, roofs) are left out
  double min_radius_m = 0.03, max_radius_m = 0.25;
  double max_rms_m = 0.01;          ///< of the circle fit, per cloud
  std::size_t min_cloud_points = 20;  ///< per cloud and pole
  /// The two clouds' axes further apart than this are two different objects (after the fine fit
  /// the clouds agree to centimetres): a sign beside a pole, a trunk the drive filtered away.
  double max_offset_m = 0.05;
};

/// One pole: its axis where each cloud puts it (xy, same frame), the shared radius.
struct Pole {
  Eigen::Vector2d source_centre = Eigen::Vector2d::Zero();
  Eigen::Vector2d target_centre = Eigen::Vector2d::Zero();
  double radius = 0.0;
  double rms_m = 0.0;
  std::size_t source_points = 0, target_points = 0;
  double time = 0.0;  ///< mean time of the source points (0 without source times)
  double height_m = 0.0;  ///< of the column it was found in
};

/// The poles both clouds see. The points not facing up or down are cut into horizontal slices
/// of cells; in each slice, a cluster of touching cells no wider than the footprint, with
/// nothing else of the slice within the clearance round it, is one slice of an upright; such
/// clusters stacked at least min_height_m high are a pole. Per pole one circle of a shared
/// radius and a centre per cloud, fitted to the points' x, y by Gauss-Newton; kept when the
/// radius, the fit and the two centres' distance are plausible. Normals unit, sign arbitrary,
/// zero when unknown. `source_times`, when given (one per source point), gives each pole the
/// mean time it was seen at.
std::vector<Pole> find_poles(const std::vector<Eigen::Vector3f>& source, const std::vector<Eigen::Vector3f>& source_normals,
                             const std::vector<Eigen::Vector3f>& target, const std::vector<Eigen::Vector3f>& target_normals,
                             const PoleOptions& opts = {}, const std::vector<double>* source_times = nullptr);

/// Offsets measured at poles seen at `times`, as a line in time: the slope (with_slope) by
/// Theil-Sen, the median of the slopes between pairs of poles seen at least min_gap_s apart
/// (when at least n - 1 pairs are); the level, at t_ref, the median of the offsets less the
/// slope; mad the median absolute deviation about the line. Without a slope: their median.
struct OffsetLine {
  double level = 0.0, slope = 0.0, mad = 0.0;
};
OffsetLine fit_offset_line(const std::vector<double>& offsets, const std::vector<double>& times, double t_ref, bool with_slope,
                           double min_gap_s);

/// The same offsets as a parabola in time, offset = level + slope (t - t_ref) + curve (t - t_ref)^2,
/// for a drift that bends within the fragment: the curvature the median of those of the
/// parabolas through every three poles seen at least min_gap_s apart from each other (none: a
/// line, curve 0), then the line through the offsets less the curvature's part
/// (fit_offset_line). mad about the parabola.
struct OffsetCurve {
  double level = 0.0, slope = 0.0, curve = 0.0, mad = 0.0;
};
OffsetCurve fit_offset_curve(const std::vector<double>& offsets, const std::vector<double>& times, double t_ref, double min_gap_s);

/// The share of the recorded points (working points at `times`, each standing for `counts`)
/// recorded within reach_s of one of pole_times.
double time_coverage(std::vector<double> pole_times, const std::vector<double>& times, const std::vector<std::uint32_t>& counts,
                     double reach_s);

}  // namespace sscreg::fine
