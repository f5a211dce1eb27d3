#include "core/fine/kdtree.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <tbb/parallel_invoke.h>

namespace sscreg::fine {

// A balanced tree of median splits whose leaves hold their points contiguously (copied in leaf
// order, with their original indices beside them): a query reads a leaf as one run of memory
// instead of gathering its points from across the cloud, which is where most of the time of
// a k-neighbourhood query went with an index-only tree.
struct KdTree::Impl {
  struct Node {
    float split = 0.0f;
    std::int32_t dim = -1;     ///< -1: a leaf of points [begin, end)
    std::uint32_t begin = 0;
    std::uint32_t end = 0;
    std::uint32_t right = 0;   ///< inner node: the right child (the left one follows the node)
  };
  std::vector<Node> nodes;
  static constexpr std::size_t kMaxLeaf = 64;
  std::vector<float> xs, ys, zs;          ///< coordinates in leaf order
  std::vector<std::uint32_t> ids;         ///< original index of the i-th point in leaf order
  std::size_t leaf = 16;

  // Nodes of a subtree over m points: fixed by m alone (median splits), so subtrees can be
  // built in parallel into their own slots of `nodes`.
  std::size_t count_nodes(std::size_t m) const { return m <= leaf ? 1 : 1 + count_nodes(m / 2) + count_nodes(m - m / 2); }

  // A point with its original index, moved as one while the tree is built: the splits
  // compare contiguous coordinates instead of gathering them through an index.
  struct Item {
    float c[3];
    std::uint32_t id;
  };

  void build(std::vector<Item>& p, std::uint32_t b, std::uint32_t e, std::size_t slot) {
    Node& node = nodes[slot];
    node.begin = b;
    node.end = e;
    const std::size_t m = e - b;
    if (m <= leaf) return;
    float lo[3] = {p[b].c[0], p[b].c[1], p[b].c[2]}, hi[3] = {lo[0], lo[1], lo[2]};
    for (std::uint32_t i = b + 1; i < e; ++i)
      for (int d = 0; d < 3; ++d) {
        lo[d] = std::min(lo[d], p[i].c[d]);
        hi[d] = std::max(hi[d], p[i].c[d]);
      }
    int dim = 0;
    for (int d = 1; d < 3; ++d)
      if (hi[d] - lo[d] > hi[dim] - lo[dim]) dim = d;
    const std::uint32_t mid = b + static_cast<std::uint32_t>(m / 2);
    std::nth_element(p.begin() + b, p.begin() + mid, p.begin() + e, [dim](const Item& x, const Item& y) { return x.c[dim] < y.c[dim]; });
    node.dim = dim;
    node.split = p[mid].c[dim];
    const std::size_t left = slot + 1, right = left + count_nodes(m / 2);
    node.right = static_cast<std::uint32_t>(right);
    if (m > 65536)
      tbb::parallel_invoke([&] { build(p, b, mid, left); }, [&] { build(p, mid, e, right); });
    else {
      build(p, b, mid, left);
      build(p, mid, e, right);
    }
  }

  // Visits the leaves in order of their distance bound, nearest side first; `worst()` the
  // current pruning distance, `take(d2, i)` each point of a visited leaf. The far side is
  // entered only when its bound (the squared distance to the splits crossed so far, kept per
  // axis) is below worst().
  template <typename Visitor>
  void search(std::size_t slot, const float* q, float bound, float* off, Visitor& v) const {
    const Node& node = nodes[slot];
    if (node.dim < 0) {
      // The leaf's distances in one vectorisable pass, then the ones that count.
      float d[kMaxLeaf];
      const std::uint32_t m = node.end - node.begin;
      const float *X = xs.data() + node.begin, *Y = ys.data() + node.begin, *Z = zs.data() + node.begin;
      for (std::uint32_t i = 0; i < m; ++i) {
        const float dx = X[i] - q[0], dy = Y[i] - q[1], dz = Z[i] - q[2];
        d[i] = dx * dx + dy * dy + dz * dz;
      }
      for (std::uint32_t i = 0; i < m; ++i)
        if (d[i] < v.worst()) v.take(d[i], node.begin + i);
      return;
    }
    const float diff = q[node.dim] - node.split;
    const std::size_t near = diff < 0 ? slot + 1 : node.right, far = diff < 0 ? node.right : slot + 1;
    search(near, q, bound, off, v);
    const float old = off[node.dim];
    const float far_bound = bound - old * old + diff * diff;
    if (far_bound * 0.99999f < v.worst()) {  // slack for the rounding of the running bound
      off[node.dim] = diff;
      search(far, q, far_bound, off, v);
      off[node.dim] = old;
    }
  }

  template <typename Visitor>
  void run(const Eigen::Vector3f& q, Visitor& v) const {
    float off[3] = {0.0f, 0.0f, 0.0f};
    search(0, q.data(), 0.0f, off, v);
  }
};

KdTree::KdTree(const std::vector<Eigen::Vector3f>& points, int leaf_size) : impl_(std::make_unique<Impl>()) {
  Impl& t = *impl_;
  t.leaf = std::clamp<std::size_t>(static_cast<std::size_t>(std::max(1, leaf_size)), 1, Impl::kMaxLeaf);
  const std::size_t n = points.size();
  if (n == 0) return;
  std::vector<Impl::Item> items(n);
  for (std::size_t i = 0; i < n; ++i) items[i] = {{points[i].x(), points[i].y(), points[i].z()}, static_cast<std::uint32_t>(i)};
  t.nodes.resize(t.count_nodes(n));
  t.build(items, 0, static_cast<std::uint32_t>(n), 0);
  t.xs.resize(n);
  t.ys.resize(n);
  t.zs.resize(n);
  t.ids.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    t.xs[i] = items[i].c[0];
    t.ys[i] = items[i].c[1];
    t.zs[i] = items[i].c[2];
    t.ids[i] = items[i].id;
  }
}
KdTree::~KdTree() = default;

std::size_t KdTree::size() const { return impl_->ids.size(); }
const std::vector<std::uint32_t>& KdTree::leaf_order() const { return impl_->ids; }

namespace {
// The k nearest so far, sorted by distance (ties: the first found stays first).
struct Knn {
  std::size_t k, count = 0;
  std::uint32_t* idx;
  float* d2;
  const std::uint32_t* ids;
  float limit;
  float worst() const { return count < k ? limit : d2[k - 1]; }
  void take(float d, std::uint32_t i) {
    if (d >= worst()) return;
    std::size_t j = count < k ? count++ : k - 1;
    for (; j > 0 && d2[j - 1] > d; --j) {
      d2[j] = d2[j - 1];
      idx[j] = idx[j - 1];
    }
    d2[j] = d;
    idx[j] = ids[i];
  }
};
// The nearest within a squared distance, the limit included.
struct Nearest {
  float best;
  std::uint32_t at = UINT32_MAX;
  float worst() const { return best; }
  void take(float d, std::uint32_t i) {
    if (d < best) {
      best = d;
      at = i;
    }
  }
};
// The same among the allowed points.
struct NearestAllowed {
  float best;
  const std::uint32_t* ids;
  const std::uint8_t* allowed;
  std::uint32_t at = UINT32_MAX;
  float worst() const { return best; }
  void take(float d, std::uint32_t i) {
    if (d < best && allowed[ids[i]]) {
      best = d;
      at = i;
    }
  }
};
// The nearest two (among the allowed points when `allowed` is set): pruned by the second.
struct NearestTwo {
  float best, second;
  const std::uint32_t* ids;
  const std::uint8_t* allowed;
  std::uint32_t at = UINT32_MAX;
  float worst() const { return second; }
  void take(float d, std::uint32_t i) {
    if (allowed && !allowed[ids[i]]) return;
    if (d < best) {
      second = best;
      best = d;
      at = i;
    } else if (d < second) {
      second = d;
    }
  }
};
struct Within {
  float r2;
  std::vector<std::uint32_t>* out;
  const std::uint32_t* ids;
  float worst() const { return r2; }
  void take(float d, std::uint32_t i) {
    if (d < r2) out->push_back(ids[i]);
  }
};
}  // namespace

std::size_t KdTree::knn(const Eigen::Vector3f& q, std::size_t k, std::uint32_t* indices, float* sq_dists) const {
  return knn(q, k, std::numeric_limits<float>::infinity(), indices, sq_dists);
}

std::size_t KdTree::knn(const Eigen::Vector3f& q, std::size_t k, float max_sq_dist, std::uint32_t* indices, float* sq_dists) const {
  if (size() == 0 || k == 0) return 0;
  Knn v{k, 0, indices, sq_dists, impl_->ids.data(), max_sq_dist};
  impl_->run(q, v);
  return v.count;
}

namespace {
// Runs a nearest-point visitor and reports its point within the limit, if any.
template <typename Visitor, typename Impl>
bool report_nearest(const Impl& t, const Eigen::Vector3f& q, float max_sq_dist, Visitor& v, std::uint32_t& index, float& sq_dist) {
  t.run(q, v);
  if (v.at == UINT32_MAX || v.best > max_sq_dist) return false;
  index = t.ids[v.at];
  sq_dist = v.best;
  return true;
}
}  // namespace

bool KdTree::nearest(const Eigen::Vector3f& q, float max_sq_dist, std::uint32_t& index, float& sq_dist) const {
  if (size() == 0) return false;
  // Only points strictly closer than `best` are taken and branches no nearer are pruned:
  // start it just above the limit so a point exactly on it counts.
  Nearest v{std::nextafter(max_sq_dist, std::numeric_limits<float>::infinity())};
  return report_nearest(*impl_, q, max_sq_dist, v, index, sq_dist);
}

bool KdTree::nearest(const Eigen::Vector3f& q, float max_sq_dist, const std::uint8_t* allowed, std::uint32_t& index,
                     float& sq_dist) const {
  if (!allowed) return nearest(q, max_sq_dist, index, sq_dist);
  if (size() == 0) return false;
  NearestAllowed v{std::nextafter(max_sq_dist, std::numeric_limits<float>::infinity()), impl_->ids.data(), allowed};
  return report_nearest(*impl_, q, max_sq_dist, v, index, sq_dist);
}

bool KdTree::nearest_two(const Eigen::Vector3f& q, float max_sq_dist, const std::uint8_t* allowed, std::uint32_t& index,
                         float& sq_dist, float& second_sq_dist) const {
  second_sq_dist = max_sq_dist;
  if (size() == 0) return false;
  const float start = std::nextafter(max_sq_dist, std::numeric_limits<float>::infinity());
  NearestTwo v{start, start, impl_->ids.data(), allowed};
  const bool found = report_nearest(*impl_, q, max_sq_dist, v, index, sq_dist);
  second_sq_dist = std::min(v.second, max_sq_dist);
  return found;
}

std::size_t KdTree::radius(const Eigen::Vector3f& q, float radius, std::vector<std::uint32_t>& indices) const {
  indices.clear();
  if (size() == 0) return 0;
  Within v{radius * radius, &indices, impl_->ids.data()};
  impl_->run(q, v);
  return indices.size();
}

}  // namespace sscreg::fine
