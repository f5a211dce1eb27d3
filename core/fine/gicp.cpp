#include "core/fine/gicp.hpp"

#include "core/fine/local_pca.hpp"

#include <cmath>
#include <limits>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

namespace sscreg::fine {

namespace {

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

// Sums of one linearisation pass.
struct Linearisation {
  Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
  double error = 0.0;
  double sq_dist = 0.0;
  std::size_t count = 0;

  void join(const Linearisation& o) {
    H += o.H;
    g += o.g;
    error += o.error;
    sq_dist += o.sq_dist;
    count += o.count;
  }
};

// One GICP factor [Segal 2009, eq. 2]: r = q - T p, W = (Cq + R Cp R^T)^-1, left perturbation.
void linearise_point(std::size_t i, const std::vector<Eigen::Vector3f>& src, const std::vector<Eigen::Matrix3f>& src_cov,
                     const GicpTarget& tgt, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, float max_sq, Linearisation& acc) {
  const Eigen::Vector3d p = R * src[i].cast<double>() + t;
  std::uint32_t j = 0;
  float d2 = 0.0f;
  if (!tgt.tree->nearest(p.cast<float>(), max_sq, j, d2)) return;
  const Eigen::Vector3d r = (*tgt.points)[j].cast<double>() - p;
  const Eigen::Matrix3d C = (*tgt.covariances)[j].cast<double>() + R * src_cov[i].cast<double>() * R.transpose();
  const Eigen::Matrix3d W = C.inverse();
  Eigen::Matrix<double, 3, 6> J;
  J.leftCols<3>() = skew(p);
  J.rightCols<3>() = -Eigen::Matrix3d::Identity();
  const Eigen::Matrix<double, 6, 3> JtW = J.transpose() * W;
  acc.H.noalias() += JtW * J;
  acc.g.noalias() += JtW * r;
  acc.error += r.dot(W * r);
  acc.sq_dist += r.squaredNorm();
  ++acc.count;
}

Linearisation linearise(const std::vector<Eigen::Vector3f>& src, const std::vector<Eigen::Matrix3f>& src_cov, const GicpTarget& tgt,
                        const Eigen::Matrix4d& T, float max_sq, bool parallel) {
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = T.topRightCorner<3, 1>();
  if (!parallel) {
    Linearisation acc;
    for (std::size_t i = 0; i < src.size(); ++i) linearise_point(i, src, src_cov, tgt, R, t, max_sq, acc);
    return acc;
  }
  // Deterministic: fixed chunks, fixed join order, whatever the thread count.
  return tbb::parallel_deterministic_reduce(
      tbb::blocked_range<std::size_t>(0, src.size(), 2048), Linearisation(),
      [&](const tbb::blocked_range<std::size_t>& r, Linearisation acc) {
        for (std::size_t i = r.begin(); i < r.end(); ++i) linearise_point(i, src, src_cov, tgt, R, t, max_sq, acc);
        return acc;
      },
      [](Linearisation a, const Linearisation& b) {
        a.join(b);
        return a;
      });
}

}  // namespace

std::vector<Eigen::Matrix3f> estimate_covariances(const std::vector<Eigen::Vector3f>& points, const KdTree& tree,
                                                  const CovarianceOptions& opts) {
  std::vector<Eigen::Matrix3f> covs(points.size());
  const Eigen::Vector3d lambda(opts.plane_epsilon, 1.0, 1.0);  // the plane model
  for_each_local_pca(points, tree, opts.num_neighbors, [&](std::size_t i, const Eigen::Vector3d*, const Eigen::Matrix3d* V) {
    covs[i] = V ? Eigen::Matrix3f((*V * lambda.asDiagonal() * V->transpose()).cast<float>()) : Eigen::Matrix3f::Identity();
  });
  return covs;
}

std::vector<Eigen::Vector3f> estimate_normals(const std::vector<Eigen::Vector3f>& points, const KdTree& tree, int num_neighbors) {
  std::vector<Eigen::Vector3f> normals(points.size());
  for_each_local_pca(points, tree, num_neighbors, [&](std::size_t i, const Eigen::Vector3d*, const Eigen::Matrix3d* V) {
    normals[i] = V ? Eigen::Vector3f(V->col(0).cast<float>()) : Eigen::Vector3f::Zero();
  });
  return normals;
}

void estimate_normals_and_covariances(const std::vector<Eigen::Vector3f>& points, const KdTree& tree,
                                      const CovarianceOptions& opts, std::vector<Eigen::Vector3f>& normals,
                                      std::vector<Eigen::Matrix3f>& covariances) {
  normals.assign(points.size(), Eigen::Vector3f::Zero());
  covariances.assign(points.size(), Eigen::Matrix3f::Identity());
  const Eigen::Vector3d lambda(opts.plane_epsilon, 1.0, 1.0);
  for_each_local_pca(points, tree, opts.num_neighbors, [&](std::size_t i, const Eigen::Vector3d*, const Eigen::Matrix3d* V) {
    if (!V) return;
    normals[i] = V->col(0).cast<float>();
    covariances[i] = (*V * lambda.asDiagonal() * V->transpose()).cast<float>();
  });
}

GicpResult gicp(const std::vector<Eigen::Vector3f>& source, const std::vector<Eigen::Matrix3f>& source_covariances,
                const GicpTarget& target, const Eigen::Matrix4d& initial, const GicpOptions& opts) {
  GicpResult res;
  res.T_target_source = initial;
  if (source.empty() || target.points == nullptr || target.points->empty()) {
    res.reason = "empty source or target";
    return res;
  }
  const float max_sq = static_cast<float>(opts.max_correspondence_distance_m * opts.max_correspondence_distance_m);
  Linearisation lin;
  // Correspondence changes can leave Gauss-Newton in a limit cycle of tiny updates: stop
  // when the mean cost has not improved for `kStall` iterations and keep the best pose.
  constexpr int kStall = 5;
  double best_mean = std::numeric_limits<double>::infinity();
  Eigen::Matrix4d best_T = res.T_target_source;
  int stall = 0;
  for (res.iterations = 0; res.iterations < opts.max_iterations; ++res.iterations) {
    lin = linearise(source, source_covariances, target, res.T_target_source, max_sq, opts.parallel);
    if (lin.count < 6) {
      res.reason = "fewer than 6 correspondences";
      break;
    }
    const double mean = lin.error / static_cast<double>(lin.count);
    if (mean < best_mean * (1.0 - 1e-9)) {
      best_mean = mean;
      best_T = res.T_target_source;
      stall = 0;
    } else if (++stall >= kStall) {
      res.T_target_source = best_T;
      res.converged = true;
      res.reason = "cost stalled: no decrease in 5 iterations (best pose kept)";
      lin = linearise(source, source_covariances, target, res.T_target_source, max_sq, opts.parallel);
      break;
    }
    const Eigen::Matrix<double, 6, 1> delta = lin.H.ldlt().solve(-lin.g);
    if (!delta.allFinite()) {
      res.reason = "singular system";
      break;
    }
    const Eigen::Vector3d w = delta.head<3>(), v = delta.tail<3>();
    Eigen::Matrix4d U = Eigen::Matrix4d::Identity();
    if (w.norm() > 0) U.topLeftCorner<3, 3>() = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
    U.topRightCorner<3, 1>() = v;
    res.T_target_source = U * res.T_target_source;
    if (w.norm() < opts.rotation_eps_rad && v.norm() < opts.translation_eps_m) {
      res.converged = true;
      res.reason = "update below tolerance";
      ++res.iterations;
      lin = linearise(source, source_covariances, target, res.T_target_source, max_sq, opts.parallel);
      break;
    }
  }
  if (res.reason.empty()) res.reason = "iteration limit";
  res.correspondences = lin.count;
  res.rmse_m = lin.count ? std::sqrt(lin.sq_dist / static_cast<double>(lin.count)) : 0.0;
  res.fitness = static_cast<double>(lin.count) / static_cast<double>(source.size());
  res.error = lin.error;
  res.hessian = lin.H;
  return res;
}

}  // namespace sscreg::fine
