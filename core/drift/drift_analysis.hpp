#pragma once
/// \file Drift analysis [4.6]: each fragment's correction as rotation angles (Rx, Ry, Rz) and
/// a translation (tx, ty, tz) at the fragment's centroid, absolute and relative to the first
/// fragment, along GPS time and distance travelled.
///
/// Convention: the correction maps the drive onto the reference, so it is the negative of
/// the drift. Angles from R = Rz Ry Rx (degrees); the translation is where the centroid goes
/// minus where it was (metres), which does not depend on the coordinate origin.

#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

namespace sscreg::drift {

struct FragmentPose {
  double t_begin = 0.0, t_end = 0.0;
  double path_length_m = 0.0;             ///< trajectory length inside the fragment
  Eigen::Vector3d centroid_local = Eigen::Vector3d::Zero();  ///< in the frame of `origin`
  Eigen::Matrix4d T_local = Eigen::Matrix4d::Identity();     ///< correction in that frame
  bool failed = false;                    ///< its transform was interpolated from neighbours
};

/// Rx, Ry, Rz (degrees) of R = Rz(Rz) Ry(Ry) Rx(Rx).
Eigen::Vector3d rotation_angles_deg(const Eigen::Matrix3d& R);

/// {"rows": [{index, gps_time_mid, distance_m, failed, rx_deg..tz_m, rel_rx_deg..rel_tz_m,
/// translation_m}], "parameters": ...}.
nlohmann::json analyse(const std::vector<FragmentPose>& fragments, const Eigen::Vector3d& origin);

}  // namespace sscreg::drift
