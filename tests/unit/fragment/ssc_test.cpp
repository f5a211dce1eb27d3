#include <gtest/gtest.h>

#include <random>

#include "core/fragment/ssc.hpp"
#include "core/sim/urban_drive.hpp"

namespace sscreg::fragment {
namespace {

using Points = std::vector<Eigen::Vector3f>;

void plane(Points& p, std::mt19937& rng, int n, Eigen::Vector3f origin, Eigen::Vector3f u, Eigen::Vector3f v) {
  std::uniform_real_distribution<float> r(0.0f, 1.0f);
  std::normal_distribution<float> noise(0.0f, 0.003f);
  const Eigen::Vector3f normal = u.cross(v).normalized();
  for (int i = 0; i < n; ++i) p.push_back(origin + r(rng) * u + r(rng) * v + noise(rng) * normal);
}

// A street along a rotated axis (the check must find it): ground, two long facades and,
// optionally, cross facades at side streets.
Points street(bool long_facades, bool cross_facades, double yaw) {
  std::mt19937 rng(1);
  Points p;
  plane(p, rng, 60000, {0, -8, 0}, {60, 0, 0}, {0, 16, 0});
  if (long_facades) {
    plane(p, rng, 30000, {0, -8, 0}, {60, 0, 0}, {0, 0, 15});
    plane(p, rng, 30000, {0, 8, 0}, {60, 0, 0}, {0, 0, 15});
  }
  if (cross_facades) {
    plane(p, rng, 8000, {18, 8, 0}, {0, 12, 0}, {0, 0, 15});   // side street faces, seen from the street
    plane(p, rng, 8000, {42, -20, 0}, {0, 12, 0}, {0, 0, 15});
  }
  const Eigen::Matrix3f R = Eigen::AngleAxisf(static_cast<float>(yaw), Eigen::Vector3f::UnitZ()).toRotationMatrix();
  for (auto& q : p) q = R * q;
  return p;
}

TEST(Ssc, AcceptsAStreetWithFacadesInBothDirections) {
  const SscResult r = semi_sphere_check(street(true, true, 0.6));
  EXPECT_TRUE(r.accepted) << r.reason;
  for (const auto& s : r.seeds) {
    EXPECT_TRUE(s.populated);
    EXPECT_LT(s.displacement, 0.25);
  }
  // The longest axis comes from a 2D PCA of the points: the side-street faces pull it ~5 deg.
  EXPECT_NEAR(std::remainder(r.yaw_rad - 0.6, M_PI), 0.0, 0.1) << "longest axis found";
  EXPECT_GT(r.iterations, 0);
  // The axis-band variant agrees.
  SscOptions band;
  band.axis_band = true;
  EXPECT_TRUE(semi_sphere_check(street(true, true, 0.6), band).accepted);
}

TEST(Ssc, RejectsARoadOnlyFragment) {
  const SscResult r = semi_sphere_check(street(false, false, 0.2));
  EXPECT_FALSE(r.accepted);
  EXPECT_NE(r.reason.find("under-populated"), std::string::npos) << r.reason;
  EXPECT_TRUE(r.seeds[4].populated) << "the ground is there";
  EXPECT_FALSE(r.seeds[0].populated);
  EXPECT_FALSE(r.seeds[2].populated);
}

TEST(Ssc, RejectsACorridorWithoutCrossFacades) {
  const SscResult r = semi_sphere_check(street(true, false, -1.0));
  EXPECT_FALSE(r.accepted);
  EXPECT_TRUE(r.seeds[2].populated && r.seeds[3].populated) << "both long facades";
  EXPECT_FALSE(r.seeds[0].populated || r.seeds[1].populated) << r.reason;
  EXPECT_NE(r.reason.find("+X"), std::string::npos);
  EXPECT_NEAR(std::remainder(r.yaw_rad + 1.0, M_PI), 0.0, 0.01) << "a symmetric corridor: PCA finds its axis";
}

TEST(Ssc, SimulatedBlocksPassAndTheParkFails) {
  auto cfg = sim::preset("park", 1);
  ASSERT_TRUE(cfg.ok());
  const sim::UrbanDrive d(*cfg);
  auto segment = [&](double x_from, double x_to) {
    // 10 m of the outbound leg, static surfaces only.
    std::vector<sim::SimPoint> pts;
    const Eigen::Matrix4d to_local = d.T_abs_local().inverse();
    std::size_t j0 = 0, j1 = 0;
    for (std::size_t j = 0; j < d.profile_count(); ++j) {
      const double x = d.pose_at(d.profile_time(j)).sensor.x();
      if (j0 == 0 && x >= x_from) j0 = j;
      if (x >= x_to) {
        j1 = j;
        break;
      }
    }
    d.scan_source(j0, j1, pts);
    Points p;
    for (const auto& s : pts)
      if (!sim::is_dynamic(s.label) && !sim::is_vegetation(s.label))
        p.push_back((to_local * s.true_abs.homogeneous()).head<3>().cast<float>());
    return p;
  };
  const double L = cfg->street_length_m;
  const SscResult blocks = semi_sphere_check(segment(0.1 * L, 0.1 * L + 30.0));
  EXPECT_TRUE(blocks.accepted) << blocks.reason;
  const SscResult park = semi_sphere_check(segment(0.5 * L, 0.5 * L + 15.0));
  EXPECT_FALSE(park.accepted) << "park: " << park.reason;
}

}  // namespace
}  // namespace sscreg::fragment
