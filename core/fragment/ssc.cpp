#include "core/fragment/ssc.hpp"

#include <cmath>

#include <Eigen/Eigenvalues>
#include <fmt/format.h>

#include "core/cloud/cloud.hpp"
#include "core/fine/gicp.hpp"
#include "core/fine/kdtree.hpp"
#include "core/preprocess/voxel_grid.hpp"

namespace sscreg::fragment {

namespace {

const char* kSeedNames[5] = {"+X", "-X", "+Y", "-Y", "+Z"};

}  // namespace

SscResult semi_sphere_check(const std::vector<Eigen::Vector3f>& points, const SscOptions& opts) {
  if (points.size() < 10) return semi_sphere_check_thinned({}, points.size(), opts);
  cloud::Cloud c;
  c.resize(0, cloud::kNone);
  c.xyz = points;
  return semi_sphere_check_thinned(preprocess::voxel_downsample(c, {opts.voxel_size_m, 1}).cloud.xyz, points.size(), opts);
}

SscResult semi_sphere_check_thinned(const std::vector<Eigen::Vector3f>& p, std::size_t recorded, const SscOptions& opts) {
  SscResult res;
  const Eigen::Vector3d seeds[5] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}};
  for (int k = 0; k < 5; ++k) res.seeds[static_cast<std::size_t>(k)].initial = seeds[k];
  if (recorded < 10 || p.empty()) {
    res.reason = "fewer than 10 points";
    return res;
  }
  // Turn the longest horizontal axis (2D PCA) onto x.
  Eigen::Vector2d mean2 = Eigen::Vector2d::Zero();
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& q : p) {
    mean2 += q.head<2>().cast<double>();
    centroid += q.cast<double>();
  }
  mean2 /= static_cast<double>(p.size());
  centroid /= static_cast<double>(p.size());
  Eigen::Matrix2d C = Eigen::Matrix2d::Zero();
  for (const auto& q : p) {
    const Eigen::Vector2d d = q.head<2>().cast<double>() - mean2;
    C += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es2(C);
  const Eigen::Vector2d major = es2.eigenvectors().col(1);
  res.yaw_rad = std::atan2(major.y(), major.x());
  const double cy = std::cos(-res.yaw_rad), sy = std::sin(-res.yaw_rad);

  // Normals oriented towards the centroid, rotated, folded onto z >= 0.
  fine::KdTree tree(p);
  const auto normals = fine::estimate_normals(p, tree, opts.normal_neighbors);
  std::vector<Eigen::Vector3d> n;
  n.reserve(p.size());
  for (std::size_t i = 0; i < p.size(); ++i) {
    Eigen::Vector3d v = normals[i].cast<double>();
    if (v.squaredNorm() < 0.5) continue;
    if (v.dot(centroid - p[i].cast<double>()) < 0) v = -v;
    v = Eigen::Vector3d(cy * v.x() - sy * v.y(), sy * v.x() + cy * v.y(), std::abs(v.z()));
    n.push_back(v);
  }
  res.normals = n.size();
  if (n.size() < 5 * opts.min_seed_points) {
    res.reason = fmt::format("only {} normals (need {} for five populated seeds)", n.size(), 5 * opts.min_seed_points);
    return res;
  }
  // (The area floor is applied below, per seed.)

  std::array<std::size_t, 5> pop{};
  std::array<Eigen::Vector3d, 5> centre;
  for (int k = 0; k < 5; ++k) centre[static_cast<std::size_t>(k)] = seeds[k];
  if (opts.axis_band) {
    const double cos_band = std::cos(opts.band_angle_deg * M_PI / 180.0);
    for (const auto& v : n)
      for (int k = 0; k < 5; ++k)
        if (v.dot(seeds[k]) >= cos_band) ++pop[static_cast<std::size_t>(k)];
  } else {
    // K-means (Lloyd) from the canonical seeds.
    std::vector<int> label(n.size(), -1);
    for (res.iterations = 1; res.iterations <= opts.max_iterations; ++res.iterations) {
      bool changed = false;
      std::array<Eigen::Vector3d, 5> sum;
      sum.fill(Eigen::Vector3d::Zero());
      pop.fill(0);
      for (std::size_t i = 0; i < n.size(); ++i) {
        int best = 0;
        double bd = (n[i] - centre[0]).squaredNorm();
        for (int k = 1; k < 5; ++k) {
          const double d = (n[i] - centre[static_cast<std::size_t>(k)]).squaredNorm();
          if (d < bd) {
            bd = d;
            best = k;
          }
        }
        changed = changed || label[i] != best;
        label[i] = best;
        sum[static_cast<std::size_t>(best)] += n[i];
        ++pop[static_cast<std::size_t>(best)];
      }
      for (std::size_t k = 0; k < 5; ++k)
        if (pop[k] > 0) centre[k] = sum[k] / static_cast<double>(pop[k]);
      if (!changed) break;
    }
  }

  const auto area_points = static_cast<std::size_t>(opts.min_seed_area_m2 / (opts.voxel_size_m * opts.voxel_size_m));
  const std::size_t min_pop = std::max({opts.min_seed_points, area_points,
                                        static_cast<std::size_t>(opts.min_seed_share * static_cast<double>(n.size()))});
  std::vector<std::string> empty;
  double sum_d = 0.0, sum_d2 = 0.0;
  int populated = 0;
  for (std::size_t k = 0; k < 5; ++k) {
    SscSeed& s = res.seeds[k];
    s.converged = centre[k];
    s.population = pop[k];
    s.displacement = (centre[k] - s.initial).norm();
    s.populated = pop[k] >= min_pop;
    if (!s.populated) {
      empty.push_back(fmt::format("{} ({} normals, {:.1f} m2, need {})", kSeedNames[k], pop[k],
                                  static_cast<double>(pop[k]) * opts.voxel_size_m * opts.voxel_size_m, min_pop));
      continue;
    }
    ++populated;
    sum_d += s.displacement;
    sum_d2 += s.displacement * s.displacement;
  }
  if (populated > 0) {
    res.mean_displacement = sum_d / populated;
    res.std_displacement = std::sqrt(std::max(0.0, sum_d2 / populated - res.mean_displacement * res.mean_displacement));
  }
  if (!empty.empty()) {
    res.reason = fmt::format("under-populated seeds: {}", fmt::join(empty, ", "));
    return res;
  }
  if (!opts.axis_band && res.mean_displacement > opts.max_mean_displacement) {
    res.reason = fmt::format("mean seed displacement {:.3f} exceeds {:.3f}", res.mean_displacement, opts.max_mean_displacement);
    return res;
  }
  res.accepted = true;
  res.reason = "accepted";
  return res;
}

}  // namespace sscreg::fragment
