#include <gtest/gtest.h>

#include <random>

#include "core/quality/m3c2.hpp"
#include "core/quality/stable_patches.hpp"

namespace sscreg::quality {
namespace {

// Uniform samples of z = f(x, y) over a square, with Gaussian noise along z.
template <typename F>
std::vector<Eigen::Vector3f> surface(F f, double half, int n, double noise, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-half, half);
  std::normal_distribution<double> e(0.0, noise);
  std::vector<Eigen::Vector3f> p;
  for (int i = 0; i < n; ++i) {
    const double x = u(rng), y = u(rng);
    p.emplace_back(static_cast<float>(x), static_cast<float>(y), static_cast<float>(f(x, y) + e(rng)));
  }
  return p;
}

struct Pair {
  std::vector<Eigen::Vector3f> a, b;
  std::unique_ptr<fine::KdTree> ta, tb;
  IndexedCloud ca() const { return {&a, ta.get()}; }
  IndexedCloud cb() const { return {&b, tb.get()}; }
};

template <typename F, typename G>
Pair make_pair_of(F f1, G f2, double noise = 0.003) {
  Pair p;
  p.a = surface(f1, 3.0, 36000, noise, 1);  // 1000 points / m^2
  p.b = surface(f2, 3.0, 36000, noise, 2);
  p.ta = std::make_unique<fine::KdTree>(p.a);
  p.tb = std::make_unique<fine::KdTree>(p.b);
  return p;
}

TEST(M3c2, ParallelPlanesGiveTheirOffsetWithin1mm) {
  const double d = 0.037;
  const Pair p = make_pair_of([](double, double) { return 0.0; }, [d](double, double) { return d; });
  for (const Eigen::Vector3d& core : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1.2, -0.7, 0), Eigen::Vector3d(-1.5, 1.5, 0)}) {
    const Eigen::Vector3d n = normal_at(core, p.ca(), 0.5, Eigen::Vector3d::UnitZ());
    const M3c2Result r = m3c2(core, n, p.ca(), p.cb());
    ASSERT_TRUE(r.valid);
    EXPECT_NEAR(r.distance_m, d, 0.001);
    EXPECT_TRUE(r.significant);
    // Spreads are the noise; LoD95 is the formula.
    EXPECT_NEAR(r.sigma1_m, 0.003, 0.0005);
    EXPECT_NEAR(r.sigma2_m, 0.003, 0.0005);
    EXPECT_DOUBLE_EQ(r.lod95_m, 1.96 * std::sqrt(r.sigma1_m * r.sigma1_m / r.n1 + r.sigma2_m * r.sigma2_m / r.n2));
    EXPECT_GT(r.n1, 600u);  // 1000/m^2 over pi 0.5^2 = 785
  }
  M3c2Options reg;
  reg.registration_error_m = 0.01;
  const M3c2Result r = m3c2({0, 0, 0}, {0, 0, 1}, p.ca(), p.cb(), reg);
  EXPECT_NEAR(r.lod95_m, lod95(r.sigma1_m, r.n1, r.sigma2_m, r.n2, 0.0) + 1.96 * 0.01, 1e-12);
  // The median statistic agrees on symmetric noise.
  M3c2Options med;
  med.median = true;
  EXPECT_NEAR(m3c2({0, 0, 0}, {0, 0, 1}, p.ca(), p.cb(), med).distance_m, d, 0.0015);
}

TEST(M3c2, NoChangeIsNotSignificant) {
  const Pair p = make_pair_of([](double, double) { return 0.0; }, [](double, double) { return 0.0; });
  const M3c2Result r = m3c2({0, 0, 0}, {0, 0, 1}, p.ca(), p.cb());
  ASSERT_TRUE(r.valid);
  EXPECT_LT(std::abs(r.distance_m), 0.0005);
  EXPECT_FALSE(r.significant);
}

TEST(M3c2, TiltedPlanesMeasureThePerpendicularDistance) {
  // Planes at 30 deg, the second 5 cm higher: M3C2 along the local normal measures
  // 5 cm x cos 30 deg (not the vertical 5 cm).
  const double t = std::tan(30.0 * M_PI / 180.0), h = 0.05;
  const Pair p = make_pair_of([t](double x, double) { return t * x; }, [t, h](double x, double) { return t * x + h; });
  const Eigen::Vector3d n = normal_at({0, 0, 0}, p.ca(), 0.5, Eigen::Vector3d::UnitZ());
  EXPECT_NEAR(std::acos(n.z()) * 180.0 / M_PI, 30.0, 0.5);
  const M3c2Result r = m3c2({0, 0, 0}, n, p.ca(), p.cb());
  ASSERT_TRUE(r.valid);
  EXPECT_NEAR(r.distance_m, h * std::cos(30.0 * M_PI / 180.0), 0.001);
}

TEST(M3c2, AStepEdgeInflatesTheLevelOfDetection) {
  // The same 10 cm step in both clouds (no change). A cylinder straddling the edge holds
  // both levels: the distance stays near zero, but the spreads and so the LoD95 grow many
  // times over a flat place; the stable-patch selection rejects such places as rough.
  auto step = [](double x, double) { return x > 0.0 ? 0.1 : 0.0; };
  const Pair p = make_pair_of(step, step);
  const M3c2Result flat = m3c2({-2.0, 0, 0}, {0, 0, 1}, p.ca(), p.cb());
  const M3c2Result edge = m3c2({-0.2, 0, 0.02}, {0, 0, 1}, p.ca(), p.cb());
  ASSERT_TRUE(flat.valid && edge.valid);
  EXPECT_LT(std::abs(edge.distance_m), 0.01);
  EXPECT_GT(edge.sigma1_m, 10 * flat.sigma1_m);
  EXPECT_GT(edge.lod95_m, 5 * flat.lod95_m);
  const auto patches = select_stable_patches(p.cb(), p.ca(), Eigen::Vector3d::UnitX());
  for (const auto& sp : patches) EXPECT_GT(std::abs(sp.centre.x()), 0.4) << "a patch on the step at x = " << sp.centre.x();
}

// A street corridor: facades along x at y = +-8, a cross facade at x = 20, ground, and a
// scattered "tree" at (5, 3).
std::vector<Eigen::Vector3f> corridor(unsigned seed, const Eigen::Vector3f& shift) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0, 1);
  std::normal_distribution<float> e(0, 0.002f);
  std::vector<Eigen::Vector3f> p;
  for (int i = 0; i < 120000; ++i) p.emplace_back(-20 + 40 * u(rng), -8 + 16 * u(rng), e(rng));
  for (float y : {-8.0f, 8.0f})
    for (int i = 0; i < 60000; ++i) p.emplace_back(-20 + 40 * u(rng), y + e(rng), 10 * u(rng));
  for (int i = 0; i < 25000; ++i) p.emplace_back(20 + e(rng), -8 + 16 * u(rng), 10 * u(rng));
  for (int i = 0; i < 20000; ++i) p.emplace_back(5 + 2 * (u(rng) - 0.5f), 3 + 2 * (u(rng) - 0.5f), 3 + 2 * u(rng));
  for (auto& q : p) q += shift;
  return p;
}

TEST(StablePatches, ThreeAxesSpreadAndNoneInTheTree) {
  const auto ref = corridor(1, Eigen::Vector3f::Zero()), frag = corridor(2, Eigen::Vector3f::Zero());
  fine::KdTree tr(ref), tf(frag);
  const auto patches = select_stable_patches({&frag, &tf}, {&ref, &tr}, Eigen::Vector3d::UnitX());
  std::size_t per[3] = {0, 0, 0};
  for (const auto& p : patches) {
    ++per[static_cast<int>(p.axis)];
    const bool in_tree = std::abs(p.centre.x() - 5) < 1.6 && std::abs(p.centre.y() - 3) < 1.6 && p.centre.z() > 1.5;
    EXPECT_FALSE(in_tree) << p.centre.transpose();
    if (p.axis == PatchAxis::kX) {
      EXPECT_NEAR(std::abs(p.centre.y()), 8.0, 0.05);
    } else if (p.axis == PatchAxis::kY) {
      EXPECT_NEAR(p.centre.x(), 20.0, 0.05);
    } else {
      EXPECT_NEAR(p.centre.z(), 0.0, 0.05);
    }
  }
  EXPECT_EQ(per[0], 20u) << per[0] << " " << per[1] << " " << per[2] << " of " << patches.size();
  EXPECT_EQ(per[1], 20u);
  EXPECT_EQ(per[2], 20u);
  for (std::size_t i = 0; i < patches.size(); ++i)
    for (std::size_t j = i + 1; j < patches.size(); ++j)
      if (patches[i].axis == patches[j].axis) {
        EXPECT_GE((patches[i].centre - patches[j].centre).norm(), 1.12);
      }
}

TEST(FragmentQuality, AxisMeansMeasureAKnownShiftAndABadFitIsFlagged) {
  const Eigen::Vector3f shift(0.004f, -0.006f, 0.003f);  // along, across, up (street = x)
  const auto ref = corridor(1, Eigen::Vector3f::Zero()), frag = corridor(2, shift);
  fine::KdTree tr(ref), tf(frag);
  const auto q = fragment_quality({&frag, &tf}, {&ref, &tr}, Eigen::Vector3d::UnitX(), Eigen::Vector3d(5e5, 5e6, 0));
  // X: facades along the street, normal across (+y): the across component.
  EXPECT_NEAR(q["axes"]["X"]["mean_m"].get<double>(), -0.006, 0.001) << q["axes"].dump();
  EXPECT_NEAR(q["axes"]["Y"]["mean_m"].get<double>(), 0.004, 0.001);
  EXPECT_NEAR(q["axes"]["Z"]["mean_m"].get<double>(), 0.003, 0.001);
  EXPECT_EQ(q["verdict"], "good") << q["why"];
  EXPECT_TRUE(q["warnings"].empty());
  EXPECT_GT(q["patch_list"][0]["centre"][1].get<double>(), 4e6) << "absolute centres";
  // Five centimetres off: bad.
  const auto far = corridor(2, Eigen::Vector3f(0.05f, 0.04f, -0.03f));
  fine::KdTree tfar(far);
  const auto bad = fragment_quality({&far, &tfar}, {&ref, &tr}, Eigen::Vector3d::UnitX(), Eigen::Vector3d::Zero());
  EXPECT_EQ(bad["verdict"], "bad") << bad.dump();
  // 15 mm across the street alone: over all patches the mean |M3C2| stays under 1 cm (the
  // ground and the cross facade agree), but the facades along the street are 15 mm off: bad,
  // naming that axis.
  const auto across = corridor(2, Eigen::Vector3f(0.0f, 0.015f, 0.0f));
  fine::KdTree tacross(across);
  const auto one_axis = fragment_quality({&across, &tacross}, {&ref, &tr}, Eigen::Vector3d::UnitX(), Eigen::Vector3d::Zero());
  EXPECT_LT(one_axis["mean_abs_m"].get<double>(), 0.01) << one_axis["axes"].dump();
  EXPECT_EQ(one_axis["verdict"], "bad") << one_axis.dump();
  EXPECT_NE(one_axis["why"].get<std::string>().find("axis X (facades along the street (across-street error)): mean |M3C2| 0.01"),
            std::string::npos)
      << one_axis["why"];
  // A corridor without a cross facade says so.
  std::vector<Eigen::Vector3f> no_cross, no_cross_f;
  for (const auto& p : ref)
    if (p.x() < 19.5f) no_cross.push_back(p);
  for (const auto& p : frag)
    if (p.x() < 19.5f) no_cross_f.push_back(p);
  fine::KdTree tn(no_cross), tnf(no_cross_f);
  const auto weak = fragment_quality({&no_cross_f, &tnf}, {&no_cross, &tn}, Eigen::Vector3d::UnitX(), Eigen::Vector3d::Zero());
  ASSERT_EQ(weak["warnings"].size(), 1u) << weak["warnings"].dump();
  EXPECT_NE(weak["warnings"][0].get<std::string>().find("axis Y"), std::string::npos);
}

}  // namespace
}  // namespace sscreg::quality
