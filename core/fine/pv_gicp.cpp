#include "core/fine/pv_gicp.hpp"

#include <chrono>

#include "core/cloud/cloud.hpp"
#include "core/preprocess/voxel_grid.hpp"

namespace sscreg::fine {

namespace {
double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

PvGicpResult pv_gicp(const std::vector<Eigen::Vector3f>& source, const std::vector<Eigen::Vector3f>& target,
                     const std::vector<Eigen::Vector3f>& target_normals, const Eigen::Matrix4d& initial,
                     const PvGicpOptions& opts, const std::vector<Eigen::Matrix3f>* target_covariances) {
  PvGicpResult res;
  const auto t0 = std::chrono::steady_clock::now();
  // The fragment at its working resolution, placed by the initial pose.
  std::vector<Eigen::Vector3f> src = preprocess::voxel_centroids(source, opts.source_voxel_m);
  const Eigen::Matrix3f R0 = initial.topLeftCorner<3, 3>().cast<float>();
  const Eigen::Vector3f t0v = initial.topRightCorner<3, 1>().cast<float>();
  std::vector<Eigen::Vector3f> placed(src.size());
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(1e30f), hi = -lo;
  for (std::size_t i = 0; i < src.size(); ++i) {
    placed[i] = R0 * src[i] + t0v;
    lo = lo.cwiseMin(placed[i]);
    hi = hi.cwiseMax(placed[i]);
  }
  // The reference crop around it.
  const float m = static_cast<float>(opts.target_margin_m);
  std::vector<std::uint32_t> crop;
  for (std::size_t i = 0; i < target.size(); ++i)
    if ((target[i].array() >= lo.array() - m).all() && (target[i].array() <= hi.array() + m).all())
      crop.push_back(static_cast<std::uint32_t>(i));
  std::vector<Eigen::Vector3f> tgt(crop.size()), tgt_n(crop.size());
  for (std::size_t k = 0; k < crop.size(); ++k) {
    tgt[k] = target[crop[k]];
    tgt_n[k] = target_normals[crop[k]];
  }
  std::vector<Eigen::Vector3f> src_sel = src, tgt_sel = tgt;
  std::vector<std::uint32_t> tgt_sel_index = crop;  // into `target`
  // Source normals and covariances from one PCA pass over the whole fragment (neighbourhoods
  // do not depend on the pose); the planar subset reuses them.
  std::vector<Eigen::Vector3f> src_normals;
  std::vector<Eigen::Matrix3f> src_covs;
  {
    KdTree src_tree(src);
    CovarianceOptions cov = opts.covariance;
    cov.num_neighbors = opts.normal_neighbors;
    estimate_normals_and_covariances(src, src_tree, cov, src_normals, src_covs);
  }
  std::vector<Eigen::Matrix3f> cs = src_covs;
  if (opts.planar_only) {
    std::vector<Eigen::Vector3f> placed_normals(src_normals.size());
    for (std::size_t i = 0; i < src_normals.size(); ++i) placed_normals[i] = R0 * src_normals[i];
    res.voxels = select_planar_voxels(placed, placed_normals, tgt, tgt_n, opts.voxels);
    src_sel.clear();
    tgt_sel.clear();
    cs.clear();
    for (auto i : res.voxels.source_indices) {
      src_sel.push_back(src[i]);
      cs.push_back(src_covs[i]);
    }
    tgt_sel_index.clear();
    for (auto i : res.voxels.target_indices) {
      tgt_sel.push_back(tgt[i]);
      tgt_sel_index.push_back(crop[i]);
    }
  }
  res.seconds_selection = since(t0);
  const auto t1 = std::chrono::steady_clock::now();
  res.source_points = src_sel.size();
  res.target_points = tgt_sel.size();
  if (src_sel.size() < 6 || tgt_sel.size() < 6) {
    res.gicp.T_target_source = initial;
    res.gicp.reason = "too few planar points";
    res.seconds_gicp = since(t1);
    return res;
  }
  KdTree tt(tgt_sel);
  std::vector<Eigen::Matrix3f> ct;
  if (target_covariances) {  // prebuilt on the whole reference: reuse
    ct.reserve(tgt_sel_index.size());
    for (auto i : tgt_sel_index) ct.push_back((*target_covariances)[i]);
  } else {
    ct = estimate_covariances(tgt_sel, tt, opts.covariance);
  }
  res.gicp = gicp(src_sel, cs, GicpTarget{&tgt_sel, &tt, &ct}, initial, opts.gicp);
  res.seconds_gicp = since(t1);
  return res;
}

}  // namespace sscreg::fine
