#include "core/pipeline/input_checks.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

namespace sscreg::pipeline {

namespace {
// What a GPS time looks like: week seconds lie within one week; adjusted standard time (GPS
// seconds minus 10^9) within a few 10^8 s of zero since 2011; GPS seconds near 10^9 and more.
std::string convention(double t) {
  if (t >= 0 && t < 604800.0) return "week seconds";
  if (std::abs(t) < 1e9 - 604800.0) return "adjusted standard GPS time";
  return "GPS seconds";
}
}  // namespace

nlohmann::json TrajectoryFit::to_json() const {
  return {{"drive_gps_time", {drive_t0, drive_t1}},
          {"trajectory_gps_time", {traj_t0, traj_t1}},
          {"time_coverage", time_coverage},
          {"near_drive_share", near_share}};
}

TrajectoryFit trajectory_fit(const io::Trajectory& traj, const std::vector<double>& times, const cloud::Box& drive_box,
                             double max_offset_m) {
  TrajectoryFit f;
  if (times.empty() || traj.poses.empty()) return f;
  const auto [lo, hi] = std::minmax_element(times.begin(), times.end());
  f.drive_t0 = *lo;
  f.drive_t1 = *hi;
  f.traj_t0 = traj.poses.front().time_s;
  f.traj_t1 = traj.poses.back().time_s;
  const double a = std::max(f.drive_t0, f.traj_t0), b = std::min(f.drive_t1, f.traj_t1);
  const double span = f.drive_t1 - f.drive_t0;
  f.time_coverage = span > 0 ? std::clamp((b - a) / span, 0.0, 1.0) : (a <= b ? 1.0 : 0.0);
  if (a > b) return f;
  std::size_t near = 0, n = 0;
  for (double t = a; t <= b; t += 1.0, ++n) {
    const Eigen::Vector3d p = traj.position_at(t);
    const double dx = std::max({drive_box.min.x() - p.x(), 0.0, p.x() - drive_box.max.x()});
    const double dy = std::max({drive_box.min.y() - p.y(), 0.0, p.y() - drive_box.max.y()});
    near += std::hypot(dx, dy) <= max_offset_m;
  }
  f.near_share = n ? static_cast<double>(near) / static_cast<double>(n) : 0.0;
  return f;
}

Status check_drive_times(const std::string& file, const std::vector<double>& times) {
  if (times.size() < 2) return Status::ok_status();
  const auto [lo, hi] = std::minmax_element(times.begin(), times.end());
  if (*hi - *lo <= 0.01)
    return invalid_argument("{}: all {} points carry GPS times within {:.3f} s ([{:.3f}, {:.3f}]); fragments cut the drive "
                            "by recording time, so each point needs the time it was recorded (an export without them "
                            "writes zeros)",
                            file, times.size(), *hi - *lo, *lo, *hi);
  // Runs of times with no gap over an hour, from a sorted sample of up to 200,000 of them; the
  // extremes of all times beside them.
  constexpr double kGap = 3600.0;
  const std::size_t step = std::max<std::size_t>(1, times.size() / 200000);
  std::vector<double> s;
  for (std::size_t i = 0; i < times.size(); i += step) s.push_back(times[i]);
  s.push_back(*lo);
  s.push_back(*hi);
  std::sort(s.begin(), s.end());
  std::vector<std::pair<double, double>> runs = {{s.front(), s.front()}};
  for (double t : s) {
    if (t - runs.back().second > kGap) runs.push_back({t, t});
    runs.back().second = t;
  }
  if (runs.size() == 1) return Status::ok_status();
  // Points per run, counted on all times.
  std::vector<std::size_t> count(runs.size(), 0);
  for (double t : times) {
    std::size_t r = 0;
    while (r + 1 < runs.size() && t >= runs[r + 1].first) ++r;
    ++count[r];
  }
  std::string parts;
  for (std::size_t r = 0; r < runs.size() && r < 4; ++r)
    parts += fmt::format("{}{} points in [{:.3f}, {:.3f}] s", r ? ", " : "", count[r], runs[r].first, runs[r].second);
  if (runs.size() > 4) parts += fmt::format(" and {} more runs", runs.size() - 4);
  return invalid_argument("{}: its GPS times fall in {} runs more than an hour apart ({}); fragments cut the drive by "
                          "recording time: expected one drive's times (points with times from elsewhere, or several "
                          "drives in one file: register each on its own)",
                          file, runs.size(), parts);
}

Status check_first_times(const std::string& file, const std::vector<double>& first) {
  if (first.size() < 2 || std::any_of(first.begin(), first.end(), [](double t) { return t != 0.0; })) return Status::ok_status();
  return invalid_argument("{}: its first {} points all carry GPS time 0.000 s; fragments cut the drive by recording time, so "
                          "each point needs the time it was recorded (an export without them writes zeros)",
                          file, first.size());
}

Status check_trajectory_times(const std::string& file, const io::Trajectory& traj, const std::vector<double>& drive_times) {
  if (traj.poses.empty() || drive_times.empty()) return Status::ok_status();
  constexpr double kDay = 86400.0;
  const double t0 = traj.poses.front().time_s, t1 = traj.poses.back().time_s;
  const auto [lo, hi] = std::minmax_element(drive_times.begin(), drive_times.end());
  if (*lo >= t0 - kDay && *hi <= t1 + kDay) return Status::ok_status();
  const std::string d = convention(*lo), t = convention(t0);
  return invalid_argument("{}: its times [{:.3f}, {:.3f}] s lie more than a day from the drive's first points' [{:.3f}, {:.3f}] s; "
                          "expected the drive's GPS time{}",
                          file, t0, t1, *lo, *hi,
                          d == t ? std::string(" (a trajectory of another drive?)")
                                 : fmt::format(" (the drive's look like {}, the trajectory's like {}: convert one to the other's)", d, t));
}

Status check_reference_overlap(const std::string& drive, const cloud::Box& d, const cloud::Box& r, double max_gap_m) {
  if (d.empty() || r.empty()) return Status::ok_status();
  const double gx = std::max({0.0, r.min.x() - d.max.x(), d.min.x() - r.max.x()});
  const double gy = std::max({0.0, r.min.y() - d.max.y(), d.min.y() - r.max.y()});
  const double gap = std::hypot(gx, gy);
  if (gap <= max_gap_m) return Status::ok_status();
  return invalid_argument("{}: the drive (x {:.1f}..{:.1f}, y {:.1f}..{:.1f}) lies {:.0f} m from the reference (x {:.1f}..{:.1f}, y {:.1f}..{:.1f}); "
                          "expected a reference of the drive's area, in the drive's CRS (another place, projection or zone?)",
                          drive, d.min.x(), d.max.x(), d.min.y(), d.max.y(), gap, r.min.x(), r.max.x(), r.min.y(), r.max.y());
}

Status check_trajectory(const std::string& file, const TrajectoryFit& f) {
  if (f.time_coverage < 0.5) {
    const std::string d = convention(f.drive_t0), t = convention(f.traj_t0);
    return invalid_argument(
        "{}: its times [{:.3f}, {:.3f}] s cover {:.0f} % of the drive's [{:.3f}, {:.3f}] s; expected the drive's GPS "
        "time{}",
        file, f.traj_t0, f.traj_t1, 100.0 * f.time_coverage, f.drive_t0, f.drive_t1,
        d == t ? std::string(" (a trajectory of another drive?)")
               : fmt::format(" (the drive's look like {}, the trajectory's like {}: convert one to the other's)", d, t));
  }
  if (f.near_share < 0.5)
    return invalid_argument(
        "{}: at the drive's times only {:.0f} % of its positions lie within 100 m of the drive's points; expected the "
        "platform's path in the drive's coordinates (the same projection and zone)",
        file, 100.0 * f.near_share);
  return Status::ok_status();
}

}  // namespace sscreg::pipeline
