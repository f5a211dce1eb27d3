#include "core/coarse/coarse.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include <fmt/format.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

#include "core/fine/gicp.hpp"
#include "core/preprocess/voxel_grid.hpp"

namespace sscreg::coarse {

namespace {
using Clock = std::chrono::steady_clock;
}

Thinned thin(const std::vector<Eigen::Vector3f>& points, double voxel_m, int normal_neighbors) {
  return prepare(preprocess::voxel_centroids(points, voxel_m), normal_neighbors);
}

Thinned prepare(std::vector<Eigen::Vector3f> points, int normal_neighbors) {
  Thinned t;
  t.points = std::move(points);
  t.tree = std::make_unique<fine::KdTree>(t.points);
  fine::CovarianceOptions co;
  co.num_neighbors = normal_neighbors;
  fine::estimate_normals_and_covariances(t.points, *t.tree, co, t.normals, t.covariances);
  return t;
}

Thinned crop(const Thinned& from, const Eigen::Vector3f& lo, const Eigen::Vector3f& hi) {
  Thinned t;
  for (std::size_t i = 0; i < from.points.size(); ++i) {
    const auto& p = from.points[i];
    if ((p.array() < lo.array()).any() || (p.array() > hi.array()).any()) continue;
    t.points.push_back(p);
    t.normals.push_back(from.normals[i]);
    t.covariances.push_back(from.covariances[i]);
  }
  t.tree = std::make_unique<fine::KdTree>(t.points);
  return t;
}

void placed_bounds(const std::vector<Eigen::Vector3f>& points, const Eigen::Matrix4d& T, Eigen::Vector3f& lo, Eigen::Vector3f& hi) {
  const Eigen::Matrix3f R = T.topLeftCorner<3, 3>().cast<float>();
  const Eigen::Vector3f t = T.topRightCorner<3, 1>().cast<float>();
  lo = Eigen::Vector3f::Constant(std::numeric_limits<float>::max());
  hi = -lo;
  for (const auto& p : points) {
    const Eigen::Vector3f q = R * p + t;
    lo = lo.cwiseMin(q);
    hi = hi.cwiseMax(q);
  }
}

double overlap(const std::vector<Eigen::Vector3f>& source, const fine::KdTree& target, const Eigen::Matrix4d& T,
               double distance_m) {
  if (source.empty()) return 0.0;
  const Eigen::Matrix3f R = T.topLeftCorner<3, 3>().cast<float>();
  const Eigen::Vector3f t = T.topRightCorner<3, 1>().cast<float>();
  const float d2 = static_cast<float>(distance_m * distance_m);
  const std::size_t hits = tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, source.size(), 2048), std::size_t{0},
      [&](const tbb::blocked_range<std::size_t>& r, std::size_t n) {
        std::uint32_t idx;
        float sq;
        for (std::size_t i = r.begin(); i < r.end(); ++i) n += target.nearest(R * source[i] + t, d2, idx, sq);
        return n;
      },
      std::plus<>());
  return static_cast<double>(hits) / static_cast<double>(source.size());
}

CoarseResult coarse_register(const Thinned& source, const Thinned& target, const CoarseOptions& opts) {
  const auto t0 = Clock::now();
  CoarseResult res;
  const double v = opts.voxel_m;
  res.voxel_m = v;
  res.source_points = source.points.size();
  res.target_points = target.points.size();
  IssOptions iss;
  iss.salient_radius_m = opts.salient_radius_voxels * v;
  iss.non_max_radius_m = opts.non_max_radius_voxels * v;
  iss.max_keypoints = opts.max_keypoints;
  const auto ks = iss_keypoints(source.points, *source.tree, iss);
  const auto kt = iss_keypoints(target.points, *target.tree, iss);
  res.source_keypoints = ks.size();
  res.target_keypoints = kt.size();
  auto finish = [&](std::string why) {
    res.reason = std::move(why);
    res.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    return res;
  };
  if (ks.size() < 3 || kt.size() < 3)
    return finish(fmt::format("too few ISS keypoints (source {}, target {})", ks.size(), kt.size()));
  const double r = opts.fpfh_radius_voxels * v;
  const auto fs = fpfh(source.points, source.normals, *source.tree, ks, r);
  const auto ft = fpfh(target.points, target.normals, *target.tree, kt, r);
  // Nearest neighbours in feature space, both directions (deduplicated).
  std::vector<std::uint32_t> st, ts;
  std::vector<float> dst, dts;
  nearest_descriptors(fs, ft, st, dst);
  nearest_descriptors(ft, fs, ts, dts);
  std::vector<Correspondence> corr;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> pairs;
  for (std::size_t i = 0; i < ks.size(); ++i) pairs.emplace_back(static_cast<std::uint32_t>(i), st[i]);
  for (std::size_t j = 0; j < kt.size(); ++j) pairs.emplace_back(ts[j], static_cast<std::uint32_t>(j));
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  for (auto [i, j] : pairs) corr.push_back({source.points[ks[i]], target.points[kt[j]]});
  GrorOptions g;
  g.top_k = opts.top_k;
  g.consistency_m = opts.consistency_voxels * v;
  g.inlier_m = opts.consistency_voxels * v;
  g.min_pair_distance_m = 3.0 * v;
  res.gror = gror(corr, g);
  if (!res.gror.found) return finish("GROR: " + res.gror.reason);
  res.T_target_source = res.gror.T_target_source;
  res.overlap = overlap(source.points, *target.tree, res.T_target_source, opts.overlap_voxels * v);
  if (res.overlap < opts.min_overlap)
    return finish(fmt::format("verification: overlap {:.2f} below {:.2f} ({} inliers of {} correspondences)", res.overlap,
                              opts.min_overlap, res.gror.inliers, res.gror.correspondences));
  res.found = true;
  return finish("");
}

Choice choose_initial(const Thinned& source, const Thinned& target, std::vector<Candidate> candidates,
                      const CoarseOptions& opts, double margin) {
  Choice ch;
  const double d = opts.overlap_voxels * opts.voxel_m;
  for (auto& c : candidates) {
    c.overlap_initial = overlap(source.points, *target.tree, c.T, d);
    Eigen::Matrix4d T = c.T;
    for (double dist : {4.0 * opts.voxel_m, 2.0 * opts.voxel_m}) {
      fine::GicpOptions go;
      go.max_iterations = 15;
      go.max_correspondence_distance_m = dist;
      const auto r = fine::gicp(source.points, source.covariances,
                                fine::GicpTarget{&target.points, target.tree.get(), &target.covariances}, T, go);
      if (r.T_target_source.allFinite()) T = r.T_target_source;
    }
    c.refined = T;
    c.overlap_refined = overlap(source.points, *target.tree, T, d);
  }
  ch.winner = 0;
  for (std::size_t k = 1; k < candidates.size(); ++k)
    if (candidates[k].overlap_refined > candidates[ch.winner].overlap_refined + (ch.winner == 0 ? margin : 0.0)) ch.winner = k;
  std::string s;
  for (const auto& c : candidates) s += fmt::format("{}{} {:.3f}", s.empty() ? "" : ", ", c.name, c.overlap_refined);
  ch.why = fmt::format("{} wins: overlap after a short GICP at {:.2f} m ({}){}", candidates.empty() ? "none" : candidates[ch.winner].name,
                       opts.voxel_m, s, ch.winner == 0 ? fmt::format("; others must beat it by {:.2f}", margin) : "");
  ch.candidates = std::move(candidates);
  return ch;
}

}  // namespace sscreg::coarse
