#include "core/preprocess/voxel_grid.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

namespace sscreg::preprocess {

namespace {

// 32 bits per axis, counted from the cloud's minimum: 4e9 voxels per axis (86,000 km at 2 cm).
__extension__ using WideKey = unsigned __int128;
WideKey pack_wide(std::uint64_t x, std::uint64_t y, std::uint64_t z) {
  return (static_cast<WideKey>(x & 0xFFFFFFFFu) << 64) | (static_cast<WideKey>(y & 0xFFFFFFFFu) << 32) |
         static_cast<WideKey>(z & 0xFFFFFFFFu);
}
// 21 bits per axis (42 km at 2 cm, every drive fragment and most references): half the bytes
// to sort, and the same order as the wide key (x, then y, then z), so the same output.
constexpr std::uint64_t kNarrowAxis = 1u << 21;
std::uint64_t pack_narrow(std::uint64_t x, std::uint64_t y, std::uint64_t z) { return (x << 42) | (y << 21) | z; }

template <typename Key, typename Pack>
VoxelGridResult downsample(const cloud::Cloud& in, const VoxelGridOptions& opts, const Eigen::Vector3d& shift, double inv, Pack pack) {
  VoxelGridResult out;
  out.cloud.origin = in.origin;
  const bool time = in.has(cloud::kGpsTime);
  out.cloud.resize(0, time ? cloud::kGpsTime : cloud::kNone);
  const std::size_t n = in.size();
  std::vector<std::pair<Key, std::uint32_t>> keys(n);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t i = r.begin(); i < r.end(); ++i) {
      const Eigen::Vector3d q = in.xyz[i].cast<double>() * inv + shift;
      keys[i] = {pack(static_cast<std::uint64_t>(std::max(0.0, std::floor(q.x()))), static_cast<std::uint64_t>(std::max(0.0, std::floor(q.y()))),
                      static_cast<std::uint64_t>(std::max(0.0, std::floor(q.z())))),
                 static_cast<std::uint32_t>(i)};
    }
  });
  tbb::parallel_sort(keys.begin(), keys.end());
  // Run boundaries, then one centroid per run (in parallel over runs).
  std::vector<std::size_t> starts;
  for (std::size_t i = 0; i < n; ++i)
    if (i == 0 || keys[i].first != keys[i - 1].first) starts.push_back(i);
  starts.push_back(n);
  const std::size_t voxels = starts.size() - 1;
  std::vector<Eigen::Vector3f> centroid(voxels);
  std::vector<double> mean_time(time ? voxels : 0);
  std::vector<std::uint32_t> count(voxels), rep(voxels);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, voxels), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t v = r.begin(); v < r.end(); ++v) {
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      double tsum = 0.0;
      for (std::size_t k = starts[v]; k < starts[v + 1]; ++k) {
        sum += in.xyz[keys[k].second].template cast<double>();
        if (time) tsum += in.gps_time[keys[k].second];
      }
      const double m = static_cast<double>(starts[v + 1] - starts[v]);
      const Eigen::Vector3d c = sum / m;
      double best = std::numeric_limits<double>::infinity();
      for (std::size_t k = starts[v]; k < starts[v + 1]; ++k) {
        const double d = (in.xyz[keys[k].second].template cast<double>() - c).squaredNorm();
        if (d < best) {
          best = d;
          rep[v] = keys[k].second;
        }
      }
      centroid[v] = c.cast<float>();
      if (time) mean_time[v] = tsum / m;
      count[v] = static_cast<std::uint32_t>(m);
    }
  });
  if (opts.record_membership) out.voxel_of.assign(n, UINT32_MAX);
  for (std::size_t v = 0; v < voxels; ++v) {
    if (count[v] < opts.min_points) continue;
    if (opts.record_membership)
      for (std::size_t k = starts[v]; k < starts[v + 1]; ++k) out.voxel_of[keys[k].second] = static_cast<std::uint32_t>(out.count.size());
    out.cloud.xyz.push_back(centroid[v]);
    if (time) out.cloud.gps_time.push_back(mean_time[v]);
    out.count.push_back(count[v]);
    out.representative.push_back(rep[v]);
  }
  return out;
}

}  // namespace

VoxelGridResult voxel_downsample(const cloud::Cloud& in, const VoxelGridOptions& opts) {
  if (in.size() == 0) return downsample<std::uint64_t>(in, opts, Eigen::Vector3d::Zero(), 1.0, pack_narrow);  // empty, same layout
  // Voxels sit on the absolute lattice (multiples of the size), so two clouds share voxels
  // whatever their origins; indices are counted from the lattice cell of the minimum.
  const cloud::Box b = in.bounds();
  const double inv = 1.0 / opts.voxel_size_m;
  const Eigen::Vector3d first = (b.min * inv).array().floor();
  const Eigen::Vector3d shift = in.origin * inv - first;  // local * inv + shift = index from first
  const Eigen::Vector3d cells = (b.max * inv).array().floor() - first.array() + 2.0;  // a cell of margin for rounding
  if (cells.maxCoeff() < static_cast<double>(kNarrowAxis)) return downsample<std::uint64_t>(in, opts, shift, inv, pack_narrow);
  return downsample<WideKey>(in, opts, shift, inv, pack_wide);
}

std::vector<Eigen::Vector3f> voxel_centroids(const std::vector<Eigen::Vector3f>& points, double voxel_size_m,
                                             std::size_t chunk_points) {
  VoxelSums sums;
  if (points.size() <= chunk_points || !sums.set_lattice(points, voxel_size_m)) {
    cloud::Cloud c;
    c.resize(0, cloud::kNone);
    c.xyz = points;
    return voxel_downsample(c, {voxel_size_m, 1}).cloud.xyz;
  }
  std::vector<VoxelSums::Voxel> voxels;
  for (std::size_t c0 = 0, part = 0; c0 < points.size(); c0 += chunk_points, ++part) {
    const auto chunk = sums.sum(points, c0, std::min(points.size(), c0 + chunk_points), nullptr, static_cast<std::uint32_t>(part), true);
    voxels.insert(voxels.end(), chunk.begin(), chunk.end());
  }
  return VoxelSums::centroids(std::move(voxels));
}

bool VoxelSums::set_lattice(const std::vector<Eigen::Vector3f>& points, double voxel_size_m) {
  if (points.empty()) return false;
  inv_ = 1.0 / voxel_size_m;
  Eigen::Vector3f lo = points[0], hi = points[0];
  for (const auto& p : points) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  first_ = (lo.cast<double>() * inv_).array().floor();
  const Eigen::Vector3d cells = (hi.cast<double>() * inv_).array().floor() - first_.array() + 2.0;  // a cell of margin for rounding
  return cells.maxCoeff() < static_cast<double>(kNarrowAxis);
}

std::vector<VoxelSums::Voxel> VoxelSums::sum(const std::vector<Eigen::Vector3f>& points, std::size_t begin, std::size_t end,
                                             const std::uint32_t* order, std::uint32_t part, bool parallel) const {
  // (voxel, point) pairs sorted, then one sum per run (points in index order, as one pass does).
  std::vector<std::pair<std::uint64_t, std::uint32_t>> keys(end - begin);
  auto key_of = [&](std::size_t a) {
    const std::uint32_t i = order ? order[a] : static_cast<std::uint32_t>(a);
    const Eigen::Vector3d q = points[i].cast<double>() * inv_ - first_;
    keys[a - begin] = {pack_narrow(static_cast<std::uint64_t>(std::max(0.0, std::floor(q.x()))),
                                   static_cast<std::uint64_t>(std::max(0.0, std::floor(q.y()))),
                                   static_cast<std::uint64_t>(std::max(0.0, std::floor(q.z())))),
                       i};
  };
  if (parallel) {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(begin, end), [&](const tbb::blocked_range<std::size_t>& r) {
      for (std::size_t a = r.begin(); a < r.end(); ++a) key_of(a);
    });
    tbb::parallel_sort(keys.begin(), keys.end());
  } else {
    for (std::size_t a = begin; a < end; ++a) key_of(a);
    std::sort(keys.begin(), keys.end());
  }
  std::vector<Voxel> out;
  for (std::size_t a = 0; a < keys.size();) {
    Voxel v{keys[a].first, part, 0, Eigen::Vector3d::Zero()};
    for (; a < keys.size() && keys[a].first == v.key; ++a, ++v.count) v.sum += points[keys[a].second].cast<double>();
    out.push_back(v);
  }
  return out;
}

std::vector<Eigen::Vector3f> VoxelSums::centroids(std::vector<Voxel> voxels) {
  tbb::parallel_sort(voxels.begin(), voxels.end(),
                     [](const Voxel& a, const Voxel& b) { return a.key != b.key ? a.key < b.key : a.part < b.part; });
  std::vector<Eigen::Vector3f> out;
  for (std::size_t a = 0; a < voxels.size();) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    double count = 0.0;
    const std::uint64_t key = voxels[a].key;
    for (; a < voxels.size() && voxels[a].key == key; ++a) {
      sum += voxels[a].sum;
      count += voxels[a].count;
    }
    out.push_back((sum / count).cast<float>());
  }
  return out;
}

}  // namespace sscreg::preprocess
