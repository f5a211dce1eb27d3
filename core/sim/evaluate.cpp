#include "core/sim/evaluate.hpp"

#include <algorithm>
#include <cmath>
#include <optional>

#include <Eigen/Geometry>

#include "core/cloud/cloud.hpp"
#include "core/io/point_io.hpp"

namespace sscreg::sim {

namespace {
double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const auto i = static_cast<std::size_t>(pos);
  const double w = pos - static_cast<double>(i);
  return i + 1 < v.size() ? (1 - w) * v[i] + w * v[i + 1] : v[i];
}

double mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0.0 : s / static_cast<double>(v.size());
}

// The quality check against the truth: at each stable patch of a fragment's `quality`, the true
// error of the fragment's points where they were put (`moved`; `truth` their true positions, both
// in the frame of `o`) along the patch normal (their mean in the M3C2 cylinder), beside the M3C2
// distance the report measured there. Nothing when the report has no patches or none holds a
// point.
std::optional<nlohmann::json> quality_check(const nlohmann::json& q, const std::vector<Eigen::Vector3d>& moved,
                                            const std::vector<Eigen::Vector3d>& truth, const Eigen::Vector3d& o) {
  if (!q.is_object() || !q.contains("patch_list")) return std::nullopt;
  const double R = q["m3c2"]["projection_radius_m"], H = q["m3c2"]["max_depth_m"];
  double sum_true = 0, sum_m3c2 = 0, sum_diff = 0;
  std::size_t n = 0;
  for (const auto& p : q["patch_list"]) {
    const Eigen::Vector3d c = Eigen::Vector3d(p["centre"][0], p["centre"][1], p["centre"][2]) - o;
    const Eigen::Vector3d nn(p["normal"][0], p["normal"][1], p["normal"][2]);
    double e = 0;
    std::size_t m = 0;
    for (std::size_t i = 0; i < moved.size(); ++i) {
      const Eigen::Vector3d d = moved[i] - c;
      const double along = d.dot(nn);
      if (std::abs(along) > H || (d - along * nn).squaredNorm() > R * R) continue;
      e += (moved[i] - truth[i]).dot(nn);
      ++m;
    }
    if (m == 0) continue;
    const double tru_e = e / static_cast<double>(m), d_m3c2 = p["distance_m"].get<double>();
    sum_true += std::abs(tru_e);
    sum_m3c2 += std::abs(d_m3c2);
    sum_diff += std::abs(d_m3c2 - tru_e);
    ++n;
  }
  if (n == 0) return std::nullopt;
  const double mt = sum_true / static_cast<double>(n), mm = sum_m3c2 / static_cast<double>(n);
  return nlohmann::json{{"patches", n},
                        {"m3c2_mean_abs_m", mm},
                        {"true_mean_abs_m", mt},
                        {"agreement_m", std::abs(mm - mt)},
                        {"patch_disagreement_mean_m", sum_diff / static_cast<double>(n)}};
}

// quality_check for each fragment of a report on its static points (`points[k]`, indices into
// both clouds) where `placed` put them; null where it has none. The agreements in `agreement`.
nlohmann::json delivered_quality_checks(const nlohmann::json& fragments, const std::vector<std::vector<std::size_t>>& points,
                                        const cloud::Cloud& placed, const cloud::Cloud& truth, std::vector<double>& agreement) {
  const Eigen::Vector3d o = truth.origin;
  nlohmann::json checks = nlohmann::json::array();
  for (std::size_t k = 0; k < points.size(); ++k) {
    std::vector<Eigen::Vector3d> moved, tru;
    moved.reserve(points[k].size());
    tru.reserve(points[k].size());
    for (std::size_t i : points[k]) {
      moved.push_back(placed.absolute(i) - o);
      tru.push_back(truth.absolute(i) - o);
    }
    std::optional<nlohmann::json> check;
    if (k < fragments.size() && fragments[k].contains("quality")) check = quality_check(fragments[k]["quality"], moved, tru, o);
    if (check) agreement.push_back((*check)["agreement_m"].get<double>());
    checks.push_back(check ? *check : nlohmann::json());
  }
  return checks;
}

bool static_class(std::uint8_t c) { return c == 2 || c == 6 || c == 11; }  // static surfaces (docs/SIMULATOR.md)
}  // namespace

Result<SimTruth> load_truth(const std::string& sim_dir) {
  SimTruth s;
  SSCREG_ASSIGN_OR_RETURN(s.recorded, io::read_cloud(sim_dir + "/source.las"));
  SSCREG_ASSIGN_OR_RETURN(s.truth, io::read_cloud(sim_dir + "/truth.las"));
  if (s.recorded.size() != s.truth.size()) return invalid_argument("{}: source.las and truth.las differ in size", sim_dir);
  return s;
}

Result<nlohmann::json> evaluate_report(const std::string& sim_dir, const nlohmann::json& report) {
  SSCREG_ASSIGN_OR_RETURN(SimTruth sim, load_truth(sim_dir));
  return evaluate_report(sim, report);
}

Result<nlohmann::json> evaluate_corrected(const std::string& sim_dir, const std::string& registered, const nlohmann::json& report) {
  SSCREG_ASSIGN_OR_RETURN(SimTruth sim, load_truth(sim_dir));
  return evaluate_corrected(sim, registered, report);
}

Result<nlohmann::json> evaluate_report(const SimTruth& sim, const nlohmann::json& report) {
  const cloud::Cloud& rec = sim.recorded;
  const cloud::Cloud& tru = sim.truth;
  const Eigen::Vector3d o = tru.origin;
  nlohmann::json rows = nlohmann::json::array();
  std::vector<double> excess, errors, floors, agreement;
  const bool rigid_quality = report.value("apply", std::string("piecewise")) == "piecewise";
  for (const auto& f : report.at("fragments")) {
    const double t0 = f.at("gps_time")[0], t1 = f.at("gps_time")[1];
    std::array<double, 16> m{};
    for (std::size_t k = 0; k < 16; ++k) m[k] = f.at("transform")[k];
    const Eigen::Matrix4d T = cloud::from_row_major(m);
    std::vector<Eigen::Vector3d> a, b;
    for (std::size_t i = 0; i < rec.size(); ++i) {
      if (rec.gps_time[i] < t0 || rec.gps_time[i] >= t1) continue;
      if (!static_class(tru.classification[i])) continue;
      a.push_back(rec.absolute(i) - o);
      b.push_back(tru.absolute(i) - o);
    }
    if (a.size() < 10) continue;
    Eigen::Matrix3Xd A(3, a.size()), B(3, b.size());
    for (std::size_t i = 0; i < a.size(); ++i) {
      A.col(static_cast<Eigen::Index>(i)) = a[i];
      B.col(static_cast<Eigen::Index>(i)) = b[i];
    }
    const Eigen::Matrix4d best = Eigen::umeyama(A, B, false);
    const Eigen::Matrix4d To = cloud::absolute_to_local(T, o);  // our transform in the frame of o
    auto rms = [&](const Eigen::Matrix4d& X) {
      double e = 0;
      for (std::size_t i = 0; i < a.size(); ++i) e += ((X * a[i].homogeneous()).head<3>() - b[i]).squaredNorm();
      return std::sqrt(e / static_cast<double>(a.size()));
    };
    const double fl = rms(best), ours = rms(To), ident = rms(Eigen::Matrix4d::Identity());
    floors.push_back(fl);
    errors.push_back(ours);
    excess.push_back(ours - fl);
    nlohmann::json row = {{"index", f.at("index")}, {"status", f.at("status")}, {"points", a.size()}, {"floor_m", fl},
                          {"error_m", ours}, {"excess_m", ours - fl}, {"identity_m", ident}};
    // Where ours is off the best rigid transform: the shift it gives the points' centroid
    // beyond the best one's, and the rotation between the two.
    {
      Eigen::Vector3d c = Eigen::Vector3d::Zero();
      for (const auto& p : a) c += p;
      c /= static_cast<double>(a.size());
      const Eigen::Vector3d off = (To * c.homogeneous()).head<3>() - (best * c.homogeneous()).head<3>();
      const Eigen::Matrix3d dR = To.topLeftCorner<3, 3>() * best.topLeftCorner<3, 3>().transpose();
      row["excess_shift_m"] = {off.x(), off.y(), off.z()};
      row["excess_rotation_deg"] = Eigen::AngleAxisd(dR).angle() * 180.0 / M_PI;
    }
    // The report's quality was measured on the fragment moved by its own transform only when
    // the corrected cloud applies that transform as it is (piecewise); otherwise it describes
    // the cloud as delivered, which evaluate_corrected checks.
    if (rigid_quality && f.contains("quality")) {
      std::vector<Eigen::Vector3d> moved(a.size());
      for (std::size_t i = 0; i < a.size(); ++i) moved[i] = (To * a[i].homogeneous()).head<3>();
      if (auto check = quality_check(f["quality"], moved, b, o)) {
        agreement.push_back((*check)["agreement_m"].get<double>());
        row["quality_check"] = std::move(*check);
      }
    }
    rows.push_back(row);
  }
  return nlohmann::json{{"fragments", rows},
                        {"summary",
                         {{"error_mean_m", mean(errors)},
                          {"error_p90_m", percentile(errors, 0.9)},
                          {"error_max_m", errors.empty() ? 0.0 : *std::max_element(errors.begin(), errors.end())},
                          {"floor_mean_m", mean(floors)},
                          {"excess_mean_m", mean(excess)},
                          {"excess_p90_m", percentile(excess, 0.9)},
                          {"excess_max_m", excess.empty() ? 0.0 : *std::max_element(excess.begin(), excess.end())},
                          // Only where this checked the quality (piecewise): corrected_cloud's otherwise.
                          {"quality_agreement_max_m", agreement.empty() ? nlohmann::json() : nlohmann::json(*std::max_element(agreement.begin(), agreement.end()))},
                          {"quality_agreement_mean_m", agreement.empty() ? nlohmann::json() : nlohmann::json(mean(agreement))}}}};
}

Result<nlohmann::json> evaluate_corrected(const SimTruth& sim, const std::string& registered, const nlohmann::json& report) {
  const cloud::Cloud& rec = sim.recorded;
  const cloud::Cloud& tru = sim.truth;
  SSCREG_ASSIGN_OR_RETURN(cloud::Cloud reg, io::read_cloud(registered));
  if (reg.size() != tru.size() || rec.size() != tru.size())
    return invalid_argument("{}: {} points, the truth has {}", registered, reg.size(), tru.size());
  std::vector<double> begins, ends;
  for (const auto& f : report.at("fragments")) {
    begins.push_back(f.at("gps_time")[0]);
    ends.push_back(f.at("gps_time")[1]);
  }
  std::vector<double> err;
  std::vector<double> frag_sq(begins.size(), 0.0);
  std::vector<std::size_t> frag_n(begins.size(), 0);
  std::vector<std::vector<std::size_t>> frag_points(begins.size());  // the static points
  // Boundary windows: sums of the error (corrected minus true position) in the 0.05 s before
  // and after each boundary. Not of the correction itself: under a drive-wide turn (the coarse
  // preset's 25 degrees) the correction grows with the distance from the turn's centre, and the
  // points recorded just before and just after a boundary lie decimetres apart, so their mean
  // corrections differ where the corrected cloud has no step at all.
  const std::size_t nb = begins.empty() ? 0 : begins.size() - 1;
  std::vector<Eigen::Vector3d> before(nb, Eigen::Vector3d::Zero()), after(nb, Eigen::Vector3d::Zero());
  std::vector<std::size_t> nbef(nb, 0), naft(nb, 0);
  for (std::size_t i = 0; i < tru.size(); ++i) {
    const double t = rec.gps_time[i];
    const auto it = std::upper_bound(begins.begin(), begins.end(), t);
    const std::size_t k = it == begins.begin() ? 0 : static_cast<std::size_t>(it - begins.begin() - 1);
    const Eigen::Vector3d miss = reg.absolute(i) - tru.absolute(i);
    if (k + 1 < begins.size() && t >= begins[k + 1] - 0.05) {
      before[k] += miss;
      ++nbef[k];
    }
    if (k > 0 && t < begins[k] + 0.05) {
      after[k - 1] += miss;
      ++naft[k - 1];
    }
    if (!static_class(tru.classification[i])) continue;
    const double e = (reg.absolute(i) - tru.absolute(i)).norm();
    err.push_back(e);
    frag_sq[k] += e * e;
    ++frag_n[k];
    frag_points[k].push_back(i);
  }
  // The report's quality against the truth where the cloud put the points (the quality stage
  // measures the fragments as delivered, whatever --apply).
  std::vector<double> agreement;
  const nlohmann::json checks = delivered_quality_checks(report.at("fragments"), frag_points, reg, tru, agreement);
  double sq = 0, sum = 0;
  for (double e : err) {
    sq += e * e;
    sum += e;
  }
  nlohmann::json per = nlohmann::json::array();
  for (std::size_t k = 0; k < begins.size(); ++k)
    per.push_back(frag_n[k] ? std::sqrt(frag_sq[k] / static_cast<double>(frag_n[k])) : 0.0);
  double max_step = 0;
  for (std::size_t b = 0; b < nb; ++b)
    if (nbef[b] && naft[b])
      max_step = std::max(max_step, (before[b] / static_cast<double>(nbef[b]) - after[b] / static_cast<double>(naft[b])).norm());
  const double n = std::max<double>(1.0, static_cast<double>(err.size()));
  return nlohmann::json{{"points", err.size()},
                        {"rms_m", std::sqrt(sq / n)},
                        {"mean_m", sum / n},
                        {"p90_m", percentile(err, 0.9)},
                        {"max_m", err.empty() ? 0.0 : *std::max_element(err.begin(), err.end())},
                        {"fragment_rms_m", per},
                        {"max_boundary_step_m", max_step},
                        {"fragment_quality_check", checks},
                        {"quality_agreement_max_m", agreement.empty() ? nlohmann::json() : nlohmann::json(*std::max_element(agreement.begin(), agreement.end()))},
                        {"quality_agreement_mean_m", agreement.empty() ? nlohmann::json() : nlohmann::json(mean(agreement))}};
}

}  // namespace sscreg::sim
