#pragma once
/// \file Our Generalized-ICP engine [3.4] (Segal et al. 2009): plane-regularised per-point
/// covariances, nearest-neighbour correspondences from a kd-tree, Gauss-Newton on SE(3)
/// with a parallel, deterministic reduction. Everything runs in one job-local float frame;
/// callers convert to absolute transforms.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "core/fine/kdtree.hpp"

namespace sscreg::fine {

/// The cross-product matrix: skew(a) b = a x b.
Eigen::Matrix3d skew(const Eigen::Vector3d& v);

struct CovarianceOptions {
  int num_neighbors = 20;        ///< k of the neighbourhood
  double plane_epsilon = 1e-3;   ///< smallest eigenvalue relative to the others (plane model)
};

/// Per-point covariances from the k nearest neighbours, regularised to the plane model:
/// eigenvalues replaced by (epsilon, 1, 1). Threading: parallel over points.
std::vector<Eigen::Matrix3f> estimate_covariances(const std::vector<Eigen::Vector3f>& points, const KdTree& tree,
                                                  const CovarianceOptions& opts = {});

/// Unit normals from the same k-neighbourhood PCA (smallest eigenvector; sign arbitrary).
std::vector<Eigen::Vector3f> estimate_normals(const std::vector<Eigen::Vector3f>& points, const KdTree& tree,
                                              int num_neighbors = 20);

/// Both from one PCA pass (what the reference index keeps).
void estimate_normals_and_covariances(const std::vector<Eigen::Vector3f>& points, const KdTree& tree,
                                      const CovarianceOptions& opts, std::vector<Eigen::Vector3f>& normals,
                                      std::vector<Eigen::Matrix3f>& covariances);

/// A target prepared once (points, search structure, covariances) and reused for many
/// registrations (the reference index keeps these).
struct GicpTarget {
  const std::vector<Eigen::Vector3f>* points = nullptr;
  const KdTree* tree = nullptr;
  const std::vector<Eigen::Matrix3f>* covariances = nullptr;
  /// When set (one entry per point, non-zero: may correspond): only these points are matched,
  /// searched in `tree` over all of them.
  const std::uint8_t* allowed = nullptr;
};

/// What a source point's last nearest-target search found, kept across the iterations and fits
/// of the same source against the same target and allowed points: the nearest (UINT32_MAX:
/// none within the correspondence distance), where the query stood, and how far it may move
/// before the answer could change (half the gap to the second nearest; with none, how far the
/// nearest lay beyond the distance; less a rounding margin). A query within that reach of where
/// it stood takes the same answer without a search, and late iterations, whose steps are a
/// fraction of a millimetre, search hardly at all. A memo with no reach only bounds the next
/// search by its point (when that point is still allowed).
struct NearestMemo {
  std::uint32_t index = UINT32_MAX;
  float reach = 0.0f;
  Eigen::Vector3f at = Eigen::Vector3f::Zero();
};


struct GicpOptions {
  int max_iterations = 50;
  double max_correspondence_distance_m = 1.0;  ///< pairs farther apart are ignored
  double rotation_eps_rad = 1e-6;              ///< converged when an update rotates less ...
  double translation_eps_m = 1e-6;             ///< ... and moves less than this
  /// Also converged when an iteration lowers the mean cost by less than this share of it
  /// (0: off): for a fit that only starts another.
  double relative_cost_stop = 0.0;
  /// Run every fit (rigid and drifting) until its Gauss-Newton step is below the tolerances,
  /// ignoring the stops on the cost, with creeping steps extrapolated: the fit's fixed point,
  /// the same from any start that leads there, at about 1.5x the iterations. Off: the stops on
  /// the cost end a creep along a weak direction where chance puts it (docs/BENCHMARKS.md "The
  /// fits creep").
  bool to_fixed_point = false;
  bool parallel = true;                        ///< false: the serial twin (same result)
  /// false: every query searched in the tree, none answered from its NearestMemo (the same
  /// result, slower; for the benchmark and the tests).
  bool memo_searches = true;
};

struct GicpResult {
  Eigen::Matrix4d T_target_source = Eigen::Matrix4d::Identity();  ///< local frame
  int iterations = 0;
  bool converged = false;
  std::size_t correspondences = 0;   ///< in the last iteration
  double rmse_m = 0.0;               ///< RMS point-to-point distance of the correspondences
  double fitness = 0.0;              ///< correspondences / source points
  double error = 0.0;                ///< final Mahalanobis cost
  Eigen::Matrix<double, 6, 6> hessian = Eigen::Matrix<double, 6, 6>::Zero();  ///< [rotation, translation]
  std::string reason;                ///< why it stopped
};

/// Registers `source` (with its covariances) to `target` starting from `initial`.
/// `memo`: each source point's last search (NearestMemo) from an earlier fit of the same source
/// to the same target and allowed points, used and updated (resized and cleared when its size
/// is not the source's); the result does not depend on it, only the time (a later call starts
/// where this one ended). Clear it when the allowed points change.
GicpResult gicp(const std::vector<Eigen::Vector3f>& source, const std::vector<Eigen::Matrix3f>& source_covariances,
                const GicpTarget& target, const Eigen::Matrix4d& initial, const GicpOptions& opts = {},
                std::vector<NearestMemo>* memo = nullptr);

/// How well the worst direction of the shift at `centre` is constrained, the rotation
/// marginalised: min / max eigenvalue of the translation information (Schur complement of the
/// [rotation, translation] Hessian of gicp(), whose perturbation is about the frame's origin,
/// re-expressed about `centre`), scale-free; 0 when degenerate. About the fragment's centroid
/// it does not depend on where the job frame's origin lies.
double translation_information_ratio(const Eigen::Matrix<double, 6, 6>& H, const Eigen::Vector3d& centre,
                                     Eigen::Vector3d* weakest_direction = nullptr);

/// The six modes of gicp()'s Hessian in one unit, so that they compare: about `centre`, with
/// each rotation expressed as the movement it gives at `length_m` from it (a fragment's RMS
/// radius), i.e. parameters [length_m * rotation (m); translation (m)]. The raw Hessian's
/// eigenvalues mix rad and m about the frame's origin, where a rotation's lever is the origin's
/// distance: there every translation looked degenerate beside the rotations.
struct HessianModes {
  Eigen::Matrix<double, 6, 1> eigenvalues = Eigen::Matrix<double, 6, 1>::Zero();  ///< ascending, 1/m^2
  Eigen::Matrix<double, 6, 6> vectors = Eigen::Matrix<double, 6, 6>::Zero();      ///< columns, as the eigenvalues
  double length_m = 0.0;
  /// The modes whose eigenvalue is below `ratio` of the largest (indices, ascending): motions
  /// the fragment barely constrains.
  std::vector<int> degenerate;
};
HessianModes hessian_modes(const Eigen::Matrix<double, 6, 6>& H, const Eigen::Vector3d& centre, double length_m, double ratio);

/// The result fields of gicp() (correspondences, RMSE, fitness, cost, Hessian) at the fixed
/// pose T, from one linearisation; iterations 0.
/// `memo` as in gicp().
GicpResult gicp_evaluate(const std::vector<Eigen::Vector3f>& source, const std::vector<Eigen::Matrix3f>& source_covariances,
                         const GicpTarget& target, const Eigen::Matrix4d& T, const GicpOptions& opts = {},
                         std::vector<NearestMemo>* memo = nullptr);

/// A pose that drifts linearly in time across a fragment: at normalised time tau in [-1, 1]
/// (the fragment's middle at 0, its ends at -1 and 1) the pose is C Exp(tau * rate) C^-1 mid,
/// with rate = (rotation, translation) in the target frame about `centre` (C the translation
/// to it), so the rate does not depend on the frame's origin. `curve` and `cubic` (rotation,
/// translation, like the rate) bend the path: the pose is
/// C Exp(tau * rate + tau^2 * curve + tau^3 * cubic) C^-1 mid (both zero: the linear drift).
/// `knots` (gicp_drifting_knots), when not empty, add a piecewise linear exponent: knot j at
/// tau = -1 + j * knot_dtau, linear between knots, held beyond the ends.
struct DriftingPose {
  Eigen::Matrix4d mid = Eigen::Matrix4d::Identity();
  Eigen::Matrix<double, 6, 1> rate = Eigen::Matrix<double, 6, 1>::Zero();
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  Eigen::Matrix<double, 6, 1> curve = Eigen::Matrix<double, 6, 1>::Zero();
  Eigen::Matrix<double, 6, 1> cubic = Eigen::Matrix<double, 6, 1>::Zero();
  std::vector<Eigen::Matrix<double, 6, 1>> knots;
  double knot_dtau = 0.0;
  Eigen::Matrix4d at(double tau) const;
};

struct DriftingGicpResult {
  DriftingPose pose;
  /// How well the rate's worst shift direction is constrained: min / max eigenvalue of the
  /// information on the rate's translation, the pose and the rate's rotation marginalised.
  double rate_information_ratio = 0.0;
  /// Order 2 or 3: the curve's translation covariance (m^2), the other parameters marginalised, from the cost's
  /// residual variance (a lower bound, as for the rigid fit: neighbouring residuals correlate).
  Eigen::Matrix3d curve_covariance = Eigen::Matrix3d::Zero();
  int iterations = 0;
  bool converged = false;
  std::size_t correspondences = 0;
  std::string reason;
};

inline constexpr std::size_t kMaxKnots = 128;

/// The knots' segment of tau and the weight of its second knot (DriftingPose::knots).
inline std::pair<std::size_t, double> knot_segment(const DriftingPose& p, double tau) {
  const double u = (tau + 1.0) / p.knot_dtau;
  const double last = static_cast<double>(p.knots.size() - 2);
  const double j = std::clamp(std::floor(u), 0.0, last);
  return {static_cast<std::size_t>(j), std::clamp(u - j, 0.0, 1.0)};
}

/// Where another fit puts a source point: a soft constraint on the drifting pose, the squared
/// distance between where the pose puts `point` at `tau` and `target`, times `weight` (m^-2),
/// added to the cost (a point-to-point factor with an isotropic information `weight`). Used to
/// join a fit to its neighbours' where their times meet.
struct DriftAnchor {
  Eigen::Vector3f point = Eigen::Vector3f::Zero();
  float tau = 0.0f;
  Eigen::Vector3d target = Eigen::Vector3d::Zero();
  double weight = 0.0;
};

/// GICP with the drifting pose (12 parameters, Gauss-Newton, perturbations about the centroid
/// of the source placed by `initial`, which becomes the pose's centre): each source point is
/// moved by the pose at its own normalised time `tau`. The rate has a ridge prior of
/// rate_prior * (mean diagonal of the pose block of the Hessian), so that what the data do
/// not constrain stays rigid. Same correspondences, covariances and stopping rules as gicp().
/// `order` 2 fits the curve too, 3 the cubic term as well (18 or 24 parameters, the same ridge on
/// them), for a span whose middle the data barely see (a stop): its drift there is then the
/// curve through the moving parts on either side rather than the straight line.
/// `memo` as in gicp() (the caller may seed it, e.g. with each point's nearest from a rigid fit).
/// `anchors` (DriftAnchor) add their factors to every linearisation (not to the correspondences
/// counted). `blind` (one per source point, or null): a point's direction (source frame, turned
/// with its pose; zero: none) along which its factor carries no information (W -> P W P with P
/// the projection off that direction).
/// GICP with a drift that is piecewise linear in time (DriftingPose::knots): a knot every
/// `knot_dtau` of tau over [-1, 1] (6 parameters each, the pose `initial` held as `mid`), each
/// point moved by the exponent interpolated at its tau, and the knots' second differences
/// penalised (a discrete smoothing spline): `smoothing` times each parameter's information
/// summed over the points, over knot_dtau^3. Where the data see a direction the knots follow
/// them; where they do not (a stand blind along its heading), the drift there is the smoothest
/// curve through what they see around it. Same correspondences, stopping rules, `memo`,
/// `anchors` and `blind` as gicp_drifting. At most kMaxKnots knots: a finer spacing is widened.
DriftingGicpResult gicp_drifting_knots(const std::vector<Eigen::Vector3f>& source, const std::vector<Eigen::Matrix3f>& source_covariances,
                                       const std::vector<float>& tau, const GicpTarget& target, const Eigen::Matrix4d& initial,
                                       const GicpOptions& opts, double knot_dtau, double smoothing,
                                       std::vector<NearestMemo>* memo = nullptr, const std::vector<DriftAnchor>* anchors = nullptr,
                                       const std::vector<Eigen::Vector3f>* blind = nullptr);

DriftingGicpResult gicp_drifting(const std::vector<Eigen::Vector3f>& source, const std::vector<Eigen::Matrix3f>& source_covariances,
                                 const std::vector<float>& tau, const GicpTarget& target, const Eigen::Matrix4d& initial,
                                 const GicpOptions& opts = {}, double rate_prior = 1e-4, int order = 1,
                                 std::vector<NearestMemo>* memo = nullptr, const std::vector<DriftAnchor>* anchors = nullptr,
                                 const std::vector<Eigen::Vector3f>* blind = nullptr);

}  // namespace sscreg::fine
