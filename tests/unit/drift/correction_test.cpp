#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "core/drift/correction.hpp"

namespace sscreg::drift {
namespace {

// A correction that rotates by `mrad` about the vertical through `c` and shifts by `t`.
Eigen::Matrix4d about(const Eigen::Vector3d& c, double mrad, const Eigen::Vector3d& t) {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  const Eigen::Matrix3d R = Eigen::AngleAxisd(mrad * 1e-3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.topLeftCorner<3, 3>() = R;
  T.topRightCorner<3, 1>() = c - R * c + t;
  return T;
}

Eigen::Vector3d apply(const Eigen::Matrix4d& T, const Eigen::Vector3d& p) { return T.topLeftCorner<3, 3>() * p + T.topRightCorner<3, 1>(); }

TEST(Correction, InterpolatesInALocalFrameAtUtmMagnitudes) {
  const Eigen::Vector3d c(691000.0, 5334000.0, 520.0);  // UTM
  const Eigen::Matrix4d A = about(c, 2.0, {0.02, 0, 0}), B = about(c, -2.0, {0.04, 0.01, 0});
  // Halfway, a point at c moves by the mean shift (the rotations cancel about c).
  const Eigen::Vector3d expect = c + Eigen::Vector3d(0.03, 0.005, 0);
  const Correction corr({0.0, 10.0}, {10.0, 20.0}, {A, B}, c + Eigen::Vector3d(100, -50, 0), ApplyMode::kSmooth);
  const Eigen::Matrix4d mid = cloud::local_to_absolute(corr.local_at(10.0), c + Eigen::Vector3d(100, -50, 0));
  // Rigid interpolation in a frame 112 m away: second order, |c - frame| (dtheta)^2 / 8 = 0.2 mm
  // for this (large) 4 mrad difference.
  EXPECT_LT((apply(mid, c) - expect).norm(), 5e-4);
  // The same blend of the absolute matrices is far off: why the frame matters.
  const Eigen::Matrix4d naive = interpolate(A, B, 0.5);
  EXPECT_GT((apply(naive, c) - expect).norm(), 0.5);
}

TEST(Correction, PiecewiseHoldsAndSmoothInterpolatesBetweenCentres) {
  const Eigen::Vector3d o(5e5, 5e6, 0);
  Eigen::Matrix4d A = Eigen::Matrix4d::Identity(), B = Eigen::Matrix4d::Identity();
  A(0, 3) = 0.10;
  B(0, 3) = 0.30;
  const Correction pw({0, 10}, {10, 20}, {A, B}, o, ApplyMode::kPiecewise), sm({0, 10}, {10, 20}, {A, B}, o, ApplyMode::kSmooth);
  EXPECT_EQ(pw.fragment_of(9.99), 0u);
  EXPECT_EQ(pw.fragment_of(10.0), 1u);
  EXPECT_NEAR(pw.local_at(9.99)(0, 3), 0.10, 1e-9);
  EXPECT_NEAR(pw.local_at(10.0)(0, 3), 0.30, 1e-9);
  EXPECT_NEAR(sm.local_at(2.0)(0, 3), 0.10, 1e-9);  // before the first centre: held
  EXPECT_NEAR(sm.local_at(10.0)(0, 3), 0.20, 1e-9);  // halfway between centres 5 and 15
  EXPECT_NEAR(sm.local_at(12.5)(0, 3), 0.25, 1e-9);
  EXPECT_NEAR(sm.local_at(19.0)(0, 3), 0.30, 1e-9);
  // A batch in another local frame is corrected in double precision.
  cloud::Cloud b;
  b.origin = o + Eigen::Vector3d(30, 40, 5);
  b.resize(2, cloud::kGpsTime);
  b.xyz[0] = Eigen::Vector3f(1, 2, 3);
  b.xyz[1] = Eigen::Vector3f(1, 2, 3);
  b.gps_time[0] = 5.0;
  b.gps_time[1] = 10.0;
  sm.apply(b);
  EXPECT_NEAR(b.xyz[0].x(), 1.10, 1e-5);
  EXPECT_NEAR(b.xyz[1].x(), 1.20, 1e-5);
  EXPECT_NEAR(b.xyz[1].y(), 2.0, 1e-5);
}

TEST(Correction, DriftFollowsEachFragmentsPoseInTimeAndBlendsItWithTheNeighboursAtTheJoins) {
  const Eigen::Vector3d o(5e5, 5e6, 0);
  const std::vector<Eigen::Matrix4d> rigid(2, Eigen::Matrix4d::Identity());
  // Fragment 0 drifts at 1 cm/s along x, fragment 1 at -2 cm/s from 0.12 m at its start: they
  // meet 2 cm apart at t = 10 (two independent fits never meet exactly).
  auto pose = [](std::size_t k, double t) -> std::optional<Eigen::Matrix4d> {
    Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
    T(0, 3) = k == 0 ? 0.01 * t : 0.12 - 0.02 * (t - 10.0);
    return T;
  };
  const Correction d({0, 10}, {10, 20}, rigid, o, ApplyMode::kDrift, pose, 1.0);
  EXPECT_NEAR(d.local_at(4.0)(0, 3), 0.04, 1e-12) << "inside a fragment: its own pose at the time";
  EXPECT_NEAR(d.local_at(15.0)(0, 3), 0.02, 1e-12);
  EXPECT_NEAR(d.local_at(8.9)(0, 3), 0.089, 1e-12) << "more than blend_s from the join: its own";
  // At the join both sides give the mean of the two poses there: no step.
  const double left = d.local_at(std::nextafter(10.0, 0.0))(0, 3), right = d.local_at(10.0)(0, 3);
  EXPECT_NEAR(left, 0.11, 1e-9);
  EXPECT_NEAR(right, 0.11, 1e-9);
  // Half a second before the join: 3/4 its own (0.095), 1/4 the neighbour's (0.13).
  EXPECT_NEAR(d.local_at(9.5)(0, 3), 0.75 * 0.095 + 0.25 * 0.13, 1e-9);
  EXPECT_NEAR(d.local_at(11.0)(0, 3), 0.10, 1e-12) << "blend_s after the join: its own again";
  // Without a pose in time it is the smooth correction; so is a fragment without one (rigid),
  // blended at its join with its neighbour's pose.
  Eigen::Matrix4d A = Eigen::Matrix4d::Identity(), B = Eigen::Matrix4d::Identity();
  A(0, 3) = 0.10;
  B(0, 3) = 0.30;
  const Correction fallback({0, 10}, {10, 20}, {A, B}, o, ApplyMode::kDrift);
  EXPECT_NEAR(fallback.local_at(12.5)(0, 3), 0.25, 1e-9);
  auto first_only = [&](std::size_t k, double t) { return k == 0 ? pose(k, t) : std::nullopt; };
  const Correction mixed({0, 10}, {10, 20}, {A, B}, o, ApplyMode::kDrift, first_only, 1.0);
  EXPECT_NEAR(mixed.local_at(4.0)(0, 3), 0.04, 1e-9);
  EXPECT_NEAR(mixed.local_at(12.5)(0, 3), 0.25, 1e-9) << "fragment 1: between the centres";
  EXPECT_NEAR(mixed.local_at(10.0)(0, 3), 0.5 * 0.10 + 0.5 * 0.20, 1e-9) << "at the join: fragment 0's 0.10, the smooth 0.20";
  // Across a hole (a recording gap: fragment 0's points end at 8 s, fragment 1 begins at 10 s)
  // nothing is blended: each side keeps its own pose up to its end.
  const Correction holed({0, 10}, {8, 20}, rigid, o, ApplyMode::kDrift, pose, 1.0);
  EXPECT_NEAR(holed.local_at(7.9)(0, 3), 0.079, 1e-12);
  EXPECT_NEAR(holed.local_at(10.0)(0, 3), 0.12, 1e-12);
  EXPECT_NEAR(holed.point_transform(10.2)(0, 3), 0.116, 1e-9);
  EXPECT_NEAR(d.local_at(10.2)(0, 3), 0.6 * 0.116 + 0.4 * 0.102, 1e-9) << "where they meet, blended";
  EXPECT_EQ(apply_mode_from("drift"), ApplyMode::kDrift);
  EXPECT_STREQ(apply_mode_name(ApplyMode::kPiecewise), "piecewise");
  EXPECT_FALSE(apply_mode_from("smoothed").has_value());
}

}  // namespace
}  // namespace sscreg::drift

#include "core/drift/drift_analysis.hpp"

namespace sscreg::drift {
namespace {

TEST(Correction, EveryPointIsCorrectedByTheSampledPosesWithinMicrometres) {
  // Drifting fragments (shift, turn and a bend in time), a rigid one between them, joins
  // blended over 2 s; points 93 m from the frame. point_transform reads the poses off samples
  // every 10 ms: it must agree with local_at everywhere and keep piecewise's steps exactly.
  // Where it differs most is a corner of a blend between two samples, by up to a quarter of the
  // blend's rate times a step: here the fits meet up to 10 cm apart at the joins (17 um); the
  // pipeline's meet within millimetres (docs/BENCHMARKS.md: under a micrometre on street seed 1).
  const Eigen::Vector3d o(5e5, 5e6, 0);
  auto pose = [&](std::size_t k, double t) -> std::optional<Eigen::Matrix4d> {
    if (k == 1) return std::nullopt;
    const double u = t - 10.0 * static_cast<double>(k);
    return about(Eigen::Vector3d(30, 40, 0), 0.05 * u + 0.002 * u * u, Eigen::Vector3d(0.004 * u, -0.003 * u * u, 0.001 * u));
  };
  const Eigen::Vector3d c0 = o + Eigen::Vector3d(20, 10, 0);  // absolute transforms turning about the data
  const std::vector<Eigen::Matrix4d> rigid = {about(c0, 0.2, {0.01, 0, 0}), about(c0, -0.1, {0.03, 0.02, 0}),
                                              about(c0, 0.4, {-0.02, 0.01, 0.005})};
  const std::vector<double> begin = {0, 10, 23.456}, end = {10, 23.456, 40};
  const Eigen::Vector3d p(70, -60, 12);  // 93 m from the frame
  for (const ApplyMode mode : {ApplyMode::kDrift, ApplyMode::kSmooth, ApplyMode::kPiecewise}) {
    SCOPED_TRACE(apply_mode_name(mode));
    const Correction c(begin, end, rigid, o, mode, pose, 2.0);
    double worst = 0.0;
    for (double t = -1.0; t < 41.0; t += 0.0037) {
      const Eigen::Matrix<double, 3, 4> fast = c.point_transform(t);
      const Eigen::Matrix4d exact = c.local_at(t);
      const double e = (fast.leftCols<3>() * p + fast.col(3) - apply(exact, p)).norm();
      worst = std::max(worst, e);
    }
    EXPECT_LT(worst, 2e-5);
    if (mode == ApplyMode::kPiecewise) {  // exactly local_at: the step at a join stays a step
      const double before = std::nextafter(10.0, 0.0);
      EXPECT_EQ((c.point_transform(before) - c.local_at(before).topRows<3>()).norm(), 0.0);
      EXPECT_EQ((c.point_transform(10.0) - c.local_at(10.0).topRows<3>()).norm(), 0.0);
      EXPECT_GT((c.point_transform(10.0) - c.point_transform(before)).norm(), 1e-3);
    }
  }
}

TEST(DriftAnalysis, AnglesAndCentroidShiftsDoNotDependOnTheOrigin) {
  EXPECT_LT((rotation_angles_deg(Eigen::Matrix3d::Identity())).norm(), 1e-12);
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(0.3 * M_PI / 180, Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(-0.2 * M_PI / 180, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(0.1 * M_PI / 180, Eigen::Vector3d::UnitX()))
                                .toRotationMatrix();
  const Eigen::Vector3d a = rotation_angles_deg(R);
  EXPECT_NEAR(a.x(), 0.1, 1e-9);
  EXPECT_NEAR(a.y(), -0.2, 1e-9);
  EXPECT_NEAR(a.z(), 0.3, 1e-9);
  // Two fragments: the second rotated about its own centroid and shifted by (0.02, -0.01, 0.005).
  const Eigen::Vector3d c1(40, 10, 2);
  for (const Eigen::Vector3d& o : {Eigen::Vector3d(5e5, 5e6, 0), Eigen::Vector3d(5e5 + 300, 5e6 - 200, 10)}) {
    const Eigen::Vector3d c_local = Eigen::Vector3d(5e5, 5e6, 0) + c1 - o;
    Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
    T.topLeftCorner<3, 3>() = R;
    T.topRightCorner<3, 1>() = c_local - R * c_local + Eigen::Vector3d(0.02, -0.01, 0.005);
    std::vector<FragmentPose> f = {{0, 10, 50, Eigen::Vector3d(1, 2, 3), Eigen::Matrix4d::Identity(), false},
                                   {10, 20, 40, c_local, T, true}};
    const auto j = analyse(f, o);
    const auto& r = j["rows"][1];
    EXPECT_NEAR(r["tx_m"].get<double>(), 0.02, 1e-9);
    EXPECT_NEAR(r["ty_m"].get<double>(), -0.01, 1e-9);
    EXPECT_NEAR(r["rel_tz_m"].get<double>(), 0.005, 1e-9);
    EXPECT_NEAR(r["rz_deg"].get<double>(), 0.3, 1e-9);
    EXPECT_NEAR(r["distance_m"].get<double>(), 70.0, 1e-12);  // 50 + 40 / 2
    EXPECT_TRUE(r["failed"].get<bool>());
    EXPECT_NEAR(r["centroid"][0].get<double>(), 5e5 + 40, 1e-6);
  }
}

}  // namespace
}  // namespace sscreg::drift
