#include "core/fine/planar_voxels.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

namespace sscreg::fine {

namespace {

struct Entry {
  std::uint64_t voxel;
  std::uint32_t index;
  bool target;
  bool operator<(const Entry& o) const {
    return voxel != o.voxel ? voxel < o.voxel : (target != o.target ? target < o.target : index < o.index);
  }
};

}  // namespace

PlanarVoxelResult select_planar_voxels(const std::vector<Eigen::Vector3f>& source, const std::vector<Eigen::Vector3f>& source_normals,
                                       const std::vector<Eigen::Vector3f>& target, const std::vector<Eigen::Vector3f>& target_normals,
                                       const PlanarVoxelOptions& opts) {
  PlanarVoxelResult res;
  if (source.empty() || target.empty()) return res;
  // Joint AABB, then 21-bit voxel indices per axis (2,000 km at 1 m) from its lattice corner.
  Eigen::Vector3f lo = source[0], hi = source[0];
  for (const auto* cloud : {&source, &target})
    for (const auto& p : *cloud) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
  // The lattice is the frame's own (multiples of the voxel size), so voxels do not move with
  // the clouds' extent; the job-local origin is a whole metre, so this is the absolute lattice.
  const double inv = 1.0 / opts.voxel_size_m;
  lo = ((lo.cast<double>() * inv).array().floor() * opts.voxel_size_m).cast<float>().matrix();
  auto key = [&](const Eigen::Vector3f& p) {
    const Eigen::Vector3d q = (p - lo).cast<double>() * inv;
    return (static_cast<std::uint64_t>(q.x()) << 42) | (static_cast<std::uint64_t>(q.y()) << 21) | static_cast<std::uint64_t>(q.z());
  };
  std::vector<Entry> e(source.size() + target.size());
  tbb::parallel_for(std::size_t(0), source.size(), [&](std::size_t i) { e[i] = {key(source[i]), static_cast<std::uint32_t>(i), false}; });
  tbb::parallel_for(std::size_t(0), target.size(),
                    [&](std::size_t i) { e[source.size() + i] = {key(target[i]), static_cast<std::uint32_t>(i), true}; });
  tbb::parallel_sort(e.begin(), e.end());
  std::vector<std::size_t> starts;
  for (std::size_t i = 0; i < e.size(); ++i)
    if (i == 0 || e[i].voxel != e[i - 1].voxel) starts.push_back(i);
  starts.push_back(e.size());
  res.voxels_occupied = starts.size() - 1;

  const double cos_max = std::cos(opts.max_angle_deg * M_PI / 180.0);
  std::vector<char> considered(res.voxels_occupied, 0), planar(res.voxels_occupied, 0);
  tbb::parallel_for(std::size_t(0), res.voxels_occupied, [&](std::size_t v) {
    const std::size_t b = starts[v], end = starts[v + 1];
    if (end - b < opts.min_points || e[b].target || !e[end - 1].target) return;  // sorted: source first
    considered[v] = 1;
    auto normal = [&](const Entry& x) -> const Eigen::Vector3f& {
      return x.target ? target_normals[x.index] : source_normals[x.index];
    };
    // The sign-free dominant direction: top eigenvector of sum n n^T.
    Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
    std::size_t m = 0;
    for (std::size_t k = b; k < end; ++k) {
      const Eigen::Vector3d n = normal(e[k]).cast<double>();
      if (n.squaredNorm() < 0.5) continue;
      S.noalias() += n * n.transpose();
      ++m;
    }
    if (m == 0) return;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
    es.computeDirect(S);
    const Eigen::Vector3d dominant = es.eigenvectors().col(2);
    // Flip every normal towards it, average, count those within the angle [eq. 1].
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (std::size_t k = b; k < end; ++k) {
      const Eigen::Vector3d n = normal(e[k]).cast<double>();
      if (n.squaredNorm() < 0.5) continue;
      mean += n.dot(dominant) >= 0 ? n : -n;
    }
    if (mean.norm() < 1e-12) return;
    mean.normalize();
    std::size_t consistent = 0;
    for (std::size_t k = b; k < end; ++k) {
      const Eigen::Vector3d n = normal(e[k]).cast<double>();
      if (n.squaredNorm() < 0.5) continue;
      if (std::abs(n.dot(mean)) >= cos_max) ++consistent;
    }
    // C over all points of the voxel (points without a normal count as inconsistent).
    planar[v] = static_cast<double>(consistent) / static_cast<double>(end - b) >= opts.min_consistency;
  });
  for (std::size_t v = 0; v < res.voxels_occupied; ++v) {
    res.voxels_considered += considered[v];
    if (!planar[v]) continue;
    ++res.voxels_planar;
    for (std::size_t k = starts[v]; k < starts[v + 1]; ++k)
      (e[k].target ? res.target_indices : res.source_indices).push_back(e[k].index);
  }
  std::sort(res.source_indices.begin(), res.source_indices.end());
  std::sort(res.target_indices.begin(), res.target_indices.end());
  return res;
}

}  // namespace sscreg::fine
