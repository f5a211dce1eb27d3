#include "core/fine/pv_gicp.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iterator>
#include <memory>

#include <Eigen/SVD>
#include <fmt/format.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include "core/cloud/cloud.hpp"
#include "core/preprocess/voxel_grid.hpp"

namespace sscreg::fine {

namespace {
double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
// A fragment at its working resolution: voxel centroids with their mean GPS time and the
// number of recorded points each stands for.
struct WorkingPoints {
  std::vector<Eigen::Vector3f> xyz;
  std::vector<double> times;
  std::vector<std::uint32_t> counts;
};

// The working points, and (slice_s > 0) the same points cut per voxel and time slice (each with
// its voxel in `slice_voxel`): a stop's voxels then keep their times instead of one mean.
WorkingPoints working_points(const std::vector<Eigen::Vector3f>& source, const std::vector<double>& times, double voxel_m,
                             double slice_s = 0.0, WorkingPoints* sliced = nullptr,
                             std::vector<std::uint32_t>* slice_voxel = nullptr) {
  cloud::Cloud c;
  c.resize(0, cloud::kGpsTime);
  c.xyz = source;
  c.gps_time = times;
  const bool slicing = slice_s > 0 && sliced && slice_voxel;
  preprocess::VoxelGridResult v = preprocess::voxel_downsample(c, {voxel_m, 1, slicing});
  if (slicing) {
    // (voxel, slice) per point, sorted: each run of equal keys is one sliced point. The slice
    // index (two's complement for negative times: adjusted GPS time before 2011) wraps every
    // 2^24 slices, far beyond a fragment.
    std::vector<std::pair<std::uint64_t, std::uint32_t>> key(source.size());
    for (std::size_t i = 0; i < source.size(); ++i)
      key[i] = {(static_cast<std::uint64_t>(v.voxel_of[i]) << 24) |
                    (static_cast<std::uint64_t>(static_cast<std::int64_t>(std::floor(times[i] / slice_s))) & ((1u << 24) - 1)),
                static_cast<std::uint32_t>(i)};
    tbb::parallel_sort(key.begin(), key.end());
    *sliced = {};
    slice_voxel->clear();
    for (std::size_t a = 0; a < key.size();) {
      std::size_t b = a;
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      double ts = 0.0;
      for (; b < key.size() && key[b].first == key[a].first; ++b) {
        sum += source[key[b].second].cast<double>();
        ts += times[key[b].second];
      }
      const double n = static_cast<double>(b - a);
      sliced->xyz.push_back((sum / n).cast<float>());
      sliced->times.push_back(ts / n);
      sliced->counts.push_back(static_cast<std::uint32_t>(b - a));
      slice_voxel->push_back(static_cast<std::uint32_t>(key[a].first >> 24));
      a = b;
    }
  }
  return {std::move(v.cloud.xyz), std::move(v.cloud.gps_time), std::move(v.count)};
}

}  // namespace

// What pv_gicp derives from the source alone, and what it was made from: the source (its size
// and first point, a cheap check against a caller's mix-up; the times are the caller's promise)
// and the settings that shape it.
struct PvGicpPrepared {
  struct MadeFrom {
    std::size_t source_size = 0;
    Eigen::Vector3f source_front = Eigen::Vector3f::Zero();
    bool drifting = false;
    double voxel_m = 0.0, slice_s = 0.0, plane_epsilon = 0.0;
    int neighbors = 0;
    bool operator==(const MadeFrom&) const = default;
  } made_from;
  WorkingPoints work, sliced;
  std::vector<std::uint32_t> slice_voxel;
  std::vector<Eigen::Vector3f> normals;
  std::vector<Eigen::Matrix3f> covs;
};

namespace {

// The one rigid transform that moves the working points, each weighted by its recorded points,
// closest to where the drifting pose (tau = (t - t_mid) / half) puts them: the transform of a
// drifting fragment's recorded points as a whole; `centroid`: their weighted centroid.
Eigen::Matrix4d rigid_summary(const WorkingPoints& w, const DriftingPose& pose, double t_mid, double half,
                              Eigen::Vector3d* centroid = nullptr, double t_from = std::numeric_limits<double>::quiet_NaN(),
                              double t_to = std::numeric_limits<double>::quiet_NaN()) {
  const auto& src = w.xyz;
  double W = 0;
  Eigen::Vector3d mp = Eigen::Vector3d::Zero(), mq = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> q(src.size());
  for (std::size_t i = 0; i < src.size(); ++i) {
    const Eigen::Vector3d p = src[i].cast<double>();
    q[i] = (pose.at(static_cast<float>((w.times[i] - t_mid) / half)) * p.homogeneous()).head<3>();
    const double wi = (w.times[i] < t_from || w.times[i] >= t_to) ? 0.0 : w.counts[i];
    W += wi;
    mp += wi * p;
    mq += wi * q[i];
  }
  mp /= W;
  mq /= W;
  if (centroid) *centroid = mp;
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < src.size(); ++i)
    if (!(w.times[i] < t_from || w.times[i] >= t_to))
      S.noalias() += static_cast<double>(w.counts[i]) * (q[i] - mq) * (src[i].cast<double>() - mp).transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(S, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) D(2, 2) = -1;
  const Eigen::Matrix3d R = svd.matrixU() * D * svd.matrixV().transpose();
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = R;
  T.topRightCorner<3, 1>() = mq - R * mp;
  return T;
}

// The pole correction at the end of a fit (PvGicpOptions::poles): the working points placed where
// the fit puts them (at their own times when the pose drifts), the poles both clouds see, and
// the fit moved along its weakest horizontal direction by the poles' offsets along it. `work`:
// the fragment's working points (their normals `src_normals`), `sliced` their time slices;
// `tgt`, `tgt_n`: the reference crop; `drifting`: the fit has times.
void correct_by_poles(PvGicpResult& r, const WorkingPoints& work, const WorkingPoints& sliced,
                      const std::vector<Eigen::Vector3f>& src_normals, const std::vector<Eigen::Vector3f>& tgt,
                      const std::vector<Eigen::Vector3f>& tgt_n, bool drifting, const PvGicpOptions& opts) {
  const std::vector<Eigen::Vector3f>& src = work.xyz;
  const std::vector<double>& times = work.times;
  const double slice_s = opts.drift_time_slice_s;
  if (!opts.poles || !r.gicp.T_target_source.allFinite()) return;
  const Eigen::Matrix4d& T = r.gicp.T_target_source;
  // The drifting pose at 512 steps of its time span (the pose moves some micrometres from one
  // to the next) rather than an exponential per point.
  constexpr int kSteps = 512;
  std::vector<Eigen::Matrix4d> steps;
  if (r.drifting)
    for (int k = 0; k <= kSteps; ++k) steps.push_back(r.drift.at(-1.0 + 2.0 * k / kSteps));
  std::vector<Eigen::Vector3f> at(src.size()), at_normals(src.size());
  tbb::parallel_for(std::size_t(0), src.size(), [&](std::size_t i) {
    const Eigen::Matrix4d& P =
        r.drifting ? steps[static_cast<std::size_t>(std::clamp(
                         std::lround(0.5 * ((times[i] - r.t_mid) / r.half_duration_s + 1.0) * kSteps), 0L, static_cast<long>(kSteps)))]
                   : T;
    at[i] = (P * src[i].cast<double>().homogeneous()).head<3>().cast<float>();
    at_normals[i] = (P.topLeftCorner<3, 3>() * src_normals[i].cast<double>()).cast<float>();
  });
  r.poles = find_poles(at, at_normals, tgt, tgt_n, opts.pole, drifting ? &times : nullptr);
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const auto& p : at) centre += p.cast<double>();
  centre /= static_cast<double>(std::max<std::size_t>(1, at.size()));
  Eigen::Vector3d weakest;
  translation_information_ratio(r.gicp.hessian, centre, &weakest);
  Eigen::Vector3d u(weakest.x(), weakest.y(), 0.0);
  if (u.norm() < 0.5) {
    r.pole_note = "the weakest direction is not horizontal";
    return;
  }
  u.normalize();
  r.pole_direction = u;
  for (const auto& p : r.poles) r.pole_offsets_m.push_back((p.target_centre - p.source_centre).dot(u.head<2>()));
  if (r.poles.size() < opts.min_poles) {
    r.pole_note = fmt::format("{} poles seen by both clouds, {} needed", r.poles.size(), opts.min_poles);
    return;
  }
  // The poles must have been seen when most of the fragment's points were recorded: a fit
  // is a mean over its points, and the poles say nothing about the points of a stop between
  // them (its 20 s of standing hold most of its points and move with the drift on their own).
  // (The points the drifting fit and its rigid summary use.)
  const WorkingPoints& timed = slice_s > 0 ? sliced : work;
  std::vector<double> seen_at;
  for (const auto& p : r.poles) seen_at.push_back(p.time);
  if (drifting && !timed.times.empty()) {
    r.pole_coverage = time_coverage(seen_at, timed.times, timed.counts, opts.pole_time_reach_s);
    if (r.pole_coverage < opts.min_pole_coverage) {
      r.pole_note = fmt::format("the poles were seen within {:.1f} s of {:.0f} % of the points, {:.0f} % needed", opts.pole_time_reach_s,
                                100.0 * r.pole_coverage, 100.0 * opts.min_pole_coverage);
      return;
    }
  }
  // Per direction (u, and with pole_across the horizontal one across it), the offsets follow
  // the drift rate's error: a line in time when the pose drifts and the poles were seen over
  // most of its span (fit_offset_line), else their median. A drifting pose moves by the line (its middle and
  // its rate), its rigid summary is taken again; a rigid fit moves by the median.
  // A line only where the poles cover the fragment's time: extrapolated over a stop they did
  // not see, a slope moves the fit by centimetres.
  const auto [t_lo, t_hi] = std::minmax_element(seen_at.begin(), seen_at.end());
  const bool with_slope = r.drifting && *t_hi - *t_lo >= opts.min_pole_time_cover * 2.0 * r.half_duration_s;
  auto fit_line = [&](const std::vector<double>& o) {
    return fit_offset_line(o, seen_at, r.drifting ? r.t_mid : 0.0, with_slope, opts.min_pole_time_gap_s);
  };
  const Eigen::Vector3d w(-u.y(), u.x(), 0.0);
  std::vector<double> across;
  for (const auto& p : r.poles) across.push_back((p.target_centre - p.source_centre).dot(w.head<2>()));
  const OffsetLine lu = fit_line(r.pole_offsets_m);
  const OffsetLine lw = opts.pole_across ? fit_line(across) : OffsetLine{};
  // Scattered about a line, the offsets may lie on a parabola: a drift that bends within the
  // fragment (a 20 s one over half a period of the drift). Then the pose bends by it too. (A
  // median scatter: with few poles, most of them near the bend's bottom, the line's stays
  // under the spread, hence the comparison of the two.)
  OffsetCurve cu, cw;
  bool curved = false;
  const double line_mad = std::max(lu.mad, lw.mad);
  if (line_mad > 0.5 * opts.max_pole_spread_m && with_slope && opts.pole_curve && r.poles.size() >= opts.min_poles_for_curve) {
    cu = fit_offset_curve(r.pole_offsets_m, seen_at, r.t_mid, opts.min_pole_time_gap_s);
    if (opts.pole_across) cw = fit_offset_curve(across, seen_at, r.t_mid, opts.min_pole_time_gap_s);
    const double curve_mad = std::max(cu.mad, cw.mad);
    curved = curve_mad <= opts.max_pole_spread_m && (line_mad > opts.max_pole_spread_m || curve_mad < 0.5 * line_mad);
  }
  if (line_mad > opts.max_pole_spread_m && !curved) {
    r.pole_note = fmt::format("the poles disagree: median absolute deviation {:.1f} mm above {:.1f} mm", 1e3 * line_mad,
                              1e3 * opts.max_pole_spread_m);
    if (cu.mad > 0 || cw.mad > 0) r.pole_note += fmt::format(" (about a parabola in time {:.1f} mm)", 1e3 * std::max(cu.mad, cw.mad));
    return;
  }
  // How far the fragment's centre moves (a changed drift rate turns the rigid summary a little,
  // so its translation alone would mislead).
  const Eigen::Vector3d centre_source = (r.gicp.T_target_source.inverse() * centre.homogeneous()).head<3>();
  if (curved) {
    const double h = r.half_duration_s;
    r.drift.mid.topRightCorner<3, 1>() += cu.level * u + cw.level * w;
    r.drift.rate.tail<3>() += h * (cu.slope * u + cw.slope * w);
    r.drift.curve.tail<3>() += h * h * (cu.curve * u + cw.curve * w);
  } else if (r.drifting) {
    r.drift.mid.topRightCorner<3, 1>() += lu.level * u + lw.level * w;
    r.drift.rate.tail<3>() += r.half_duration_s * (lu.slope * u + lw.slope * w);
  } else {
    r.gicp.T_target_source.topRightCorner<3, 1>() += lu.level * u + lw.level * w;
  }
  // A moved drift gives the fragment a new rigid summary.
  if (curved || r.drifting)
    r.gicp.T_target_source = rigid_summary(timed, r.drift, r.t_mid, r.half_duration_s, nullptr, opts.summary_from_s, opts.summary_to_s);
  const Eigen::Vector3d moved = (r.gicp.T_target_source * centre_source.homogeneous()).head<3>() - centre;
  r.pole_applied = true;
  r.pole_shift_m = moved.dot(u);
  r.pole_rate_m_per_s = curved ? cu.slope : lu.slope;
  r.pole_across_shift_m = moved.dot(w);
  r.pole_across_rate_m_per_s = curved ? cw.slope : lw.slope;
  r.pole_curve_m_per_s2 = cu.curve;
  r.pole_across_curve_m_per_s2 = cw.curve;
  r.pole_note = curved ? fmt::format("shifted {:.1f} mm along ({:.2f}, {:.2f}) ({:.1f} across), the drift bent: the parabolas through {} poles "
                                     "({:.2f} mm/s^2, {:.2f} across; median absolute deviation {:.1f} mm, {:.1f} about lines)",
                                     1e3 * r.pole_shift_m, u.x(), u.y(), 1e3 * moved.dot(w), r.poles.size(), 1e3 * cu.curve, 1e3 * cw.curve,
                                     1e3 * std::max(cu.mad, cw.mad), 1e3 * line_mad)
              : r.drifting ? fmt::format("shifted {:.1f} mm along ({:.2f}, {:.2f}) ({:.1f} across), the drift rate {:.2f} mm/s ({:.2f} across): the lines through {} poles",
                                         1e3 * r.pole_shift_m, u.x(), u.y(), 1e3 * moved.dot(w), 1e3 * lu.slope, 1e3 * lw.slope, r.poles.size())
                           : fmt::format("shifted {:.1f} mm along ({:.2f}, {:.2f}) ({:.1f} across): the median of {} poles", 1e3 * r.pole_shift_m, u.x(),
                                         u.y(), 1e3 * moved.dot(w), r.poles.size());
  return;
}

}  // namespace

PvGicpResult pv_gicp(const std::vector<Eigen::Vector3f>& source, const std::vector<Eigen::Vector3f>& target,
                     const std::vector<Eigen::Vector3f>& target_normals, const Eigen::Matrix4d& initial,
                     const PvGicpOptions& opts, const std::vector<Eigen::Matrix3f>* target_covariances,
                     const std::vector<double>* source_times, const KdTree* target_tree,
                     const std::vector<PoseAnchor>* anchors, std::shared_ptr<PvGicpPrepared>* prepared) {
  PvGicpResult res;
  const auto t0 = std::chrono::steady_clock::now();
  // The fragment at its working resolution (mean time and recorded points per centroid).
  const bool drifting = opts.motion == PvGicpOptions::Motion::kLinear && source_times && source_times->size() == source.size() &&
                        !source.empty();
  const double slice_s = opts.drift_time_slice_s;
  CovarianceOptions cov = opts.covariance;
  cov.num_neighbors = opts.normal_neighbors;
  const PvGicpPrepared::MadeFrom made_from{source.size(), source.empty() ? Eigen::Vector3f::Zero() : source.front(), drifting,
                                           opts.source_voxel_m, slice_s, cov.plane_epsilon, cov.num_neighbors};
  std::shared_ptr<PvGicpPrepared> prep = prepared ? *prepared : nullptr;
  if (!prep || !(prep->made_from == made_from)) {
    prep = std::make_shared<PvGicpPrepared>();
    prep->made_from = made_from;
    if (drifting) prep->work = working_points(source, *source_times, opts.source_voxel_m, slice_s, &prep->sliced, &prep->slice_voxel);
    else prep->work.xyz = preprocess::voxel_centroids(source, opts.source_voxel_m);
    // Source normals and covariances from one PCA pass over the whole fragment (neighbourhoods
    // do not depend on the pose); the planar subset reuses them.
    KdTree src_tree(prep->work.xyz);
    estimate_normals_and_covariances(prep->work.xyz, src_tree, cov, prep->normals, prep->covs);
    if (prepared) *prepared = prep;
  }
  const WorkingPoints& work = prep->work;
  const WorkingPoints& sliced = prep->sliced;
  const std::vector<std::uint32_t>& slice_voxel = prep->slice_voxel;
  const std::vector<Eigen::Vector3f>& src_normals = prep->normals;
  const std::vector<Eigen::Matrix3f>& src_covs = prep->covs;
  const std::vector<Eigen::Vector3f>& src = work.xyz;
  const std::vector<double>& times = work.times;
  const Eigen::Matrix3f R0 = initial.topLeftCorner<3, 3>().cast<float>();
  const Eigen::Vector3f t0v = initial.topRightCorner<3, 1>().cast<float>();
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(1e30f), hi = -lo;
  for (const auto& p : src) {
    const Eigen::Vector3f placed = R0 * p + t0v;
    lo = lo.cwiseMin(placed);
    hi = hi.cwiseMax(placed);
  }
  // The reference crop around where the initial pose puts it.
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
  auto finish = [&](PvGicpResult& r) -> PvGicpResult& {
    correct_by_poles(r, work, sliced, src_normals, tgt, tgt_n, drifting, opts);
    return r;
  };
  // The planar voxels where `pose` puts the fragment.
  auto choose = [&](const Eigen::Matrix4d& pose) {
    const Eigen::Matrix3f R = pose.topLeftCorner<3, 3>().cast<float>();
    const Eigen::Vector3f t = pose.topRightCorner<3, 1>().cast<float>();
    std::vector<Eigen::Vector3f> at(src.size()), at_normals(src.size());
    for (std::size_t i = 0; i < src.size(); ++i) {
      at[i] = R * src[i] + t;
      at_normals[i] = R * src_normals[i];
    }
    return select_planar_voxels(at, at_normals, tgt, tgt_n, opts.voxels);
  };
  // What GICP works on: the chosen voxels' points (all of them without planar_only), the
  // target's search tree and covariances. With the target's tree and covariances prebuilt (the
  // reference index), the chosen target points are marked in it rather than copied into a
  // tree of their own: the same nearest points, no tree to build per selection.
  const bool prebuilt = target_tree && target_covariances && target_tree->size() == target.size() &&
                        target_covariances->size() == target.size();
  struct Selection {
    std::vector<Eigen::Vector3f> src, tgt;
    std::vector<Eigen::Matrix3f> src_cov, tgt_cov;
    std::vector<std::uint32_t> src_index;  // into `src` of the fragment
    std::vector<std::uint32_t> tgt_index;  // into the crop (`tgt`)
    std::unique_ptr<KdTree> tree;
    std::vector<std::uint8_t> allowed;     // prebuilt: the chosen target points, by target index
  } sel;
  auto sel_target = [&] {
    return prebuilt ? GicpTarget{&target, target_tree, target_covariances, sel.allowed.data()}
                    : GicpTarget{&sel.tgt, sel.tree.get(), &sel.tgt_cov};
  };
  if (prebuilt) sel.allowed.assign(target.size(), 0);
  auto build = [&](const PlanarVoxelResult* voxels) {
    sel.tree.reset();
    sel.src.clear();
    sel.tgt.clear();
    sel.src_cov.clear();
    if (prebuilt)
      for (auto i : sel.tgt_index) sel.allowed[crop[i]] = 0;
    if (voxels) {
      sel.src_index = voxels->source_indices;
      sel.tgt_index = voxels->target_indices;
    } else {
      sel.src_index.resize(src.size());
      for (std::size_t i = 0; i < src.size(); ++i) sel.src_index[i] = static_cast<std::uint32_t>(i);
      sel.tgt_index.resize(tgt.size());
      for (std::size_t i = 0; i < tgt.size(); ++i) sel.tgt_index[i] = static_cast<std::uint32_t>(i);
    }
    for (auto i : sel.src_index) {
      sel.src.push_back(src[i]);
      sel.src_cov.push_back(src_covs[i]);
    }
    if (sel.src.size() < 6 || sel.tgt_index.size() < 6) return false;
    if (prebuilt) {
      for (auto i : sel.tgt_index) sel.allowed[crop[i]] = 1;
      return true;
    }
    for (auto i : sel.tgt_index) sel.tgt.push_back(tgt[i]);
    sel.tree = std::make_unique<KdTree>(sel.tgt);
    sel.tgt_cov.clear();
    if (target_covariances) {  // prebuilt on the whole reference: reuse
      sel.tgt_cov.reserve(sel.tgt_index.size());
      for (auto i : sel.tgt_index) sel.tgt_cov.push_back((*target_covariances)[crop[i]]);
    } else {
      sel.tgt_cov = estimate_covariances(sel.tgt, *sel.tree, opts.covariance);
    }
    return true;
  };
  if (opts.planar_only) res.voxels = choose(initial);
  const bool selected = build(opts.planar_only ? &res.voxels : nullptr);
  res.initial_selection_points = sel.src.size();
  res.seconds_selection = since(t0);
  res.source_points = sel.src.size();
  res.target_points = sel.tgt_index.size();
  if (!selected) {
    res.gicp.T_target_source = initial;
    res.gicp.reason = "too few planar points";
    return res;
  }
  double gicp_s = 0.0;
  std::vector<NearestMemo> memo;  // each selected point's last search in the reference, carried from fit to fit
  auto fit = [&](const Eigen::Matrix4d& from, const GicpOptions& o) {
    const auto t = std::chrono::steady_clock::now();
    GicpResult g = gicp(sel.src, sel.src_cov, sel_target(), from, o, &memo);
    gicp_s += since(t);
    return g;
  };
  // The voxels again where a fit put the fragment (reselect_at_fit); true when that changed the
  // selection, and GICP then works on the new one.
  auto reselect = [&](const Eigen::Matrix4d& pose) {
    if (!opts.planar_only || !opts.reselect_at_fit || !pose.allFinite()) return false;
    const auto t = std::chrono::steady_clock::now();
    PlanarVoxelResult again = choose(pose);
    const auto& a = res.voxels.source_indices;
    const auto& b = again.source_indices;
    std::vector<std::uint32_t> common;
    std::set_intersection(a.begin(), a.end(), b.begin(), b.end(), std::back_inserter(common));
    res.reselection_changed_points = (a.size() - common.size()) + (b.size() - common.size());
    bool changed = res.reselection_changed_points > 0 || again.target_indices != res.voxels.target_indices;
    if (changed) {
      // Each point's nearest so far, by its index in the fragment (the selection's order changes).
      std::vector<std::uint32_t> nearest_of(prebuilt ? src.size() : 0, UINT32_MAX);
      if (prebuilt && memo.size() == sel.src_index.size())
        for (std::size_t k = 0; k < memo.size(); ++k) nearest_of[sel.src_index[k]] = memo[k].index;
      PlanarVoxelResult kept = std::move(res.voxels);
      res.voxels = std::move(again);
      if (!build(&res.voxels)) {  // too few planar points there: the first selection stays
        res.voxels = std::move(kept);
        build(&res.voxels);
        res.reselection_changed_points = 0;
        changed = false;
      }
      // Other allowed points: the nearest found only bound the next searches (no reach: a newly
      // allowed point may be nearer); without the prebuilt tree, another target.
      memo.clear();
      if (prebuilt)
        for (auto i : sel.src_index) memo.push_back({nearest_of[i], 0.0f, Eigen::Vector3f::Zero()});
      res.source_points = sel.src.size();
      res.target_points = sel.tgt_index.size();
    }
    res.seconds_selection += since(t);
    return changed;
  };
  // A fit on the voxels chosen at the initial pose, resumed on those chosen where it ended.
  auto fit_chosen = [&](const GicpOptions& o) {
    GicpResult g = fit(initial, o);
    if (reselect(g.T_target_source)) {
      const int before = g.iterations;
      g = fit(g.T_target_source, o);
      g.iterations += before;
    }
    return g;
  };
  if (!drifting) {
    res.gicp = fit_chosen(opts.gicp);
    res.seconds_gicp = gicp_s;
    return finish(res);
  }
  // From the rigid fit: the drifting one then only refines (started from `initial` its first
  // steps, far from the surfaces, can put the error into the rate). As a start it stops once
  // an iteration lowers the cost by less than 1e-4 of it (the drifting fit's own stop) instead
  // of waiting for the tolerances or five iterations without a decrease; when the fragment
  // stays rigid, the fit goes on to them.
  GicpOptions start = opts.gicp;
  start.relative_cost_stop = 1e-4;
  GicpResult rigid = fit_chosen(start);
  auto stay_rigid = [&](std::string why) {
    const int started = rigid.iterations;
    rigid = fit(rigid.T_target_source, opts.gicp);
    rigid.iterations += started;
    res.gicp = rigid;
    res.motion_note = std::move(why);
    res.seconds_gicp = gicp_s;
    return finish(res);
  };
  const auto [tmin, tmax] = std::minmax_element(times.begin(), times.end());
  res.t_mid = 0.5 * (*tmin + *tmax);
  res.half_duration_s = std::max(1e-3, 0.5 * (*tmax - *tmin));
  Eigen::Vector3d placed_centre = Eigen::Vector3d::Zero();
  for (const auto& p : sel.src) placed_centre += (rigid.T_target_source * p.cast<double>().homogeneous()).head<3>();
  placed_centre /= static_cast<double>(sel.src.size());
  res.translation_information_ratio = translation_information_ratio(rigid.hessian, placed_centre);
  if (res.translation_information_ratio < opts.min_information_for_drift)
    return stay_rigid(fmt::format("translation information ratio {:.4f} below {:.4f}: the shift is barely constrained",
                                  res.translation_information_ratio, opts.min_information_for_drift));
  if (2.0 * res.half_duration_s > opts.max_drift_span_s)
    return stay_rigid(fmt::format("the fragment spans {:.0f} s, more than the {:.0f} s a single drift rate models",
                                  2.0 * res.half_duration_s, opts.max_drift_span_s));
  // The drifting pose over the fragment's time span (fitted on the time-sliced points of the
  // selected voxels, each with its voxel's covariance; on the voxels themselves when not
  // slicing), then the one rigid transform that moves the fragment's points (each weighted by
  // its recorded points) closest to where the drifting pose puts them: the transform for the
  // recorded points as a whole.
  std::vector<int> sel_pos(src.size(), -1);
  for (std::size_t k = 0; k < sel.src.size(); ++k) sel_pos[sel.src_index[k]] = static_cast<int>(k);
  const bool slicing = slice_s > 0;
  const WorkingPoints& fit_points = slicing ? sliced : work;
  std::vector<Eigen::Vector3f> dp;
  std::vector<Eigen::Matrix3f> dc;
  std::vector<float> tau;
  std::vector<NearestMemo> drift_memo;  // each point's voxel's nearest in the rigid fit: a bound on its first search
  const bool seeded = memo.size() == sel.src.size();
  for (std::size_t q = 0; q < fit_points.xyz.size(); ++q) {
    const int k = sel_pos[slicing ? slice_voxel[q] : q];
    if (k < 0) continue;
    dp.push_back(fit_points.xyz[q]);
    dc.push_back(sel.src_cov[static_cast<std::size_t>(k)]);
    tau.push_back(static_cast<float>((fit_points.times[q] - res.t_mid) / res.half_duration_s));
    drift_memo.push_back({seeded ? memo[static_cast<std::size_t>(k)].index : UINT32_MAX, 0.0f, Eigen::Vector3f::Zero()});
  }
  std::vector<DriftAnchor> drift_anchors;
  if (anchors)
    for (const auto& a : *anchors)
      drift_anchors.push_back({a.point, static_cast<float>((a.time - res.t_mid) / res.half_duration_s), a.target, a.weight});
  const auto td = std::chrono::steady_clock::now();
  // Points recorded within a blind span (a stand, along its heading) fit no information along it.
  std::vector<Eigen::Vector3f> blind;
  std::size_t blinded = 0;
  if (!opts.blind.empty()) {
    blind.assign(dp.size(), Eigen::Vector3f::Zero());
    for (std::size_t q = 0; q < dp.size(); ++q) {
      const double tq = res.t_mid + static_cast<double>(tau[q]) * res.half_duration_s;
      for (const auto& span : opts.blind)
        if (tq >= span.t_begin && tq < span.t_end && span.direction.squaredNorm() > 0) {
          blind[q] = span.direction;
          ++blinded;
          break;
        }
    }
  }
  const DriftingGicpResult d =
      opts.drift_knot_s > 0
          ? gicp_drifting_knots(dp, dc, tau, sel_target(), rigid.T_target_source, opts.gicp, opts.drift_knot_s / res.half_duration_s,
                                opts.drift_knot_smoothing, &drift_memo, drift_anchors.empty() ? nullptr : &drift_anchors,
                                blind.empty() ? nullptr : &blind)
          : gicp_drifting(dp, dc, tau, sel_target(), rigid.T_target_source, opts.gicp, opts.rate_prior, opts.drift_order, &drift_memo,
                          drift_anchors.empty() ? nullptr : &drift_anchors, blind.empty() ? nullptr : &blind);
  gicp_s += since(td);
  if (!d.pose.mid.allFinite() || !d.pose.rate.allFinite() || !d.pose.curve.allFinite() || !d.pose.cubic.allFinite() || d.correspondences < 12)
    return stay_rigid("the drifting fit failed (" + d.reason + "): the rigid fit kept");
  const Eigen::Matrix4d T = rigid_summary(fit_points, d.pose, res.t_mid, res.half_duration_s, &res.drift_centre, opts.summary_from_s, opts.summary_to_s);
  // The reported fields (correspondences, RMSE, Hessian, ...) are those of this rigid transform.
  const auto te = std::chrono::steady_clock::now();
  res.gicp = gicp_evaluate(sel.src, sel.src_cov, sel_target(), T, opts.gicp, &memo);
  gicp_s += since(te);
  res.gicp.iterations = rigid.iterations + d.iterations;
  res.gicp.converged = d.converged;
  res.gicp.reason = d.reason;
  res.drifting = true;
  res.drift_order = std::clamp(opts.drift_order, 1, 3);
  res.curve_covariance = d.curve_covariance;
  res.drift = d.pose;
  res.drift_iterations = d.iterations;
  res.blind_points = blinded;
  res.rate_information_ratio = d.rate_information_ratio;
  res.seconds_gicp = gicp_s;
  return finish(res);
}

}  // namespace sscreg::fine
