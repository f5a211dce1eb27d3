#pragma once
/// \file PV-GICP [3.4]: planar voxel selection on the joint AABB of a fragment and its
/// reference crop, then our GICP on the planar points only. Also runs on all points (plain
/// GICP) for comparison.

#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/fine/gicp.hpp"
#include "core/fine/planar_voxels.hpp"
#include "core/fine/poles.hpp"

namespace sscreg::fine {

/// A span of GPS time whose points carry no information along `direction` (a unit vector in the
/// source's frame, turned with the pose): a drifting fit drops that component of their factors.
struct BlindSpan {
  double t_begin = 0.0, t_end = 0.0;
  Eigen::Vector3f direction = Eigen::Vector3f::Zero();
};

struct PvGicpOptions {
  double source_voxel_m = 0.05;   ///< working resolution of the fragment (centroids)
  double target_margin_m = 2.0;   ///< reference crop: fragment AABB grown by this
  int normal_neighbors = 20;
  bool planar_only = true;        ///< false: plain GICP on all points
  /// The fragment's motion model. kLinear (with source times): a pose drifting linearly in
  /// time across the fragment (gicp_drifting), reported as the best rigid transform of the
  /// fragment's working points it corrects, each weighted by the recorded points behind it;
  /// kRigid, or no times: one rigid pose (the paper).
  enum class Motion { kRigid, kLinear };
  Motion motion = Motion::kLinear;
  double rate_prior = 1e-8;       ///< ridge on the drift rate (gicp_drifting): a numerical safeguard only
  /// A single rate is a fair model of an INS drift over up to about 30 s (drift varies over
  /// periods of tens of seconds); a longer fragment drifts on knots (the pipeline's
  /// long_knot_s), or stays rigid.
  double max_drift_span_s = 35.0;
  /// A fragment that holds a stop between moving parts (fragment::Fragment::holds_stop) is
  /// fitted twice when stop_drift_order > 1: as any other, and on its points without trees and
  /// cars (the geometric static filter, on this fragment) with a drift of that order in time
  /// (2 a curve, 3 a cubic: DriftingPose::curve, cubic). Standing, the scanner sees little
  /// along the street but records trees and cars for many seconds; its drift there is
  /// interpolated between the moving parts, and over a 20 s stop the drift bends. The second
  /// fit is kept when it drifts on its curve and a check says it is the better one (the pipeline
  /// chooses; pv_gicp fits `drift_order`):
  /// - stop_poles_choose: the poles both fits see lie closer to the reference's, their offsets'
  ///   RMS lower by at least stop_pole_gain of the first's;
  /// - stop_ends_choose: it meets its neighbours' fits more closely where their times join (the
  ///   drift is continuous; RMS over the points recorded within 1 s of each join).
  /// Either check suffices; with both off, a refit that drifts is always kept. Over the 19 stop
  /// fragments of street and coarse seeds 1-11 the refit was the better fit 15 times; the poles
  /// chose right 11 times, the ends 13, either of them 14, and always keeping the refit would
  /// put coarse seed 7 57 mm off instead of 17 (docs/BENCHMARKS.md "Which fit a stop keeps").
  int stop_drift_order = 3;
  /// With stop_drift_order 3, the stop's fragment is also refitted with a drift one order lower
  /// (a quadratic: better conditioned where the cubic swings over the stop, e.g. a 40 s fragment);
  /// of the refits the checks admit, the one that meets its neighbours' fits more closely is
  /// kept. Over the 19 stop fragments of street and coarse seeds 1-11 the worst kept fit goes
  /// from 15.0 to 6.6 mm on seed 11 (docs/BENCHMARKS.md "A stop refitted on a quadratic too").
  bool stop_refit_lower_order = true;
  /// Information (m^-2) of each anchor of a stop's anchored refit; 0: no such refit. With it,
  /// once every fragment has its first fit, a stop's fragment is refitted once more (its points
  /// without trees and cars, a drift of stop_drift_order) with its ends held where its neighbours'
  /// first fits put the points recorded within 1 s of their joins (a few thousand per join), and
  /// that refit replaces the fit chosen above (the first or a refit) when the poles both see lie
  /// closer to the reference's by stop_pole_gain. Over the 19 stop fragments of street and coarse
  /// seeds 1-11 it is kept on 12, each better than the fit it replaces (coarse seed 7 16.9 -> 9.1 mm,
  /// street seed 4 4.98 -> 0.45), and refused on 7 (docs/BENCHMARKS.md "A stop held to its neighbours").
  /// 10 since the refits run on knots (stop_knot_s): the neighbours' seconds in the fit hold its
  /// ends, and 1000 tied them to the neighbours' linear fits, millimetres off there (street seed
  /// 7: 5.8 mm at the join); on coarse seed 7 1000 leaves 3.4 mm above the floor, 10 1.1 mm.
  double stop_anchor_weight = 10.0;
  bool stop_poles_choose = true;
  bool stop_ends_choose = true;
  double stop_pole_gain = 0.2;
  /// With stop_anchor_weight: the anchored refit of a stop held at both ends (fitted neighbours
  /// on both sides) replaces the fit the checks chose whenever it is made (true, the default), or
  /// only when the poles both see lie closer to the reference's by stop_pole_gain (false: the
  /// nineteenth session's rule; and always for a stop held at one end only, whose other end is
  /// free: the tiny drive's stop opens it, and kept it would be 23 mm above its floor against the
  /// first fit's 11.7). With true, a stop's fragment between two neighbours is refitted unanchored
  /// (cubic, quadratic) only when it cannot be held. On the 29 stops of street and coarse seeds
  /// 1-16 (with stop_neighbour_window_s 2) the sum of their excess falls 68.1 -> 56.2 mm and the
  /// worst 9.1 -> 6.3 mm; well-fitted stops get worse (street seed 4 0.45 -> 3.53 mm), the pooled
  /// p90 by 0.1-0.2 mm (docs/BENCHMARKS.md, "A stop fitted through its neighbours' seconds").
  bool stop_anchored_always = true;
  /// The anchors: the neighbours' points recorded within 1 s of each join, held where the
  /// neighbours' fits put them (true: there those fits interpolate their own data), or the
  /// stop's own points there (false, the default: the neighbours' fits extrapolated into the
  /// stop). The neighbours' side was worse on seeds 12-16 (coarse 15: 10.0 mm against 1.35).
  bool stop_anchor_neighbour_side = false;
  /// A stop's refits treat the points recorded while the platform stood (fragment::Stand) as
  /// blind along its heading: standing, a profiler rescans the same lines, and the few surfaces
  /// that face along the street there (window reveals, a pole) pull the drift along it by
  /// centimetres (on coarse seed 7 its middle is 29 mm off the truth along the street, 0.3 mm
  /// across). The drift along the street over a stand is then the curve's interpolation between
  /// the moving seconds either side of it; across it and up, and the rotations, the stand's own
  /// records still fit it. With a cubic it helped as many stops as it hurt (the cubic over the
  /// whole span could not follow the moving seconds); on knots (stop_knot_s) it is the default
  /// (docs/BENCHMARKS.md, "A stand blind along its heading", "A stop's drift on knots").
  bool stop_blind_heading = true;
  /// Drifting fits: with drift_knot_s > 0 the drift is piecewise linear in time, a knot every
  /// drift_knot_s seconds, smoothed by drift_knot_smoothing (gicp_drifting_knots) instead of a
  /// polynomial of drift_order (a stop's refits with fine.stop_knot_s).
  double drift_knot_s = 0.0;
  double drift_knot_smoothing = 1e-6;
  /// A stop's refits on knots every this many seconds (0: the polynomial of stop_drift_order, and
  /// its lower-order refit), smoothed by stop_knot_smoothing. On the 44 street and coarse drives
  /// (with stop_neighbour_window_s 4, stop_blind_heading, stop_anchor_weight 10) the 41 stops'
  /// excess sums to a third of the cubic's, and the worst falls 6.28 -> 3.13 mm (docs/BENCHMARKS.md,
  /// "A stop's drift on knots").
  double stop_knot_s = 2.0;
  double stop_knot_smoothing = 1e-6;
  /// A fragment longer than max_drift_span_s (a long stand: SSC grows a fragment while the
  /// standing scanner rescans one profile), or one without a stand longer than long_from_s,
  /// drifts on knots every this many seconds, smoothed by stop_knot_smoothing, and is
  /// summarised by the rigid transform of its recorded points (0: the first stays rigid, fitted
  /// on its voxels, where the stand's millions of points weigh as much as the few seconds of
  /// moving ones; the second drifts at one rate). With long_static_filter it is fitted on its points
  /// without trees and cars (the geometric static filter, when the drive is not filtered as a
  /// whole): standing, the scanner records them for a minute, and they pulled the fit along the
  /// street by 3-4 cm on street seed 1's stands. With long_blind_heading its stands are blind
  /// along their headings, as a stop's refits; off, because a stand with one moving side has
  /// its drift along the street extrapolated from that side by the knots, 23 cm off on one stand
  /// drive (docs/BENCHMARKS.md, "A long stand on knots").
  double long_knot_s = 2.0;
  /// The pipeline fits a fragment without a stand longer than this on knots as above
  /// (long_knot_s > 0). SSC grows a fragment beyond its 10 s frame where one frame sees too
  /// little: through a U-turn, where the drift jumps at a loop closure, or a sparse stretch;
  /// over such 20-30 s one rate misses the drift's bends (the corrected cloud's RMS over the 44
  /// street and coarse drives 6.64 -> 5.01 mm). One with a stand keeps its rate up to
  /// max_drift_span_s: on knots its drift along the street over the stand follows one side
  /// only (docs/BENCHMARKS.md, "A grown fragment on knots").
  double long_from_s = 15.0;
  bool long_static_filter = true;
  bool long_blind_heading = false;
  /// Drifting fits: the points recorded within these spans carry no information along their
  /// directions (a stop's refits with stop_blind_heading: the stands, along their headings).
  std::vector<BlindSpan> blind;
  /// A stop's refits also fit the points its neighbours recorded within this many seconds of
  /// each join (0: the stop's own points only): the drift there, where the platform moved, is
  /// seen in the data, and the curve must pass through it. The stop's transform stays the rigid
  /// summary of its own time span (summary_from_s .. summary_to_s). With a cubic 1 and 5 s were
  /// worse than 2; on knots 4 s, which give the curve the moving seconds around the stop.
  double stop_neighbour_window_s = 4.0;
  /// The rigid summary of a drifting fit over the working points recorded in [summary_from_s,
  /// summary_to_s) (GPS s; NaN: all of them): a fit on more than one fragment's points,
  /// summarised for one of them.
  double summary_from_s = std::numeric_limits<double>::quiet_NaN();
  double summary_to_s = std::numeric_limits<double>::quiet_NaN();
  int drift_order = 1;
  /// Nor does a fragment whose shift is barely constrained in some direction (translation
  /// information ratio at its centroid below this; the report's `weak_translation`): a rate
  /// there follows the reference's sampling rather than the drift.
  double min_information_for_drift = 0.003;
  /// The drifting fit and the fragment's summary use the working points cut per voxel and
  /// time slice of this many seconds (0: one point per voxel): where the platform stands, a
  /// voxel is scanned for many seconds, and merging those points into one at their mean time
  /// would hide the drift over the stop.
  double drift_time_slice_s = 2.0;
  /// The planar voxels are chosen where the initial pose puts the fragment; with this, once the
  /// rigid fit has settled they are chosen again where it put it, and the fit resumes on them
  /// (a start some centimetres off moves points across voxel boundaries, flips voxels, and the
  /// fit then settles millimetres away along weakly constrained directions).
  bool reselect_at_fit = true;
  PlanarVoxelOptions voxels;
  /// After the fit, the poles both clouds see (find_poles, at the fitted pose, each working
  /// point placed at its own time when the pose drifts) correct the fit's weakest horizontal
  /// direction by the median of their axes' offsets along it, when at least `min_poles` agree.
  bool poles = true;
  PoleOptions pole;
  std::size_t min_poles = 3;
  double max_pole_spread_m = 0.01;  ///< the offsets' median absolute deviation (about their line) above this: no correction
  /// With a drifting pose the offsets are fitted by a line in time (the drift rate's error
  /// along the direction) from the pairs of poles seen at least this far apart.
  double min_pole_time_gap_s = 1.0;
  /// ... and only when the poles were seen over at least this share of the fragment's time span.
  double min_pole_time_cover = 0.5;
  /// With times, the poles correct the fit only when at least min_pole_coverage of its recorded
  /// points were recorded within pole_time_reach_s of a pole (not over a stop between them).
  double pole_time_reach_s = 2.0;
  double min_pole_coverage = 0.5;
  /// The poles correct across the weakest direction as well (horizontal, perpendicular to it).
  bool pole_across = true;
  /// When the offsets lie within max_pole_spread_m about parabolas in time (fit_offset_curve; at
  /// least min_poles_for_curve poles over the span min_pole_time_cover asks) and scatter about
  /// their lines beyond it, or by more than half of it and at least twice as much as about the
  /// parabolas, the drifting pose bends by them (DriftingPose::curve).
  bool pole_curve = true;
  std::size_t min_poles_for_curve = 6;
  CovarianceOptions covariance;
  GicpOptions gicp;
};

struct PvGicpResult {
  GicpResult gicp;                ///< T_target_source in the shared local frame
  PlanarVoxelResult voxels;        ///< the selection GICP ended on
  /// The selection at the initial pose (source points), and with reselect_at_fit how many
  /// source points the selection at the fitted pose added or dropped (0: the same voxels).
  std::size_t initial_selection_points = 0;
  std::size_t reselection_changed_points = 0;
  std::size_t source_points = 0;  ///< used by GICP
  std::size_t target_points = 0;
  double seconds_selection = 0.0;
  double seconds_gicp = 0.0;
  /// With Motion::kLinear: the drifting pose (tau = -1 .. 1 over [t_mid - half, t_mid + half]).
  bool drifting = false;
  int drift_order = 1;  ///< of the fitted drift (PvGicpOptions::drift_order)
  Eigen::Matrix3d curve_covariance = Eigen::Matrix3d::Zero();  ///< DriftingGicpResult::curve_covariance
  DriftingPose drift;
  double t_mid = 0.0, half_duration_s = 0.0;
  Eigen::Vector3d drift_centre = Eigen::Vector3d::Zero();  ///< the working points' centroid (local)
  int drift_iterations = 0;
  /// The drifting fit's working points within a blind span (PvGicpOptions::blind).
  std::size_t blind_points = 0;
  double rate_information_ratio = 0.0;
  double translation_information_ratio = 0.0;  ///< of the rigid fit, at the selection's centroid
  std::string motion_note;  ///< why a fragment with times stayed rigid
  /// The pole correction (PvGicpOptions::poles): the poles found, each one's axis offset
  /// (reference minus fragment) along `pole_direction`; whether it was applied, how far it moved
  /// the fragment's centre along that direction and across it, and the drift rates it changed
  /// (drifting only). Not applied: see the note.
  std::vector<Pole> poles;
  std::vector<double> pole_offsets_m;
  Eigen::Vector3d pole_direction = Eigen::Vector3d::Zero();
  bool pole_applied = false;
  double pole_shift_m = 0.0, pole_across_shift_m = 0.0;
  double pole_rate_m_per_s = 0.0, pole_across_rate_m_per_s = 0.0;
  double pole_curve_m_per_s2 = 0.0, pole_across_curve_m_per_s2 = 0.0;  ///< PvGicpOptions::pole_curve (0: lines)
  double pole_coverage = 0.0;  ///< share of the points recorded within pole_time_reach_s of a pole (with times)
  std::string pole_note;
};

/// Where a neighbouring fit puts a source point recorded at `time` (local frame), held there with
/// the information `weight` (m^-2): a DriftAnchor of the drifting fit.
struct PoseAnchor {
  Eigen::Vector3f point = Eigen::Vector3f::Zero();
  double time = 0.0;
  Eigen::Vector3d target = Eigen::Vector3d::Zero();
  double weight = 0.0;
};

/// Registers `source` to `target` (same local frame; target normals precomputed, e.g. by
/// the reference index, and its covariances too when `target_covariances` is given) from
/// `initial`. `source_times` (GPS time per source point) enable the linear motion model.
/// `target_tree` (over `target`, with `target_covariances`): the reference index's own tree,
/// searched for the chosen target points instead of a tree built for them.
/// `prepared`: what a fit derives from the source alone (its working points, their time slices,
/// normals and covariances), filled by the first call that gets it and reused by later calls on
/// the same source and times (a stop's refits): the same result, without the work. It remembers
/// the settings it was made with and is made again when they differ.
struct PvGicpPrepared;
PvGicpResult pv_gicp(const std::vector<Eigen::Vector3f>& source, const std::vector<Eigen::Vector3f>& target,
                     const std::vector<Eigen::Vector3f>& target_normals, const Eigen::Matrix4d& initial,
                     const PvGicpOptions& opts = {}, const std::vector<Eigen::Matrix3f>* target_covariances = nullptr,
                     const std::vector<double>* source_times = nullptr, const KdTree* target_tree = nullptr,
                     const std::vector<PoseAnchor>* anchors = nullptr, std::shared_ptr<PvGicpPrepared>* prepared = nullptr);

}  // namespace sscreg::fine
