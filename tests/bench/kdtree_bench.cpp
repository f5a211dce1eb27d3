// Our kd-tree against nanoflann (the index-only tree it replaced) on a simulated drive at the
// fine stage's 5 cm: build, the k = 20 neighbourhoods of normals and covariances, GICP's
// nearest within 1 m and within a tight bound (what the bounded search of later iterations
// asks), on 1 and 2 threads; the answers compared point for point.
// Usage: bench_kdtree SIMDIR [POINTS] (default: the first 300,000 points at 5 cm).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>

#include <nanoflann.hpp>
#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include "core/fine/kdtree.hpp"
#include "core/preprocess/voxel_grid.hpp"
#include "core/sim/evaluate.hpp"

using namespace sscreg;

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
using Nano = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, Adaptor, float, std::uint32_t>, Adaptor, 3,
                                                 std::uint32_t>;

template <typename F>
double best_of_3(F&& f) {
  double best = 1e30;
  for (int r = 0; r < 3; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  return best;
}
}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s SIMDIR [POINTS]\n", argv[0]);
    return 2;
  }
  auto sim = sim::load_truth(argv[1]);
  if (!sim.ok()) {
    std::fprintf(stderr, "%s\n", sim.status().to_string().c_str());
    return 1;
  }
  auto pts = preprocess::voxel_centroids(sim->recorded.xyz, 0.05);
  const std::size_t n = std::min<std::size_t>(pts.size(), argc > 2 ? std::strtoul(argv[2], nullptr, 10) : 300000);
  pts.resize(n);
  std::vector<Eigen::Vector3f> queries(n);  // GICP's: each point moved off its place by ~2 cm
  for (std::size_t i = 0; i < n; ++i) queries[i] = pts[i] + Eigen::Vector3f(0.012f, -0.015f, 0.004f);
  constexpr std::size_t k = 20;
  std::printf("%zu points at 5 cm, k = %zu, leaf 16\n\n", n, k);
  std::printf("| threads | tree | build | k = %zu of every point | the same, bounded by a guess | nearest within 1 m | nearest within 3 cm |\n|---|---|---|---|---|---|---|\n", k);
  std::vector<std::uint32_t> a_idx(n * k), b_idx(n * k), a_near(n), b_near(n);
  std::vector<float> a_d(n * k), b_d(n * k);
  for (const int threads : {1, 2}) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));
    // Ours.
    std::unique_ptr<fine::KdTree> ours;
    const int leaf = std::getenv("LEAF") ? std::atoi(std::getenv("LEAF")) : 16;
    const double ob = best_of_3([&] { ours = std::make_unique<fine::KdTree>(pts, leaf); });
    const double ok = best_of_3([&] {
      tbb::parallel_for(std::size_t(0), n, [&](std::size_t i) { ours->knn(pts[i], k, &a_idx[i * k], &a_d[i * k]); });
    });
    // As the PCA asks (core/fine/local_pca.hpp): bounded by twice the last point's k-th distance.
    const double okb = best_of_3([&] {
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 1024), [&](const tbb::blocked_range<std::size_t>& r) {
        float guess = 1e30f;
        for (std::size_t i = r.begin(); i < r.end(); ++i) {
          std::size_t got = ours->knn(pts[i], k, guess, &a_idx[i * k], &a_d[i * k]);
          if (got < k) got = ours->knn(pts[i], k, &a_idx[i * k], &a_d[i * k]);
          guess = got == k ? 2.0f * a_d[i * k + k - 1] : 1e30f;
        }
      });
    });
    auto ours_nearest = [&](float bound) {
      return best_of_3([&] {
        tbb::parallel_for(std::size_t(0), n, [&](std::size_t i) {
          float d2;
          if (!ours->nearest(queries[i], bound, a_near[i], d2)) a_near[i] = UINT32_MAX;
        });
      });
    };
    const double on1 = ours_nearest(1.0f), on3 = ours_nearest(0.03f * 0.03f);
    // nanoflann 1.4, leaf 16, the same queries.
    Adaptor ad{pts};
    std::unique_ptr<Nano> nano;
    const double nb = best_of_3([&] {
      nano = std::make_unique<Nano>(3, ad, nanoflann::KDTreeSingleIndexAdaptorParams(16));
      nano->buildIndex();
    });
    const double nk = best_of_3([&] {
      tbb::parallel_for(std::size_t(0), n, [&](std::size_t i) {
        nanoflann::KNNResultSet<float, std::uint32_t, std::size_t> rs(k);
        rs.init(&b_idx[i * k], &b_d[i * k]);
        nano->findNeighbors(rs, pts[i].data(), nanoflann::SearchParams());
      });
    });
    auto nano_nearest = [&](float bound) {
      return best_of_3([&] {
        tbb::parallel_for(std::size_t(0), n, [&](std::size_t i) {
          nanoflann::KNNResultSet<float, std::uint32_t, std::size_t> rs(1);
          std::uint32_t j = UINT32_MAX;
          float d = std::nextafter(bound, 1e30f);
          rs.init(&j, &d);
          nano->findNeighbors(rs, queries[i].data(), nanoflann::SearchParams());
          b_near[i] = rs.size() && d <= bound ? j : UINT32_MAX;
        });
      });
    };
    const double nn1 = nano_nearest(1.0f), nn3 = nano_nearest(0.03f * 0.03f);
    std::size_t knn_diff = 0, near_diff = 0;
    for (std::size_t i = 0; i < n * k; ++i) knn_diff += a_d[i] != b_d[i];
    for (std::size_t i = 0; i < n; ++i) near_diff += a_near[i] != b_near[i];
    std::printf("| %d | ours | %.3f s | %.3f s | %.3f s | %.3f s | %.3f s |\n", threads, ob, ok, okb, on1, on3);
    std::printf("| %d | nanoflann | %.3f s | %.3f s | - | %.3f s | %.3f s |\n", threads, nb, nk, nn1, nn3);
    std::printf("| %d | nanoflann / ours | %.2fx | %.2fx | %.2fx | %.2fx | %.2fx |\n", threads, nb / ob, nk / ok, nk / okb, nn1 / on1, nn3 / on3);
    std::fprintf(stderr, "threads %d: k-distances differing %zu of %zu, nearest (3 cm) differing %zu of %zu\n", threads, knn_diff,
                 n * k, near_diff, n);
  }
  return 0;
}
