#include "tests/support/sim_fragment.hpp"

#include "core/sim/urban_drive.hpp"

namespace sscreg::test {

SimFragment sim_fragment(const std::string& preset, unsigned seed, double t_from, double seconds) {
  const auto cfg = sim::preset(preset, seed);
  const sim::UrbanDrive d(*cfg);
  std::vector<sim::SimPoint> src, ref;
  const auto j0 = static_cast<std::size_t>(t_from * cfg->profile_hz);
  d.scan_source(j0, j0 + static_cast<std::size_t>(seconds * cfg->profile_hz), src);
  // Only the reference near the fragment: airborne strips around it, the outbound MLS leg.
  const double x0 = d.pose_at(d.profile_time(j0)).sensor.x();
  for (std::size_t s = 0; s < d.als_strip_count(); ++s) {
    const double strip_x = -20.0 + 10.0 * static_cast<double>(s);
    if (strip_x > x0 - 50.0 && strip_x < x0 + 120.0) d.scan_als(s, ref);
  }
  d.scan_ref_mls(0, static_cast<std::size_t>(0.4 * static_cast<double>(d.ref_mls_profile_count())), ref);
  SimFragment f;
  f.origin = src.front().true_abs.array().round();
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
  for (const auto& p : src) {
    if (sim::is_dynamic(p.label) || sim::is_vegetation(p.label)) continue;
    f.truth.push_back((p.true_abs - f.origin).cast<float>());
    f.recorded.push_back((p.recorded_abs - f.origin).cast<float>());
    f.times.push_back(p.t);
    lo = lo.cwiseMin(p.true_abs);
    hi = hi.cwiseMax(p.true_abs);
  }
  for (const auto& p : ref)
    if ((p.true_abs.array() >= lo.array() - 2.0).all() && (p.true_abs.array() <= hi.array() + 2.0).all())
      f.target.push_back((p.true_abs - f.origin).cast<float>());
  return f;
}

}  // namespace sscreg::test
