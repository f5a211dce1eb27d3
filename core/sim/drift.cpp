#include "core/sim/drift.hpp"

#include <cmath>

#include "core/sim/rng.hpp"

namespace sscreg::sim {

Eigen::Matrix3d rotation_rpy(double rx, double ry, double rz) {
  return (Eigen::AngleAxisd(rz, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(ry, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(rx, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

DriftModel DriftModel::random(std::uint64_t seed, double t_start, double duration, double max_translation_m,
                              double max_rotation_deg, double t_reset, double reset_ratio) {
  DriftModel m;
  Rng rng(hash_keys(seed, 0xD81F7));
  m.t_start = t_start;
  m.duration = duration;
  m.grow_s = std::max(5.0, 0.15 * duration);
  m.t_reset = t_reset;
  m.reset_ratio = reset_ratio;
  for (int k = 0; k < 6; ++k) {
    const auto i = static_cast<std::size_t>(k);
    const double scale = k < 3 ? max_translation_m * (k == 2 ? 0.5 : 1.0) : max_rotation_deg * M_PI / 180.0 * (k == 5 ? 1.0 : 0.4);
    m.amp[i] = scale * rng.uniform(0.6, 1.0) * (rng.chance(0.5) ? 1.0 : -1.0);
    m.w_sin1[i] = rng.uniform(0.3, 0.5);
    m.w_sin2[i] = rng.uniform(0.1, 0.25);
    m.w_lin[i] = 1.0 - m.w_sin1[i] - m.w_sin2[i];
    m.period1[i] = rng.uniform(0.5, 1.2) * duration;
    m.period2[i] = rng.uniform(25.0, 60.0);
    m.phase1[i] = rng.uniform(0.0, 2 * M_PI);
    m.phase2[i] = rng.uniform(0.0, 2 * M_PI);
  }
  return m;
}

Eigen::Matrix<double, 6, 1> DriftModel::at(double t) const {
  auto raw = [&](std::size_t k, double tau) {
    tau = std::max(0.0, tau);
    const double env = 1.0 - std::exp(-tau / grow_s);
    return amp[k] * env *
           (w_sin1[k] * std::sin(2 * M_PI * tau / period1[k] + phase1[k]) +
            w_sin2[k] * std::sin(2 * M_PI * tau / period2[k] + phase2[k]) + w_lin[k] * tau / duration);
  };
  Eigen::Matrix<double, 6, 1> v;
  const double tau = t - t_start;
  const double tau_reset = t_reset - t_start;
  for (std::size_t k = 0; k < 6; ++k) {
    double x = raw(k, tau);
    if (tau > tau_reset) {
      const double u = std::min(1.0, (tau - tau_reset) / reset_blend_s);
      const double smooth = u * u * (3 - 2 * u);
      x -= reset_ratio * raw(k, tau_reset) * smooth;
    }
    if (k < 3) x += offset[k];
    v[static_cast<Eigen::Index>(k)] = x;
  }
  return v;
}

void DriftModel::error(double t, Eigen::Matrix3d& R, Eigen::Vector3d& t_err) const {
  const auto v = at(t);
  t_err = v.head<3>();
  R = rotation_rpy(v[3], v[4], v[5]);
}

Eigen::Vector3d DriftModel::apply(const Eigen::Vector3d& p, const Eigen::Vector3d& c, double t) const {
  Eigen::Matrix3d R;
  Eigen::Vector3d te;
  error(t, R, te);
  return c + te + R * (p - c);
}

Eigen::Vector3d DriftModel::invert(const Eigen::Vector3d& recorded, const Eigen::Vector3d& c, double t) const {
  Eigen::Matrix3d R;
  Eigen::Vector3d te;
  error(t, R, te);
  return c + R.transpose() * (recorded - c - te);
}

nlohmann::json DriftModel::to_json() const {
  return {{"t_start", t_start},   {"duration", duration}, {"grow_s", grow_s},   {"t_reset", t_reset},
          {"reset_ratio", reset_ratio}, {"reset_blend_s", reset_blend_s}, {"amp", amp}, {"w_sin1", w_sin1},
          {"w_sin2", w_sin2},     {"w_lin", w_lin},       {"period1", period1}, {"period2", period2},
          {"phase1", phase1},     {"phase2", phase2},     {"offset", offset},
          {"formula", "component_k(t) = offset_k (translations only) + amp_k (1 - exp(-tau/grow_s)) (w_sin1_k sin(2 pi tau/period1_k + phase1_k) + "
                      "w_sin2_k sin(2 pi tau/period2_k + phase2_k) + w_lin_k tau/duration), tau = t - t_start; for "
                      "t > t_reset subtract reset_ratio component_k(t_reset) s(u), s = 3u^2 - 2u^3, u = min(1, "
                      "(t - t_reset)/reset_blend_s). Components tx,ty,tz (m), rx,ry,rz (rad); R = Rz Ry Rx; recorded = "
                      "c + t_err + R (true - c), c = true platform position"}};
}

DriftModel DriftModel::from_json(const nlohmann::json& j) {
  DriftModel m;
  m.t_start = j.at("t_start");
  m.duration = j.at("duration");
  m.grow_s = j.at("grow_s");
  m.t_reset = j.at("t_reset");
  m.reset_ratio = j.at("reset_ratio");
  m.reset_blend_s = j.at("reset_blend_s");
  m.amp = j.at("amp");
  m.w_sin1 = j.at("w_sin1");
  m.w_sin2 = j.at("w_sin2");
  m.w_lin = j.at("w_lin");
  m.period1 = j.at("period1");
  m.period2 = j.at("period2");
  m.phase1 = j.at("phase1");
  m.phase2 = j.at("phase2");
  m.offset = j.value("offset", std::array<double, 3>{});  // truth written before the offset existed: none
  return m;
}

}  // namespace sscreg::sim
