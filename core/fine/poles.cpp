#include "core/fine/poles.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <unordered_map>

#include <Eigen/Dense>

namespace sscreg::fine {

namespace {

struct Voxel {
  Eigen::Vector3i cell;
  std::vector<std::uint32_t> src, tgt;
};

// Joint voxel key from integer cell coordinates (21 bits each, offset so negatives fit).
std::uint64_t key_of(std::int64_t x, std::int64_t y, std::int64_t z) {
  constexpr std::int64_t kOff = 1 << 20;
  return (static_cast<std::uint64_t>(x + kOff) << 42) | (static_cast<std::uint64_t>(y + kOff) << 21) |
         static_cast<std::uint64_t>(z + kOff);
}

// The algebraic circle through the points (x^2 + y^2 + D x + E y + F = 0 by least squares):
// biased on a short arc, but on the arc's concave side, where the geometric fit starts.
Eigen::Vector2d kasa_centre(const std::vector<Eigen::Vector2d>& pts) {
  Eigen::Vector2d m = Eigen::Vector2d::Zero();
  for (const auto& p : pts) m += p;
  m /= static_cast<double>(pts.size());
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const auto& p : pts) {
    const Eigen::Vector2d d = p - m;
    const Eigen::Vector3d row(d.x(), d.y(), 1.0);
    A.noalias() += row * row.transpose();
    b += row * -(d.squaredNorm());
  }
  const Eigen::Vector3d x = A.ldlt().solve(b);
  return x.allFinite() ? Eigen::Vector2d(m - 0.5 * x.head<2>()) : m;
}

// Circle of a shared radius r with centre a for the source points and b for the target points:
// min sum (|p - a| - r)^2 + sum (|q - b| - r)^2 by Gauss-Newton from each cloud's algebraic circle.
bool fit_pair(const std::vector<Eigen::Vector2d>& s, const std::vector<Eigen::Vector2d>& t, Pole& pole) {
  Eigen::Vector2d a = kasa_centre(s), b = kasa_centre(t);
  double r = 0.0;
  for (const auto& p : s) r += (p - a).norm();
  for (const auto& q : t) r += (q - b).norm();
  r /= static_cast<double>(s.size() + t.size());
  for (int it = 0; it < 50; ++it) {
    Eigen::Matrix<double, 5, 5> H = Eigen::Matrix<double, 5, 5>::Zero();
    Eigen::Matrix<double, 5, 1> g = Eigen::Matrix<double, 5, 1>::Zero();
    auto add = [&](const std::vector<Eigen::Vector2d>& pts, const Eigen::Vector2d& c, int off) {
      for (const auto& p : pts) {
        const Eigen::Vector2d d = p - c;
        const double n = d.norm();
        if (n < 1e-9) continue;
        Eigen::Matrix<double, 5, 1> J = Eigen::Matrix<double, 5, 1>::Zero();
        J.segment<2>(off) = -d / n;
        J(4) = -1.0;
        const double e = n - r;
        H.noalias() += J * J.transpose();
        g.noalias() += J * e;
      }
    };
    add(s, a, 0);
    add(t, b, 2);
    const Eigen::Matrix<double, 5, 1> step = H.ldlt().solve(-g);
    if (!step.allFinite()) return false;
    a += step.segment<2>(0);
    b += step.segment<2>(2);
    r += step(4);
    if (step.norm() < 1e-8) break;
  }
  double sum = 0.0;
  for (const auto& p : s) sum += std::pow((p - a).norm() - r, 2);
  for (const auto& q : t) sum += std::pow((q - b).norm() - r, 2);
  pole.source_centre = a;
  pole.target_centre = b;
  pole.radius = r;
  pole.rms_m = std::sqrt(sum / static_cast<double>(s.size() + t.size()));
  return true;
}

}  // namespace

std::vector<Pole> find_poles(const std::vector<Eigen::Vector3f>& source, const std::vector<Eigen::Vector3f>& source_normals,
                             const std::vector<Eigen::Vector3f>& target, const std::vector<Eigen::Vector3f>& target_normals,
                             const PoleOptions& opts) {
  std::vector<Pole> poles;
  const double inv = 1.0 / opts.voxel_size_m;
  auto cell = [&](const Eigen::Vector3f& p) {
    return Eigen::Vector3i(static_cast<int>(std::floor(p.x() * inv)), static_cast<int>(std::floor(p.y() * inv)),
                           static_cast<int>(std::floor(p.z() * inv)));
  };
  std::unordered_map<std::uint64_t, Voxel> voxels;
  for (std::size_t i = 0; i < source.size(); ++i) {
    const Eigen::Vector3i c = cell(source[i]);
    Voxel& v = voxels[key_of(c.x(), c.y(), c.z())];
    v.cell = c;
    v.src.push_back(static_cast<std::uint32_t>(i));
  }
  for (std::size_t i = 0; i < target.size(); ++i) {
    const Eigen::Vector3i c = cell(target[i]);
    const auto it = voxels.find(key_of(c.x(), c.y(), c.z()));
    if (it != voxels.end()) it->second.tgt.push_back(static_cast<std::uint32_t>(i));
  }
  // Pole voxels, by column.
  std::map<std::pair<int, int>, std::vector<int>> columns;  // (x, y) -> z of the pole voxels
  for (const auto& [key, v] : voxels) {
    if (v.tgt.empty() || v.src.size() + v.tgt.size() < opts.min_points) continue;
    Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
    std::size_t m = 0;
    Eigen::Vector2f lo = Eigen::Vector2f::Constant(1e30f), hi = -lo;
    auto take = [&](const Eigen::Vector3f& p, const Eigen::Vector3f& nf) {
      lo = lo.cwiseMin(p.head<2>());
      hi = hi.cwiseMax(p.head<2>());
      if (nf.squaredNorm() < 0.5f) return;
      const Eigen::Vector3d n = nf.cast<double>();
      S.noalias() += n * n.transpose();
      ++m;
    };
    for (auto i : v.src) take(source[i], source_normals[i]);
    for (auto i : v.tgt) take(target[i], target_normals[i]);
    if (m < 10 || ((hi - lo).array() > static_cast<float>(opts.max_footprint_m)).any()) continue;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
    eig.computeDirect(S / static_cast<double>(m));
    const Eigen::Vector3d ev = eig.eigenvalues();
    if (ev(0) < 0.05 && std::abs(eig.eigenvectors().col(0).z()) > 0.95 && ev(1) > 0.1) {
      columns[{v.cell.x(), v.cell.y()}].push_back(v.cell.z());
    }
  }
  for (auto& [xy, zs] : columns) {
    std::sort(zs.begin(), zs.end());
    // The longest run of consecutive pole voxels.
    std::size_t best_b = 0, best_n = 0;
    for (std::size_t b = 0; b < zs.size();) {
      std::size_t e = b + 1;
      while (e < zs.size() && zs[e] == zs[e - 1] + 1) ++e;
      if (e - b > best_n) {
        best_n = e - b;
        best_b = b;
      }
      b = e;
    }
    if (best_n < static_cast<std::size_t>(opts.min_voxels)) continue;
    std::vector<Eigen::Vector2d> s, t;
    for (std::size_t j = best_b; j < best_b + best_n; ++j) {
      const auto& v = voxels.at(key_of(xy.first, xy.second, zs[j]));
      for (auto i : v.src) s.push_back(source[i].head<2>().cast<double>());
      for (auto i : v.tgt) t.push_back(target[i].head<2>().cast<double>());
    }
    if (s.size() < opts.min_cloud_points || t.size() < opts.min_cloud_points) continue;
    Pole pole;
    pole.source_points = s.size();
    pole.target_points = t.size();
    if (!fit_pair(s, t, pole)) continue;
    if (pole.radius < opts.min_radius_m || pole.radius > opts.max_radius_m || pole.rms_m > opts.max_rms_m) continue;
    if ((pole.source_centre - pole.target_centre).norm() > opts.max_footprint_m) continue;
    poles.push_back(pole);
  }
  return poles;
}

}  // namespace sscreg::fine
