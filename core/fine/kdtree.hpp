#pragma once
/// \file A 3D kd-tree over float points (our own: median splits, contiguous leaves), built once and queried from many
/// threads: k nearest neighbours and nearest-within-radius.

#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>

namespace sscreg::fine {

/// Threading: immutable after construction; queries are thread-safe.
class KdTree {
 public:
  /// Indexes `points` (the vector must outlive the tree and stay unchanged).
  explicit KdTree(const std::vector<Eigen::Vector3f>& points, int leaf_size = 16);  ///< leaves of at most 64
  ~KdTree();
  KdTree(const KdTree&) = delete;
  KdTree& operator=(const KdTree&) = delete;

  /// The k nearest points to q (fewer if the cloud is smaller): indices and squared
  /// distances, nearest first; returns how many were found.
  std::size_t knn(const Eigen::Vector3f& q, std::size_t k, std::uint32_t* indices, float* sq_dists) const;
  /// The same among the points closer than sqrt(max_sq_dist) (fewer than k when fewer are):
  /// with a good guess of the k-th distance the search prunes from the start.
  std::size_t knn(const Eigen::Vector3f& q, std::size_t k, float max_sq_dist, std::uint32_t* indices, float* sq_dists) const;
  /// The nearest point within sqrt(max_sq_dist), or false.
  bool nearest(const Eigen::Vector3f& q, float max_sq_dist, std::uint32_t& index, float& sq_dist) const;
  /// The same among the points `allowed` marks (non-zero, by original index; size() entries):
  /// a subset searched in the whole cloud's tree, no tree of its own to build.
  bool nearest(const Eigen::Vector3f& q, float max_sq_dist, const std::uint8_t* allowed, std::uint32_t& index,
               float& sq_dist) const;
  /// The nearest (among `allowed` when given) within sqrt(max_sq_dist), as nearest(), and in
  /// `second_sq_dist` the squared distance of the next nearest, or max_sq_dist when no other
  /// lies within the limit: no point but the nearest is closer than its root.
  bool nearest_two(const Eigen::Vector3f& q, float max_sq_dist, const std::uint8_t* allowed, std::uint32_t& index, float& sq_dist,
                   float& second_sq_dist) const;

  /// Every point within `radius` of q (unsorted), appended to `indices` after clearing it;
  /// returns how many.
  std::size_t radius(const Eigen::Vector3f& q, float radius, std::vector<std::uint32_t>& indices) const;

  std::size_t size() const;
  /// The points' indices in the order the leaves hold them (neighbours next to each other):
  /// querying a tree's own points in this order reuses the cache from one query to the next.
  const std::vector<std::uint32_t>& leaf_order() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace sscreg::fine
