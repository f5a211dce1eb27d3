#include "core/fine/planar_voxels.hpp"

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include <Eigen/Eigenvalues>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

namespace sscreg::fine {

namespace {

struct Entry {
  std::uint64_t voxel;
  std::uint32_t index;
  bool operator<(const Entry& o) const { return voxel != o.voxel ? voxel < o.voxel : index < o.index; }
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
  // Only voxels holding source points can be selected: sort the source into voxels, then
  // give each target point the voxel it falls in (or none) by a hash lookup. The target side
  // (often 5-10x the source) is never sorted.
  std::vector<Entry> es(source.size());
  tbb::parallel_for(std::size_t(0), source.size(), [&](std::size_t i) { es[i] = {key(source[i]), static_cast<std::uint32_t>(i)}; });
  tbb::parallel_sort(es.begin(), es.end());
  std::vector<std::size_t> starts;
  std::vector<std::uint64_t> keys;
  for (std::size_t i = 0; i < es.size(); ++i)
    if (i == 0 || es[i].voxel != es[i - 1].voxel) {
      starts.push_back(i);
      keys.push_back(es[i].voxel);
    }
  starts.push_back(es.size());
  const std::size_t nv = keys.size();
  res.voxels_occupied = nv;
  std::unordered_map<std::uint64_t, std::uint32_t> voxel_id;
  voxel_id.reserve(2 * nv);
  for (std::size_t v = 0; v < nv; ++v) voxel_id.emplace(keys[v], static_cast<std::uint32_t>(v));
  constexpr std::uint32_t kNone = UINT32_MAX;
  std::vector<std::uint32_t> tv(target.size(), kNone);
  const Eigen::Vector3f top = lo + Eigen::Vector3f::Constant(static_cast<float>(opts.voxel_size_m * (1u << 21)));
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, target.size(), 4096), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t i = r.begin(); i < r.end(); ++i) {
      if ((target[i].array() < lo.array()).any() || (target[i].array() >= top.array()).any()) continue;
      const auto it = voxel_id.find(key(target[i]));
      if (it != voxel_id.end()) tv[i] = it->second;
    }
  });
  // Target points per voxel, in index order (counting sort).
  std::vector<std::size_t> tstart(nv + 1, 0);
  for (auto v : tv)
    if (v != kNone) ++tstart[v + 1];
  for (std::size_t v = 0; v < nv; ++v) tstart[v + 1] += tstart[v];
  std::vector<std::uint32_t> tidx(tstart[nv]);
  {
    std::vector<std::size_t> fill(tstart.begin(), tstart.end() - 1);
    for (std::size_t i = 0; i < tv.size(); ++i)
      if (tv[i] != kNone) tidx[fill[tv[i]]++] = static_cast<std::uint32_t>(i);
  }

  const double cos_max = std::cos(opts.max_angle_deg * M_PI / 180.0);
  std::vector<char> considered(nv, 0), planar(nv, 0);
  tbb::parallel_for(std::size_t(0), nv, [&](std::size_t v) {
    const std::size_t sb = starts[v], se = starts[v + 1], tb = tstart[v], te = tstart[v + 1];
    const std::size_t total = (se - sb) + (te - tb);
    if (total < opts.min_points || te == tb) return;  // source present by construction
    considered[v] = 1;
    auto for_each_normal = [&](auto&& g) {
      for (std::size_t k = sb; k < se; ++k) g(source_normals[es[k].index]);
      for (std::size_t k = tb; k < te; ++k) g(target_normals[tidx[k]]);
    };
    // The sign-free dominant direction: top eigenvector of sum n n^T.
    Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
    std::size_t m = 0;
    for_each_normal([&](const Eigen::Vector3f& nf) {
      const Eigen::Vector3d n = nf.cast<double>();
      if (n.squaredNorm() < 0.5) return;
      S.noalias() += n * n.transpose();
      ++m;
    });
    if (m == 0) return;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
    eig.computeDirect(S);
    const Eigen::Vector3d dominant = eig.eigenvectors().col(2);
    // Flip every normal towards it, average, count those within the angle [eq. 1].
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for_each_normal([&](const Eigen::Vector3f& nf) {
      const Eigen::Vector3d n = nf.cast<double>();
      if (n.squaredNorm() < 0.5) return;
      mean += n.dot(dominant) >= 0 ? n : -n;
    });
    if (mean.norm() < 1e-12) return;
    mean.normalize();
    std::size_t consistent = 0;
    for_each_normal([&](const Eigen::Vector3f& nf) {
      const Eigen::Vector3d n = nf.cast<double>();
      if (n.squaredNorm() >= 0.5 && std::abs(n.dot(mean)) >= cos_max) ++consistent;
    });
    // C over all points of the voxel (points without a normal count as inconsistent).
    planar[v] = static_cast<double>(consistent) / static_cast<double>(total) >= opts.min_consistency;
  });
  for (std::size_t v = 0; v < nv; ++v) {
    res.voxels_considered += considered[v];
    if (!planar[v]) continue;
    ++res.voxels_planar;
    for (std::size_t k = starts[v]; k < starts[v + 1]; ++k) res.source_indices.push_back(es[k].index);
    for (std::size_t k = tstart[v]; k < tstart[v + 1]; ++k) res.target_indices.push_back(tidx[k]);
  }
  std::sort(res.source_indices.begin(), res.source_indices.end());
  std::sort(res.target_indices.begin(), res.target_indices.end());
  return res;
}

}  // namespace sscreg::fine
