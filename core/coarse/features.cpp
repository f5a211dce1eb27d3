#include "core/coarse/features.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include <Eigen/Eigenvalues>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace sscreg::coarse {

std::vector<std::uint32_t> iss_keypoints(const std::vector<Eigen::Vector3f>& points, const fine::KdTree& tree,
                                         const IssOptions& opts) {
  const std::size_t n = points.size();
  // Saliency: the smallest eigenvalue of the weighted scatter matrix (0 = not a candidate).
  std::vector<float> saliency(n, 0.0f);
  // Weights 1/|N(p_j)| (density compensation, as in ISS) need every point's neighbour count.
  std::vector<std::uint32_t> count(n, 0);
  const float rs = static_cast<float>(opts.salient_radius_m);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 512), [&](const tbb::blocked_range<std::size_t>& r) {
    std::vector<std::uint32_t> nb;
    for (std::size_t i = r.begin(); i < r.end(); ++i) count[i] = static_cast<std::uint32_t>(tree.radius(points[i], rs, nb));
  });
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 512), [&](const tbb::blocked_range<std::size_t>& r) {
    std::vector<std::uint32_t> nb;
    for (std::size_t i = r.begin(); i < r.end(); ++i) {
      if (tree.radius(points[i], rs, nb) < static_cast<std::size_t>(opts.min_neighbors)) continue;
      const Eigen::Vector3d c = points[i].cast<double>();
      Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
      double wsum = 0.0;
      for (auto j : nb) {
        const double w = 1.0 / std::max<std::uint32_t>(1, count[j]);
        const Eigen::Vector3d d = points[j].cast<double>() - c;
        S.noalias() += w * d * d.transpose();
        wsum += w;
      }
      S /= wsum;
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
      es.computeDirect(S, Eigen::EigenvaluesOnly);
      const double l3 = es.eigenvalues()(0), l2 = es.eigenvalues()(1), l1 = es.eigenvalues()(2);
      if (l1 <= 0 || l2 <= 0) continue;
      if (l2 / l1 < opts.gamma21 && l3 / l2 < opts.gamma32 && l3 >= opts.min_l3_ratio * l1) saliency[i] = static_cast<float>(l3);
    }
  });
  // Non-maximum suppression: keep a candidate that is the most salient within the radius
  // (ties broken by index, so the result is deterministic).
  std::vector<char> keep(n, 0);
  const float rn = static_cast<float>(opts.non_max_radius_m);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 512), [&](const tbb::blocked_range<std::size_t>& r) {
    std::vector<std::uint32_t> nb;
    for (std::size_t i = r.begin(); i < r.end(); ++i) {
      if (saliency[i] <= 0.0f) continue;
      tree.radius(points[i], rn, nb);
      bool is_max = true;
      for (auto j : nb)
        if (j != i && (saliency[j] > saliency[i] || (saliency[j] == saliency[i] && j < i))) {
          is_max = false;
          break;
        }
      keep[i] = is_max;
    }
  });
  std::vector<std::uint32_t> out;
  for (std::size_t i = 0; i < n; ++i)
    if (keep[i]) out.push_back(static_cast<std::uint32_t>(i));
  std::stable_sort(out.begin(), out.end(), [&](std::uint32_t a, std::uint32_t b) { return saliency[a] > saliency[b]; });
  if (out.size() > opts.max_keypoints) out.resize(opts.max_keypoints);
  return out;
}

namespace {

using Spfh = std::array<float, 3 * kFpfhBins>;

int bin(double v, double lo, double hi) {
  const int b = static_cast<int>(std::floor((v - lo) / (hi - lo) * kFpfhBins));
  return std::clamp(b, 0, kFpfhBins - 1);
}

// The simplified point feature histogram of point i over its neighbours `nb`, each
// histogram normalised to 100.
Spfh spfh(const std::vector<Eigen::Vector3f>& points, const std::vector<Eigen::Vector3f>& normals, std::uint32_t i,
          const std::vector<std::uint32_t>& nb) {
  Spfh h{};
  const Eigen::Vector3d p = points[i].cast<double>(), u = normals[i].cast<double>();
  int m = 0;
  for (auto j : nb) {
    if (j == i) continue;
    Eigen::Vector3d d = points[j].cast<double>() - p;
    const double len = d.norm();
    if (len < 1e-9) continue;
    d /= len;
    const Eigen::Vector3d nt = normals[j].cast<double>();
    Eigen::Vector3d v = d.cross(u);
    const double vn = v.norm();
    if (vn < 1e-9) continue;  // the neighbour lies along the normal: no Darboux frame
    v /= vn;
    const Eigen::Vector3d w = u.cross(v);
    const double alpha = std::abs(v.dot(nt));
    const double phi = std::abs(u.dot(d));
    const double theta = std::atan2(std::abs(w.dot(nt)), std::abs(u.dot(nt)));
    h[static_cast<std::size_t>(bin(alpha, 0.0, 1.0))] += 1.0f;
    h[static_cast<std::size_t>(kFpfhBins + bin(phi, 0.0, 1.0))] += 1.0f;
    h[static_cast<std::size_t>(2 * kFpfhBins + bin(theta, 0.0, M_PI / 2))] += 1.0f;
    ++m;
  }
  if (m > 0)
    for (auto& x : h) x *= 100.0f / static_cast<float>(m);
  return h;
}

}  // namespace

std::vector<Fpfh> fpfh(const std::vector<Eigen::Vector3f>& points, const std::vector<Eigen::Vector3f>& normals,
                       const fine::KdTree& tree, const std::vector<std::uint32_t>& at, double radius_m) {
  const float r = static_cast<float>(radius_m);
  // SPFH is needed for the keypoints and all their neighbours: compute it lazily per point
  // once (the set of needed points, then in parallel).
  std::vector<char> need(points.size(), 0);
  std::vector<std::vector<std::uint32_t>> nbs(at.size());
  tbb::parallel_for(std::size_t(0), at.size(), [&](std::size_t k) { tree.radius(points[at[k]], r, nbs[k]); });
  for (std::size_t k = 0; k < at.size(); ++k) {
    need[at[k]] = 1;
    for (auto j : nbs[k]) need[j] = 1;
  }
  std::vector<std::uint32_t> needed;
  for (std::size_t i = 0; i < points.size(); ++i)
    if (need[i]) needed.push_back(static_cast<std::uint32_t>(i));
  std::vector<Spfh> s(points.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, needed.size(), 64), [&](const tbb::blocked_range<std::size_t>& rg) {
    std::vector<std::uint32_t> nb;
    for (std::size_t q = rg.begin(); q < rg.end(); ++q) {
      const std::uint32_t i = needed[q];
      tree.radius(points[i], r, nb);
      s[i] = spfh(points, normals, i, nb);
    }
  });
  std::vector<Fpfh> out(at.size());
  tbb::parallel_for(std::size_t(0), at.size(), [&](std::size_t k) {
    const std::uint32_t i = at[k];
    Fpfh f = s[i];
    const auto& nb = nbs[k];
    if (nb.size() < 3) {
      out[k] = Fpfh{};
      return;
    }
    // FPFH(p) = SPFH(p) + 1/k sum_j SPFH(p_j) / w_j, w_j the distance to p_j.
    Fpfh acc{};
    int m = 0;
    for (auto j : nb) {
      if (j == i) continue;
      const float w = (points[j] - points[i]).norm();
      if (w < 1e-6f) continue;
      for (std::size_t b = 0; b < acc.size(); ++b) acc[b] += s[j][b] / w;
      ++m;
    }
    if (m > 0)
      for (std::size_t b = 0; b < f.size(); ++b) f[b] += acc[b] / static_cast<float>(m);
    // Renormalise each histogram to 100.
    for (int hgram = 0; hgram < 3; ++hgram) {
      float sum = 0.0f;
      for (int b = 0; b < kFpfhBins; ++b) sum += f[static_cast<std::size_t>(hgram * kFpfhBins + b)];
      if (sum > 0)
        for (int b = 0; b < kFpfhBins; ++b) f[static_cast<std::size_t>(hgram * kFpfhBins + b)] *= 100.0f / sum;
    }
    out[k] = f;
  });
  return out;
}

void nearest_descriptors(const std::vector<Fpfh>& a, const std::vector<Fpfh>& b, std::vector<std::uint32_t>& index,
                         std::vector<float>& sq_dist) {
  index.assign(a.size(), 0);
  sq_dist.assign(a.size(), std::numeric_limits<float>::infinity());
  if (b.empty()) return;
  // Brute force: keypoint sets are capped at a few thousand, and 33-D kd-trees gain little.
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, a.size(), 16), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t i = r.begin(); i < r.end(); ++i) {
      float best = std::numeric_limits<float>::infinity();
      std::uint32_t bi = 0;
      for (std::size_t j = 0; j < b.size(); ++j) {
        float d = 0.0f;
        for (std::size_t k = 0; k < a[i].size(); ++k) {
          const float e = a[i][k] - b[j][k];
          d += e * e;
        }
        if (d < best) {
          best = d;
          bi = static_cast<std::uint32_t>(j);
        }
      }
      index[i] = bi;
      sq_dist[i] = best;
    }
  });
}

}  // namespace sscreg::coarse
