#include "core/fine/gicp.hpp"

#include "core/fine/local_pca.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <initializer_list>
#include <limits>

#include <fmt/format.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

namespace sscreg::fine {

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

namespace {

// The SE(3) update of a perturbation (rotation vector, translation).
Eigen::Matrix4d exp_se3(const Eigen::Matrix<double, 6, 1>& x) {
  Eigen::Matrix4d U = Eigen::Matrix4d::Identity();
  const Eigen::Vector3d w = x.head<3>();
  if (w.norm() > 0) U.topLeftCorner<3, 3>() = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
  U.topRightCorner<3, 1>() = x.tail<3>();
  return U;
}

// Gauss-Newton with the correspondences chosen again at every iteration converges only
// linearly along a weakly constrained direction (sliding along a street: each re-association
// takes back part of the step). Its steps then keep their direction and shrink by a steady
// ratio rho, and the way left is their geometric sum, the step over (1 - rho): Aitken's
// extrapolation. Steps are compared with rotations weighted by kLeverM (their motion at that
// distance); the step after an extrapolated one is taken plain, so a ratio is always that of
// two plain steps.
template <int N>
class StepExtrapolation {
 public:
  static constexpr double kLeverM = 10.0;
  static constexpr double kMinCos = 0.9;    // the same direction (within 25 degrees)
  static constexpr double kMinRatio = 0.3;  // converging faster, plain steps get there soon
  static constexpr double kMaxRatio = 0.9;  // at most ten steps' worth at once
  explicit StepExtrapolation(int n = N) : prev_(Eigen::Matrix<double, N, 1>::Zero(n)) {}
  /// The factor for this Gauss-Newton step (1: as it is). `rotations`: the offsets of the
  /// step's rotation vectors.
  double factor(const Eigen::Matrix<double, N, 1>& step, std::initializer_list<int> rotations) {
    Eigen::Matrix<double, N, 1> s = step;
    for (int b : rotations)
      if (b + 3 <= s.size()) s.template segment<3>(b) *= kLeverM;
    double f = 1.0;
    const double pn = prev_.norm(), sn = s.norm();
    if (have_prev_ && pn > 0 && sn > 0) {
      const double cos = prev_.dot(s) / (pn * sn), rho = sn / pn;
      if (cos >= kMinCos && rho >= kMinRatio && rho <= kMaxRatio) f = 1.0 / (1.0 - rho);
    }
    have_prev_ = f == 1.0;
    prev_ = s;
    return f;
  }

 private:
  Eigen::Matrix<double, N, 1> prev_;
  bool have_prev_ = false;
};

// Sums over the source points of f(i, acc), serially or in parallel with the same result:
// fixed chunks, fixed join order, whatever the thread count.
// `zero`: the empty sum.
template <typename Acc, typename F>
Acc sum_over_points(std::size_t n, bool parallel, F&& f, const Acc& zero = Acc()) {
  if (!parallel) {
    Acc acc = zero;
    for (std::size_t i = 0; i < n; ++i) f(i, acc);
    return acc;
  }
  return tbb::parallel_deterministic_reduce(
      tbb::blocked_range<std::size_t>(0, n, 2048), zero,
      [&](const tbb::blocked_range<std::size_t>& r, Acc acc) {
        for (std::size_t i = r.begin(); i < r.end(); ++i) f(i, acc);
        return acc;
      },
      [](Acc a, const Acc& b) {
        a.join(b);
        return a;
      });
}

// Sums of one linearisation pass.
struct Linearisation {
  Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
  double error = 0.0;
  double sq_dist = 0.0;
  std::size_t count = 0;

  void join(const Linearisation& o) {
    H += o.H;
    g += o.g;
    error += o.error;
    sq_dist += o.sq_dist;
    count += o.count;
  }
};

constexpr std::uint32_t kNoHint = UINT32_MAX;
// A search with a memo looks for the second nearest up to this far beyond the first: the memo's
// reach is then at most half of it, and the search costs little more than the nearest's.
constexpr float kSecondBeyondM = 0.02f;
// A search without a point to bound it looks this far beyond the limit: finding nothing within
// the limit, the memo then knows how far the query may move before a point could come within it.
constexpr float kNoneBeyondM = 0.1f;
// Margin on a memo's reach for the rounding of the float distances compared.
constexpr float kReachMarginM = 1e-5f;

// The nearest target point within sqrt(max_sq). `memo` (this source point's NearestMemo): while
// the query stays within its reach of where the memo's search stood, the memo's answer holds:
// its nearest is still the nearest (every other point was at least twice the reach farther),
// or still none lies within the limit (none was within the limit plus the reach). Otherwise the
// memo's point, no farther than the nearest now, bounds a new search, which also finds the
// second nearest for the new reach. With `use_memo` false the memo only bounds the search for
// the nearest (the same answer either way).
bool nearest_target(const GicpTarget& tgt, const Eigen::Vector3f& q, float max_sq, NearestMemo* memo, bool use_memo, std::uint32_t& j,
                    float& d2) {
  if (!memo) return tgt.tree->nearest(q, max_sq, tgt.allowed, j, d2) && d2 <= max_sq;
  NearestMemo& m = *memo;
  if (m.index != kNoHint && tgt.allowed && !tgt.allowed[m.index]) m = NearestMemo{};  // no longer a candidate
  const bool within = use_memo && (q - m.at).squaredNorm() < m.reach * m.reach;
  if (m.index == kNoHint && within) return false;
  const float limit = std::sqrt(max_sq);
  float bound = use_memo ? (limit + kNoneBeyondM) * (limit + kNoneBeyondM) : max_sq;
  if (m.index != kNoHint) {
    const float dh = ((*tgt.points)[m.index] - q).squaredNorm();
    if (within) {
      j = m.index;
      d2 = dh;
      return d2 <= max_sq;
    }
    if (dh < max_sq) {
      const float r = std::sqrt(dh) + kSecondBeyondM;
      bound = use_memo ? std::min(max_sq, r * r) : std::min(max_sq, dh * (1.0f + 1e-5f) + 1e-12f);  // float rounding of either distance
    }
  }
  if (!use_memo) {
    const bool found = tgt.tree->nearest(q, bound, tgt.allowed, j, d2) && d2 <= max_sq;
    m.index = found ? j : kNoHint;
    m.reach = 0.0f;
    return found;
  }
  float second = 0.0f;
  const bool any = tgt.tree->nearest_two(q, bound, tgt.allowed, j, d2, second);
  const bool found = any && d2 <= max_sq;
  m.at = q;
  if (found) {
    m.index = j;
    m.reach = std::max(0.0f, 0.5f * (std::sqrt(second) - std::sqrt(d2)) - kReachMarginM);
  } else {  // nothing within the limit: every point at least as far as the nearest found, or the bound
    m.index = kNoHint;
    m.reach = std::max(0.0f, std::sqrt(any ? d2 : bound) - limit - kReachMarginM);
  }
  return found;
}

// One GICP factor [Segal 2009, eq. 2]: r = q - T p, W = (Cq + R Cp R^T)^-1, left perturbation.
void linearise_point(std::size_t i, const std::vector<Eigen::Vector3f>& src, const std::vector<Eigen::Matrix3f>& src_cov,
                     const GicpTarget& tgt, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, float max_sq, NearestMemo* memo,
                     bool use_memo, Linearisation& acc) {
  const Eigen::Vector3d p = R * src[i].cast<double>() + t;
  std::uint32_t j = 0;
  float d2 = 0.0f;
  if (!nearest_target(tgt, p.cast<float>(), max_sq, memo ? &memo[i] : nullptr, use_memo, j, d2)) return;
  const Eigen::Vector3d r = (*tgt.points)[j].cast<double>() - p;
  const Eigen::Matrix3d C = (*tgt.covariances)[j].cast<double>() + R * src_cov[i].cast<double>() * R.transpose();
  const Eigen::Matrix3d W = C.inverse();
  Eigen::Matrix<double, 3, 6> J;
  J.leftCols<3>() = skew(p);
  J.rightCols<3>() = -Eigen::Matrix3d::Identity();
  const Eigen::Matrix<double, 6, 3> JtW = J.transpose() * W;
  acc.H.noalias() += JtW * J;
  acc.g.noalias() += JtW * r;
  acc.error += r.dot(W * r);
  acc.sq_dist += r.squaredNorm();
  ++acc.count;
}

Linearisation linearise(const std::vector<Eigen::Vector3f>& src, const std::vector<Eigen::Matrix3f>& src_cov, const GicpTarget& tgt,
                        const Eigen::Matrix4d& T, float max_sq, bool parallel, NearestMemo* memo = nullptr, bool use_memo = false) {
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = T.topRightCorner<3, 1>();
  return sum_over_points<Linearisation>(src.size(), parallel, [&](std::size_t i, Linearisation& acc) {
    linearise_point(i, src, src_cov, tgt, R, t, max_sq, memo, use_memo, acc);
  });
}

}  // namespace

std::vector<Eigen::Matrix3f> estimate_covariances(const std::vector<Eigen::Vector3f>& points, const KdTree& tree,
                                                  const CovarianceOptions& opts) {
  std::vector<Eigen::Matrix3f> covs(points.size());
  const Eigen::Vector3d lambda(opts.plane_epsilon, 1.0, 1.0);  // the plane model
  for_each_local_pca(points, tree, opts.num_neighbors, [&](std::size_t i, const Eigen::Vector3d*, const Eigen::Matrix3d* V) {
    covs[i] = V ? Eigen::Matrix3f((*V * lambda.asDiagonal() * V->transpose()).cast<float>()) : Eigen::Matrix3f::Identity();
  });
  return covs;
}

std::vector<Eigen::Vector3f> estimate_normals(const std::vector<Eigen::Vector3f>& points, const KdTree& tree, int num_neighbors) {
  std::vector<Eigen::Vector3f> normals(points.size());
  for_each_local_pca(points, tree, num_neighbors, [&](std::size_t i, const Eigen::Vector3d*, const Eigen::Matrix3d* V) {
    normals[i] = V ? Eigen::Vector3f(V->col(0).cast<float>()) : Eigen::Vector3f::Zero();
  });
  return normals;
}

void estimate_normals_and_covariances(const std::vector<Eigen::Vector3f>& points, const KdTree& tree,
                                      const CovarianceOptions& opts, std::vector<Eigen::Vector3f>& normals,
                                      std::vector<Eigen::Matrix3f>& covariances) {
  normals.assign(points.size(), Eigen::Vector3f::Zero());
  covariances.assign(points.size(), Eigen::Matrix3f::Identity());
  const Eigen::Vector3d lambda(opts.plane_epsilon, 1.0, 1.0);
  for_each_local_pca(points, tree, opts.num_neighbors, [&](std::size_t i, const Eigen::Vector3d*, const Eigen::Matrix3d* V) {
    if (!V) return;
    normals[i] = V->col(0).cast<float>();
    covariances[i] = (*V * lambda.asDiagonal() * V->transpose()).cast<float>();
  });
}

GicpResult gicp(const std::vector<Eigen::Vector3f>& source, const std::vector<Eigen::Matrix3f>& source_covariances,
                const GicpTarget& target, const Eigen::Matrix4d& initial, const GicpOptions& opts,
                std::vector<NearestMemo>* memo) {
  GicpResult res;
  res.T_target_source = initial;
  if (source.empty() || target.points == nullptr || target.points->empty()) {
    res.reason = "empty source or target";
    return res;
  }
  const float max_sq = static_cast<float>(opts.max_correspondence_distance_m * opts.max_correspondence_distance_m);
  Linearisation lin;
  std::vector<NearestMemo> own;
  if (!memo || memo->size() != source.size()) {
    own.assign(source.size(), NearestMemo{});
    if (memo) memo->swap(own);
  }
  NearestMemo* const m = memo ? memo->data() : own.data();
  const bool use = opts.memo_searches;
  // Correspondence changes can leave Gauss-Newton in a limit cycle of tiny updates: stop
  // when the mean cost has not improved for `kStall` iterations and keep the best pose.
  constexpr int kStall = 5;
  double best_mean = std::numeric_limits<double>::infinity();
  Eigen::Matrix4d best_T = res.T_target_source;
  Linearisation best_lin;  // the sums at best_T: what a stalled fit reports, without another pass
  int stall = 0;
  StepExtrapolation<6> extrapolation;  // to_fixed_point
  for (res.iterations = 0; res.iterations < opts.max_iterations; ++res.iterations) {
    lin = linearise(source, source_covariances, target, res.T_target_source, max_sq, opts.parallel, m, use);
    if (lin.count < 6) {
      res.reason = "fewer than 6 correspondences";
      break;
    }
    const double mean = lin.error / static_cast<double>(lin.count);
    // to_fixed_point: no stop on the cost, only the step ends the fit.
    if (!opts.to_fixed_point && mean < best_mean * (1.0 - 1e-9)) {
      const bool settled = best_mean - mean < opts.relative_cost_stop * best_mean;
      best_mean = mean;
      best_T = res.T_target_source;
      best_lin = lin;
      stall = 0;
      if (settled) {
        res.converged = true;
        res.reason = "cost decrease below the relative stop";
        break;
      }
    } else if (!opts.to_fixed_point && ++stall >= kStall) {
      res.T_target_source = best_T;
      res.converged = true;
      res.reason = "cost stalled: no decrease in 5 iterations (best pose kept)";
      lin = best_lin;
      break;
    }
    const Eigen::Matrix<double, 6, 1> delta = lin.H.ldlt().solve(-lin.g);
    if (!delta.allFinite()) {
      res.reason = "singular system";
      break;
    }
    const Eigen::Vector3d w = delta.head<3>(), v = delta.tail<3>();
    const double f = opts.to_fixed_point ? extrapolation.factor(delta, {0}) : 1.0;
    res.T_target_source = exp_se3(f * delta) * res.T_target_source;
    if (w.norm() < opts.rotation_eps_rad && v.norm() < opts.translation_eps_m) {
      res.converged = true;
      res.reason = "update below tolerance";
      ++res.iterations;
      lin = linearise(source, source_covariances, target, res.T_target_source, max_sq, opts.parallel, m, use);
      break;
    }
  }
  if (res.reason.empty()) res.reason = "iteration limit";
  res.correspondences = lin.count;
  res.rmse_m = lin.count ? std::sqrt(lin.sq_dist / static_cast<double>(lin.count)) : 0.0;
  res.fitness = static_cast<double>(lin.count) / static_cast<double>(source.size());
  res.error = lin.error;
  res.hessian = lin.H;
  return res;
}

namespace {

// The sums of one drifting pass. A point's Jacobian is [J, tau J, tau^2 J, ...] up to the
// drift's order K (J that of a rigid left perturbation about the centre), so the Hessian's block
// (i, j) is A_{i+j} and the gradient's block i is b_i, with A_k the sum of tau^k J^T W J and b_k
// of tau^k J^T W r: 2K + 1 sums of 6x6 instead of one 6(K+1) square.
constexpr int kMaxDriftOrder = 3;
struct DriftingSums {
  int order = 1;
  std::array<Eigen::Matrix<double, 6, 6>, 2 * kMaxDriftOrder + 1> A;
  std::array<Eigen::Matrix<double, 6, 1>, kMaxDriftOrder + 1> b;
  double error = 0.0;
  double anchor_error = 0.0;  ///< the anchors' share of `error`
  std::size_t count = 0;
  DriftingSums() {
    for (auto& m : A) m.setZero();
    for (auto& v : b) v.setZero();
  }
  void join(const DriftingSums& o) {
    for (int k = 0; k <= 2 * order; ++k) A[k] += o.A[k];
    for (int k = 0; k <= order; ++k) b[k] += o.b[k];
    error += o.error;
    count += o.count;
  }
};

struct DriftingLinearisation {
  Eigen::MatrixXd H;
  Eigen::VectorXd g;
  double error = 0.0;
  double anchor_error = 0.0;
  std::size_t count = 0;
};

DriftingLinearisation assemble(const DriftingSums& s) {
  const int n = 6 * (s.order + 1);
  DriftingLinearisation l;
  l.H.resize(n, n);
  l.g.resize(n);
  for (int i = 0; i <= s.order; ++i) {
    l.g.segment<6>(6 * i) = s.b[i];
    for (int j = 0; j <= s.order; ++j) l.H.block<6, 6>(6 * i, 6 * j) = s.A[i + j];
  }
  l.error = s.error;
  l.anchor_error = s.anchor_error;
  l.count = s.count;
  return l;
}

// The pose's exponent at tau, sum over k of tau^k * term_k (rate, curve, cubic).
Eigen::Matrix<double, 6, 1> drift_exponent(const DriftingPose& pose, double tau) {
  Eigen::Matrix<double, 6, 1> x = tau * pose.rate + (tau * tau) * pose.curve + (tau * tau * tau) * pose.cubic;
  if (pose.knots.size() >= 2) {
    const auto [j, w] = knot_segment(pose, tau);
    x += (1.0 - w) * pose.knots[j] + w * pose.knots[j + 1];
  }
  return x;
}

// The pose at tau, p -> c + Exp(a) (R_mid p + t_mid - c) + s with (a, s) = drift_exponent
// (DriftingPose::at), with the rotation by Rodrigues' formula: evaluated once per point and pass.
struct PoseAtTau {
  const DriftingPose& pose;
  Eigen::Matrix3d R_mid;
  Eigen::Vector3d t_mid_c, c;
  explicit PoseAtTau(const DriftingPose& p)
      : pose(p), R_mid(p.mid.topLeftCorner<3, 3>()), t_mid_c(p.mid.topRightCorner<3, 1>() - p.centre), c(p.centre) {}
  void at(double tau, const Eigen::Vector3d& p, Eigen::Matrix3d& R, Eigen::Vector3d& q) const {
    const Eigen::Matrix<double, 6, 1> x = drift_exponent(pose, tau);
    const Eigen::Vector3d a = x.head<3>();
    const double theta = a.norm();
    Eigen::Matrix3d E = Eigen::Matrix3d::Identity();
    if (theta > 0) {
      const Eigen::Matrix3d K = skew(a / theta);
      E += std::sin(theta) * K + (1.0 - std::cos(theta)) * K * K;
    }
    R = E * R_mid;
    q = c + E * (R_mid * p + t_mid_c) + x.tail<3>();
  }
};

// The factor of eq. 2 with the point's pose at its tau; the Jacobian of a left perturbation
// (d_mid, d_rate, d_curve, ...) is [J, tau J, tau^2 J, ...] to first order.
// Point i's factor at its pose (rigid left perturbation about the pose's centre): false when it
// has no correspondence within max_sq. Its information loses the point's blind direction.
bool drifting_factor(std::size_t i, const std::vector<Eigen::Vector3f>& src, const std::vector<Eigen::Matrix3f>& src_cov,
                     const std::vector<float>& tau, const GicpTarget& tgt, const PoseAtTau& pose, float max_sq, NearestMemo* memo,
                     bool use_memo, const std::vector<Eigen::Vector3f>* blind, Eigen::Matrix<double, 6, 6>& A,
                     Eigen::Matrix<double, 6, 1>& b, double& cost) {
  Eigen::Matrix3d R;
  Eigen::Vector3d p;
  pose.at(static_cast<double>(tau[i]), src[i].cast<double>(), R, p);
  std::uint32_t j = 0;
  float d2 = 0.0f;
  if (!nearest_target(tgt, p.cast<float>(), max_sq, memo ? &memo[i] : nullptr, use_memo, j, d2)) return false;
  const Eigen::Vector3d r = (*tgt.points)[j].cast<double>() - p;
  Eigen::Matrix3d W = ((*tgt.covariances)[j].cast<double>() + R * src_cov[i].cast<double>() * R.transpose()).inverse();
  if (blind && !(*blind)[i].isZero()) {  // no information along the point's blind direction
    const Eigen::Vector3d h = R * (*blind)[i].cast<double>().normalized();
    const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - h * h.transpose();
    W = P * W * P;
  }
  Eigen::Matrix<double, 3, 6> J;
  J.leftCols<3>() = skew(p - pose.c);
  J.rightCols<3>() = -Eigen::Matrix3d::Identity();
  const Eigen::Matrix<double, 6, 3> JtW = J.transpose() * W;
  A = JtW * J;
  b = JtW * r;
  cost = r.dot(W * r);
  return true;
}

void linearise_drifting_point(std::size_t i, const std::vector<Eigen::Vector3f>& src, const std::vector<Eigen::Matrix3f>& src_cov,
                              const std::vector<float>& tau, const GicpTarget& tgt, const PoseAtTau& pose, float max_sq,
                              NearestMemo* memo, bool use_memo, const std::vector<Eigen::Vector3f>* blind, DriftingSums& acc) {
  const double ti = static_cast<double>(tau[i]);
  Eigen::Matrix<double, 6, 6> A;
  Eigen::Matrix<double, 6, 1> b;
  double cost = 0.0;
  if (!drifting_factor(i, src, src_cov, tau, tgt, pose, max_sq, memo, use_memo, blind, A, b, cost)) return;
  acc.A[0] += A;
  acc.b[0] += b;
  double tk = 1.0;
  for (int k = 1; k <= 2 * acc.order; ++k) {
    tk *= ti;
    acc.A[k] += tk * A;
    if (k <= acc.order) acc.b[k] += tk * b;
  }
  acc.error += cost;
  ++acc.count;
}

// An anchor's factor (DriftAnchor): r = target - pose(tau) p, W = weight I, the same Jacobian as a
// correspondence's; added to the sums, not to their count.
void linearise_anchor(const DriftAnchor& a, const PoseAtTau& pose, DriftingSums& acc) {
  Eigen::Matrix3d R;
  Eigen::Vector3d p;
  pose.at(static_cast<double>(a.tau), a.point.cast<double>(), R, p);
  const Eigen::Vector3d r = a.target - p;
  Eigen::Matrix<double, 3, 6> J;
  J.leftCols<3>() = skew(p - pose.c);
  J.rightCols<3>() = -Eigen::Matrix3d::Identity();
  const Eigen::Matrix<double, 6, 6> A = a.weight * J.transpose() * J;
  const Eigen::Matrix<double, 6, 1> b = a.weight * J.transpose() * r;
  double tk = 1.0;
  for (int k = 0; k <= 2 * acc.order; ++k, tk *= a.tau) {
    acc.A[k] += tk * A;
    if (k <= acc.order) acc.b[k] += tk * b;
  }
  const double cost = a.weight * r.squaredNorm();
  acc.error += cost;
  acc.anchor_error += cost;
}

DriftingLinearisation linearise_drifting(const std::vector<Eigen::Vector3f>& src, const std::vector<Eigen::Matrix3f>& src_cov,
                                         const std::vector<float>& tau, const GicpTarget& tgt, const DriftingPose& pose, float max_sq,
                                         bool parallel, NearestMemo* memo, bool use_memo, int order,
                                         const std::vector<DriftAnchor>* anchors, const std::vector<Eigen::Vector3f>* blind) {
  const PoseAtTau at(pose);
  DriftingSums zero;
  zero.order = order;
  auto sums = sum_over_points<DriftingSums>(
      src.size(), parallel, [&](std::size_t i, DriftingSums& acc) { linearise_drifting_point(i, src, src_cov, tau, tgt, at, max_sq, memo, use_memo, blind, acc); },
      zero);
  if (anchors)
    for (const auto& a : *anchors) linearise_anchor(a, at, sums);
  return assemble(sums);
}

// The drifting fits refine a rigid fit, so they stop on the cost: when an iteration lowers the
// mean cost by less than kRelative of it (their updates rarely fall below the rigid fit's
// tolerances: correspondences keep changing at that scale), or when it has not improved for
// kStall iterations (the best pose put back).
struct DriftCostStop {
  static constexpr int kStall = 3;
  static constexpr double kRelative = 1e-4;
  double best_mean = std::numeric_limits<double>::infinity();
  DriftingPose best;
  int stall = 0;
  // After a pass of mean cost `mean` at `pose`: why the fit ends (pose put back to the best when
  // it stalled), or nullptr to go on.
  const char* check(double mean, DriftingPose& pose) {
    if (mean < best_mean * (1.0 - 1e-9)) {
      const bool settled = best_mean - mean < kRelative * best_mean;
      best_mean = mean;
      best = pose;
      stall = 0;
      return settled ? "cost decrease below 1e-4 of the cost" : nullptr;
    }
    if (++stall < kStall) return nullptr;
    pose = best;
    return "cost stalled: no decrease in 3 iterations (best pose kept)";
  }
};

// The sums of one pass of the knotted drift: a point between knots j and j+1 (weights 1 - w, w)
// adds (1-w)^2 A, (1-w) w A, w^2 A to the blocks (j, j), (j, j+1), (j+1, j+1) and (1-w) b, w b to
// the gradient's j and j+1: a block tridiagonal Hessian.
struct KnotSums {
  std::vector<Eigen::Matrix<double, 6, 6>> diag, off;  // off[j]: block (j, j + 1)
  std::vector<Eigen::Matrix<double, 6, 1>> b;
  double error = 0.0;
  std::size_t count = 0;
  explicit KnotSums(std::size_t k = 0)
      : diag(k, Eigen::Matrix<double, 6, 6>::Zero()), off(k ? k - 1 : 0, Eigen::Matrix<double, 6, 6>::Zero()), b(k, Eigen::Matrix<double, 6, 1>::Zero()) {}
  void add(std::size_t j, double w, const Eigen::Matrix<double, 6, 6>& A, const Eigen::Matrix<double, 6, 1>& g) {
    const double a = 1.0 - w;
    diag[j] += (a * a) * A;
    diag[j + 1] += (w * w) * A;
    off[j] += (a * w) * A;
    b[j] += a * g;
    b[j + 1] += w * g;
  }
  void join(const KnotSums& o) {
    for (std::size_t j = 0; j < diag.size(); ++j) diag[j] += o.diag[j];
    for (std::size_t j = 0; j < off.size(); ++j) off[j] += o.off[j];
    for (std::size_t j = 0; j < b.size(); ++j) b[j] += o.b[j];
    error += o.error;
    count += o.count;
  }
};

KnotSums linearise_knots(const std::vector<Eigen::Vector3f>& src, const std::vector<Eigen::Matrix3f>& src_cov, const std::vector<float>& tau,
                         const GicpTarget& tgt, const DriftingPose& pose, float max_sq, bool parallel, NearestMemo* memo, bool use_memo,
                         const std::vector<DriftAnchor>* anchors, const std::vector<Eigen::Vector3f>* blind) {
  const PoseAtTau at(pose);
  const KnotSums zero(pose.knots.size());
  KnotSums sums = sum_over_points<KnotSums>(
      src.size(), parallel,
      [&](std::size_t i, KnotSums& acc) {
        Eigen::Matrix<double, 6, 6> A;
        Eigen::Matrix<double, 6, 1> b;
        double cost = 0.0;
        if (!drifting_factor(i, src, src_cov, tau, tgt, at, max_sq, memo, use_memo, blind, A, b, cost)) return;
        const auto [k, w] = knot_segment(pose, static_cast<double>(tau[i]));
        acc.add(k, w, A, b);
        acc.error += cost;
        ++acc.count;
      },
      zero);
  if (anchors)
    for (const auto& a : *anchors) {
      Eigen::Matrix3d R;
      Eigen::Vector3d p;
      at.at(static_cast<double>(a.tau), a.point.cast<double>(), R, p);
      const Eigen::Vector3d r = a.target - p;
      Eigen::Matrix<double, 3, 6> J;
      J.leftCols<3>() = skew(p - at.c);
      J.rightCols<3>() = -Eigen::Matrix3d::Identity();
      const auto [k, w] = knot_segment(pose, static_cast<double>(a.tau));
      sums.add(k, w, a.weight * J.transpose() * J, a.weight * J.transpose() * r);
      sums.error += a.weight * r.squaredNorm();
    }
  return sums;
}

}  // namespace

DriftingGicpResult gicp_drifting_knots(const std::vector<Eigen::Vector3f>& source, const std::vector<Eigen::Matrix3f>& source_covariances,
                                       const std::vector<float>& tau, const GicpTarget& target, const Eigen::Matrix4d& initial,
                                       const GicpOptions& opts, double knot_dtau, double smoothing, std::vector<NearestMemo>* memo_io,
                                       const std::vector<DriftAnchor>* anchors, const std::vector<Eigen::Vector3f>* blind) {
  DriftingGicpResult res;
  res.pose.mid = initial;
  if (source.empty() || target.points == nullptr || target.points->empty() || tau.size() != source.size() || !(knot_dtau > 0)) {
    res.reason = tau.size() != source.size() ? "one time per source point expected" : !(knot_dtau > 0) ? "knot spacing must be positive"
                                                                                                      : "empty source or target";
    return res;
  }
  // At most kMaxKnots (a settings file's tiny spacing must not make a dense system of gigabytes).
  const std::size_t K = std::min<std::size_t>(kMaxKnots, static_cast<std::size_t>(std::ceil(std::min(2.0 / knot_dtau, 1e6) - 1e-9)) + 1);
  res.pose.knot_dtau = 2.0 / static_cast<double>(K - 1);
  res.pose.knots.assign(K, Eigen::Matrix<double, 6, 1>::Zero());
  for (const auto& p : source) res.pose.centre += (initial * p.cast<double>().homogeneous()).head<3>();
  res.pose.centre /= static_cast<double>(source.size());
  const float max_sq = static_cast<float>(opts.max_correspondence_distance_m * opts.max_correspondence_distance_m);
  std::vector<NearestMemo> own;
  if (!memo_io || memo_io->size() != source.size()) {
    own.assign(source.size(), NearestMemo{});
    if (memo_io) memo_io->swap(own);
  }
  NearestMemo* const memo = memo_io ? memo_io->data() : own.data();
  const int n = static_cast<int>(6 * K);
  // The smoothing's weights, per parameter: `smoothing` times its information over all points
  // (the first pass's), over dtau^3 (a curvature integral: the same smoothness at any spacing).
  Eigen::Matrix<double, 6, 1> lambda = Eigen::Matrix<double, 6, 1>::Zero();
  DriftCostStop cost_stop;
  KnotSums lin;
  auto penalty = [&](const DriftingPose& p) {
    double c = 0.0;
    for (std::size_t j = 1; j + 1 < K; ++j) c += (p.knots[j - 1] - 2.0 * p.knots[j] + p.knots[j + 1]).cwiseAbs2().dot(lambda);
    return c;
  };
  for (res.iterations = 0; res.iterations < opts.max_iterations; ++res.iterations) {
    lin = linearise_knots(source, source_covariances, tau, target, res.pose, max_sq, opts.parallel, memo, opts.memo_searches, anchors, blind);
    if (lin.count < static_cast<std::size_t>(n)) {
      res.reason = fmt::format("fewer than {} correspondences", n);
      break;
    }
    if (res.iterations == 0) {
      Eigen::Matrix<double, 6, 6> total = Eigen::Matrix<double, 6, 6>::Zero();
      for (std::size_t j = 0; j < K; ++j) total += lin.diag[j];
      for (std::size_t j = 0; j + 1 < K; ++j) total += 2.0 * lin.off[j];
      const double d3 = res.pose.knot_dtau * res.pose.knot_dtau * res.pose.knot_dtau;
      lambda = smoothing * total.diagonal() / d3;
    }
    if (const char* why = cost_stop.check((lin.error + penalty(res.pose)) / static_cast<double>(lin.count), res.pose)) {
      res.converged = true;
      res.reason = why;
      break;
    }
    // The normal equations: the data's block tridiagonal part, then the second differences'
    // penalty sum_j lambda (x_{j-1} - 2 x_j + x_{j+1})^2 (its Hessian D^T D per parameter).
    Eigen::MatrixXd H = Eigen::MatrixXd::Zero(n, n);
    Eigen::VectorXd g = Eigen::VectorXd::Zero(n);
    for (std::size_t j = 0; j < K; ++j) {
      H.block<6, 6>(6 * j, 6 * j) = lin.diag[j];
      g.segment<6>(6 * j) = lin.b[j];
      if (j + 1 < K) {
        H.block<6, 6>(6 * j, 6 * (j + 1)) = lin.off[j];
        H.block<6, 6>(6 * (j + 1), 6 * j) = lin.off[j].transpose();
      }
    }
    for (std::size_t j = 1; j + 1 < K; ++j) {
      const std::size_t idx[3] = {j - 1, j, j + 1};
      const double c[3] = {1.0, -2.0, 1.0};
      const Eigen::Matrix<double, 6, 1> second = res.pose.knots[j - 1] - 2.0 * res.pose.knots[j] + res.pose.knots[j + 1];
      for (int a = 0; a < 3; ++a) {
        g.segment<6>(6 * idx[a]) += c[a] * lambda.cwiseProduct(second);
        for (int b = 0; b < 3; ++b) H.block<6, 6>(6 * idx[a], 6 * idx[b]).diagonal() += (c[a] * c[b]) * lambda;
      }
    }
    // A whisper of ridge: a knot no point reaches and the penalty leaves free stays put.
    H.diagonal().array() += 1e-12 * H.diagonal().maxCoeff();
    const Eigen::VectorXd delta = H.ldlt().solve(-g);
    if (!delta.allFinite()) {
      res.reason = "singular system";
      break;
    }
    bool small = true;
    for (std::size_t j = 0; j < K; ++j) {
      res.pose.knots[j] += delta.segment<6>(6 * j);
      small = small && delta.segment<3>(6 * j).norm() < opts.rotation_eps_rad && delta.segment<3>(6 * j + 3).norm() < opts.translation_eps_m;
    }
    if (small) {
      res.converged = true;
      res.reason = "update below tolerance";
      ++res.iterations;
      break;
    }
  }
  if (res.reason.empty()) res.reason = "iteration limit";
  res.correspondences = lin.count;
  return res;
}

double translation_information_ratio(const Eigen::Matrix<double, 6, 6>& H0, const Eigen::Vector3d& centre,
                                     Eigen::Vector3d* weakest_direction) {
  // [w; v_origin] = A [w; v_centre] with v_origin = v_centre + centre x w.
  Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Identity();
  A.bottomLeftCorner<3, 3>() = skew(centre);
  const Eigen::Matrix<double, 6, 6> H = A.transpose() * H0 * A;
  const Eigen::Matrix3d Hrr = H.topLeftCorner<3, 3>(), Htt = H.bottomRightCorner<3, 3>(), Hrt = H.topRightCorner<3, 3>();
  const Eigen::Matrix3d It = Htt - Hrt.transpose() * Hrr.ldlt().solve(Hrt);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> est(It);
  const Eigen::Vector3d tev = est.eigenvalues();
  if (weakest_direction) *weakest_direction = est.eigenvectors().col(0);
  return tev(2) > 0 ? tev(0) / tev(2) : 0.0;
}

HessianModes hessian_modes(const Eigen::Matrix<double, 6, 6>& H0, const Eigen::Vector3d& centre, double length_m, double ratio) {
  HessianModes m;
  m.length_m = length_m;
  if (!(length_m > 0) || !H0.allFinite()) return m;
  // [w; v_origin] = A [w; v_centre] (as translation_information_ratio), w = p_r / length_m.
  Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Identity();
  A.bottomLeftCorner<3, 3>() = skew(centre);
  A.leftCols<3>() /= length_m;
  const Eigen::Matrix<double, 6, 6> H = A.transpose() * H0 * A;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> es(0.5 * (H + H.transpose()));
  m.eigenvalues = es.eigenvalues();
  m.vectors = es.eigenvectors();
  for (int e = 0; e < 6; ++e)
    if (m.eigenvalues(5) > 0 && m.eigenvalues(e) < ratio * m.eigenvalues(5)) m.degenerate.push_back(e);
  return m;
}

GicpResult gicp_evaluate(const std::vector<Eigen::Vector3f>& source, const std::vector<Eigen::Matrix3f>& source_covariances,
                         const GicpTarget& target, const Eigen::Matrix4d& T, const GicpOptions& opts,
                         std::vector<NearestMemo>* memo) {
  GicpResult res;
  res.T_target_source = T;
  res.converged = true;
  if (source.empty() || target.points == nullptr || target.points->empty()) {
    res.reason = "empty source or target";
    return res;
  }
  const float max_sq = static_cast<float>(opts.max_correspondence_distance_m * opts.max_correspondence_distance_m);
  const bool remembered = memo && memo->size() == source.size();
  const Linearisation lin =
      linearise(source, source_covariances, target, T, max_sq, opts.parallel, remembered ? memo->data() : nullptr, opts.memo_searches);
  res.correspondences = lin.count;
  res.rmse_m = lin.count ? std::sqrt(lin.sq_dist / static_cast<double>(lin.count)) : 0.0;
  res.fitness = static_cast<double>(lin.count) / static_cast<double>(source.size());
  res.error = lin.error;
  res.hessian = lin.H;
  return res;
}

Eigen::Matrix4d DriftingPose::at(double tau) const {
  Eigen::Matrix4d C = Eigen::Matrix4d::Identity(), Ci = Eigen::Matrix4d::Identity();
  C.topRightCorner<3, 1>() = centre;
  Ci.topRightCorner<3, 1>() = -centre;
  return C * exp_se3(drift_exponent(*this, tau)) * Ci * mid;
}

DriftingGicpResult gicp_drifting(const std::vector<Eigen::Vector3f>& source, const std::vector<Eigen::Matrix3f>& source_covariances,
                                 const std::vector<float>& tau, const GicpTarget& target, const Eigen::Matrix4d& initial,
                                 const GicpOptions& opts, double rate_prior, int order, std::vector<NearestMemo>* memo_io,
                                 const std::vector<DriftAnchor>* anchors, const std::vector<Eigen::Vector3f>* blind) {
  DriftingGicpResult res;
  res.pose.mid = initial;
  if (source.empty() || target.points == nullptr || target.points->empty() || tau.size() != source.size()) {
    res.reason = tau.size() != source.size() ? "one time per source point expected" : "empty source or target";
    return res;
  }
  order = std::clamp(order, 1, kMaxDriftOrder);
  for (const auto& p : source) res.pose.centre += (initial * p.cast<double>().homogeneous()).head<3>();
  res.pose.centre /= static_cast<double>(source.size());
  Eigen::Matrix4d C = Eigen::Matrix4d::Identity(), Ci = Eigen::Matrix4d::Identity();
  C.topRightCorner<3, 1>() = res.pose.centre;
  Ci.topRightCorner<3, 1>() = -res.pose.centre;
  const float max_sq = static_cast<float>(opts.max_correspondence_distance_m * opts.max_correspondence_distance_m);
  DriftCostStop cost_stop;  // (not with to_fixed_point)
  const int n = 6 * (order + 1);  // parameters: the pose, then the rate, the curve, the cubic term
  auto terms = [&](DriftingPose& p) -> std::array<Eigen::Matrix<double, 6, 1>*, kMaxDriftOrder> { return {&p.rate, &p.curve, &p.cubic}; };
  DriftingLinearisation lin;
  std::vector<NearestMemo> own;
  if (!memo_io || memo_io->size() != source.size()) {
    own.assign(source.size(), NearestMemo{});
    if (memo_io) memo_io->swap(own);
  }
  NearestMemo* const memo = memo_io ? memo_io->data() : own.data();
  StepExtrapolation<12> extrapolation;      // to_fixed_point, linear
  StepExtrapolation<Eigen::Dynamic> extrapolation_n(n);
  for (res.iterations = 0; res.iterations < opts.max_iterations; ++res.iterations) {
    lin = linearise_drifting(source, source_covariances, tau, target, res.pose, max_sq, opts.parallel, memo, opts.memo_searches, order, anchors, blind);
    if (lin.count < static_cast<std::size_t>(n)) {
      res.reason = fmt::format("fewer than {} correspondences", n);
      break;
    }
    const double lambda = rate_prior * lin.H.topLeftCorner<6, 6>().trace() / 6.0;
    double prior_cost = 0.0;
    for (int k = 0; k < order; ++k) prior_cost += terms(res.pose)[k]->squaredNorm();
    const double mean = (lin.error + lambda * prior_cost) / static_cast<double>(lin.count);
    // to_fixed_point: no stop on the cost, only the step ends the fit.
    if (const char* why = opts.to_fixed_point ? nullptr : cost_stop.check(mean, res.pose)) {
      res.converged = true;
      res.reason = why;
      break;
    }
    Eigen::VectorXd delta;
    double f = 1.0;
    if (order == 1) {  // fixed size: the linear drift as it always was
      Eigen::Matrix<double, 12, 12> H = lin.H;
      Eigen::Matrix<double, 12, 1> g = lin.g;
      H.bottomRightCorner<6, 6>().diagonal().array() += lambda;
      g.tail<6>() += lambda * res.pose.rate;
      const Eigen::Matrix<double, 12, 1> d = H.ldlt().solve(-g);
      delta = d;
      if (opts.to_fixed_point && d.allFinite()) f = extrapolation.factor(d, {0, 6});
    } else {
      Eigen::MatrixXd H = lin.H;
      Eigen::VectorXd g = lin.g;
      H.bottomRightCorner(n - 6, n - 6).diagonal().array() += lambda;
      for (int k = 0; k < order; ++k) g.segment<6>(6 * (k + 1)) += lambda * *terms(res.pose)[k];
      delta = H.ldlt().solve(-g);
      if (opts.to_fixed_point && delta.allFinite()) f = extrapolation_n.factor(delta, {0, 6, 12, 18});
    }
    if (!delta.allFinite()) {
      res.reason = "singular system";
      break;
    }
    res.pose.mid = C * exp_se3(f * delta.head<6>()) * Ci * res.pose.mid;
    bool small = delta.segment<3>(0).norm() < opts.rotation_eps_rad && delta.segment<3>(3).norm() < opts.translation_eps_m;
    for (int k = 0; k < order; ++k) {
      *terms(res.pose)[k] += f * delta.segment<6>(6 * (k + 1));
      small = small && delta.segment<3>(6 * (k + 1)).norm() < opts.rotation_eps_rad &&
              delta.segment<3>(6 * (k + 1) + 3).norm() < opts.translation_eps_m;
    }
    if (small) {
      res.converged = true;
      res.reason = "update below tolerance";
      ++res.iterations;
      break;
    }
  }
  if (res.reason.empty()) res.reason = "iteration limit";
  res.correspondences = lin.count;
  if (lin.count >= 12) {
    // Order (mid rotation, mid translation, rate rotation, rate translation): marginalise the
    // first nine onto the last three (the higher terms held: the rate's own information).
    const Eigen::Matrix<double, 9, 9> A = lin.H.topLeftCorner<9, 9>();
    const Eigen::Matrix<double, 9, 3> B = lin.H.block<9, 3>(0, 9);
    const Eigen::Matrix3d I = lin.H.block<3, 3>(9, 9) - B.transpose() * A.ldlt().solve(B);
    const Eigen::Vector3d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(I).eigenvalues();
    res.rate_information_ratio = ev(2) > 0 ? std::max(0.0, ev(0)) / ev(2) : 0.0;
  }
  if (order >= 2 && lin.count > static_cast<std::size_t>(n)) {
    // The curve's translation at the centre, everything else marginalised.
    std::vector<int> rest;  // every row but the curve's translation, rows 15-17
    for (int k = 0; k < n; ++k)
      if (k < 15 || k >= 18) rest.push_back(k);
    const Eigen::MatrixXd B = lin.H(rest, Eigen::seqN(15, 3));
    const Eigen::Matrix3d I = lin.H.block<3, 3>(15, 15) - B.transpose() * Eigen::MatrixXd(lin.H(rest, rest)).ldlt().solve(B);
    // The residual variance of the correspondences alone: the anchors are not measurements of
    // this fragment (their information stays in H).
    const double s2 = (lin.error - lin.anchor_error) / static_cast<double>(lin.count - n);
    res.curve_covariance = s2 * I.inverse();
  }
  return res;
}

}  // namespace sscreg::fine
