#include "core/coarse/gror.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <tbb/parallel_for.h>

namespace sscreg::coarse {

Eigen::Matrix4d rigid_fit(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst) {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  const std::size_t n = std::min(src.size(), dst.size());
  if (n < 3) return T;
  Eigen::Vector3d ms = Eigen::Vector3d::Zero(), md = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    ms += src[i];
    md += dst[i];
  }
  ms /= static_cast<double>(n);
  md /= static_cast<double>(n);
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < n; ++i) H += (src[i] - ms) * (dst[i] - md).transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0) D(2, 2) = -1.0;  // no reflection
  const Eigen::Matrix3d R = svd.matrixV() * D * svd.matrixU().transpose();
  T.topLeftCorner<3, 3>() = R;
  T.topRightCorner<3, 1>() = md - R * ms;
  return T;
}

namespace {

bool consistent(const Correspondence& a, const Correspondence& b, const GrorOptions& o) {
  const float ds = (a.source - b.source).norm(), dt = (a.target - b.target).norm();
  return std::max(ds, dt) >= o.min_pair_distance_m && std::abs(ds - dt) < o.consistency_m;
}

std::size_t count_inliers(const std::vector<Correspondence>& c, const Eigen::Matrix4d& T, double tol,
                          std::vector<std::uint32_t>* which = nullptr) {
  const Eigen::Matrix3f R = T.topLeftCorner<3, 3>().cast<float>();
  const Eigen::Vector3f t = T.topRightCorner<3, 1>().cast<float>();
  const float tol2 = static_cast<float>(tol * tol);
  std::size_t n = 0;
  for (std::size_t i = 0; i < c.size(); ++i)
    if ((R * c[i].source + t - c[i].target).squaredNorm() < tol2) {
      ++n;
      if (which) which->push_back(static_cast<std::uint32_t>(i));
    }
  return n;
}

}  // namespace

GrorResult gror(const std::vector<Correspondence>& c, const GrorOptions& opts) {
  GrorResult res;
  res.correspondences = c.size();
  const std::size_t n = c.size();
  if (n < 3) {
    res.reason = "fewer than 3 correspondences";
    return res;
  }
  // Node reliability: consistent partners among all correspondences.
  std::vector<std::uint32_t> degree(n, 0);
  tbb::parallel_for(std::size_t(0), n, [&](std::size_t i) {
    std::uint32_t d = 0;
    for (std::size_t j = 0; j < n; ++j)
      if (j != i && consistent(c[i], c[j], opts)) ++d;
    degree[i] = d;
  });
  // Ordinal selection: the top K by reliability (ties by index: deterministic).
  std::vector<std::uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  std::stable_sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) { return degree[a] > degree[b]; });
  const std::size_t K = std::min(n, opts.top_k);
  order.resize(K);
  res.kept = K;
  res.max_reliability = degree[order[0]];
  // Adjacency among the kept nodes.
  std::vector<std::vector<char>> adj(K, std::vector<char>(K, 0));
  tbb::parallel_for(std::size_t(0), K, [&](std::size_t a) {
    for (std::size_t b = 0; b < K; ++b) adj[a][b] = a != b && consistent(c[order[a]], c[order[b]], opts);
  });
  // Hypotheses: from each of the most reliable seeds, greedily grow a mutually consistent
  // set (partners in reliability order); fit; score by inliers over all correspondences.
  const std::size_t S = std::min(K, opts.seeds);
  struct Hyp {
    Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
    std::size_t inliers = 0, clique = 0;
  };
  std::vector<Hyp> hyps(S);
  tbb::parallel_for(std::size_t(0), S, [&](std::size_t s) {
    std::vector<std::size_t> set = {s};
    for (std::size_t b = 0; b < K; ++b) {
      if (b == s || !adj[s][b]) continue;
      bool ok = true;
      for (auto m : set)
        if (!adj[m][b]) {
          ok = false;
          break;
        }
      if (ok) set.push_back(b);
    }
    if (set.size() < 3) return;
    std::vector<Eigen::Vector3d> ps, qs;
    for (auto m : set) {
      ps.push_back(c[order[m]].source.cast<double>());
      qs.push_back(c[order[m]].target.cast<double>());
    }
    hyps[s].T = rigid_fit(ps, qs);
    hyps[s].clique = set.size();
    hyps[s].inliers = count_inliers(c, hyps[s].T, opts.inlier_m);
  });
  std::size_t best = 0;
  for (std::size_t s = 1; s < S; ++s)
    if (hyps[s].inliers > hyps[best].inliers) best = s;
  if (hyps[best].inliers < 3) {
    res.reason = "no consistent set of 3 or more correspondences";
    return res;
  }
  // Refine on all inliers (twice: the inlier set can grow).
  Eigen::Matrix4d T = hyps[best].T;
  for (int it = 0; it < 2; ++it) {
    std::vector<std::uint32_t> in;
    count_inliers(c, T, opts.inlier_m, &in);
    if (in.size() < 3) break;
    std::vector<Eigen::Vector3d> ps, qs;
    for (auto i : in) {
      ps.push_back(c[i].source.cast<double>());
      qs.push_back(c[i].target.cast<double>());
    }
    T = rigid_fit(ps, qs);
  }
  res.T_target_source = T;
  res.clique = hyps[best].clique;
  res.inliers = count_inliers(c, T, opts.inlier_m);
  res.found = true;
  return res;
}

}  // namespace sscreg::coarse
