#include "core/preprocess/static_filter.hpp"

#include <algorithm>

#include <Eigen/Eigenvalues>
#include <tbb/parallel_for.h>

#include "core/fine/local_pca.hpp"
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
  tbb::parallel_for(std::size_t(0), tp.size(), [&](std::size_t v) {
    std::uint32_t j = 0;
    float dd = 0;
    if (!reference.nearest(tp[v], max_d2, j, dd)) voxel_class[v] = 1;
  });
  fine::for_each_local_pca(tp, tree, opts.neighbors, [&](std::size_t v, const Eigen::Vector3d* ev, const Eigen::Matrix3d*) {
    if (voxel_class[v] == 0 && ev && (*ev)(2) > 0 && (*ev)(0) / (*ev)(2) > opts.max_scattering) voxel_class[v] = 2;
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
