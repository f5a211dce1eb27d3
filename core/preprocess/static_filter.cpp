#include "core/preprocess/static_filter.hpp"

#include <algorithm>

#include <Eigen/Eigenvalues>
#include <tbb/parallel_for.h>

#include "core/preprocess/voxel_grid.hpp"

namespace sscreg::preprocess {

bool static_asprs_class(std::uint8_t c) { return c == 0 || c == 1 || c == 2 || c == 6 || c == 11; }

std::vector<bool> geometric_static_mask(const std::vector<Eigen::Vector3f>& points, const fine::KdTree& reference,
                                        const StaticFilterOptions& opts, StaticFilterStats* stats) {
  const std::size_t n = points.size();
  // Eigen-features on a thinned copy: each thinned point speaks for its voxel.
  cloud::Cloud c;
  c.resize(0, cloud::kNone);
  c.xyz = points;
  const VoxelGridResult thin = voxel_downsample(c, {opts.thinning_voxel_m, 1, true});
  const auto& tp = thin.cloud.xyz;
  fine::KdTree tree(tp);
  const float max_d2 = static_cast<float>(opts.max_reference_distance_m * opts.max_reference_distance_m);
  std::vector<std::uint8_t> voxel_class(tp.size(), 0);  // 0 static, 1 far, 2 scattered
  const std::size_t k = static_cast<std::size_t>(std::max(4, opts.neighbors));
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, tp.size(), 512), [&](const tbb::blocked_range<std::size_t>& r) {
    std::vector<std::uint32_t> idx(k);
    std::vector<float> d2(k);
    for (std::size_t v = r.begin(); v < r.end(); ++v) {
      std::uint32_t j = 0;
      float dd = 0;
      if (!reference.nearest(tp[v], max_d2, j, dd)) {
        voxel_class[v] = 1;
        continue;
      }
      const std::size_t m = tree.knn(tp[v], k, idx.data(), d2.data());
      if (m < 4) continue;
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      for (std::size_t q = 0; q < m; ++q) mean += tp[idx[q]].cast<double>();
      mean /= static_cast<double>(m);
      Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
      for (std::size_t q = 0; q < m; ++q) {
        const Eigen::Vector3d d = tp[idx[q]].cast<double>() - mean;
        C += d * d.transpose();
      }
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
      es.computeDirect(C, Eigen::EigenvaluesOnly);
      const auto ev = es.eigenvalues();
      if (ev(2) > 0 && ev(0) / ev(2) > opts.max_scattering) voxel_class[v] = 2;
    }
  });
  // Back to every point through its voxel.
  std::vector<bool> mask(n, true);
  StaticFilterStats s;
  s.input = n;
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint8_t vc = voxel_class[thin.voxel_of[i]];
    if (vc == 1) ++s.far_from_reference;
    if (vc == 2) ++s.scattered;
    mask[i] = vc == 0;
    s.kept += mask[i];
  }
  if (stats) *stats = s;
  return mask;
}

}  // namespace sscreg::preprocess
