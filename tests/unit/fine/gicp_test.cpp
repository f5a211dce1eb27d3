#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <random>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include "core/fine/gicp.hpp"
#include "tests/support/sim_fragment.hpp"

namespace sscreg::fine {
namespace {

Eigen::Matrix4d make_T(double rx_deg, double ry_deg, double rz_deg, Eigen::Vector3d t) {
  const double d = M_PI / 180.0;
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = (Eigen::AngleAxisd(rz_deg * d, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(ry_deg * d, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(rx_deg * d, Eigen::Vector3d::UnitX()))
                                .toRotationMatrix();
  T.topRightCorner<3, 1>() = t;
  return T;
}

// Rotation angle (deg) and translation (m) of A^-1 B.
std::pair<double, double> difference(const Eigen::Matrix4d& A, const Eigen::Matrix4d& B) {
  const Eigen::Matrix4d D = A.inverse() * B;
  const double angle = Eigen::AngleAxisd(Eigen::Matrix3d(D.topLeftCorner<3, 3>())).angle() * 180.0 / M_PI;
  return {angle, D.topRightCorner<3, 1>().norm()};
}

std::vector<Eigen::Vector3f> transformed(const std::vector<Eigen::Vector3f>& p, const Eigen::Matrix4d& T) {
  std::vector<Eigen::Vector3f> out(p.size());
  for (std::size_t i = 0; i < p.size(); ++i) out[i] = (T.topLeftCorner<3, 3>() * p[i].cast<double>() + T.topRightCorner<3, 1>()).cast<float>();
  return out;
}

// A street corner: ground, a long facade and a cross facade, with 3 mm noise.
std::vector<Eigen::Vector3f> corner(unsigned seed, int n) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-20.0f, 20.0f), h(0.0f, 12.0f);
  std::normal_distribution<float> noise(0.0f, 0.003f);
  std::vector<Eigen::Vector3f> p;
  for (int i = 0; i < n; ++i) {
    switch (i % 3) {
      case 0: p.emplace_back(u(rng), u(rng), noise(rng)); break;
      case 1: p.emplace_back(u(rng), 8.0f + noise(rng), h(rng)); break;
      default: p.emplace_back(15.0f + noise(rng), 0.5f * u(rng), h(rng)); break;
    }
  }
  return p;
}

TEST(Gicp, RecoversAKnownTransformOnOrthogonalPlanes) {
  const auto target = corner(1, 60000);
  const auto source_true = corner(2, 30000);  // other samples of the same surfaces
  const Eigen::Matrix4d T_err = make_T(0.2, -0.1, 0.8, {0.30, -0.20, 0.05});
  const auto source = transformed(source_true, T_err);
  KdTree tt(target), ts(source);
  const auto ct = estimate_covariances(target, tt), cs = estimate_covariances(source, ts);
  GicpTarget tgt{&target, &tt, &ct};
  const GicpResult r = gicp(source, cs, tgt, Eigen::Matrix4d::Identity());
  EXPECT_TRUE(r.converged) << r.reason;
  const auto [deg, m] = difference(r.T_target_source, T_err.inverse());
  EXPECT_LT(deg, 0.003);
  EXPECT_LT(m, 0.0005);
  EXPECT_GT(r.fitness, 0.95);
  EXPECT_LT(r.rmse_m, 0.2) << "different samples of the same planes: about their spacing";
  // The serial twin computes the same.
  GicpOptions serial;
  serial.parallel = false;
  const GicpResult s = gicp(source, cs, tgt, Eigen::Matrix4d::Identity(), serial);
  EXPECT_LT((s.T_target_source - r.T_target_source).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_EQ(s.iterations, r.iterations);
}

// A fit that only starts another (PV-GICP's rigid start of the drifting fit) stops once the
// cost settles: fewer iterations, and near the fully converged pose (clean planes converge in
// four iterations: a stop at half the cost shows it).
TEST(Gicp, ARelativeCostStopEndsTheFitOnceTheCostSettles) {
  const auto target = corner(3, 60000);
  const auto source_true = corner(4, 30000);
  const Eigen::Matrix4d T_err = make_T(0.5, 0.3, -1.2, {0.45, 0.35, -0.1});
  const auto source = transformed(source_true, T_err);
  KdTree tt(target), ts(source);
  const auto ct = estimate_covariances(target, tt), cs = estimate_covariances(source, ts);
  GicpTarget tgt{&target, &tt, &ct};
  const GicpResult full = gicp(source, cs, tgt, Eigen::Matrix4d::Identity());
  GicpOptions start;
  start.relative_cost_stop = 0.5;
  const GicpResult rough = gicp(source, cs, tgt, Eigen::Matrix4d::Identity(), start);
  EXPECT_EQ(rough.reason, "cost decrease below the relative stop");
  EXPECT_TRUE(rough.converged);
  EXPECT_LT(rough.iterations, full.iterations);
  const auto [deg, m] = difference(rough.T_target_source, full.T_target_source);
  EXPECT_LT(deg, 0.01);
  EXPECT_LT(m, 0.002);
  // Resumed without it, it reaches the full fit's pose.
  const GicpResult resumed = gicp(source, cs, tgt, rough.T_target_source);
  const auto [deg2, m2] = difference(resumed.T_target_source, full.T_target_source);
  EXPECT_LT(deg2, 0.001);
  EXPECT_LT(m2, 0.0002);
}

// The searches a fit remembers (NearestMemo) change nothing but the time: the same fit with
// every query searched in the tree; a memo carried into the next fit and the evaluation gives
// the same as a fresh one. Every remembered point's nearest is the nearest where it was
// searched, and no other point lies within twice its reach of that nearer one; a point
// remembered without one has no target point within the limit plus its reach. (Some source
// points float about the correspondence limit, 1 m, above the open ground, and cross it.)
TEST(Gicp, RememberedSearchesChangeNothingButTheTime) {
  const auto target = corner(3, 60000);
  std::vector<Eigen::Vector3f> scan = corner(4, 30000);
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> x(-18.0f, 10.0f), y(-18.0f, 4.0f), up(0.9f, 1.25f);
  for (int i = 0; i < 3000; ++i) scan.emplace_back(x(rng), y(rng), up(rng));
  const auto source = transformed(scan, make_T(0.5, 0.3, -1.2, {0.15, 0.1, -0.05}));
  KdTree tt(target), ts(source);
  const auto ct = estimate_covariances(target, tt), cs = estimate_covariances(source, ts);
  GicpTarget tgt{&target, &tt, &ct};
  GicpOptions searched;
  searched.memo_searches = false;
  const GicpResult plain = gicp(source, cs, tgt, Eigen::Matrix4d::Identity(), searched);
  const GicpResult remembered = gicp(source, cs, tgt, Eigen::Matrix4d::Identity());
  EXPECT_EQ(remembered.iterations, plain.iterations);
  EXPECT_EQ(remembered.correspondences, plain.correspondences);
  EXPECT_EQ(remembered.error, plain.error);
  EXPECT_TRUE(remembered.T_target_source.isApprox(plain.T_target_source, 0.0)) << remembered.T_target_source - plain.T_target_source;

  GicpOptions start;
  start.relative_cost_stop = 1e-2;
  std::vector<NearestMemo> memo;
  const GicpResult a = gicp(source, cs, tgt, Eigen::Matrix4d::Identity(), start, &memo);
  ASSERT_EQ(memo.size(), source.size());
  std::size_t known = 0, reaching = 0, none = 0;
  for (std::size_t i = 0; i < source.size(); ++i) {
    const NearestMemo& m = memo[i];
    if (m.index == UINT32_MAX) {
      if (m.reach <= 0.0f) continue;
      ++none;
      std::uint32_t j = 0;
      float d2 = 0.0f;
      EXPECT_FALSE(tt.nearest(m.at, (1.0f + m.reach) * (1.0f + m.reach), j, d2)) << i;
      continue;
    }
    ++known;
    if (m.reach > 1e-4f) ++reaching;
    if (i % 97) continue;
    std::uint32_t idx[2];
    float d2[2];
    ASSERT_EQ(tt.knn(m.at, 2, idx, d2), 2u);
    EXPECT_NEAR((target[m.index] - m.at).squaredNorm(), d2[0], 1e-7f) << i;  // the nearest where it was searched
    EXPECT_LE(std::sqrt(d2[0]) + 2.0f * m.reach, std::sqrt(d2[1]) + 1e-6f) << i;  // the others beyond its reach
  }
  EXPECT_GT(known, source.size() / 2);
  EXPECT_GT(reaching, known / 2) << "most points may move without a search";
  EXPECT_GT(none, 100u) << "floating points remembered without a nearest";
  const GicpResult resumed = gicp(source, cs, tgt, a.T_target_source, {}, &memo);
  const GicpResult fresh = gicp(source, cs, tgt, a.T_target_source, searched);
  EXPECT_EQ(resumed.iterations, fresh.iterations);
  EXPECT_EQ(resumed.correspondences, fresh.correspondences);
  EXPECT_TRUE(resumed.T_target_source.isApprox(fresh.T_target_source, 0.0)) << resumed.T_target_source - fresh.T_target_source;
  const GicpResult e1 = gicp_evaluate(source, cs, tgt, resumed.T_target_source, {}, &memo);
  const GicpResult e0 = gicp_evaluate(source, cs, tgt, resumed.T_target_source, searched);
  EXPECT_EQ(e1.correspondences, e0.correspondences);
  EXPECT_EQ(e1.error, e0.error);
  EXPECT_EQ(e1.hessian, e0.hessian);
}

TEST(Gicp, HessianRevealsADegenerateCorridor) {
  // Ground and one facade only: translation along the facade is unconstrained.
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-20.0f, 20.0f), h(0.0f, 12.0f);
  std::vector<Eigen::Vector3f> target;
  for (int i = 0; i < 40000; ++i) target.push_back(i % 2 ? Eigen::Vector3f(u(rng), u(rng), 0.0f) : Eigen::Vector3f(u(rng), 8.0f, h(rng)));
  KdTree tree(target);
  const auto cov = estimate_covariances(target, tree);
  const GicpResult r = gicp(target, cov, GicpTarget{&target, &tree, &cov}, Eigen::Matrix4d::Identity());
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> es(r.hessian);
  const auto ev = es.eigenvalues();
  EXPECT_LT(ev(0) / ev(5), 1e-4) << "one direction is (nearly) unobservable";
  const Eigen::Matrix<double, 6, 1> weakest = es.eigenvectors().col(0);
  EXPECT_GT(std::abs(weakest(3)), 0.9) << "and it is translation along x";
}

TEST(Gicp, HessianModesFlagOnlyWhatTheGeometryLeavesFreeWhereverTheFrameLies) {
  // The modes about the fragment, rotations as movement at its radius: a street corner leaves
  // nothing free, a corridor (ground and two parallel facades) its length only; and the same
  // whether the job frame's origin lies at the fragment or 600 m away. The raw Hessian, about
  // the origin, flagged every translation of a street fragment beside the rotations.
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-20.0f, 20.0f), h(0.0f, 12.0f);
  std::normal_distribution<float> noise(0.0f, 0.003f);
  std::vector<Eigen::Vector3f> corridor;
  for (int i = 0; i < 45000; ++i) {
    switch (i % 3) {
      case 0: corridor.emplace_back(u(rng), 0.3f * u(rng), noise(rng)); break;
      case 1: corridor.emplace_back(u(rng), 6.0f + noise(rng), h(rng)); break;
      default: corridor.emplace_back(u(rng), -6.0f + noise(rng), h(rng)); break;
    }
  }
  auto modes_of = [](const std::vector<Eigen::Vector3f>& pts, const Eigen::Vector3d& offset) {
    const auto moved = transformed(pts, make_T(0, 0, 0, offset));
    KdTree tree(moved);
    const auto cov = estimate_covariances(moved, tree);
    const GicpResult r = gicp_evaluate(moved, cov, GicpTarget{&moved, &tree, &cov}, Eigen::Matrix4d::Identity());
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (const auto& p : moved) c += p.cast<double>();
    c /= static_cast<double>(moved.size());
    double r2 = 0;
    for (const auto& p : moved) r2 += (p.cast<double>() - c).squaredNorm();
    return hessian_modes(r.hessian, c, std::sqrt(r2 / static_cast<double>(moved.size())), 5e-3);
  };
  const HessianModes street = modes_of(corner(4, 45000), Eigen::Vector3d::Zero());
  EXPECT_TRUE(street.degenerate.empty()) << "smallest / largest " << street.eigenvalues(0) / street.eigenvalues(5);
  EXPECT_GT(street.length_m, 5.0);
  const Eigen::Vector3d far(600.0, -450.0, 40.0);
  const HessianModes street_far = modes_of(corner(4, 45000), far);
  EXPECT_TRUE(street_far.degenerate.empty());
  for (int e = 0; e < 6; ++e) EXPECT_NEAR(street_far.eigenvalues(e) / street.eigenvalues(e), 1.0, 1e-3) << e;
  // The raw Hessian about the frame's origin 600 m away says otherwise.
  {
    const auto moved = transformed(corner(4, 45000), make_T(0, 0, 0, far));
    KdTree tree(moved);
    const auto cov = estimate_covariances(moved, tree);
    const GicpResult r = gicp_evaluate(moved, cov, GicpTarget{&moved, &tree, &cov}, Eigen::Matrix4d::Identity());
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> es(r.hessian);
    EXPECT_LT(es.eigenvalues()(0) / es.eigenvalues()(5), 5e-3);
  }
  for (const Eigen::Vector3d& at : std::vector<Eigen::Vector3d>{Eigen::Vector3d::Zero(), far}) {
    const HessianModes m = modes_of(corridor, at);
    ASSERT_EQ(m.degenerate.size(), 1u) << "smallest ratios " << m.eigenvalues(0) / m.eigenvalues(5) << " "
                                       << m.eigenvalues(1) / m.eigenvalues(5);
    EXPECT_EQ(m.degenerate[0], 0);
    EXPECT_GT(std::abs(m.vectors(3, 0)), 0.99) << "the free motion is the shift along the corridor (x)";
    EXPECT_GT(m.eigenvalues(1) / m.eigenvalues(5), 1e-2) << "and nothing else is close to free";
  }
}

TEST(Gicp, RegistersASimulatedFragmentToItsReferenceAtUtmMagnitudes) {
  const test::SimFragment frag = test::sim_fragment("street", 3, 5.0, 10.0);
  std::vector<Eigen::Vector3f> source_true;
  for (std::size_t i = 0; i < frag.truth.size(); i += 2) source_true.push_back(frag.truth[i]);
  const std::vector<Eigen::Vector3f>& target = frag.target;
  ASSERT_GT(source_true.size(), 20000u);
  ASSERT_GT(target.size(), 20000u);
  EXPECT_GT(frag.origin.y(), 5.3e6);
  const Eigen::Matrix4d T_err = make_T(0.05, 0.05, 0.15, {0.12, -0.08, 0.04});
  const auto source = transformed(source_true, T_err);
  KdTree tt(target), ts(source);
  const auto ct = estimate_covariances(target, tt), cs = estimate_covariances(source, ts);
  const GicpResult r = gicp(source, cs, GicpTarget{&target, &tt, &ct}, Eigen::Matrix4d::Identity());
  EXPECT_TRUE(r.converged) << r.reason;
  const auto [deg, m] = difference(r.T_target_source, T_err.inverse());
  EXPECT_LT(deg, 0.01) << "rotation error";
  EXPECT_LT(m, 0.005) << "translation error";
}

// A corner scanned by a drifting pose: the source recorded at random normalised times tau,
// each point moved off the target by the inverse of `drift` at its time.
struct DriftScene {
  std::vector<Eigen::Vector3f> target, source;
  std::vector<float> tau;
  std::unique_ptr<KdTree> target_tree, source_tree;
  std::vector<Eigen::Matrix3f> target_cov, source_cov;
  DriftingPose drift;
  GicpTarget gicp_target() const { return GicpTarget{&target, target_tree.get(), &target_cov}; }
  // The largest distance between where `pose(tau)` and the drift put a point (every 97th).
  template <typename Pose>
  double worst(Pose&& pose) const {
    double w = 0;
    for (std::size_t i = 0; i < source.size(); i += 97) {
      const Eigen::Vector4d p = source[i].cast<double>().homogeneous();
      const Eigen::Matrix4d P = pose(tau[i]);
      w = std::max(w, ((P - drift.at(tau[i])) * p).head<3>().norm());
    }
    return w;
  }
};

DriftScene drift_scene(const DriftingPose& drift, unsigned seed) {
  DriftScene sc;
  sc.drift = drift;
  sc.target = corner(1, 60000);
  const auto truth = corner(2, 30000);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  sc.tau.resize(truth.size());
  for (auto& x : sc.tau) x = u(rng);
  sc.source.resize(truth.size());
  for (std::size_t i = 0; i < truth.size(); ++i)
    sc.source[i] = (drift.at(sc.tau[i]).inverse() * truth[i].cast<double>().homogeneous()).head<3>().cast<float>();
  sc.target_tree = std::make_unique<KdTree>(sc.target);
  sc.source_tree = std::make_unique<KdTree>(sc.source);
  sc.target_cov = estimate_covariances(sc.target, *sc.target_tree);
  sc.source_cov = estimate_covariances(sc.source, *sc.source_tree);
  return sc;
}

TEST(GicpDrifting, RecoversAPoseDriftingLinearlyInTime) {
  DriftingPose drift;  // source -> target at each tau
  drift.mid = make_T(0.1, -0.05, 0.3, {0.10, -0.05, 0.02});
  drift.rate << 0.0005, -0.0003, 0.001, 0.02, -0.01, 0.005;
  const DriftScene sc = drift_scene(drift, 3);
  const DriftingGicpResult d = gicp_drifting(sc.source, sc.source_cov, sc.tau, sc.gicp_target(), Eigen::Matrix4d::Identity());
  EXPECT_TRUE(d.converged) << d.reason;
  const auto [deg, m] = difference(d.pose.mid, drift.mid);
  EXPECT_LT(deg, 0.003);
  EXPECT_LT(m, 0.001);
  // The rotation rate does not depend on the centre the rate is taken about (the shift rate
  // does: the per-point check below covers it).
  EXPECT_LT((d.pose.rate - drift.rate).head<3>().norm(), 5e-5) << d.pose.rate.transpose();
  // Each point's pose: within a millimetre of the drift everywhere; a rigid fit cannot
  // follow it (centimetres off at the ends).
  const GicpResult rigid = gicp(sc.source, sc.source_cov, sc.gicp_target(), Eigen::Matrix4d::Identity());
  EXPECT_LT(sc.worst([&](double t) { return d.pose.at(t); }), 0.001);
  EXPECT_GT(sc.worst([&](double) { return rigid.T_target_source; }), 0.01);
}

// The drifting fit remembers its searches too: the same fit, at order 1 and 3, with every query
// searched in the tree.
TEST(GicpDrifting, RememberedSearchesChangeNothing) {
  DriftingPose drift;
  drift.mid = make_T(0.1, -0.05, 0.3, {0.10, -0.05, 0.02});
  drift.rate << 0.0005, -0.0003, 0.001, 0.02, -0.01, 0.005;
  const DriftScene sc = drift_scene(drift, 4);
  GicpOptions searched;
  searched.memo_searches = false;
  for (const int order : {1, 3}) {
    const DriftingGicpResult a = gicp_drifting(sc.source, sc.source_cov, sc.tau, sc.gicp_target(), Eigen::Matrix4d::Identity(), {}, 1e-8, order);
    const DriftingGicpResult b =
        gicp_drifting(sc.source, sc.source_cov, sc.tau, sc.gicp_target(), Eigen::Matrix4d::Identity(), searched, 1e-8, order);
    EXPECT_EQ(a.iterations, b.iterations) << order;
    EXPECT_EQ(a.correspondences, b.correspondences) << order;
    EXPECT_TRUE(a.pose.mid.isApprox(b.pose.mid, 0.0)) << order;
    EXPECT_EQ(a.pose.rate, b.pose.rate) << order;
    EXPECT_EQ(a.pose.cubic, b.pose.cubic) << order;
    EXPECT_LT(sc.worst([&](double t) { return a.pose.at(t); }), 0.0015) << order;
  }
}

// A drift that bends (order 2) or bends and turns back (order 3): the fit of that order follows
// it within 1.5 mm everywhere, one order lower cannot (centimetres off).
TEST(GicpDrifting, FollowsACurvedOrCubicDriftOnlyAtThatOrder) {
  for (int order : {2, 3}) {
    DriftingPose drift;  // source -> target at each tau, bending by 15 mm and 0.03 degrees
    drift.mid = make_T(0.05, -0.02, 0.1, {0.03, -0.02, 0.01});
    drift.rate << 0.0003, -0.0002, 0.0008, 0.01, -0.006, 0.003;
    drift.curve << 0.0002, 0.0001, -0.0005, -0.015, 0.010, 0.006;
    if (order == 3) drift.cubic << -0.0003, 0.0, 0.0006, 0.025, -0.015, -0.008;
    const DriftScene sc = drift_scene(drift, 5);
    const DriftingGicpResult fit = gicp_drifting(sc.source, sc.source_cov, sc.tau, sc.gicp_target(), Eigen::Matrix4d::Identity(), {}, 1e-8, order);
    const DriftingGicpResult lower = gicp_drifting(sc.source, sc.source_cov, sc.tau, sc.gicp_target(), Eigen::Matrix4d::Identity(), {}, 1e-8, order - 1);
    EXPECT_TRUE(fit.converged) << fit.reason;
    EXPECT_EQ(lower.pose.cubic, (Eigen::Matrix<double, 6, 1>::Zero())) << "a lower order leaves the higher terms alone";
    if (order == 2) {
      EXPECT_EQ(lower.pose.curve, (Eigen::Matrix<double, 6, 1>::Zero()));
      EXPECT_EQ(lower.curve_covariance, Eigen::Matrix3d::Zero());
    }
    // The curve's translation at the centre is well constrained here: its standard deviation
    // is far below the curve.
    EXPECT_GT(fit.curve_covariance.trace(), 0.0);
    EXPECT_LT(std::sqrt(fit.curve_covariance.trace()), 0.001);
    const double worst = sc.worst([&](double t) { return fit.pose.at(t); });
    const double worst_lower = sc.worst([&](double t) { return lower.pose.at(t); });
    std::printf("order %d drift: worst %.2f mm at that order (%s, %d iterations), %.2f mm one lower\n", order, 1e3 * worst, fit.reason.c_str(),
                fit.iterations, 1e3 * worst_lower);
    EXPECT_LT(worst, 0.0015) << "order " << order << ": within 1.5 mm of the drift everywhere";
    EXPECT_GT(worst_lower, 0.01) << "order " << order << ": one order lower cannot follow it";
  }
}

// A corridor (ground and one long facade along x) leaves the shift along x to the drifting fit's
// ridge: the data do not see it. Anchors (where another fit puts a few points at the span's
// ends) decide it: at their true places the fit follows the drift along x within 1.5 mm, placed
// 5 mm farther along x they move it by those 5 mm; without them it stays centimetres off.
TEST(GicpDrifting, AnchorsDecideTheDirectionTheDataDoNotSee) {
  auto corridor = [](unsigned seed, int n) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(-20.0f, 20.0f), h(0.0f, 12.0f);
    std::normal_distribution<float> noise(0.0f, 0.003f);
    std::vector<Eigen::Vector3f> p;
    for (int i = 0; i < n; ++i) p.emplace_back(u(rng), i % 2 ? 8.0f + noise(rng) : u(rng) * 0.2f, i % 2 ? h(rng) : noise(rng));
    return p;
  };
  DriftingPose drift;
  drift.mid = make_T(0.05, -0.02, 0.1, {0.05, -0.02, 0.01});
  drift.rate << 0.0002, -0.0001, 0.0004, 0.02, -0.004, 0.002;
  DriftScene sc;
  sc.drift = drift;
  sc.target = corridor(1, 60000);
  const auto truth = corridor(2, 30000);
  std::mt19937 rng(6);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (const auto& q : truth) {
    sc.tau.push_back(u(rng));
    sc.source.push_back((drift.at(sc.tau.back()).inverse() * q.cast<double>().homogeneous()).head<3>().cast<float>());
  }
  sc.target_tree = std::make_unique<KdTree>(sc.target);
  sc.source_tree = std::make_unique<KdTree>(sc.source);
  sc.target_cov = estimate_covariances(sc.target, *sc.target_tree);
  sc.source_cov = estimate_covariances(sc.source, *sc.source_tree);
  // Anchors: the source points recorded in the first and last 5 % of the span, where the drift
  // puts them (plus `along` in x).
  auto anchors = [&](double along) {
    std::vector<DriftAnchor> a;
    for (std::size_t i = 0; i < sc.source.size(); i += 7)
      if (std::abs(sc.tau[i]) > 0.95f)
        a.push_back({sc.source[i], sc.tau[i], (drift.at(sc.tau[i]) * sc.source[i].cast<double>().homogeneous()).head<3>() + Eigen::Vector3d(along, 0, 0),
                     1e4});
    return a;
  };
  const auto at_truth = anchors(0.0), shifted = anchors(0.005);
  ASSERT_GT(at_truth.size(), 100u);
  const DriftingGicpResult free = gicp_drifting(sc.source, sc.source_cov, sc.tau, sc.gicp_target(), Eigen::Matrix4d::Identity(), {}, 1e-8, 1);
  const DriftingGicpResult held =
      gicp_drifting(sc.source, sc.source_cov, sc.tau, sc.gicp_target(), Eigen::Matrix4d::Identity(), {}, 1e-8, 1, nullptr, &at_truth);
  const DriftingGicpResult moved =
      gicp_drifting(sc.source, sc.source_cov, sc.tau, sc.gicp_target(), Eigen::Matrix4d::Identity(), {}, 1e-8, 1, nullptr, &shifted);
  EXPECT_TRUE(held.converged) << held.reason;
  const double w_free = sc.worst([&](double t) { return free.pose.at(t); });
  const double w_held = sc.worst([&](double t) { return held.pose.at(t); });
  std::printf("corridor: worst %.2f mm without anchors, %.2f mm with them\n", 1e3 * w_free, 1e3 * w_held);
  EXPECT_GT(w_free, 0.01) << "without anchors the shift along the corridor stays where the start put it";
  EXPECT_LT(w_held, 0.0015);
  EXPECT_EQ(held.correspondences, free.correspondences) << "anchors are not correspondences";
  // Anchored 5 mm farther along x, the pose moves with them along x only.
  for (const double t : {-1.0, 0.0, 1.0}) {
    const Eigen::Vector3d d = (moved.pose.at(t) - held.pose.at(t)).col(3).head<3>() +
                              (moved.pose.at(t) - held.pose.at(t)).topLeftCorner<3, 3>() * Eigen::Vector3d(0, 8, 6);  // at the facade
    EXPECT_NEAR(d.x(), 0.005, 0.001) << t;
    EXPECT_LT(d.tail<2>().norm(), 0.001) << t;
  }
  // The curve's covariance scales by the correspondences' residual variance, not the anchors':
  // each anchor twice, both copies at its place or one 5 mm ahead along x and one 5 mm behind
  // (the data do not see x, so the fit lies between them, the same information either way).
  // Held hard (1e6), the split copies' cost is of the order of the data's; the covariance must
  // not grow with it.
  auto doubled = [&](double apart) {
    std::vector<DriftAnchor> a;
    for (const auto& x : anchors(0.0)) {
      a.push_back({x.point, x.tau, x.target + Eigen::Vector3d(apart, 0, 0), 1e6});
      a.push_back({x.point, x.tau, x.target - Eigen::Vector3d(apart, 0, 0), 1e6});
    }
    return a;
  };
  const auto together = doubled(0.0), split = doubled(0.005);
  const DriftingGicpResult c_together =
      gicp_drifting(sc.source, sc.source_cov, sc.tau, sc.gicp_target(), Eigen::Matrix4d::Identity(), {}, 1e-8, 2, nullptr, &together);
  const DriftingGicpResult c_split =
      gicp_drifting(sc.source, sc.source_cov, sc.tau, sc.gicp_target(), Eigen::Matrix4d::Identity(), {}, 1e-8, 2, nullptr, &split);
  const double v_together = c_together.curve_covariance.trace(), v_split = c_split.curve_covariance.trace();
  std::printf("curve covariance trace: %.3g with the anchors together, %.3g with them split\n", v_together, v_split);
  ASSERT_GT(v_together, 0.0);
  EXPECT_NEAR(v_split / v_together, 1.0, 0.05);
}

// The cubic drift of FollowsACurvedOrCubicDriftOnlyAtThatOrder with the mid pose turned by
// `yaw_deg`, its corner scene recorded with the middle half of the span (|tau| < 0.5) 2 cm off
// along the target's x.
DriftScene biased_middle_scene(double yaw_deg, unsigned seed) {
  DriftingPose drift;
  drift.mid = make_T(0.05, -0.02, yaw_deg, {0.03, -0.02, 0.01});
  drift.rate << 0.0003, -0.0002, 0.0008, 0.01, -0.006, 0.003;
  drift.curve << 0.0002, 0.0001, -0.0005, -0.015, 0.010, 0.006;
  drift.cubic << -0.0003, 0.0, 0.0006, 0.025, -0.015, -0.008;
  DriftScene sc = drift_scene(drift, seed);
  const Eigen::Vector3d bias(0.02, 0.0, 0.0);  // in the target's frame
  for (std::size_t i = 0; i < sc.source.size(); ++i)
    if (std::abs(sc.tau[i]) < 0.5f)
      sc.source[i] = (drift.at(sc.tau[i]).inverse() * ((drift.at(sc.tau[i]) * sc.source[i].cast<double>().homogeneous()).head<3>() + bias).homogeneous())
                         .head<3>()
                         .cast<float>();
  sc.source_tree = std::make_unique<KdTree>(sc.source);
  sc.source_cov = estimate_covariances(sc.source, *sc.source_tree);
  return sc;
}
// Blind along `d` (source frame) for the points of that middle half, none elsewhere.
std::vector<Eigen::Vector3f> blind_middle(const DriftScene& sc, const Eigen::Vector3d& d) {
  std::vector<Eigen::Vector3f> b(sc.source.size(), Eigen::Vector3f::Zero());
  for (std::size_t i = 0; i < b.size(); ++i)
    if (std::abs(sc.tau[i]) < 0.5f) b[i] = d.cast<float>();
  return b;
}

// A span whose points are blind along a direction (a platform standing: fine.stop_blind_heading)
// fits nothing along it. The corner's middle half of the span (|tau| < 0.5) is recorded 2 cm off
// along the target's x, the only direction the cross facade sees there: fitted as it is, the
// cubic bends towards those 2 cm; with the span blind along x (the direction given in the source's
// frame, the pose turned by 60 degrees), the drift along x there is the curve through the rest,
// and the fit follows the drift everywhere. Given in the target's frame instead (not turned with
// the pose), much of the 2 cm leaks in.
TEST(GicpDrifting, ASpanBlindAlongADirectionFitsNothingAlongIt) {
  const DriftScene sc = biased_middle_scene(60.0, 7);
  const DriftingPose& drift = sc.drift;
  const Eigen::Matrix3d R = drift.mid.topLeftCorner<3, 3>();
  const auto in_source = blind_middle(sc, R.transpose() * Eigen::Vector3d::UnitX()), in_target = blind_middle(sc, Eigen::Vector3d::UnitX());
  // The worst offset outside the biased span (where the drift is the truth), and inside it.
  auto worst = [&](const DriftingGicpResult& r) {
    double w = 0;
    for (std::size_t i = 0; i < sc.source.size(); i += 31) {
      if (std::abs(sc.tau[i]) < 0.5f) continue;
      const Eigen::Vector4d p = sc.source[i].cast<double>().homogeneous();
      w = std::max(w, ((r.pose.at(sc.tau[i]) - drift.at(sc.tau[i])) * p).head<3>().norm());
    }
    for (const float t : {-0.4f, -0.2f, 0.0f, 0.2f, 0.4f})  // the true drift of a point at the facade, inside the span
      w = std::max(w, ((r.pose.at(t) - drift.at(t)) * Eigen::Vector4d(14.0, 0.0, 6.0, 1.0)).head<3>().norm());
    return w;
  };
  const GicpOptions opts;
  const DriftingGicpResult fitted = gicp_drifting(sc.source, sc.source_cov, sc.tau, sc.gicp_target(), drift.mid, opts, 1e-8, 3);
  const DriftingGicpResult blind = gicp_drifting(sc.source, sc.source_cov, sc.tau, sc.gicp_target(), drift.mid, opts, 1e-8, 3, nullptr, nullptr, &in_source);
  const DriftingGicpResult unturned =
      gicp_drifting(sc.source, sc.source_cov, sc.tau, sc.gicp_target(), drift.mid, opts, 1e-8, 3, nullptr, nullptr, &in_target);
  std::printf("2 cm along x in the middle: worst %.2f mm fitted, %.2f mm blind along x, %.2f mm blind along the unturned x\n",
              1e3 * worst(fitted), 1e3 * worst(blind), 1e3 * worst(unturned));
  EXPECT_TRUE(blind.converged) << blind.reason;
  EXPECT_GT(worst(fitted), 0.005) << "the biased span pulls the fit that sees it";
  EXPECT_LT(worst(blind), 0.0015);
  EXPECT_GT(worst(unturned), 0.004) << "a blind direction not turned with the pose lets the bias in";
  EXPECT_EQ(blind.correspondences, fitted.correspondences) << "blind points still correspond";
}

// A drift that turns back twice within the span (knots every 0.1 of tau, a sine along x and y):
// the knotted fit at that spacing follows it within 1.5 mm everywhere; the cubic cannot
// (centimetres off). And a cubic drift whose middle half is recorded 2 cm off along x, blind along
// x there: the knots' smoothest curve through the rest is the cubic itself (within 2 mm); fitting
// the biased points instead bends it towards them.
TEST(GicpDrifting, KnotsFollowADriftNoCubicCanAndBridgeABlindSpanSmoothly) {
  DriftingPose wavy;
  wavy.mid = make_T(0.05, -0.02, 0.1, {0.03, -0.02, 0.01});
  wavy.knot_dtau = 0.1;
  for (int j = 0; j <= 20; ++j) {
    const double t = -1.0 + 0.1 * j;
    Eigen::Matrix<double, 6, 1> x;
    x << 0.0002 * std::sin(2.5 * t), 0.0, 0.0004 * std::cos(4.0 * t), 0.02 * std::sin(5.0 * t), -0.015 * std::cos(6.0 * t), 0.003 * t;
    wavy.knots.push_back(x);
  }
  const DriftScene sc = drift_scene(wavy, 8);
  const GicpOptions opts;
  const DriftingGicpResult knots = gicp_drifting_knots(sc.source, sc.source_cov, sc.tau, sc.gicp_target(), wavy.mid, opts, 0.1, 1e-7);
  const DriftingGicpResult cubic = gicp_drifting(sc.source, sc.source_cov, sc.tau, sc.gicp_target(), wavy.mid, opts, 1e-8, 3);
  const double w_knots = sc.worst([&](double t) { return knots.pose.at(t); });
  const double w_cubic = sc.worst([&](double t) { return cubic.pose.at(t); });
  std::printf("wavy drift: worst %.2f mm on knots (%s, %d iterations), %.2f mm on a cubic\n", 1e3 * w_knots, knots.reason.c_str(),
              knots.iterations, 1e3 * w_cubic);
  EXPECT_TRUE(knots.converged) << knots.reason;
  EXPECT_EQ(knots.pose.knots.size(), 21u);
  EXPECT_LT(w_knots, 0.0015);
  EXPECT_GT(w_cubic, 0.005);
  // A spacing far too fine (a settings file's 1 ms over a minute) is widened to kMaxKnots knots.
  GicpOptions two;
  two.max_iterations = 2;
  const DriftingGicpResult fine = gicp_drifting_knots(sc.source, sc.source_cov, sc.tau, sc.gicp_target(), wavy.mid, two, 1e-5, 1e-7);
  EXPECT_EQ(fine.pose.knots.size(), kMaxKnots);
  EXPECT_NEAR(fine.pose.knot_dtau, 2.0 / static_cast<double>(kMaxKnots - 1), 1e-12);

  const DriftScene biased = biased_middle_scene(0.1, 9);
  const DriftingPose& drift = biased.drift;
  const auto blind = blind_middle(biased, drift.mid.topLeftCorner<3, 3>().transpose() * Eigen::Vector3d::UnitX());
  const DriftingGicpResult bridged =
      gicp_drifting_knots(biased.source, biased.source_cov, biased.tau, biased.gicp_target(), drift.mid, opts, 0.1, 1e-7, nullptr, nullptr, &blind);
  const DriftingGicpResult pulled = gicp_drifting_knots(biased.source, biased.source_cov, biased.tau, biased.gicp_target(), drift.mid, opts, 0.1, 1e-7);
  auto worst_at_facade = [&](const DriftingGicpResult& r) {  // the true drift of a point on the cross facade, all along the span
    double w = 0;
    for (double t = -1.0; t <= 1.0; t += 0.05) w = std::max(w, ((r.pose.at(t) - drift.at(t)) * Eigen::Vector4d(14.0, 0.0, 6.0, 1.0)).head<3>().norm());
    return w;
  };
  std::printf("2 cm along x in the middle: worst %.2f mm on knots blind along x there, %.2f mm fitting it\n", 1e3 * worst_at_facade(bridged),
              1e3 * worst_at_facade(pulled));
  EXPECT_LT(worst_at_facade(bridged), 0.002);
  EXPECT_GT(worst_at_facade(pulled), 0.01);
}

}  // namespace
}  // namespace sscreg::fine
