#include "core/fine/kdtree.hpp"

#include <cmath>
#include <limits>

#include <nanoflann.hpp>

namespace sscreg::fine {

namespace {
struct Adaptor {
  const std::vector<Eigen::Vector3f>& pts;
  std::size_t kdtree_get_point_count() const { return pts.size(); }
  float kdtree_get_pt(std::size_t i, std::size_t dim) const { return pts[i][static_cast<Eigen::Index>(dim)]; }
  template <class B>
  bool kdtree_get_bbox(B&) const {
    return false;
  }
};
using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, Adaptor, float, std::uint32_t>, Adaptor, 3,
                                                 std::uint32_t>;
}  // namespace

struct KdTree::Impl {
  explicit Impl(const std::vector<Eigen::Vector3f>& p, int leaf)
      : adaptor{p}, tree(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(static_cast<std::size_t>(leaf))) {
    tree.buildIndex();
  }
  Adaptor adaptor;
  Tree tree;
};

KdTree::KdTree(const std::vector<Eigen::Vector3f>& points, int leaf_size) : impl_(std::make_unique<Impl>(points, leaf_size)) {}
KdTree::~KdTree() = default;

std::size_t KdTree::size() const { return impl_->adaptor.pts.size(); }

std::size_t KdTree::knn(const Eigen::Vector3f& q, std::size_t k, std::uint32_t* indices, float* sq_dists) const {
  if (size() == 0 || k == 0) return 0;
  nanoflann::KNNResultSet<float, std::uint32_t, std::size_t> rs(k);
  rs.init(indices, sq_dists);
  impl_->tree.findNeighbors(rs, q.data(), nanoflann::SearchParams());
  return rs.size();
}

bool KdTree::nearest(const Eigen::Vector3f& q, float max_sq_dist, std::uint32_t& index, float& sq_dist) const {
  if (size() == 0) return false;
  nanoflann::KNNResultSet<float, std::uint32_t, std::size_t> rs(1);
  std::uint32_t i = 0;
  float d = 0.0f;
  rs.init(&i, &d);
  // Only points strictly closer than the worst distance are taken and branches farther are
  // pruned: start it just above the bound (the same answer, fewer nodes visited).
  d = std::nextafter(max_sq_dist, std::numeric_limits<float>::infinity());
  impl_->tree.findNeighbors(rs, q.data(), nanoflann::SearchParams());
  if (rs.size() == 0 || d > max_sq_dist) return false;
  index = i;
  sq_dist = d;
  return true;
}

std::size_t KdTree::radius(const Eigen::Vector3f& q, float radius, std::vector<std::uint32_t>& indices) const {
  indices.clear();
  if (size() == 0) return 0;
  // nanoflann 1.4 radius result set: squared radius, matches as (index, sq distance).
  std::vector<std::pair<std::uint32_t, float>> matches;
  nanoflann::RadiusResultSet<float, std::uint32_t> rs(radius * radius, matches);
  impl_->tree.findNeighbors(rs, q.data(), nanoflann::SearchParams());
  indices.reserve(matches.size());
  for (const auto& m : matches) indices.push_back(m.first);
  return indices.size();
}

}  // namespace sscreg::fine
