// The simulator is the ground truth of every later accuracy test: it must be deterministic
// and its truth must be exact (a recorded point mapped back by the inverse drift lands on
// the surface it was cast at).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <set>

#include "core/cloud/cloud.hpp"
#include "core/io/point_io.hpp"
#include "core/sim/evaluate.hpp"
#include "core/sim/urban_drive.hpp"
#include "tests/support/test_support.hpp"

namespace sscreg::sim {
namespace {

DriveConfig tiny(std::uint64_t seed, double noise = 0.003) {
  auto c = preset("tiny", seed);
  EXPECT_TRUE(c.ok());
  c->range_noise_m = noise;
  return *c;
}

std::vector<SimPoint> scan_middle(const UrbanDrive& d, std::size_t count = 80) {
  std::vector<SimPoint> pts;
  const std::size_t mid = d.profile_count() / 2;
  d.scan_source(mid, mid + count, pts);
  return pts;
}

TEST(Simulator, DeterministicBySeed) {
  const UrbanDrive a(tiny(5)), b(tiny(5)), c(tiny(6));
  const auto pa = scan_middle(a), pb = scan_middle(b), pc = scan_middle(c);
  ASSERT_GT(pa.size(), 1000u);
  ASSERT_EQ(pa.size(), pb.size());
  for (std::size_t i = 0; i < pa.size(); ++i) {
    ASSERT_EQ(pa[i].recorded_abs, pb[i].recorded_abs);
    ASSERT_EQ(pa[i].t, pb[i].t);
  }
  bool differs = pa.size() != pc.size();
  for (std::size_t i = 0; !differs && i < pa.size(); ++i) differs = pa[i].recorded_abs != pc[i].recorded_abs;
  EXPECT_TRUE(differs) << "another seed must give another drive";
}

TEST(Simulator, RecordedPointsMapBackOntoTheSurfaceTheyWereCastAt) {
  for (double noise : {0.0, 0.003}) {
    const UrbanDrive d(tiny(11, noise));
    const auto pts = scan_middle(d, 200);
    const Eigen::Matrix4d to_local = d.T_abs_local().inverse();
    double worst = 0.0;
    std::size_t checked = 0;
    for (const auto& p : pts) {
      const Eigen::Vector3d truth = d.true_position(p.recorded_abs, p.t);
      ASSERT_LT((truth - p.true_abs).norm(), 1e-6);
      // Re-cast from the true sensor position towards the true point: the first surface
      // must be the primitive recorded, at the distance measured minus the noise.
      const Eigen::Vector3d local = (to_local * truth.homogeneous()).head<3>();
      const Eigen::Vector3d sensor = d.pose_at(p.t).sensor;
      const double range = (local - sensor).norm();
      Ray ray{sensor, (local - sensor) / range};
      Hit hit;
      ASSERT_TRUE(d.scene().cast(ray, 0.5, 200.0, p.t, p.ray_key, hit)) << label_name(p.label);
      EXPECT_EQ(hit.primitive, p.primitive) << label_name(p.label) << " range " << range << " hit " << label_name(hit.label);
      worst = std::max(worst, std::abs(hit.t - (range - p.noise_m)));
      ++checked;
    }
    EXPECT_GT(checked, 10000u);
    EXPECT_LT(worst, 1e-6) << "noise " << noise;
  }
}

TEST(Simulator, RoadPointsLieOnTheAnalyticRoad) {
  const UrbanDrive d(tiny(3, 0.0));
  const auto pts = scan_middle(d, 100);
  const Eigen::Matrix4d to_local = d.T_abs_local().inverse();
  std::size_t road = 0;
  for (const auto& p : pts) {
    if (p.label != Label::kRoad) continue;
    const Eigen::Vector3d l = (to_local * p.true_abs.homogeneous()).head<3>();
    if (std::abs(l.y()) > 5.0) continue;  // main carriageway (side streets are flat)
    EXPECT_NEAR(l.z(), road_height(l.x(), l.y()), 1e-6);
    ++road;
  }
  EXPECT_GT(road, 1000u);
}

TEST(Simulator, DriftIsSmoothBoundedAndExactlyInvertible) {
  const UrbanDrive d(*preset("street", 2));
  const DriftModel& m = d.drift();
  double max_t = 0.0, max_r = 0.0, max_step = 0.0;
  auto prev = m.at(d.t_begin());
  for (double t = d.t_begin(); t <= d.t_end(); t += 0.1) {
    const auto v = m.at(t);
    max_t = std::max(max_t, v.head<3>().cwiseAbs().maxCoeff());
    max_r = std::max(max_r, v.tail<3>().cwiseAbs().maxCoeff());
    max_step = std::max(max_step, (v - prev).head<3>().cwiseAbs().maxCoeff());
    prev = v;
  }
  EXPECT_GT(max_t, 0.05);
  EXPECT_LE(max_t, 0.3);
  EXPECT_LE(max_r * 180.0 / M_PI, 0.2);
  EXPECT_LT(max_step, 0.002) << "smooth: under 2 mm per 0.1 s";
  EXPECT_NEAR(m.at(d.t_begin()).norm(), 0.0, 1e-12) << "drift grows from zero";
  // Partial reset after the U-turn.
  const DriftModel no_reset = [&] {
    DriftModel r = m;
    r.reset_ratio = 0.0;
    return r;
  }();
  const double t = d.t_uturn_end() + 10.0;
  EXPECT_GT((m.at(t) - no_reset.at(t)).norm(), 0.0);
  // JSON round trip: the truth file recomputes the model exactly.
  const DriftModel back = DriftModel::from_json(m.to_json());
  EXPECT_EQ(back.at(t), m.at(t));
  const Eigen::Vector3d p(691100.0, 5334050.0, 530.0), c(691095.0, 5334040.0, 521.0);
  EXPECT_LT((m.invert(m.apply(p, c, t), c, t) - p).norm(), 1e-9);
}

TEST(Simulator, PlatformStopsTurnsAndTimesAreUnique) {
  const UrbanDrive d(*preset("street", 1));
  const auto [s0, s1] = d.stop_interval();
  EXPECT_NEAR(s1 - s0, 20.0, 1e-6);
  const auto a = d.pose_at(s0 + 1.0), b = d.pose_at(s1 - 1.0);
  EXPECT_LT((a.sensor - b.sensor).norm(), 0.05) << "standing at the light";
  EXPECT_NEAR(d.pose_at(d.t_end()).heading, M_PI, 1e-6) << "came back after the U-turn";
  EXPECT_GT(d.trajectory().back().s, 1.8 * d.config().street_length_m * 0.85);
  std::vector<SimPoint> pts;
  d.scan_source(0, 200, pts);
  for (std::size_t i = 1; i < pts.size(); ++i) ASSERT_LT(pts[i - 1].t, pts[i].t) << i;
}

TEST(Simulator, DynamicObjectsOnlyInTheSourceAndTreesAreVolumetric) {
  const UrbanDrive d(tiny(4));
  std::set<Label> source_labels, ref_labels;
  std::vector<SimPoint> pts;
  d.scan_source(0, d.profile_count(), pts);
  for (const auto& p : pts) source_labels.insert(p.label);
  for (Label l : {Label::kCarParked, Label::kBuilding, Label::kWindow, Label::kRoad, Label::kCurb, Label::kPole, Label::kCrown})
    EXPECT_TRUE(source_labels.count(l)) << label_name(l);
  std::vector<SimPoint> ref;
  for (std::size_t s = 0; s < d.als_strip_count(); ++s) d.scan_als(s, ref);
  d.scan_ref_mls(0, d.ref_mls_profile_count(), ref);
  for (const auto& p : ref) ref_labels.insert(p.label);
  for (Label l : ref_labels) EXPECT_FALSE(is_dynamic(l)) << label_name(l);
  EXPECT_TRUE(ref_labels.count(Label::kBuilding));
  // Crown points are inside their crowns (scatter in the volume, not on a shell).
  const Eigen::Matrix4d to_local = d.T_abs_local().inverse();
  double deepest = 1.0;
  for (const auto& p : pts) {
    if (p.label != Label::kCrown) continue;
    const Primitive& c = d.scene().primitives()[p.primitive];
    const Eigen::Vector3d l = (to_local * p.true_abs.homogeneous()).head<3>();
    const double r = (l - c.c).cwiseQuotient(c.h).norm();
    EXPECT_LT(r, 1.0 + 0.01);
    deepest = std::min(deepest, r);
  }
  EXPECT_LT(deepest, 0.9);
}

TEST(Simulator, WrittenFilesCarryTheTruth) {
  test::TempDir tmp;
  const DriveConfig cfg = tiny(9);
  auto sum = write_drive(cfg, tmp.dir().string());
  ASSERT_TRUE(sum.ok()) << sum.status().to_string();
  auto src = io::read_cloud(tmp.path("source.las"));
  auto truth = io::read_cloud(tmp.path("truth.las"));
  auto ref = io::read_cloud(tmp.path("reference.las"));
  ASSERT_TRUE(src.ok() && truth.ok() && ref.ok());
  ASSERT_EQ(src->size(), sum->source_points);
  ASSERT_EQ(truth->size(), src->size());
  EXPECT_EQ(ref->size(), sum->reference_points);
  EXPECT_GT(src->size(), 300000u);
  EXPECT_GT(src->origin.y(), 5.3e6) << "UTM-like coordinates";
  const UrbanDrive d(cfg);
  double worst = 0.0;
  for (std::size_t i = 0; i < src->size(); i += 97) {
    ASSERT_EQ(src->gps_time[i], truth->gps_time[i]);
    const Eigen::Vector3d t = d.true_position(src->absolute(i), src->gps_time[i]);
    worst = std::max(worst, (t - truth->absolute(i)).cwiseAbs().maxCoeff());
  }
  EXPECT_LT(worst, 0.0011) << "exact up to the 1 mm LAS grid of both files";
  std::ifstream f(tmp.path("truth.json"));
  const auto j = nlohmann::json::parse(f);
  EXPECT_EQ(j["schema"], "sscreg.sim.truth/1");
  EXPECT_EQ(DriftModel::from_json(j["drift"]).at(d.t_end()), d.drift().at(d.t_end()));
  EXPECT_GT(j["points_by_label"]["building"].get<int>(), 1000);
}

TEST(Simulator, ReturnsFromTheAirAreTheirShareAndLeaveEveryOtherPointAsItWas) {
  DriveConfig noisy = tiny(2);
  noisy.noise_returns = 0.05;
  const UrbanDrive clean_drive(tiny(2)), noisy_drive(noisy);
  const auto clean = scan_middle(clean_drive), air = scan_middle(noisy_drive);
  ASSERT_EQ(clean.size(), air.size()) << "a return from the air replaces the ray's return";
  std::size_t n = 0;
  for (std::size_t i = 0; i < air.size(); ++i) {
    ASSERT_EQ(air[i].ray_key, clean[i].ray_key);
    if (air[i].label != Label::kNoise) {
      EXPECT_EQ(air[i].recorded_abs, clean[i].recorded_abs);
      EXPECT_EQ(air[i].true_abs, clean[i].true_abs);
      continue;
    }
    ++n;
    // On the same ray, short of the surface and at least 1 m from the sensor.
    const Eigen::Vector3d sensor = (clean_drive.T_abs_local() * clean_drive.pose_at(air[i].t).sensor.homogeneous()).head<3>();
    const double r_air = (air[i].true_abs - sensor).norm(), r_surface = (clean[i].true_abs - sensor).norm();
    EXPECT_GE(r_air, 1.0 - 1e-6);
    EXPECT_LT(r_air, r_surface - 0.4);
    EXPECT_NEAR((air[i].true_abs - sensor).normalized().dot((clean[i].true_abs - sensor).normalized()), 1.0, 1e-9);
    EXPECT_EQ(asprs_class(air[i].label), 7);
  }
  EXPECT_NEAR(static_cast<double>(n) / static_cast<double>(air.size()), 0.05, 0.01);
}

TEST(Simulator, EvaluationSaysHowFarAndWhichWayAFragmentIsOffItsBestTransform) {
  test::TempDir tmp;
  ASSERT_TRUE(write_drive(tiny(5), tmp.dir().string()).ok());
  auto sim = load_truth(tmp.dir().string());
  ASSERT_TRUE(sim.ok()) << sim.status().to_string();
  const auto [t0, t1] = std::minmax_element(sim->recorded.gps_time.begin(), sim->recorded.gps_time.end());
  auto evaluate = [&](const Eigen::Matrix4d& T_abs) {
    const nlohmann::json rep = {
        {"fragments", {{{"index", 0}, {"status", "ok"}, {"gps_time", {*t0, *t1 + 1}}, {"transform", cloud::to_row_major(T_abs)}}}}};
    auto ev = evaluate_report(*sim, rep);
    EXPECT_TRUE(ev.ok()) << ev.status().to_string();
    return (*ev)["fragments"][0];
  };
  // The truth's offset from the drive: identity leaves the recorded points where they are.
  const auto id = evaluate(Eigen::Matrix4d::Identity());
  const Eigen::Vector3d s0(id["excess_shift_m"][0], id["excess_shift_m"][1], id["excess_shift_m"][2]);
  EXPECT_GT(s0.norm(), 1e-3) << "the tiny drive drifts";
  // 5 mm more along x (an absolute shift) is 5 mm more along x at the centroid, same rotation.
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T(0, 3) = 0.005;
  const auto moved = evaluate(T);
  const Eigen::Vector3d s1(moved["excess_shift_m"][0], moved["excess_shift_m"][1], moved["excess_shift_m"][2]);
  EXPECT_NEAR((s1 - s0 - Eigen::Vector3d(0.005, 0, 0)).norm(), 0.0, 1e-6);
  EXPECT_NEAR(moved["excess_rotation_deg"].get<double>(), id["excess_rotation_deg"].get<double>(), 1e-9);
  EXPECT_GE(moved["excess_m"].get<double>(), 0.0);
}

TEST(Simulator, AnInitialErrorOffsetsTheRecordedDriveFromItsStartAlongTheStreetsAxes) {
  DriveConfig biased = tiny(3);
  biased.initial_error_m = {0.02, -0.01, 0.005};  // along, across, up
  const UrbanDrive exact(tiny(3)), off(biased);
  // At the start the drift is zero: what remains is the bias, along the street's azimuth.
  std::vector<SimPoint> a, b;
  exact.scan_source(0, 5, a);
  off.scan_source(0, 5, b);
  ASSERT_EQ(a.size(), b.size());
  ASSERT_GT(a.size(), 100u);
  const double az = biased.street_azimuth_deg * M_PI / 180.0;
  const Eigen::Vector3d along(std::cos(az), std::sin(az), 0.0), across(-std::sin(az), std::cos(az), 0.0);
  for (std::size_t i = 0; i < a.size(); i += 7) {
    ASSERT_EQ(a[i].true_abs, b[i].true_abs) << "the same scene and rays";
    const Eigen::Vector3d d = (b[i].recorded_abs - b[i].true_abs) - (a[i].recorded_abs - a[i].true_abs);
    EXPECT_NEAR(d.dot(along), 0.02, 1e-6);
    EXPECT_NEAR(d.dot(across), -0.01, 1e-6);
    EXPECT_NEAR(d.z(), 0.005, 1e-6);
  }
  // Later the drift adds on top; the truth still inverts it exactly, also from the truth file.
  const double t = 0.5 * (off.t_begin() + off.t_end());
  EXPECT_NEAR((off.drift().at(t) - exact.drift().at(t)).head<3>().norm(), std::sqrt(0.02 * 0.02 + 0.01 * 0.01 + 0.005 * 0.005), 1e-12);
  EXPECT_EQ(DriftModel::from_json(off.drift().to_json()).at(t), off.drift().at(t));
  nlohmann::json old = exact.drift().to_json();
  old.erase("offset");
  EXPECT_EQ(DriftModel::from_json(old).at(t), exact.drift().at(t)) << "truth files written before the option";
}

TEST(Simulator, TheReferenceHoldsThePartsAskedFor) {
  for (const auto& [airborne, mobile] : {std::pair{true, false}, std::pair{false, true}}) {
    test::TempDir tmp;
    DriveConfig cfg = tiny(4);
    cfg.reference_airborne = airborne;
    cfg.reference_mobile = mobile;
    auto sum = write_drive(cfg, tmp.dir().string());
    ASSERT_TRUE(sum.ok()) << sum.status().to_string();
    EXPECT_EQ(sum->als_points > 0, airborne);
    EXPECT_EQ(sum->ref_mls_points > 0, mobile);
    auto ref = io::read_cloud(tmp.path("reference.las"));
    ASSERT_TRUE(ref.ok()) << ref.status().to_string();
    ASSERT_GT(ref->size(), 1000u);
    ASSERT_EQ(ref->size(), sum->reference_points);
    const std::uint16_t want = airborne ? 1 : 2;
    EXPECT_TRUE(std::all_of(ref->point_source_id.begin(), ref->point_source_id.end(), [&](std::uint16_t id) { return id == want; }));
  }
}

TEST(Simulator, CoarsePresetHasALargeInitialOffset) {
  const UrbanDrive d(*preset("coarse", 1));
  const Eigen::Matrix4d& G = d.T_offset();
  const Eigen::Vector3d shift = G.topRightCorner<3, 1>();
  EXPECT_GT(shift.norm(), 10.0);
  const double yaw = std::atan2(G(1, 0), G(0, 0)) * 180.0 / M_PI;
  EXPECT_NEAR(yaw, 25.0, 1e-9);
  std::vector<SimPoint> pts;
  d.scan_source(100, 110, pts);
  double min_err = 1e9;
  for (const auto& p : pts) min_err = std::min(min_err, (p.recorded_abs - p.true_abs).norm());
  EXPECT_GT(min_err, 10.0);
  EXPECT_FALSE(preset("nope", 1).ok());
}

}  // namespace
}  // namespace sscreg::sim
