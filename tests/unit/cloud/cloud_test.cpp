#include <gtest/gtest.h>

#include <cmath>

#include "core/cloud/cloud.hpp"

namespace sscreg::cloud {
namespace {

// UTM magnitudes (DESIGN.md): x ~ 691000, y ~ 5334000.
const Eigen::Vector3d kUtm(691234.567, 5334123.456, 519.321);

Cloud utm_cloud() {
  Cloud c;
  c.origin = Eigen::Vector3d(691000.0, 5334000.0, 500.0);
  c.resize(0, kGpsTime | kIntensity);
  // A 1 mm lattice spread over 2 km: every point must keep its millimetre.
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Vector3d p = kUtm + Eigen::Vector3d(i * 1.001, -i * 0.999, i * 0.001);
    c.xyz.push_back((p - c.origin).cast<float>());
    c.gps_time.push_back(302400.0 + i * 1e-5);
    c.intensity.push_back(static_cast<std::uint16_t>(i));
  }
  return c;
}

TEST(Cloud, AbsoluteCoordinatesKeepMillimetresAtUtmMagnitudes) {
  const Cloud c = utm_cloud();
  ASSERT_TRUE(c.consistent());
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Vector3d expect = kUtm + Eigen::Vector3d(i * 1.001, -i * 0.999, i * 0.001);
    EXPECT_LT((c.absolute(static_cast<std::size_t>(i)) - expect).cwiseAbs().maxCoeff(), 1e-4) << i;
  }
  // A plain float would lose it: 5334123.456 as float is off by tens of centimetres.
  EXPECT_GT(std::abs(static_cast<double>(static_cast<float>(kUtm.y())) - kUtm.y()), 0.01);
}

TEST(Cloud, OneMillimetreStaysOneMillimetreThroughTransform) {
  Cloud c;
  c.origin = kUtm.array().round();
  c.resize(0, kNone);
  c.xyz.push_back((kUtm - c.origin).cast<float>());
  c.xyz.push_back((kUtm + Eigen::Vector3d(0.001, 0.0, 0.0) - c.origin).cast<float>());
  // A rigid transform at UTM magnitude: 30 deg about z around a far pivot plus a shift.
  Transform T = Transform::Identity();
  T.topLeftCorner<3, 3>() = Eigen::AngleAxisd(M_PI / 6, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.topRightCorner<3, 1>() = Eigen::Vector3d(120.25, -80.5, 3.0);
  Cloud moved = c;
  transform_cloud(moved, T);
  const Eigen::Vector3d a = moved.absolute(0), b = moved.absolute(1);
  EXPECT_NEAR((b - a).norm(), 0.001, 1e-5);
  const Eigen::Vector3d expect_a = T.topLeftCorner<3, 3>() * kUtm + T.topRightCorner<3, 1>();
  EXPECT_LT((a - expect_a).norm(), 1e-4);
  // And back.
  transform_cloud(moved, T.inverse());
  EXPECT_LT((moved.absolute(0) - kUtm).norm(), 1e-4);
  EXPECT_LT((moved.absolute(1) - kUtm - Eigen::Vector3d(0.001, 0, 0)).norm(), 1e-4);
}

TEST(Cloud, RebaseAndAppendKeepAbsolutePositions) {
  Cloud a = utm_cloud();
  Cloud b = utm_cloud();
  b.rebase(b.origin + Eigen::Vector3d(800.0, -300.0, 10.0));
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_LT((a.absolute(i) - b.absolute(i)).norm(), 1e-4);
  Cloud all = a;
  all.append(b);  // different origins: re-expressed point by point
  ASSERT_EQ(all.size(), 2000u);
  ASSERT_TRUE(all.consistent());
  EXPECT_LT((all.absolute(1500) - a.absolute(500)).norm(), 1e-4);
  EXPECT_EQ(all.gps_time[1500], a.gps_time[500]);
  EXPECT_EQ(all.intensity[1500], 500);
  Cloud same = a;
  same.append(a);  // same origin and layout: bulk path
  ASSERT_TRUE(same.consistent());
  EXPECT_EQ(same.xyz[1999], a.xyz[999]);
}

TEST(Cloud, ResizeDeclaresAttributes) {
  Cloud c;
  c.extra_bytes_per_point = 3;
  c.scalar_names = {"a", "b"};
  c.resize(5, kGpsTime | kRgb | kExtraBytes | kScalars);
  EXPECT_TRUE(c.consistent());
  EXPECT_EQ(c.rgb.size(), 5u);
  EXPECT_EQ(c.extra_bytes.size(), 15u);
  EXPECT_EQ(c.scalars.size(), 2u);
  EXPECT_TRUE(c.intensity.empty());
  c.resize(2, kGpsTime);
  EXPECT_TRUE(c.consistent());
  EXPECT_TRUE(c.rgb.empty());
  EXPECT_EQ(c.extra_bytes_per_point, 0);
  c.intensity.push_back(1);  // present but not declared
  EXPECT_FALSE(c.consistent());
  EXPECT_EQ(attr_names(kGpsTime | kRgb), (std::vector<std::string>{"gps_time", "rgb"}));
}

TEST(Cloud, BoundsAndRowMajor) {
  const Cloud c = utm_cloud();
  const Box b = c.bounds();
  EXPECT_NEAR(b.min.x(), kUtm.x(), 1e-4);
  EXPECT_NEAR(b.max.y(), kUtm.y(), 1e-4);
  Transform T = Transform::Identity();
  T(0, 3) = 5.0;
  T(1, 0) = 0.5;
  const auto m = to_row_major(T);
  EXPECT_EQ(m[3], 5.0);
  EXPECT_EQ(m[4], 0.5);
  EXPECT_EQ(from_row_major(m), T);
  EXPECT_EQ(origin_for(b), Eigen::Vector3d(std::round(b.center().x()), std::round(b.center().y()), std::round(b.center().z())));
}

TEST(Cloud, LocalAndAbsoluteTransformsDescribeTheSameMotion) {
  Transform T = Transform::Identity();
  T.topLeftCorner<3, 3>() = Eigen::AngleAxisd(0.2, Eigen::Vector3d(0.1, 0.2, 1.0).normalized()).toRotationMatrix();
  T.topRightCorner<3, 1>() = Eigen::Vector3d(0.3, -0.2, 0.05);
  const Eigen::Vector3d o = kUtm.array().round();
  const Transform A = local_to_absolute(T, o);
  const Eigen::Vector3d local(12.5, -3.25, 1.0);
  const Eigen::Vector3d moved_local = (T * local.homogeneous()).head<3>();
  EXPECT_LT(((A * (o + local).homogeneous()).head<3>() - (o + moved_local)).norm(), 1e-6);
  EXPECT_LT((absolute_to_local(A, o) - T).cwiseAbs().maxCoeff(), 1e-9);
}

}  // namespace
}  // namespace sscreg::cloud
