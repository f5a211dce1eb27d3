#include "core/drift/drift_analysis.hpp"

#include <algorithm>
#include <cmath>

namespace sscreg::drift {

Eigen::Vector3d rotation_angles_deg(const Eigen::Matrix3d& R) {
  const double rx = std::atan2(R(2, 1), R(2, 2));
  const double ry = -std::asin(std::clamp(R(2, 0), -1.0, 1.0));
  const double rz = std::atan2(R(1, 0), R(0, 0));
  return Eigen::Vector3d(rx, ry, rz) * 180.0 / M_PI;
}

nlohmann::json analyse(const std::vector<FragmentPose>& f, const Eigen::Vector3d& origin) {
  nlohmann::json rows = nlohmann::json::array();
  double travelled = 0.0;
  Eigen::Matrix3d R0 = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t0 = Eigen::Vector3d::Zero();
  for (std::size_t k = 0; k < f.size(); ++k) {
    const Eigen::Matrix3d R = f[k].T_local.topLeftCorner<3, 3>();
    const Eigen::Vector3d c = f[k].centroid_local;
    const Eigen::Vector3d t = R * c + f[k].T_local.topRightCorner<3, 1>() - c;  // displacement of the centroid
    if (k == 0) {
      R0 = R;
      t0 = t;
    }
    const Eigen::Vector3d a = rotation_angles_deg(R), ar = rotation_angles_deg(R0.transpose() * R);
    const Eigen::Vector3d tr = t - t0;
    const Eigen::Vector3d ca = origin + c;
    rows.push_back({{"index", k},
                    {"gps_time_mid", 0.5 * (f[k].t_begin + f[k].t_end)},
                    {"distance_m", travelled + 0.5 * f[k].path_length_m},
                    {"centroid", {ca.x(), ca.y(), ca.z()}},
                    {"failed", f[k].failed},
                    {"rx_deg", a.x()},
                    {"ry_deg", a.y()},
                    {"rz_deg", a.z()},
                    {"tx_m", t.x()},
                    {"ty_m", t.y()},
                    {"tz_m", t.z()},
                    {"translation_m", t.norm()},
                    {"rel_rx_deg", ar.x()},
                    {"rel_ry_deg", ar.y()},
                    {"rel_rz_deg", ar.z()},
                    {"rel_tx_m", tr.x()},
                    {"rel_ty_m", tr.y()},
                    {"rel_tz_m", tr.z()}});
    travelled += f[k].path_length_m;
  }
  return {{"rows", rows},
          {"parameters",
           "correction per fragment (drive -> reference, the negative of the drift): angles of R = Rz Ry Rx in degrees, "
           "translation of the fragment centroid in metres (x east, y north, z up); rel_* relative to the first fragment"}};
}

}  // namespace sscreg::drift
