#include "core/preprocess/outliers.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include <Eigen/Eigenvalues>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "core/fine/kdtree.hpp"

namespace sscreg::preprocess {

const char* outlier_method_name(OutlierOptions::Method m) { return m == OutlierOptions::Method::kLocal ? "local" : "global"; }

std::vector<bool> outlier_mask(const std::vector<Eigen::Vector3f>& points, const OutlierOptions& opts, OutlierStats* stats) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::size_t n = points.size();
  std::vector<bool> keep(n, true);
  OutlierStats st;
  st.input = n;
  const std::size_t k = static_cast<std::size_t>(std::max(1, opts.neighbors));
  if (n > k) {
    const fine::KdTree tree(points);
    // d_i: the mean distance to the k nearest others (the first hit is the point itself);
    // the local test keeps the neighbours to compare with.
    const bool local = opts.method == OutlierOptions::Method::kLocal;
    std::vector<float> d(n);
    std::vector<std::uint32_t> nb(local ? n * k : 0);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096), [&](const tbb::blocked_range<std::size_t>& r) {
      std::vector<std::uint32_t> idx(k + 1);
      std::vector<float> sq(k + 1);
      for (std::size_t i = r.begin(); i < r.end(); ++i) {
        const std::size_t m = tree.knn(points[i], k + 1, idx.data(), sq.data());
        double s = 0.0;
        std::size_t c = 0;
        for (std::size_t j = 0; j < m; ++j) {
          if (idx[j] == i) continue;
          if (c == k) break;
          s += std::sqrt(static_cast<double>(sq[j]));
          if (local) nb[i * k + c] = idx[j];
          ++c;
        }
        for (std::size_t j = c; local && j < k; ++j) nb[i * k + j] = static_cast<std::uint32_t>(i);
        d[i] = c ? static_cast<float>(s / static_cast<double>(c)) : 0.0f;
      }
    });
    double sum = 0.0, sum2 = 0.0;
    for (float v : d) {
      sum += v;
      sum2 += static_cast<double>(v) * v;
    }
    st.mean_distance_m = sum / static_cast<double>(n);
    st.sd_distance_m = std::sqrt(std::max(0.0, sum2 / static_cast<double>(n) - st.mean_distance_m * st.mean_distance_m));
    const double limit = st.mean_distance_m + opts.std_ratio * st.sd_distance_m;
    if (local) {
      std::vector<char> out(n, 0);
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096), [&](const tbb::blocked_range<std::size_t>& r) {
        std::vector<float> around(k);
        for (std::size_t i = r.begin(); i < r.end(); ++i) {
          for (std::size_t j = 0; j < k; ++j) around[j] = d[nb[i * k + j]];
          std::nth_element(around.begin(), around.begin() + static_cast<std::ptrdiff_t>(k / 2), around.end());
          if (d[i] > opts.local_ratio * around[k / 2]) {
            out[i] = 1;
            continue;
          }
          if (d[i] <= limit) continue;
          // Sparse like its neighbours: a surface seen from afar, or returns from the air?
          Eigen::Vector3d mean = points[i].cast<double>();
          for (std::size_t j = 0; j < k; ++j) mean += points[nb[i * k + j]].cast<double>();
          mean /= static_cast<double>(k + 1);
          Eigen::Matrix3d C = (points[i].cast<double>() - mean) * (points[i].cast<double>() - mean).transpose();
          for (std::size_t j = 0; j < k; ++j) {
            const Eigen::Vector3d q = points[nb[i * k + j]].cast<double>() - mean;
            C.noalias() += q * q.transpose();
          }
          Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
          eig.computeDirect(C, Eigen::EigenvaluesOnly);
          const double sum = eig.eigenvalues().sum();
          out[i] = sum > 0 && eig.eigenvalues()(0) / sum > opts.max_scattering;
        }
      });
      for (std::size_t i = 0; i < n; ++i) keep[i] = !out[i];
    } else {
      for (std::size_t i = 0; i < n; ++i) keep[i] = d[i] <= limit;
    }
    for (std::size_t i = 0; i < n; ++i) st.removed += !keep[i];
  }
  st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (stats) *stats = st;
  return keep;
}

}  // namespace sscreg::preprocess
