#pragma once
/// \file Fragmentation of a drive [3.2]: initial 10 s GPS-time frames (10 m of trajectory
/// without time), distance validation (append frames while the trajectory is shorter than
/// 10 m), then the Semi-sphere Check (append frames while it fails, up to a maximum). Also
/// the fixed-interval mode of the paper's comparison. Fragments partition the drive's time.

#include <optional>
#include <string>
#include <vector>

#include "core/cloud/cloud.hpp"
#include "core/fragment/ssc.hpp"
#include "core/io/trajectory.hpp"

namespace sscreg::fragment {

struct FragmenterOptions {
  enum class Mode { kSsc, kFixed };
  Mode mode = Mode::kSsc;
  double frame_s = 10.0;          ///< initial frame length, s (paper: 10 s)
  double frame_m = 10.0;          ///< without GPS time: frame length along the drive, m
  double fixed_s = 30.0;          ///< kFixed: fragment length, s (paper's comparison: 30 s)
  double min_length_m = 10.0;     ///< distance validation: trajectory per fragment at least this
  double max_duration_s = 60.0;   ///< SSC stops growing a fragment here
  /// Stops. A frame along which the platform moved less than `stationary_frame_m` is
  /// stationary (0: off, the paper's rule). Standing, a profiler scans one line over and over,
  /// so a fragment that began with a stop would extrapolate its drift across the stop from the
  /// moving part after it. Instead the fragment before takes the stop and the frame the
  /// platform moves off in, while it stays within `max_stop_join_s`; a longer stop is split
  /// in half between the fragments around it.
  double stationary_frame_m = 1.0;
  double max_stop_join_s = 30.0;
  /// Stands (Fragment::stands): the platform moved slower than this (m/s) ...
  double stand_speed_mps = 0.2;
  /// ... for at least this long (s; 0: no stands recorded).
  double min_stand_s = 2.0;
  SscOptions ssc;
};

/// A span of GPS time over which the platform stood (moved slower than
/// FragmenterOptions::stand_speed_mps), and the heading it stood at: the horizontal direction
/// of the last 10 m it travelled before (after, for a drive that opens standing), a unit vector
/// in the drive's frame. Standing, a profiler scans the same lines over and over: its records
/// see the street's cross-section, and nothing of a drift along the street it faces.
struct Stand {
  double t_begin = 0.0, t_end = 0.0;
  Eigen::Vector3f heading = Eigen::Vector3f::Zero();
};

/// One fragment and how it came to be.
struct Fragment {
  double t_begin = 0.0, t_end = 0.0;  ///< [t_begin, t_end) GPS time (or metres along the drive, see by_distance)
  bool by_distance = false;           ///< no GPS time: the key is the distance along the main axis
  std::vector<std::uint32_t> indices; ///< points of the drive in this fragment
  double trajectory_length_m = 0.0;
  int frames = 0;                     ///< initial frames merged
  bool ssc_accepted = false;          ///< kFixed: not checked (false)
  SscResult ssc;                      ///< the last check
  /// Holds a stop with moving frames on both sides (the stop and the frame the platform moves
  /// off in joined here): the drift over the stop can only be interpolated between them.
  bool holds_stop = false;
  /// The stands within [t_begin, t_end), cut to it (by GPS time only).
  std::vector<Stand> stands;
  /// A recording gap (frames without points) follows it, at its end: the next fragment begins
  /// after the gap and the drift is not continuous between them.
  bool ends_at_gap = false;
  std::vector<std::string> log;       ///< why it grew ("distance 6.2 m < 10 m: +1 frame", ...)
};

/// Whether fragment k meets a neighbour on `side` (0: the one before, 1: the one after) with
/// no recording gap between them, where the drift runs on from one into the other.
inline bool meets_neighbour(const std::vector<Fragment>& f, std::size_t k, int side) {
  return side == 0 ? k > 0 && !f[k - 1].ends_at_gap : k + 1 < f.size() && !f[k].ends_at_gap;
}

/// Splits `drive` into fragments. A tail at the end of the drive that fails the SSC with no
/// frames left is merged into the fragment before it (and the merge logged there). With GPS
/// time, no fragment spans a recording gap (a frame without points): the fragment before it
/// ends there (`ends_at_gap`, its span taking the gap's frames), a tail before the gap merges as
/// at the drive's end, and nothing after the gap joins a fragment before it. With GPS time the trajectory, when given, measures the
/// distance travelled, otherwise it is estimated from the points (per 0.5 s centroids).
/// Without GPS time the points are ordered by their position along the cloud's main
/// horizontal axis and framed every `frame_m` (straight streets; a curved drive without
/// time needs its trajectory).
Result<std::vector<Fragment>> fragment_drive(const cloud::Cloud& drive, const io::Trajectory* trajectory,
                                             const FragmenterOptions& opts = {});

}  // namespace sscreg::fragment
