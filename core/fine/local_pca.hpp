#pragma once
/// \file The k-neighbourhood PCA shared by normals, GICP covariances and the eigen-features
/// of the static-structure filter.

#include <algorithm>
#include <cstdint>
#include <limits>
#include <vector>

#include <Eigen/Eigenvalues>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "core/fine/kdtree.hpp"

namespace sscreg::fine {

/// Calls f(i, eigenvalues, eigenvectors) for every point with the PCA of its k nearest
/// neighbours (ascending eigenvalues, closed-form 3x3 solver), or f(i, nullptr, nullptr)
/// when fewer than 3 neighbours exist. Threading: parallel over points; f must be safe to
/// call concurrently for different i.
template <typename F>
void for_each_local_pca(const std::vector<Eigen::Vector3f>& points, const KdTree& tree, int num_neighbors, F&& f) {
  const std::size_t k = static_cast<std::size_t>(std::max(3, num_neighbors));
  // A tree over these points: visited in its leaf order (the order does not change a result).
  const std::uint32_t* order = tree.size() == points.size() ? tree.leaf_order().data() : nullptr;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, points.size(), 1024), [&](const tbb::blocked_range<std::size_t>& r) {
    std::vector<std::uint32_t> idx(k);
    std::vector<float> d2(k);
    // Neighbouring queries follow each other: the last k-th distance, doubled, bounds
    // this search; when fewer than k lie within it, the search is repeated unbounded (the
    // same neighbours either way).
    float guess = std::numeric_limits<float>::infinity();
    for (std::size_t pos = r.begin(); pos < r.end(); ++pos) {
      const std::size_t i = order ? order[pos] : pos;
      std::size_t n = tree.knn(points[i], k, guess, idx.data(), d2.data());
      if (n < k && guess < std::numeric_limits<float>::infinity()) n = tree.knn(points[i], k, idx.data(), d2.data());
      guess = n == k ? 2.0f * d2[k - 1] : std::numeric_limits<float>::infinity();
      if (n < 3) {
        f(i, static_cast<const Eigen::Vector3d*>(nullptr), static_cast<const Eigen::Matrix3d*>(nullptr));
        continue;
      }
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      for (std::size_t m = 0; m < n; ++m) mean += points[idx[m]].cast<double>();
      mean /= static_cast<double>(n);
      Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
      for (std::size_t m = 0; m < n; ++m) {
        const Eigen::Vector3d d = points[idx[m]].cast<double>() - mean;
        C.noalias() += d * d.transpose();
      }
      C /= static_cast<double>(n);
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
      es.computeDirect(C);
      const Eigen::Vector3d lambda = es.eigenvalues();
      const Eigen::Matrix3d V = es.eigenvectors();
      f(i, &lambda, &V);
    }
  });
}

}  // namespace sscreg::fine
