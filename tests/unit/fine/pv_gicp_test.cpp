#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iterator>
#include <memory>
#include <random>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include "core/fine/pv_gicp.hpp"
#include "tests/support/sim_fragment.hpp"

namespace sscreg::fine {
namespace {

// A 10 s street fragment at true positions (static surfaces) and the reference near it.
struct Fragment {
  std::vector<Eigen::Vector3f> source, target, target_normals;
};

Fragment make_fragment() {
  test::SimFragment sim = test::sim_fragment("street", 1, 5.0, 10.0);
  Fragment f{std::move(sim.truth), std::move(sim.target), {}};
  KdTree tree(f.target);
  f.target_normals = estimate_normals(f.target, tree);
  return f;
}

TEST(PvGicp, RecoversAKnownTransformWithFewerPointsThanPlainGicp) {
  const Fragment f = make_fragment();
  Eigen::Matrix4d T_err = Eigen::Matrix4d::Identity();
  T_err.topLeftCorner<3, 3>() = Eigen::AngleAxisd(0.15 * M_PI / 180.0, Eigen::Vector3d(0.2, 0.1, 1.0).normalized()).toRotationMatrix();
  T_err.topRightCorner<3, 1>() = Eigen::Vector3d(0.10, -0.07, 0.03);
  std::vector<Eigen::Vector3f> moved(f.source.size());
  for (std::size_t i = 0; i < moved.size(); ++i)
    moved[i] = (T_err.topLeftCorner<3, 3>() * f.source[i].cast<double>() + T_err.topRightCorner<3, 1>()).cast<float>();
  const PvGicpResult pv = pv_gicp(moved, f.target, f.target_normals, Eigen::Matrix4d::Identity());
  PvGicpOptions all;
  all.planar_only = false;
  const PvGicpResult plain = pv_gicp(moved, f.target, f.target_normals, Eigen::Matrix4d::Identity(), all);
  for (const auto* r : {&pv, &plain}) {
    const Eigen::Matrix4d D = r->gicp.T_target_source * T_err;  // identity when recovered
    EXPECT_LT(Eigen::AngleAxisd(Eigen::Matrix3d(D.topLeftCorner<3, 3>())).angle() * 180.0 / M_PI, 0.01);
    const Eigen::Vector3d residual = D.topRightCorner<3, 1>();
    EXPECT_LT(residual.norm(), 0.004);
  }
  EXPECT_GT(pv.voxels.voxels_planar, 100u);
  EXPECT_LT(pv.voxels.voxels_planar, pv.voxels.voxels_considered) << "some voxels are not planar";
  EXPECT_LT(pv.source_points, plain.source_points);
  EXPECT_LT(pv.target_points, plain.target_points);
}

// With the reference's tree and covariances prebuilt (the reference index), PV-GICP marks the
// chosen target points in that tree instead of building one for them: the same fit, from the
// same selection, rigid and drifting.
TEST(PvGicp, SearchingTheChosenPointsInThePrebuiltTreeGivesTheSameFit) {
  const test::SimFragment sim = test::sim_fragment("street", 1, 40.0, 10.0);
  const KdTree tree(sim.target);
  const auto tn = estimate_normals(sim.target, tree);
  const auto tc = estimate_covariances(sim.target, tree);
  Eigen::Matrix4d start = Eigen::Matrix4d::Identity();
  start.topRightCorner<3, 1>() = Eigen::Vector3d(0.06, -0.04, 0.02);
  PvGicpOptions rigid;
  rigid.motion = PvGicpOptions::Motion::kRigid;
  for (const PvGicpOptions& o : {rigid, PvGicpOptions{}}) {
    const PvGicpResult own = pv_gicp(sim.recorded, sim.target, tn, start, o, &tc, &sim.times);
    const PvGicpResult shared = pv_gicp(sim.recorded, sim.target, tn, start, o, &tc, &sim.times, &tree);
    ASSERT_TRUE(own.gicp.T_target_source.allFinite());
    EXPECT_EQ(own.drifting, o.motion == PvGicpOptions::Motion::kLinear);
    EXPECT_EQ(shared.drifting, own.drifting);
    EXPECT_EQ(shared.target_points, own.target_points);
    EXPECT_EQ(shared.source_points, own.source_points);
    EXPECT_EQ(shared.voxels.voxels_planar, own.voxels.voxels_planar);
    EXPECT_LT(shared.target_points, sim.target.size() / 2) << "a subset of the tree's points is searched";
    const Eigen::Matrix4d D = shared.gicp.T_target_source.inverse() * own.gicp.T_target_source;
    const Eigen::Vector3d shift = D.topRightCorner<3, 1>();
    const double angle = Eigen::AngleAxisd(Eigen::Matrix3d(D.topLeftCorner<3, 3>())).angle();
    EXPECT_LT(shift.norm(), 1e-5);
    EXPECT_LT(angle, 1e-6);
    EXPECT_EQ(shared.gicp.correspondences, own.gicp.correspondences);
  }
}

// The RMS distance from the truth of a fragment's recorded points moved by T; its floor is that
// of the best rigid transform (from the truth).
class TruthRms {
 public:
  explicit TruthRms(const test::SimFragment& sim) : A_(3, sim.recorded.size()), B_(3, sim.truth.size()) {
    for (std::size_t i = 0; i < sim.truth.size(); ++i) {
      A_.col(static_cast<Eigen::Index>(i)) = sim.recorded[i].cast<double>();
      B_.col(static_cast<Eigen::Index>(i)) = sim.truth[i].cast<double>();
    }
  }
  double operator()(const Eigen::Matrix4d& T) const {
    return std::sqrt(((T.topLeftCorner<3, 3>() * A_).colwise() + T.topRightCorner<3, 1>() - B_).colwise().squaredNorm().mean());
  }
  double floor() const { return (*this)(Eigen::umeyama(A_, B_, false)); }

 private:
  Eigen::Matrix3Xd A_, B_;
};

// The simulator's drift over 20 s of street: the fragment's best rigid transform (from the
// truth) leaves a floor; the drifting fit's rigid summary comes closer to it than a rigid fit.
TEST(PvGicp, TheLinearMotionModelComesCloserToTheFloorThanARigidFit) {
  const test::SimFragment sim = test::sim_fragment("street", 1, 60.0, 20.0);
  KdTree tree(sim.target);
  const auto tn = estimate_normals(sim.target, tree);
  const TruthRms rms(sim);
  const double floor = rms.floor();
  PvGicpOptions rigid_opts;
  rigid_opts.motion = PvGicpOptions::Motion::kRigid;
  const PvGicpResult rigid = pv_gicp(sim.recorded, sim.target, tn, Eigen::Matrix4d::Identity(), rigid_opts, nullptr, &sim.times);
  const PvGicpResult linear = pv_gicp(sim.recorded, sim.target, tn, Eigen::Matrix4d::Identity(), {}, nullptr, &sim.times);
  EXPECT_FALSE(rigid.drifting);
  ASSERT_TRUE(linear.drifting) << linear.motion_note;
  EXPECT_NEAR(linear.half_duration_s, 10.0, 0.1);
  const double e_rigid = rms(rigid.gicp.T_target_source) - floor, e_linear = rms(linear.gicp.T_target_source) - floor;
  std::printf("floor %.2f mm, above it: rigid %.2f mm, linear %.2f mm\n", 1e3 * floor, 1e3 * e_rigid, 1e3 * e_linear);
  EXPECT_GT(floor, 0.005) << "the drift must vary within the fragment for this test to mean anything";
  EXPECT_LT(e_linear, e_rigid);
  EXPECT_LT(e_linear, 0.002);
  // Without times the model falls back to rigid.
  EXPECT_FALSE(pv_gicp(sim.recorded, sim.target, tn, Eigen::Matrix4d::Identity()).drifting);
}

// What a fit derives from the source alone, kept in `prepared` by the first call, gives a later
// call on the same source the same fit (a stop's refits share it); other settings make it again.
TEST(PvGicp, APreparedSourceGivesTheSameFitAsOneMadeAnew) {
  const test::SimFragment sim = test::sim_fragment("street", 1, 60.0, 6.0);
  KdTree tree(sim.target);
  const auto tn = estimate_normals(sim.target, tree);
  PvGicpOptions cubic;
  cubic.drift_order = 3;
  cubic.max_drift_span_s = 60.0;
  std::shared_ptr<PvGicpPrepared> prepared;
  const PvGicpResult first = pv_gicp(sim.recorded, sim.target, tn, Eigen::Matrix4d::Identity(), {}, nullptr, &sim.times, nullptr, nullptr, &prepared);
  ASSERT_TRUE(prepared) << "the first call keeps what it made";
  const PvGicpPrepared* made = prepared.get();
  const PvGicpResult again = pv_gicp(sim.recorded, sim.target, tn, Eigen::Matrix4d::Identity(), cubic, nullptr, &sim.times, nullptr, nullptr, &prepared);
  EXPECT_EQ(prepared.get(), made) << "the same source and settings: reused";
  const PvGicpResult anew = pv_gicp(sim.recorded, sim.target, tn, Eigen::Matrix4d::Identity(), cubic, nullptr, &sim.times);
  ASSERT_TRUE(again.drifting && anew.drifting) << anew.motion_note;
  EXPECT_EQ(again.drift_order, 3);
  EXPECT_TRUE(again.gicp.T_target_source == anew.gicp.T_target_source) << "reused, the fit must be the one made anew";
  EXPECT_EQ(again.gicp.iterations, anew.gicp.iterations);
  EXPECT_EQ(again.source_points, anew.source_points);
  EXPECT_FALSE(first.gicp.T_target_source == again.gicp.T_target_source) << "a cubic differs from the straight drift";
  // Another working resolution, or another source: made again.
  PvGicpOptions coarser = cubic;
  coarser.source_voxel_m = 0.08;
  const PvGicpResult other = pv_gicp(sim.recorded, sim.target, tn, Eigen::Matrix4d::Identity(), coarser, nullptr, &sim.times, nullptr, nullptr, &prepared);
  EXPECT_NE(prepared.get(), made);
  const PvGicpResult other_anew = pv_gicp(sim.recorded, sim.target, tn, Eigen::Matrix4d::Identity(), coarser, nullptr, &sim.times);
  EXPECT_TRUE(other.gicp.T_target_source == other_anew.gicp.T_target_source);
  std::vector<Eigen::Vector3f> fewer(sim.recorded.begin() + 1, sim.recorded.end());
  std::vector<double> fewer_times(sim.times.begin() + 1, sim.times.end());
  made = prepared.get();
  pv_gicp(fewer, sim.target, tn, Eigen::Matrix4d::Identity(), coarser, nullptr, &fewer_times, nullptr, nullptr, &prepared);
  EXPECT_NE(prepared.get(), made);
}

// A fit over more than one fragment's points (a stop's refit with its neighbours' seconds) is
// summarised for one of them: the rigid summary over [summary_from_s, summary_to_s) is the best
// transform for the points recorded then, where the summary over all of them is not.
TEST(PvGicp, TheRigidSummaryOfATimeSpanIsTheTransformForThePointsRecordedThen) {
  const test::SimFragment sim = test::sim_fragment("street", 1, 60.0, 20.0);
  KdTree tree(sim.target);
  const auto tn = estimate_normals(sim.target, tree);
  const double t0 = *std::min_element(sim.times.begin(), sim.times.end());
  const double cut = t0 + 12.0;
  test::SimFragment part;
  for (std::size_t i = 0; i < sim.times.size(); ++i)
    if (sim.times[i] < cut) {
      part.recorded.push_back(sim.recorded[i]);
      part.truth.push_back(sim.truth[i]);
    }
  ASSERT_GT(part.recorded.size(), sim.recorded.size() / 3);
  const TruthRms rms(part);
  const double floor = rms.floor();
  PvGicpOptions whole;
  whole.drift_order = 3;
  whole.max_drift_span_s = 60.0;
  PvGicpOptions windowed = whole;
  windowed.summary_from_s = t0 - 1.0;
  windowed.summary_to_s = cut;
  const PvGicpResult a = pv_gicp(sim.recorded, sim.target, tn, Eigen::Matrix4d::Identity(), whole, nullptr, &sim.times);
  const PvGicpResult b = pv_gicp(sim.recorded, sim.target, tn, Eigen::Matrix4d::Identity(), windowed, nullptr, &sim.times);
  ASSERT_TRUE(a.drifting && b.drifting) << a.motion_note << " / " << b.motion_note;
  EXPECT_NEAR(b.half_duration_s, 10.0, 0.1) << "the fit spans every point; only its summary is windowed";
  const double above_whole = rms(a.gicp.T_target_source) - floor, above_window = rms(b.gicp.T_target_source) - floor;
  std::printf("the first 12 s: floor %.2f mm, above it: summary over all 20 s %.2f mm, over the 12 s %.2f mm\n", 1e3 * floor,
              1e3 * above_whole, 1e3 * above_window);
  EXPECT_GT(floor, 0.003) << "the drift must vary within the part for this test to mean anything";
  EXPECT_LT(above_window, 0.5 * above_whole);
  EXPECT_LT(above_window, 0.0015);
}

// A simulated fragment fitted from identity with options a and with b (the defaults), and how
// far each fit lands above the fragment's floor (the best rigid transform, from the truth).
struct TwoFits {
  PvGicpResult a, b;
  double floor = 0.0, above_a = 0.0, above_b = 0.0;
};
TwoFits fit_twice(const test::SimFragment& sim, const PvGicpOptions& a, const PvGicpOptions& b = {}) {
  KdTree tree(sim.target);
  const auto tn = estimate_normals(sim.target, tree);
  const TruthRms rms(sim);
  TwoFits f;
  f.floor = rms.floor();
  f.a = pv_gicp(sim.recorded, sim.target, tn, Eigen::Matrix4d::Identity(), a, nullptr, &sim.times);
  f.b = pv_gicp(sim.recorded, sim.target, tn, Eigen::Matrix4d::Identity(), b, nullptr, &sim.times);
  f.above_a = rms(f.a.gicp.T_target_source) - f.floor;
  f.above_b = rms(f.b.gicp.T_target_source) - f.floor;
  return f;
}

// Held along the street only by window reveals and edges, a drifting fragment's fit is off along
// it by millimetres (and its drift rate with it); the poles both clouds see say by how much, at
// the times they were passed. With them the fit comes to its floor (the best rigid transform,
// from the truth); the report says what they did.
TEST(PvGicp, ThePolesBringADriftingFragmentToItsFloor) {
  for (const double t_from : {0.0, 120.0}) {
    const test::SimFragment sim = test::sim_fragment("street", 1, t_from, 10.0);
    PvGicpOptions without;
    without.poles = false;
    const TwoFits fits = fit_twice(sim, without);
    const PvGicpResult &plain = fits.a, &poles = fits.b;
    const double floor = fits.floor, e_plain = fits.above_a, e_poles = fits.above_b;
    std::printf("[%.0f, %.0f) s: floor %.2f mm, above it: without poles %.2f mm, with %zu poles %.2f mm (%s)\n", t_from, t_from + 10.0,
                1e3 * floor, 1e3 * e_plain, poles.poles.size(), 1e3 * e_poles, poles.pole_note.c_str());
    ASSERT_TRUE(poles.drifting) << poles.motion_note;
    EXPECT_TRUE(plain.poles.empty());
    EXPECT_GE(poles.poles.size(), 3u);
    EXPECT_TRUE(poles.pole_applied) << poles.pole_note;
    EXPECT_GT(poles.pole_coverage, 0.5);
    EXPECT_GT(e_plain, 0.0008) << "a fragment the poles have something to say about";
    EXPECT_LT(e_poles, 0.5 * e_plain);
    EXPECT_LT(e_poles, 0.0005);
  }
}

// Over 20 s the drift may bend (street seeds 4 and 9 have such fragments): here street seed 1
// [100, 120) s, recorded 100 mm further along the street at its ends than in its middle (a
// parabola in time), which the planes barely see. Its 6 poles are seen over 12 s, 4 of them
// near the bend's bottom, so their median scatter about a line stays under max_pole_spread_m
// and the lines move the fit; about parabolas they scatter far less, and the pose bends by them.
TEST(PvGicp, ThePolesBendADriftThatBendsWithinTheFragment) {
  test::SimFragment sim = test::sim_fragment("street", 1, 100.0, 20.0);
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& p : sim.truth) mean += p.head<2>().cast<double>();
  mean /= static_cast<double>(sim.truth.size());
  Eigen::Matrix2d scatter = Eigen::Matrix2d::Zero();
  for (const auto& p : sim.truth) scatter += (p.head<2>().cast<double>() - mean) * (p.head<2>().cast<double>() - mean).transpose();
  const Eigen::Vector2d along = Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(scatter).eigenvectors().col(1);
  const auto [t0, t1] = std::minmax_element(sim.times.begin(), sim.times.end());
  const double mid = 0.5 * (*t0 + *t1), half = 0.5 * (*t1 - *t0);
  for (std::size_t i = 0; i < sim.recorded.size(); ++i) {
    const double tau = (sim.times[i] - mid) / half;
    sim.recorded[i].head<2>() += (0.1 * tau * tau * along).cast<float>();
  }
  PvGicpOptions lines;
  lines.pole_curve = false;
  const TwoFits fits = fit_twice(sim, lines);
  const PvGicpResult &straight = fits.a, &bent = fits.b;
  const double floor = fits.floor, e_straight = fits.above_a, e_bent = fits.above_b;
  std::printf("floor %.2f mm, above it: lines %.2f mm (%s), parabolas %.2f mm (%s)\n", 1e3 * floor, 1e3 * e_straight,
              straight.pole_note.c_str(), 1e3 * e_bent, bent.pole_note.c_str());
  ASSERT_TRUE(straight.drifting && bent.drifting) << straight.motion_note;
  EXPECT_EQ(straight.pole_curve_m_per_s2, 0.0);
  EXPECT_EQ(straight.pole_across_curve_m_per_s2, 0.0);
  ASSERT_TRUE(bent.pole_applied) << bent.pole_note;
  EXPECT_NE(bent.pole_note.find("bent"), std::string::npos) << bent.pole_note;
  // 100 mm at tau = +-1 over 10 s: 1 mm/s^2 along the street, of which the fit's planes see a
  // little; the rest is the poles' (whichever way the fit's weakest direction points).
  const double imposed = 0.1 / (half * half), curve = std::hypot(bent.pole_curve_m_per_s2, bent.pole_across_curve_m_per_s2);
  EXPECT_GT(curve, 0.5 * imposed);
  EXPECT_LT(curve, 1.1 * imposed);
  EXPECT_GT(e_straight, 0.003) << "a fragment a line cannot follow";
  EXPECT_LT(e_bent, 0.25 * e_straight);
}

// A scanner standing for 19 s in a street corner while its pose drifts: the same spots are
// recorded once a second, each time displaced by the drift of that second. One point per voxel
// merges a spot's recordings at their mean time and hides the drift; cut per 2 s slice, the
// drifting fit follows it.
TEST(PvGicp, TimeSlicesLetTheDriftingFitFollowTheDriftAcrossAStop) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(0.0f, 10.0f), h(0.0f, 6.0f);
  std::normal_distribution<float> noise(0.0f, 0.002f);
  auto spot = [&](int i) -> Eigen::Vector3f {  // ground, a facade, a cross facade
    switch (i % 3) {
      case 0: return {u(rng), u(rng), noise(rng)};
      case 1: return {u(rng), 8.0f + noise(rng), h(rng)};
      default: return {9.0f + noise(rng), 0.8f * u(rng), h(rng)};
    }
  };
  std::vector<Eigen::Vector3f> target, spots;
  for (int i = 0; i < 90000; ++i) target.push_back(spot(i));
  for (int i = 0; i < 6000; ++i) spots.push_back(spot(i));
  KdTree tree(target);
  const auto tn = estimate_normals(target, tree);
  DriftingPose truth;  // recorded -> true at tau = (t - 9.5) / 9.5
  truth.centre = Eigen::Vector3d(5, 5, 2);
  truth.rate << 0.0002, -0.0001, 0.0004, 0.004, -0.006, 0.002;
  std::vector<Eigen::Vector3f> recorded;
  std::vector<double> times;
  for (int k = 0; k < 20; ++k) {
    const double t = 1000.0 + k, tau = (t - 1009.5) / 9.5;
    const Eigen::Matrix4d inv = truth.at(tau).inverse();
    for (const auto& p : spots) {
      recorded.push_back((inv * p.cast<double>().homogeneous()).head<3>().cast<float>());
      times.push_back(t);
    }
  }
  auto end_error = [&](const PvGicpResult& r) {  // worst over the spots at the two ends, m
    double worst = 0;
    for (double t : {1000.0, 1019.0}) {
      const double tau_fit = (t - r.t_mid) / r.half_duration_s, tau_true = (t - 1009.5) / 9.5;
      for (std::size_t i = 0; i < spots.size(); i += 50) {
        const Eigen::Vector4d p = (truth.at(tau_true).inverse() * spots[i].cast<double>().homogeneous());
        worst = std::max(worst, ((r.drift.at(tau_fit) * p).head<3>() - spots[i].cast<double>()).norm());
      }
    }
    return worst;
  };
  PvGicpOptions merged;
  merged.drift_time_slice_s = 0.0;
  const PvGicpResult one = pv_gicp(recorded, target, tn, Eigen::Matrix4d::Identity(), merged, nullptr, &times);
  const PvGicpResult sliced = pv_gicp(recorded, target, tn, Eigen::Matrix4d::Identity(), {}, nullptr, &times);
  ASSERT_TRUE(one.drifting && sliced.drifting) << one.motion_note << sliced.motion_note;
  std::printf("worst error at the ends: one point per voxel %.2f mm, 2 s slices %.2f mm\n", 1e3 * end_error(one),
              1e3 * end_error(sliced));
  // The drift moves the ends by about 8 mm; sliced, the fit follows it to within 2 mm, and at
  // least half again better than one point per voxel.
  EXPECT_LT(end_error(sliced), 0.002);
  EXPECT_LT(end_error(sliced), 0.6 * end_error(one));
  // Negative times (adjusted GPS time before 2011) slice the same way.
  std::vector<double> before_2011(times);
  for (auto& t : before_2011) t -= 1e6;
  const PvGicpResult neg = pv_gicp(recorded, target, tn, Eigen::Matrix4d::Identity(), {}, nullptr, &before_2011);
  ASSERT_TRUE(neg.drifting);
  EXPECT_NEAR(neg.t_mid, sliced.t_mid - 1e6, 1e-6);
  EXPECT_LT((neg.gicp.T_target_source - sliced.gicp.T_target_source).norm(), 1e-9);
}


// A 10 s street fragment (its true positions as the source, so the truth is identity), its
// target's normals, and two starts 7-9 cm and about 0.1 degrees off, on either side.
struct TwoStarts {
  test::SimFragment sim;
  std::vector<Eigen::Vector3f> target_normals;
  Eigen::Matrix4d a, b;
};
TwoStarts two_starts() {
  TwoStarts s{test::sim_fragment("street", 1, 5.0, 10.0), {}, {}, {}};
  KdTree tree(s.sim.target);
  s.target_normals = estimate_normals(s.sim.target, tree);
  auto start = [](double deg, const Eigen::Vector3d& t) {
    Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
    T.topLeftCorner<3, 3>() = Eigen::AngleAxisd(deg * M_PI / 180.0, Eigen::Vector3d(0.1, -0.2, 1.0).normalized()).toRotationMatrix();
    T.topRightCorner<3, 1>() = t;
    return T;
  };
  s.a = start(0.1, {0.06, -0.04, 0.02});
  s.b = start(-0.12, {-0.05, 0.07, -0.03});
  return s;
}

// Started from two poses some centimetres apart (as from the georeference and from a
// drive-level coarse prior), the planar voxels are chosen where each start puts the fragment:
// points cross voxel boundaries and voxels flip. Chosen again where the rigid fit put it, the
// two fits work on (nearly) the same voxels and end at the same pose.
TEST(PvGicp, VoxelsChosenAgainAtTheFittedPoseMakeTheResultIndependentOfTheStart) {
  const TwoStarts setup = two_starts();
  const test::SimFragment& sim = setup.sim;
  const auto& tn = setup.target_normals;
  const Eigen::Matrix4d &a = setup.a, &b = setup.b;
  auto off_truth = [](const PvGicpResult& r) { return r.gicp.T_target_source.topRightCorner<3, 1>().norm(); };  // truth: identity
  // The fits themselves: the pole correction after them (which moves both to where the
  // reference's poles are, about a millimetre from the truth here) is tested on its own.
  PvGicpOptions again;
  again.poles = false;
  const PvGicpResult ra = pv_gicp(sim.truth, sim.target, tn, a, again, nullptr, &sim.times);
  const PvGicpResult rb = pv_gicp(sim.truth, sim.target, tn, b, again, nullptr, &sim.times);
  PvGicpOptions once = again;
  once.reselect_at_fit = false;
  const PvGicpResult rb_once = pv_gicp(sim.truth, sim.target, tn, b, once, nullptr, &sim.times);
  std::printf("off the truth: chosen again %.2f / %.2f mm (%zu / %zu points changed), chosen once %.2f mm\n", 1e3 * off_truth(ra),
              1e3 * off_truth(rb), ra.reselection_changed_points, rb.reselection_changed_points, 1e3 * off_truth(rb_once));
  EXPECT_GT(ra.reselection_changed_points, 1000u);
  EXPECT_GT(rb.reselection_changed_points, 1000u);
  EXPECT_EQ(rb_once.reselection_changed_points, 0u);
  EXPECT_EQ(rb_once.initial_selection_points, rb_once.source_points);
  EXPECT_LT((ra.gicp.T_target_source.topRightCorner<3, 1>() - rb.gicp.T_target_source.topRightCorner<3, 1>()).norm(), 0.0005);
  EXPECT_LT(off_truth(ra), 0.001);
  EXPECT_LT(off_truth(rb), 0.001);
  // The scene is one where the start matters: chosen once, start b settles millimetres away.
  EXPECT_GT(off_truth(rb_once), 0.002);
}

// Run to its fixed point (gicp.to_fixed_point), a fit no longer stops on the cost: each one
// ends where its Gauss-Newton steps lead, below the step tolerances, so two starts centimetres
// apart end at the same pose to a small fraction of a millimetre, the first fit, the one
// resumed on the voxels chosen again and the drifting one each on their step. (On this fragment
// the stops on the cost also end the two starts within 0.02 mm; on whole drives they leave a
// street fragment and its coarse-preset twin up to 3 mm apart, docs/BENCHMARKS.md "The fits creep".)
TEST(PvGicp, RunToItsFixedPointTheFitEndsAtTheSamePoseFromEitherStart) {
  const TwoStarts setup = two_starts();
  const test::SimFragment& sim = setup.sim;
  const auto& tn = setup.target_normals;
  const Eigen::Matrix4d &a = setup.a, &b = setup.b;
  auto apart = [](const PvGicpResult& x, const PvGicpResult& y) {
    return (x.gicp.T_target_source.topRightCorner<3, 1>() - y.gicp.T_target_source.topRightCorner<3, 1>()).norm();
  };
  PvGicpOptions fixed;
  fixed.gicp.to_fixed_point = true;
  const PvGicpResult fa = pv_gicp(sim.truth, sim.target, tn, a, fixed, nullptr, &sim.times);
  const PvGicpResult fb = pv_gicp(sim.truth, sim.target, tn, b, fixed, nullptr, &sim.times);
  const PvGicpResult ca = pv_gicp(sim.truth, sim.target, tn, a, {}, nullptr, &sim.times);
  std::printf("the two starts end %.4f mm apart at the fixed point (%d / %d iterations; start a with the stops on the cost: %d)\n",
              1e3 * apart(fa, fb), fa.gicp.iterations, fb.gicp.iterations, ca.gicp.iterations);
  ASSERT_TRUE(fa.drifting && fb.drifting) << fa.motion_note << fb.motion_note;
  EXPECT_EQ(fa.gicp.reason, "update below tolerance");
  EXPECT_EQ(fb.gicp.reason, "update below tolerance");
  EXPECT_LT(apart(fa, fb), 5e-5);
  EXPECT_GT(fa.gicp.iterations, ca.gicp.iterations);  // the stops on the cost end earlier
  // The fixed point is not the truth (identity): the reference's sampling biases it, here by
  // about 2 mm, while the stops on the cost end this fragment's creep 0.24 mm from the truth.
  EXPECT_LT((fa.gicp.T_target_source.topRightCorner<3, 1>().norm()), 0.003);
}

}  // namespace
}  // namespace sscreg::fine
