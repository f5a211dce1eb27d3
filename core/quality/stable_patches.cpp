#include "core/quality/stable_patches.hpp"

#include "core/preprocess/voxel_grid.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>
#include <fmt/format.h>
#include <tbb/parallel_for.h>

namespace sscreg::quality {

const char* axis_name(PatchAxis a) {
  switch (a) {
    case PatchAxis::kX: return "X";
    case PatchAxis::kY: return "Y";
    case PatchAxis::kZ: return "Z";
  }
  return "?";
}

Eigen::Vector3d main_horizontal_direction(const std::vector<Eigen::Vector3f>& points) {
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  const std::size_t step = std::max<std::size_t>(1, points.size() / 20000);
  std::size_t n = 0;
  for (std::size_t i = 0; i < points.size(); i += step, ++n) mean += points[i].head<2>().cast<double>();
  if (n == 0) return Eigen::Vector3d::UnitX();
  mean /= static_cast<double>(n);
  Eigen::Matrix2d C = Eigen::Matrix2d::Zero();
  for (std::size_t i = 0; i < points.size(); i += step) {
    const Eigen::Vector2d d = points[i].head<2>().cast<double>() - mean;
    C += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(C);
  const Eigen::Vector2d v = es.eigenvectors().col(1);
  return Eigen::Vector3d(v.x(), v.y(), 0.0).normalized();
}

namespace {

struct Candidate {
  bool ok = false;
  StablePatch patch;
};

}  // namespace

std::vector<StablePatch> select_stable_patches(const IndexedCloud& fragment, const IndexedCloud& reference,
                                               const Eigen::Vector3d& street_in, const StablePatchOptions& o) {
  const Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d street = Eigen::Vector3d(street_in.x(), street_in.y(), 0.0).normalized();
  const Eigen::Vector3d across = up.cross(street);
  // Candidate centres: one per occupied cell of the fragment.
  const std::vector<Eigen::Vector3f> centres = preprocess::voxel_centroids(*fragment.points, o.candidate_spacing_m);
  const double r = o.patch_radius_m;
  const double disc_var = r * r / 4.0;  // in-plane variance of a uniformly covered disc
  const double cos_tol = std::cos(o.axis_tolerance_deg * M_PI / 180.0);
  std::vector<Candidate> cand(centres.size());
  tbb::parallel_for(std::size_t(0), centres.size(), [&](std::size_t k) {
    Eigen::Vector3d mean, lambda;
    Eigen::Matrix3d V;
    if (!radius_pca(centres[k].cast<double>(), reference, r, o.min_points, mean, lambda, V)) return;
    // Re-centre on the reference surface and look again (the cell centroid can be off it).
    if (!radius_pca(mean, reference, r, o.min_points, mean, lambda, V)) return;
    if (std::sqrt(std::max(0.0, lambda(0))) > o.max_roughness_m) return;        // rough
    if (lambda(1) < o.min_coverage * disc_var || lambda(2) < o.min_coverage * disc_var) return;  // partial
    Eigen::Vector3d n = V.col(0);
    PatchAxis axis;
    if (std::abs(n.dot(up)) >= cos_tol) {
      axis = PatchAxis::kZ;
      if (n.z() < 0) n = -n;
    } else if (std::abs(n.dot(across)) >= cos_tol) {
      axis = PatchAxis::kX;
      if (n.dot(across) < 0) n = -n;
    } else if (std::abs(n.dot(street)) >= cos_tol) {
      axis = PatchAxis::kY;
      if (n.dot(street) < 0) n = -n;
    } else {
      return;  // oblique
    }
    // The fragment must cover the same disc, flat too.
    Eigen::Vector3d fm, fl;
    Eigen::Matrix3d fV;
    if (!radius_pca(mean, fragment, r, o.min_points, fm, fl, fV)) return;
    if (std::sqrt(std::max(0.0, fl(0))) > 3.0 * o.max_roughness_m) return;
    if (fl(1) < o.min_coverage * disc_var) return;
    cand[k].ok = true;
    cand[k].patch = {mean, n, axis, std::sqrt(std::max(0.0, lambda(0)))};
  });
  // Per axis, spread over the fragment: farthest-point sampling from the candidate nearest
  // the axis's centroid (patches closer than a patch diameter are never both kept).
  std::vector<StablePatch> out;
  for (PatchAxis axis : {PatchAxis::kX, PatchAxis::kY, PatchAxis::kZ}) {
    std::vector<const StablePatch*> pool;
    for (const auto& c : cand)
      if (c.ok && c.patch.axis == axis) pool.push_back(&c.patch);
    if (pool.empty()) continue;
    Eigen::Vector3d g = Eigen::Vector3d::Zero();
    for (const auto* p : pool) g += p->centre;
    g /= static_cast<double>(pool.size());
    std::size_t first = 0;
    for (std::size_t i = 1; i < pool.size(); ++i)
      if ((pool[i]->centre - g).squaredNorm() < (pool[first]->centre - g).squaredNorm()) first = i;
    std::vector<double> dist(pool.size(), std::numeric_limits<double>::infinity());
    std::size_t next = first;
    for (std::size_t taken = 0; taken < o.per_axis; ++taken) {
      if (dist[next] < 2.0 * r) break;
      out.push_back(*pool[next]);
      for (std::size_t i = 0; i < pool.size(); ++i) dist[i] = std::min(dist[i], (pool[i]->centre - pool[next]->centre).norm());
      next = static_cast<std::size_t>(std::max_element(dist.begin(), dist.end()) - dist.begin());
    }
  }
  return out;
}

nlohmann::json fragment_quality(const IndexedCloud& fragment, const IndexedCloud& reference, const Eigen::Vector3d& street,
                                const Eigen::Vector3d& origin, const QualityOptions& opts) {
  const auto patches = select_stable_patches(fragment, reference, street, opts.patches);
  nlohmann::json list = nlohmann::json::array();
  double sum[3] = {0, 0, 0}, abs_sum[3] = {0, 0, 0};
  std::size_t count[3] = {0, 0, 0}, significant = 0, valid = 0;
  double all_abs = 0;
  for (const auto& p : patches) {
    const M3c2Result m = m3c2(p.centre, p.normal, reference, fragment, opts.m3c2);
    if (!m.valid) continue;
    const int a = static_cast<int>(p.axis);
    sum[a] += m.distance_m;
    abs_sum[a] += std::abs(m.distance_m);
    ++count[a];
    ++valid;
    significant += m.significant;
    all_abs += std::abs(m.distance_m);
    const Eigen::Vector3d c = origin + p.centre;
    list.push_back({{"centre", {c.x(), c.y(), c.z()}},
                    {"normal", {p.normal.x(), p.normal.y(), p.normal.z()}},
                    {"axis", axis_name(p.axis)},
                    {"distance_m", m.distance_m},
                    {"lod95_m", m.lod95_m},
                    {"significant", m.significant},
                    {"n1", m.n1},
                    {"n2", m.n2},
                    {"sigma1_m", m.sigma1_m},
                    {"sigma2_m", m.sigma2_m},
                    {"roughness_m", p.roughness_m}});
  }
  nlohmann::json axes = nlohmann::json::object();
  nlohmann::json warnings = nlohmann::json::array();
  static const char* meaning[3] = {"facades along the street (across-street error)", "facades across the street (along-street error)",
                                   "ground (height error)"};
  for (int a = 0; a < 3; ++a) {
    const char* name = axis_name(static_cast<PatchAxis>(a));
    axes[name] = {{"patches", count[a]},
                  {"mean_m", count[a] ? sum[a] / static_cast<double>(count[a]) : 0.0},
                  {"mean_abs_m", count[a] ? abs_sum[a] / static_cast<double>(count[a]) : 0.0},
                  {"surfaces", meaning[a]}};
    if (count[a] < opts.patches.min_per_axis)
      warnings.push_back(fmt::format("axis {} has {} stable patches (fewer than {}): {} are not checked", name, count[a],
                                     opts.patches.min_per_axis, meaning[a]));
  }
  const double mean_abs = valid ? all_abs / static_cast<double>(valid) : 0.0;
  const double share = valid ? static_cast<double>(significant) / static_cast<double>(valid) : 0.0;
  std::string verdict = "good", why;
  if (valid == 0) {
    verdict = "unknown";
    why = "no stable patch in both clouds";
  } else if (mean_abs > opts.bad_mean_abs_m) {
    verdict = "bad";
    why = fmt::format("mean |M3C2| {:.3f} m above {:.3f} m", mean_abs, opts.bad_mean_abs_m);
  } else {
    // An error in one direction alone: the other axes' patches must not average it away (a
    // fragment 15 mm off across the street on good ground would read 8 mm over all patches).
    for (int a = 0; a < 3; ++a) {
      if (count[a] < opts.patches.min_per_axis) continue;
      const double axis_abs = abs_sum[a] / static_cast<double>(count[a]);
      if (axis_abs <= opts.bad_mean_abs_m) continue;
      verdict = "bad";
      why += fmt::format("{}axis {} ({}): mean |M3C2| {:.3f} m above {:.3f} m", why.empty() ? "" : "; ",
                         axis_name(static_cast<PatchAxis>(a)), meaning[a], axis_abs, opts.bad_mean_abs_m);
    }
  }
  return {{"verdict", verdict},
          {"why", why},
          {"patches", valid},
          {"mean_abs_m", mean_abs},
          {"significant_share", share},
          {"axes", axes},
          {"warnings", warnings},
          {"patch_list", list},
          {"street_direction", {street.x(), street.y(), street.z()}},
          {"m3c2",
           {{"normal_radius_m", opts.m3c2.normal_radius_m},
            {"projection_radius_m", opts.m3c2.projection_radius_m},
            {"max_depth_m", opts.m3c2.max_depth_m},
            {"statistic", opts.m3c2.median ? "median" : "mean"},
            {"scales", "radii"}}}};
}

}  // namespace sscreg::quality
