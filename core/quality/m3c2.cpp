#include "core/quality/m3c2.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Eigenvalues>

namespace sscreg::quality {

bool radius_pca(const Eigen::Vector3d& centre, const IndexedCloud& cloud, double radius_m, std::size_t min_points,
                Eigen::Vector3d& mean, Eigen::Vector3d& lambda, Eigen::Matrix3d& V) {
  std::vector<std::uint32_t> nb;
  cloud.tree->radius(centre.cast<float>(), static_cast<float>(radius_m), nb);
  if (nb.size() < std::max<std::size_t>(3, min_points)) return false;
  mean.setZero();
  for (auto i : nb) mean += (*cloud.points)[i].cast<double>();
  mean /= static_cast<double>(nb.size());
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (auto i : nb) {
    const Eigen::Vector3d d = (*cloud.points)[i].cast<double>() - mean;
    C += d * d.transpose();
  }
  C /= static_cast<double>(nb.size());
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
  es.computeDirect(C);
  lambda = es.eigenvalues();
  V = es.eigenvectors();
  return true;
}

Eigen::Vector3d normal_at(const Eigen::Vector3d& core, const IndexedCloud& cloud, double radius_m, const Eigen::Vector3d& towards) {
  Eigen::Vector3d mean, lambda;
  Eigen::Matrix3d V;
  if (!radius_pca(core, cloud, radius_m, 3, mean, lambda, V)) return Eigen::Vector3d::Zero();
  Eigen::Vector3d n = V.col(0).normalized();
  if (towards.squaredNorm() > 0 && n.dot(towards) < 0) n = -n;
  return n;
}

double lod95(double sigma1, std::size_t n1, double sigma2, std::size_t n2, double reg) {
  if (n1 == 0 || n2 == 0) return std::numeric_limits<double>::infinity();
  return 1.96 * (std::sqrt(sigma1 * sigma1 / static_cast<double>(n1) + sigma2 * sigma2 / static_cast<double>(n2)) + reg);
}

namespace {

// Positions along the normal of the cloud's points inside the cylinder.
std::vector<double> along(const Eigen::Vector3d& core, const Eigen::Vector3d& n, const IndexedCloud& c, const M3c2Options& o) {
  const double R = o.projection_radius_m, H = o.max_depth_m;
  std::vector<std::uint32_t> nb;
  c.tree->radius(core.cast<float>(), static_cast<float>(std::sqrt(R * R + H * H)), nb);
  std::vector<double> t;
  t.reserve(nb.size());
  for (auto i : nb) {
    const Eigen::Vector3d d = (*c.points)[i].cast<double>() - core;
    const double a = d.dot(n);
    if (std::abs(a) > H) continue;
    if ((d - a * n).squaredNorm() > R * R) continue;
    t.push_back(a);
  }
  return t;
}

void stats(std::vector<double>& t, bool median, double& centre, double& sigma) {
  double mean = 0;
  for (double v : t) mean += v;
  mean /= static_cast<double>(t.size());
  double var = 0;
  for (double v : t) var += (v - mean) * (v - mean);
  sigma = t.size() > 1 ? std::sqrt(var / static_cast<double>(t.size() - 1)) : 0.0;
  if (!median) {
    centre = mean;
    return;
  }
  const auto mid = t.begin() + static_cast<std::ptrdiff_t>(t.size() / 2);
  std::nth_element(t.begin(), mid, t.end());
  centre = *mid;
  if (t.size() % 2 == 0) centre = 0.5 * (centre + *std::max_element(t.begin(), mid));
}

}  // namespace

M3c2Result m3c2(const Eigen::Vector3d& core, const Eigen::Vector3d& normal, const IndexedCloud& cloud1,
                const IndexedCloud& cloud2, const M3c2Options& opts) {
  M3c2Result r;
  r.normal = normal;
  auto t1 = along(core, normal, cloud1, opts), t2 = along(core, normal, cloud2, opts);
  r.n1 = t1.size();
  r.n2 = t2.size();
  if (r.n1 < opts.min_points || r.n2 < opts.min_points) return r;
  double c1, c2;
  stats(t1, opts.median, c1, r.sigma1_m);
  stats(t2, opts.median, c2, r.sigma2_m);
  r.distance_m = c2 - c1;
  r.lod95_m = lod95(r.sigma1_m, r.n1, r.sigma2_m, r.n2, opts.registration_error_m);
  r.significant = std::abs(r.distance_m) > r.lod95_m;
  r.valid = true;
  return r;
}

}  // namespace sscreg::quality
