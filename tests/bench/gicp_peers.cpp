// GICP engines like for like on one simulated 10 s street fragment at 5 cm (issue: speed
// targets a-c): our GICP with both clouds' kd-trees and covariances built inside the timing,
// ours with the reference side prebuilt (as the service runs it), PV-GICP, and PCL 1.13's
// GeneralizedIterativeClosestPoint; same k = 20 neighbours for covariances, 50 iterations,
// 1 m correspondence distance. Accuracy: the residual of the recovered known error.
// Usage: bench_gicp_peers [--threads 1,2] [--no-pcl]
#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/registration/gicp.h>
#include <tbb/task_arena.h>

#include "core/cloud/cloud.hpp"
#include "core/fine/gicp.hpp"
#include "core/fine/pv_gicp.hpp"
#include "core/preprocess/voxel_grid.hpp"
#include "tests/support/sim_fragment.hpp"

using Clock = std::chrono::steady_clock;
using namespace sscreg;

namespace {
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

void residual(const Eigen::Matrix4d& T, const Eigen::Matrix4d& T_err, double& deg, double& mm) {
  const Eigen::Matrix4d D = T * T_err;  // identity when the error is undone
  const Eigen::Matrix3d R = D.topLeftCorner<3, 3>();
  deg = Eigen::AngleAxisd(R).angle() * 180.0 / M_PI;
  mm = 1000.0 * D.topRightCorner<3, 1>().norm();
}
}  // namespace

int main(int argc, char** argv) {
  std::vector<int> threads = {1, 2};
  bool pcl_on = true;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--no-pcl") pcl_on = false;
    if (a == "--threads" && i + 1 < argc) {
      threads.clear();
      for (const char* s = argv[++i]; *s;) {
        threads.push_back(std::atoi(s));
        while (*s && *s != ',') ++s;
        if (*s == ',') ++s;
      }
    }
  }
  const test::SimFragment f = test::sim_fragment("street", 1, 5.0, 10.0);
  const auto src0 = preprocess::voxel_centroids(f.truth, 0.05), tgt = preprocess::voxel_centroids(f.target, 0.05);
  Eigen::Matrix4d T_err = Eigen::Matrix4d::Identity();
  T_err.topLeftCorner<3, 3>() = Eigen::AngleAxisd(0.15 * M_PI / 180.0, Eigen::Vector3d(0.2, 0.1, 1.0).normalized()).toRotationMatrix();
  T_err.topRightCorner<3, 1>() = Eigen::Vector3d(0.10, -0.07, 0.03);
  std::vector<Eigen::Vector3f> src(src0.size());
  for (std::size_t i = 0; i < src.size(); ++i)
    src[i] = (T_err.topLeftCorner<3, 3>() * src0[i].cast<double>() + T_err.topRightCorner<3, 1>()).cast<float>();
  std::printf("fragment: %zu source / %zu reference points at 5 cm (street preset, seed 1, t = 5-15 s)\n", src.size(), tgt.size());
  fine::GicpOptions go;
  go.max_iterations = 50;
  go.max_correspondence_distance_m = 1.0;
  fine::CovarianceOptions co;
  co.num_neighbors = 20;
  co.plane_epsilon = 1e-3;  // like for like: the peers regularise with (1e-3, 1, 1)

  for (int n : threads) {
    tbb::task_arena arena(n);
    arena.execute([&] {
      double deg, mm;
      // (a) everything inside the timing.
      auto t0 = Clock::now();
      fine::KdTree ts(src), tt(tgt);
      const auto cs = fine::estimate_covariances(src, ts, co), ct = fine::estimate_covariances(tgt, tt, co);
      const double prep = since(t0);
      const auto r = fine::gicp(src, cs, {&tgt, &tt, &ct}, Eigen::Matrix4d::Identity(), go);
      const double total = since(t0);
      residual(r.T_target_source, T_err, deg, mm);
      std::printf("%d thread(s) ours GICP, all built inside: %.3f s (trees + covariances %.3f s, %d iterations), residual %.4f deg %.2f mm\n",
                  n, total, prep, r.iterations, deg, mm);
      // (b) the reference side prebuilt (the service's reference index).
      t0 = Clock::now();
      fine::KdTree ts2(src);
      const auto cs2 = fine::estimate_covariances(src, ts2, co);
      const auto r2 = fine::gicp(src, cs2, {&tgt, &tt, &ct}, Eigen::Matrix4d::Identity(), go);
      const double t_b = since(t0);
      residual(r2.T_target_source, T_err, deg, mm);
      std::printf("%d thread(s) ours GICP, reference prebuilt: %.3f s, residual %.4f deg %.2f mm\n", n, t_b, deg, mm);
      // The same with every query searched in the tree (no NearestMemo): what the memo saves.
      fine::GicpOptions searched = go;
      searched.memo_searches = false;
      t0 = Clock::now();
      fine::KdTree ts3(src);
      const auto cs3 = fine::estimate_covariances(src, ts3, co);
      const auto r3 = fine::gicp(src, cs3, {&tgt, &tt, &ct}, Eigen::Matrix4d::Identity(), searched);
      const double t_s = since(t0);
      std::printf("%d thread(s) ours GICP, reference prebuilt, every query searched: %.3f s, %s\n", n, t_s,
                  r3.T_target_source == r2.T_target_source ? "the same transform" : "A DIFFERENT TRANSFORM");
      // (c) PV-GICP (selection + GICP), reference tree, normals and covariances prebuilt (the
      // chosen reference points searched in the prebuilt tree, as the service runs it).
      std::vector<Eigen::Vector3f> tn;
      std::vector<Eigen::Matrix3f> tc;
      fine::estimate_normals_and_covariances(tgt, tt, co, tn, tc);
      fine::PvGicpOptions po;
      po.source_voxel_m = 0.05;
      po.gicp = go;
      po.covariance = co;
      // The voxels chosen once at the initial pose (the paper), then also again at the fit (our
      // default); the chosen reference points in a tree of their own, or marked in the prebuilt one.
      // (c) is selection + GICP: the pole step the pipeline adds after the fit (on by default)
      // is off, and timed once on its own below.
      for (bool poles : {false, true})
        for (bool again : {false, true})
          for (bool marked : {false, true}) {
            if (poles && !(again && marked)) continue;  // the pole step only as the pipeline runs it
            po.reselect_at_fit = again;
            po.poles = poles;
            t0 = Clock::now();
            const auto pv = fine::pv_gicp(src, tgt, tn, Eigen::Matrix4d::Identity(), po, &tc, nullptr, marked ? &tt : nullptr);
            const double t_c = since(t0);
            residual(pv.gicp.T_target_source, T_err, deg, mm);
            std::printf("%d thread(s) ours PV-GICP%s%s, reference prebuilt, %s: %.3f s (selection %.3f, GICP %.3f, %d iterations; %zu of %zu source points), residual %.4f deg %.2f mm\n",
                        n, again ? " (voxels chosen again at the fit)" : "", poles ? " with the pole step" : "",
                        marked ? "chosen points marked in its tree" : "a tree for the chosen points", t_c, pv.seconds_selection, pv.seconds_gicp,
                        pv.gicp.iterations, pv.source_points, src.size(), deg, mm);
            if (poles) std::printf("  the pole step: %s\n", pv.pole_note.c_str());
          }
    });
  }
  if (pcl_on) {
    pcl::PointCloud<pcl::PointXYZ>::Ptr ps(new pcl::PointCloud<pcl::PointXYZ>), pt(new pcl::PointCloud<pcl::PointXYZ>), out(new pcl::PointCloud<pcl::PointXYZ>);
    for (const auto& p : src) ps->push_back({p.x(), p.y(), p.z()});
    for (const auto& p : tgt) pt->push_back({p.x(), p.y(), p.z()});
    pcl::GeneralizedIterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ> g;
    g.setCorrespondenceRandomness(20);
    g.setMaximumIterations(50);
    g.setMaxCorrespondenceDistance(1.0);
    g.setTransformationEpsilon(1e-6);
    g.setInputSource(ps);
    g.setInputTarget(pt);
    const auto t0 = Clock::now();
    g.align(*out);
    const double t = since(t0);
    double deg, mm;
    residual(g.getFinalTransformation().cast<double>(), T_err, deg, mm);
    std::printf("PCL 1.13 GICP (1 thread; its only mode), trees + covariances inside: %.3f s, converged %d, residual %.4f deg %.2f mm\n", t,
                g.hasConverged() ? 1 : 0, deg, mm);
  }
  return 0;
}
