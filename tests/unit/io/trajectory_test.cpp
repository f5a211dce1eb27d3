#include <gtest/gtest.h>

#include <cmath>

#include "core/io/info.hpp"
#include "core/io/trajectory.hpp"
#include "tests/support/test_support.hpp"

namespace sscreg::io {
namespace {

constexpr double kDeg = M_PI / 180.0;

TEST(Sbet, ReadsTheRealTwoRecordSample) {
  SSCREG_REQUIRE_REAL_DATA();
  auto t = read_sbet(test::real_data("pdal_sbet/2-points.sbet"));
  ASSERT_TRUE(t.ok()) << t.status().to_string();
  ASSERT_EQ(t->poses.size(), 2u);
  EXPECT_TRUE(t->geographic);
  // README: t = 151631.0028 s, lat 32.54522 deg, lon -116.97818 deg, alt 107.7 m, 5 ms apart.
  EXPECT_NEAR(t->poses[0].time_s, 151631.0028, 1e-3);
  EXPECT_NEAR(t->poses[1].time_s - t->poses[0].time_s, 0.005, 1e-4);
  EXPECT_NEAR(t->poses[0].position.y() / kDeg, 32.54522, 1e-5);
  EXPECT_NEAR(t->poses[0].position.x() / kDeg, -116.97818, 1e-5);
  EXPECT_NEAR(t->poses[0].position.z(), 107.7, 0.05);
  auto any = read_trajectory(test::real_data("pdal_sbet/2-points.sbet"));
  ASSERT_TRUE(any.ok());
  project_to_utm(*any);
  EXPECT_FALSE(any->geographic);
  EXPECT_EQ(utm_zone(-116.97818 * kDeg), 11);
  // San Diego area, UTM 11N: easting ~ 500 km, northing ~ 3.6e6 m.
  EXPECT_NEAR(any->poses[0].position.x(), 502040.0, 300.0);
  EXPECT_NEAR(any->poses[0].position.y(), 3601000.0, 2000.0);
}

TEST(Sbet, InfoSummarisesATrajectoryAndNamesWhyOtherBinaryIsNeither) {
  SSCREG_REQUIRE_REAL_DATA();
  auto j = file_info(test::real_data("pdal_sbet/2-points.sbet"));
  ASSERT_TRUE(j.ok()) << j.status().to_string();
  EXPECT_EQ((*j)["format"], "SBET trajectory");
  EXPECT_EQ((*j)["poses"], 2);
  EXPECT_NEAR((*j)["gps_time"]["min"].get<double>(), 151631.0028, 1e-3);
  EXPECT_NEAR((*j)["latitude_deg"][0].get<double>(), 32.54522, 1e-5);
  EXPECT_NEAR((*j)["longitude_deg"][1].get<double>(), -116.97818, 1e-5);
  EXPECT_EQ((*j)["utm_zone"], 11);
  EXPECT_FALSE(j->contains("warning"));
  // Binary that is neither a point cloud nor an SBET: both reasons, with the SBET's offset.
  test::TempDir tmp;
  test::write_file(tmp.path("junk.bin"), std::string(1000, '\x01'));
  auto junk = file_info(tmp.path("junk.bin"));
  ASSERT_FALSE(junk.ok());
  EXPECT_NE(junk.status().message().find("unrecognised point cloud format"), std::string::npos) << junk.status().message();
  EXPECT_NE(junk.status().message().find("nor an SBET trajectory"), std::string::npos) << junk.status().message();
  EXPECT_NE(junk.status().message().find("truncated at byte 952"), std::string::npos) << junk.status().message();
}

TEST(Utm, KnownValues) {
  // On the central meridian easting is 500 km and northing is k0 times the meridian arc:
  // WGS84 meridian distance to 45 deg is 4,984,944.378 m.
  const Eigen::Vector2d cm = utm_forward(45.0 * kDeg, 9.0 * kDeg, 32);
  EXPECT_NEAR(cm.x(), 500000.0, 1e-6);
  EXPECT_NEAR(cm.y(), 0.9996 * 4984944.378, 0.01);
  // Symmetric about the central meridian; the equator maps to northing 0.
  const Eigen::Vector2d e = utm_forward(48.0 * kDeg, 11.5 * kDeg, 32), w = utm_forward(48.0 * kDeg, 6.5 * kDeg, 32);
  EXPECT_NEAR(e.x() - 500000.0, 500000.0 - w.x(), 1e-6);
  EXPECT_NEAR(e.y(), w.y(), 1e-6);
  EXPECT_NEAR(utm_forward(0.0, 3.0 * kDeg).y(), 0.0, 1e-6);
  EXPECT_EQ(utm_zone(11.58 * kDeg), 32);  // Munich
}

TEST(TrajectoryCsv, RoundTripAndInterpolation) {
  Trajectory t;
  for (int i = 0; i < 5; ++i) {
    Pose p;
    p.time_s = 302400.0 + i * 0.01;
    p.position = {691000.0 + i, 5334000.0 + 2 * i, 520.0};
    p.rpy = {0.01 * i, -0.02, 1.5};
    t.poses.push_back(p);
  }
  test::TempDir tmp;
  ASSERT_OK(write_trajectory_csv(tmp.path("t.csv"), t));
  auto back = read_trajectory(tmp.path("t.csv"));
  ASSERT_TRUE(back.ok()) << back.status().to_string();
  ASSERT_EQ(back->poses.size(), 5u);
  EXPECT_TRUE(back->has_attitude);
  EXPECT_NEAR(back->poses[3].position.y(), 5334006.0, 1e-4);
  EXPECT_NEAR(back->poses[3].rpy.x(), 0.03, 1e-6);
  const Eigen::Vector3d mid = back->position_at(302400.015);
  EXPECT_NEAR(mid.x(), 691001.5, 1e-4);
  EXPECT_NEAR(back->position_at(0.0).x(), 691000.0, 1e-9);  // clamped
  // Without attitude and with blanks.
  test::write_file(tmp.path("p.txt"), "1.0 10 20 30\n2.0 11 21 31\n");
  auto plain = read_trajectory_csv(tmp.path("p.txt"));
  ASSERT_TRUE(plain.ok());
  EXPECT_FALSE(plain->has_attitude);
  EXPECT_NEAR(plain->position_at(1.5).z(), 30.5, 1e-9);
}

}  // namespace
}  // namespace sscreg::io
