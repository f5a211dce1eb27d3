#include "core/pipeline/initial_pose.hpp"

#include <utility>

#include <fmt/format.h>

#include "core/cloud/cloud.hpp"
#include "core/preprocess/voxel_grid.hpp"

namespace sscreg::pipeline {

DrivePrior drive_prior(const std::vector<Eigen::Vector3f>& xyz, const reference::ReferenceIndex& ref, const CoarseStageOptions& cs,
                       const Eigen::Vector3d& origin) {
  DrivePrior out;
  out.record = {{"applied", false}};
  if (cs.mode == CoarseStageOptions::Mode::kOff) return out;
  const Eigen::Matrix4d I = Eigen::Matrix4d::Identity();
  const auto& d = cs.drive;
  // The centroids first: their tree and normals only when the overlap asks for a coarse search.
  std::vector<Eigen::Vector3f> drive_centroids = preprocess::voxel_centroids(xyz, d.voxel_m);
  const double ov = coarse::overlap(drive_centroids, ref.tree(), I, d.overlap_voxels * d.voxel_m);
  out.record["identity_overlap"] = ov;
  if (ov >= cs.accept_overlap) return out;
  const coarse::Thinned drive_thin = coarse::prepare(std::move(drive_centroids));
  Eigen::Vector3f lo, hi;
  coarse::placed_bounds(drive_thin.points, I, lo, hi);
  lo.array() -= static_cast<float>(cs.drive_margin_m);
  hi.array() += static_cast<float>(cs.drive_margin_m);
  std::vector<Eigen::Vector3f> near;
  for (const auto& p : ref.points())
    if ((p.array() >= lo.array()).all() && (p.array() <= hi.array()).all()) near.push_back(p);
  const coarse::Thinned rt = coarse::thin(near, d.voxel_m);
  const coarse::CoarseResult cr = coarse::coarse_register(drive_thin, rt, d);
  std::vector<coarse::Candidate> cands = {{"identity", I}};
  if (cr.found) cands.push_back({"coarse", cr.T_target_source});
  const coarse::Choice ch = coarse::choose_initial(drive_thin, rt, cands, d);
  out.T = ch.candidates[ch.winner].refined;
  out.moved = ch.candidates[ch.winner].name != "identity";
  out.record = {{"applied", true},
                {"identity_overlap", ov},
                {"found", cr.found},
                {"reason", cr.reason},
                {"keypoints", {cr.source_keypoints, cr.target_keypoints}},
                {"correspondences", cr.gror.correspondences},
                {"inliers", cr.gror.inliers},
                {"chosen", ch.candidates[ch.winner].name},
                {"why", ch.why},
                {"prior", cloud::to_row_major(cloud::local_to_absolute(out.T, origin))},
                {"seconds", cr.seconds}};
  return out;
}

FragmentStarts::FragmentStarts(const reference::ReferenceIndex& ref, const CoarseStageOptions& cs, const DrivePrior& prior,
                               const Eigen::Vector3d& origin)
    : ref_(ref), cs_(cs), prior_(prior), origin_(origin), prior_name_(prior.moved ? "drive-prior" : "identity") {}

FragmentStart FragmentStarts::operator()(const std::vector<Eigen::Vector3f>& pts) const {
  FragmentStart out;
  out.initial = prior_.T;
  nlohmann::json& cj = out.record;
  if (cs_.mode == CoarseStageOptions::Mode::kOff) {
    cj = {{"method", "identity"}, {"why", "coarse stage off"}};
  } else {
    const auto& fo = cs_.fragment;
    const double tol = fo.overlap_voxels * fo.voxel_m;
    std::vector<Eigen::Vector3f> centroids = preprocess::voxel_centroids(pts, fo.voxel_m);  // prepared only for a coarse search
    const double ov = coarse::overlap(centroids, ref_.tree(), prior_.T, tol);
    cj = {{"check_overlap", ov}, {"accept_overlap", cs_.accept_overlap}};
    if (cs_.mode == CoarseStageOptions::Mode::kAuto && ov >= cs_.accept_overlap) {
      cj["method"] = prior_name_;
      cj["why"] = fmt::format("{} kept: {:.2f} of the fragment lies within {:.2f} m of the reference (accepted at {:.2f})", prior_name_,
                              ov, tol, cs_.accept_overlap);
    } else {
      const coarse::Thinned ft = coarse::prepare(std::move(centroids));
      std::call_once(thin_once_, [&] { thin_ = coarse::thin(ref_.points(), fo.voxel_m); });
      Eigen::Vector3f lo, hi;
      coarse::placed_bounds(ft.points, prior_.T, lo, hi);
      lo.array() -= static_cast<float>(cs_.search_margin_m);
      hi.array() += static_cast<float>(cs_.search_margin_m);
      const coarse::Thinned rc = coarse::crop(thin_, lo, hi);
      const coarse::CoarseResult cr = coarse::coarse_register(ft, rc, fo);
      std::vector<coarse::Candidate> cands = {{prior_name_, prior_.T}};
      if (prior_.moved) cands.push_back({"identity", Eigen::Matrix4d::Identity()});
      if (cr.found) cands.push_back({"coarse", cr.T_target_source});
      const coarse::Choice ch = coarse::choose_initial(ft, rc, cands, fo);
      const auto& win = ch.candidates[ch.winner];
      out.initial = win.refined;
      nlohmann::json cl = nlohmann::json::array();
      for (const auto& c : ch.candidates)
        cl.push_back({{"name", c.name}, {"overlap_initial", c.overlap_initial}, {"overlap_refined", c.overlap_refined}});
      cj.update({{"method", win.name},
                 {"why", ch.why},
                 {"candidates", cl},
                 {"coarse",
                  {{"found", cr.found},
                   {"reason", cr.reason},
                   {"voxel_m", cr.voxel_m},
                   {"keypoints", {cr.source_keypoints, cr.target_keypoints}},
                   {"correspondences", cr.gror.correspondences},
                   {"gror_kept", cr.gror.kept},
                   {"inliers", cr.gror.inliers},
                   {"overlap", cr.overlap},
                   {"seconds", cr.seconds}}}});
      if (win.overlap_refined < cs_.min_overlap)
        out.failure = fmt::format("no initial pose: the best ({}) leaves overlap {:.2f} below {:.2f}", win.name, win.overlap_refined,
                                  cs_.min_overlap);
    }
  }
  cj["initial_transform"] = cloud::to_row_major(cloud::local_to_absolute(out.initial, origin_));
  return out;
}

}  // namespace sscreg::pipeline
