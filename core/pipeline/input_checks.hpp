#pragma once
/// \file Whether a drive's GPS times can cut it, and whether a trajectory file belongs to the
/// drive it came with. An export that writes zeros for the times, or a few points with times
/// from elsewhere, would not fail anywhere either: the drive would become one fragment, or
/// thousands of empty frames. A trajectory in another
/// GPS time convention (week seconds against adjusted standard time, 10^9 s apart) or from
/// another drive would not fail anywhere: the fragmenter would measure no distance travelled and
/// cut the drive into one fragment. So its times and places are checked against the drive's.

#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "core/base/status.hpp"
#include "core/cloud/cloud.hpp"
#include "core/io/trajectory.hpp"

namespace sscreg::pipeline {

/// How `traj` (in the frame of the drive's points) covers the drive: `time_coverage`, the share
/// of the drive's time span [t0, t1] the trajectory's times cover; `near_share`, of the poses in
/// that span (sampled every second), the share within `max_offset_m` of the drive's bounding
/// box, horizontally. Both in the report (`summary.trajectory`).
struct TrajectoryFit {
  double drive_t0 = 0, drive_t1 = 0, traj_t0 = 0, traj_t1 = 0;
  double time_coverage = 0.0;
  double near_share = 0.0;
  nlohmann::json to_json() const;
};
TrajectoryFit trajectory_fit(const io::Trajectory& traj, const std::vector<double>& times, const cloud::Box& drive_box,
                             double max_offset_m = 100.0);

/// OK when the drive's times advance (they span more than 0.01 s) and form one run, without a
/// gap of more than an hour; otherwise an error naming `file`, the runs (their points and time
/// ranges) and what is expected. Fragments cut the drive by recording time: it needs the points'
/// GPS times, of one drive.
Status check_drive_times(const std::string& file, const std::vector<double>& times);

/// The same refusal of times that do not advance, from a file's first points only (a first look
/// before the whole drive is read, e.g. at upload): OK unless there are two or more and all carry
/// GPS time 0 (an export that wrote none). Only zero: a scanner's first points may lie within a
/// few milliseconds, and an export that rounds times to the second may give a whole batch one
/// value and still be a drive; check_drive_times judges all of the times.
Status check_first_times(const std::string& file, const std::vector<double>& first);

/// OK when the trajectory covers at least half the drive's time and its poses lie by the drive;
/// otherwise an error naming `file`, both time ranges (and the GPS time conventions they look
/// like) or the offset, and what is expected.
Status check_trajectory(const std::string& file, const TrajectoryFit& fit);

/// OK when the drive's bounds come within `max_gap_m` of the reference's, horizontally (both
/// absolute); otherwise an error naming `drive` (its file), both bounds and the gap. Registration searches
/// the reference around where the drive lies (its coarse stage too): a drive farther off has
/// nothing to register against (a reference of another place, or another projection or zone).
Status check_reference_overlap(const std::string& drive, const cloud::Box& drive_box, const cloud::Box& reference_box,
                               double max_gap_m = 500.0);

/// A first look at a trajectory against some of the drive's GPS times (a file's first points,
/// e.g. at upload): OK unless they lie more than a day outside the trajectory's times, which no
/// trajectory check_trajectory passes does (its times cover half the drive's); otherwise an error
/// naming `file`, both times and the GPS time conventions they look like.
Status check_trajectory_times(const std::string& file, const io::Trajectory& traj, const std::vector<double>& drive_times);

}  // namespace sscreg::pipeline
