#pragma once
/// \file Platform trajectories: CSV (time,x,y,z[,roll,pitch,yaw]) and Applanix SBET.

#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/base/status.hpp"

namespace sscreg::io {

/// One pose of the platform.
struct Pose {
  double time_s = 0.0;                                  ///< GPS time, s
  Eigen::Vector3d position = Eigen::Vector3d::Zero();   ///< projected m (SBET: see Trajectory)
  Eigen::Vector3d rpy = Eigen::Vector3d::Zero();        ///< roll, pitch, yaw (heading), rad
};

struct Trajectory {
  std::vector<Pose> poses;    ///< increasing time
  bool geographic = false;    ///< SBET as read: position = (lon rad, lat rad, ellipsoidal height m)
  bool has_attitude = false;  ///< roll/pitch/yaw were given

  /// Position at time t, linear between poses, clamped at the ends.
  Eigen::Vector3d position_at(double t) const;
};

/// Reads a trajectory CSV: optional header line; columns time,x,y,z[,roll,pitch,yaw]
/// (angles in degrees in the file, radians in memory); comma or blank separated.
Result<Trajectory> read_trajectory_csv(const std::string& path);
/// Writes a trajectory CSV with a header line (angles in degrees).
Status write_trajectory_csv(const std::string& path, const Trajectory& t);

/// Reads an SBET file: records of 17 little-endian doubles (time, lat, lon, alt, velocities,
/// roll, pitch, heading, wander, accelerations, angular rates), angles in radians.
Result<Trajectory> read_sbet(const std::string& path);

/// Reads either, by content (SBET is binary, CSV text).
Result<Trajectory> read_trajectory(const std::string& path);
/// The test read_trajectory makes: whether the file's first 256 bytes hold a byte no text has
/// (NUL, or a control character other than tab, CR and LF). Unreadable: false.
bool starts_binary(const std::string& path);

/// Transverse Mercator (UTM) forward projection of WGS84 geographic coordinates
/// (radians) in `zone` (1..60; 0 picks the zone from the longitude); returns easting,
/// northing (false northing 1e7 in the southern hemisphere).
Eigen::Vector2d utm_forward(double lat_rad, double lon_rad, int zone = 0);
/// The UTM zone of a longitude (radians).
int utm_zone(double lon_rad);
/// Projects a geographic trajectory (SBET) to UTM in place.
void project_to_utm(Trajectory& t, int zone = 0);

}  // namespace sscreg::io
