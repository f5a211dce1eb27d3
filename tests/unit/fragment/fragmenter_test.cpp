#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>

#include "core/fragment/fragmenter.hpp"
#include "core/sim/urban_drive.hpp"

namespace sscreg::fragment {
namespace {

// The tiny drive (140 m street, U-turn) with a 25 s stop, static surfaces, as one cloud.
sim::DriveConfig config() {
  sim::DriveConfig c = *sim::preset("tiny", 2);
  c.stop_s = 25.0;
  return c;
}

struct Drive {
  sim::DriveConfig cfg = config();
  sim::UrbanDrive d{cfg};
  cloud::Cloud cloud;
  io::Trajectory traj;
  Drive() {
    std::vector<sim::SimPoint> pts;
    d.scan_source(0, d.profile_count(), pts);
    cloud.origin = pts.front().true_abs.array().round();
    cloud.resize(0, cloud::kGpsTime);
    for (const auto& p : pts) {
      if (sim::is_dynamic(p.label) || sim::is_vegetation(p.label)) continue;
      cloud.xyz.push_back((p.recorded_abs - cloud.origin).cast<float>());
      cloud.gps_time.push_back(p.t);
    }
    for (const auto& s : d.trajectory()) {
      io::Pose pose;
      pose.time_s = s.t;
      pose.position = (d.T_abs_local() * s.sensor.homogeneous()).head<3>() - cloud.origin;
      traj.poses.push_back(pose);
    }
  }
};

const Drive& drive() {
  static const Drive d;
  return d;
}

void expect_partition(const std::vector<Fragment>& f, std::size_t n) {
  ASSERT_FALSE(f.empty());
  std::vector<int> seen(n, 0);
  for (std::size_t i = 0; i < f.size(); ++i) {
    if (i > 0) {
      EXPECT_EQ(f[i].t_begin, f[i - 1].t_end) << "no gap, no overlap at fragment " << i;
    }
    EXPECT_LT(f[i].t_begin, f[i].t_end);
    for (auto k : f[i].indices) ++seen[k];
  }
  for (std::size_t k = 0; k < n; ++k) ASSERT_EQ(seen[k], 1) << "point " << k;
}

TEST(Fragmenter, SscFragmentsPartitionTheDriveAndRecordTheirDecisions) {
  const Drive& dr = drive();
  auto f = fragment_drive(dr.cloud, &dr.traj);
  ASSERT_TRUE(f.ok()) << f.status().to_string();
  expect_partition(*f, dr.cloud.size());
  std::size_t accepted = 0;
  for (const auto& x : *f) {
    EXPECT_GE(x.trajectory_length_m, 10.0 - 1e-9) << "distance validation";
    EXPECT_GE(x.frames, 1);
    EXPECT_GT(x.ssc.normals, 0u);
    if (x.ssc_accepted) ++accepted;
    // Every grown fragment says why.
    EXPECT_EQ(x.log.size() + 1 >= static_cast<std::size_t>(x.frames), true);
  }
  EXPECT_GE(accepted, f->size() - 1) << "only the last, cut-off fragment may fail";
  // A fragment that grew says why, frame by frame.
  for (const auto& x : *f)
    if (x.frames > 1) {
      EXPECT_FALSE(x.log.empty());
    }
}

// The fragmenter thins each frame once and merges the frames of a check; the check must be
// the one on the fragment's own points, thinned whole.
TEST(Fragmenter, EachChecksThinnedFramesGiveTheCheckOfItsOwnPoints) {
  const Drive& dr = drive();
  FragmenterOptions opts;
  opts.stationary_frame_m = 0.0;  // no stop joins: each fragment's points are those of its last check
  auto f = fragment_drive(dr.cloud, &dr.traj, opts);
  ASSERT_TRUE(f.ok()) << f.status().to_string();
  ASSERT_GE(f->size(), 2u);
  std::size_t compared = 0;
  for (const auto& x : *f) {
    if (std::any_of(x.log.begin(), x.log.end(), [](const std::string& l) { return l.find("merged here") != std::string::npos; }))
      continue;  // a tail merged after the check
    std::vector<Eigen::Vector3f> pts;
    for (auto i : x.indices) pts.push_back(dr.cloud.xyz[i]);
    const SscResult own = semi_sphere_check(pts, opts.ssc);
    EXPECT_EQ(x.ssc.normals, own.normals);
    EXPECT_EQ(x.ssc.accepted, own.accepted);
    EXPECT_NEAR(x.ssc.mean_displacement, own.mean_displacement, 1e-9);
    EXPECT_NEAR(x.ssc.yaw_rad, own.yaw_rad, 1e-9);
    for (std::size_t k = 0; k < 5; ++k) EXPECT_EQ(x.ssc.seeds[k].population, own.seeds[k].population) << "seed " << k;
    ++compared;
  }
  EXPECT_GE(compared, 2u);
}

TEST(Fragmenter, DistanceValidationMergesTheFramesOfAStop) {
  const Drive& dr = drive();
  FragmenterOptions o;
  o.ssc.min_seed_points = 0;  // accept every SSC: only the distance rule merges frames
  o.ssc.min_seed_share = 0.0;
  o.ssc.max_mean_displacement = 10.0;
  auto f = fragment_drive(dr.cloud, &dr.traj, o);
  ASSERT_TRUE(f.ok());
  expect_partition(*f, dr.cloud.size());
  const auto [s0, s1] = dr.d.stop_interval();
  bool merged_at_stop = false;
  for (const auto& x : *f) {
    EXPECT_GE(x.trajectory_length_m, 10.0 - 1e-9);
    const bool overlaps_stop = x.t_begin < s1 && x.t_end > s0;
    if (overlaps_stop && x.frames > 1) merged_at_stop = true;
    if (!overlaps_stop && x.t_end < dr.d.t_end() - 10.0) {
      EXPECT_EQ(x.frames, 1) << "moving: one 10 s frame is enough";
    }
  }
  EXPECT_TRUE(merged_at_stop);
}

// Distance travelled along the given trajectory in [t0, t1).
double travelled(const io::Trajectory& traj, double t0, double t1) {
  double len = 0;
  for (std::size_t i = 1; i < traj.poses.size(); ++i)
    if (traj.poses[i - 1].time_s >= t0 && traj.poses[i].time_s < t1)
      len += (traj.poses[i].position - traj.poses[i - 1].position).head<2>().norm();
  return len;
}

TEST(Fragmenter, AStopJoinsTheFragmentBeforeItWithTheFrameThePlatformMovesOffIn) {
  const Drive& dr = drive();
  const auto [s0, s1] = dr.d.stop_interval();
  FragmenterOptions o;
  o.ssc.min_seed_points = 0;  // accept every SSC: only the distance and stop rules shape fragments
  o.ssc.min_seed_share = 0.0;
  o.ssc.min_seed_area_m2 = 0.0;
  o.ssc.max_mean_displacement = 10.0;
  o.min_length_m = 1.0;  // nor does the distance validation absorb the stop
  FragmenterOptions paper = o;
  paper.stationary_frame_m = 0.0;
  auto off = fragment_drive(dr.cloud, &dr.traj, paper);
  auto on = fragment_drive(dr.cloud, &dr.traj, o);
  ASSERT_TRUE(off.ok() && on.ok());
  expect_partition(*on, dr.cloud.size());
  // The paper's rule: a fragment opens with a stationary frame inside the stop (the distance
  // validation then appends frames until the platform has moved 10 m).
  auto opens_standing = [&](const Fragment& x) { return travelled(dr.traj, x.t_begin, x.t_begin + o.frame_s) < o.stationary_frame_m; };
  bool paper_opens_in_stop = false;
  for (std::size_t i = 1; i < off->size(); ++i) paper_opens_in_stop = paper_opens_in_stop || opens_standing((*off)[i]);
  ASSERT_TRUE(paper_opens_in_stop) << "the tiny drive's stop must open a fragment under the paper's rule for this test";
  // Joined: no fragment but the first opens standing; the one holding the stop has moving
  // time on both sides of it, says so, and stays within max_stop_join_s.
  bool joined = false;
  for (std::size_t i = 0; i < on->size(); ++i) {
    const Fragment& x = (*on)[i];
    if (i > 0) {
      EXPECT_FALSE(opens_standing(x)) << "fragment " << i << " opens with a stationary frame";
    }
    if (x.t_begin < s0 && x.t_end > s1) {
      joined = true;
      EXPECT_LE(x.t_end - x.t_begin, o.max_stop_join_s + 1e-6);
      EXPECT_GT(travelled(dr.traj, x.t_begin, s0), 1.0) << "moving before the stop";
      EXPECT_GT(travelled(dr.traj, s1, x.t_end), 1.0) << "moving after the stop";
      ASSERT_FALSE(x.log.empty());
      EXPECT_NE(x.log.back().find("stop:"), std::string::npos) << x.log.back();
    }
    // It alone holds a stop between moving frames (fine.curve_over_stops curves its drift).
    EXPECT_EQ(x.holds_stop, x.t_begin < s0 && x.t_end > s1) << "fragment " << i;
    EXPECT_GE(x.trajectory_length_m, o.min_length_m - 1e-9) << "distance validation still holds";
  }
  EXPECT_TRUE(joined);
  for (const auto& x : *off) EXPECT_FALSE(x.holds_stop) << "stops are not looked for under the paper's rule";
  // A stop too long to join is split in half between the fragments around it.
  FragmenterOptions split = o;
  split.max_stop_join_s = 0.0;
  auto halves = fragment_drive(dr.cloud, &dr.traj, split);
  ASSERT_TRUE(halves.ok());
  expect_partition(*halves, dr.cloud.size());
  bool split_logged = false;
  for (const auto& x : *halves) {
    for (const auto& line : x.log) split_logged = split_logged || line.find("first half of the stop") != std::string::npos;
    EXPECT_FALSE(x.holds_stop) << "each half ends or opens standing: no moving frames on both sides";
  }
  EXPECT_TRUE(split_logged);
}

// The stand at the light (Fragment::stands): the fragments it falls in record it, cut to each,
// together from within a second of the simulator's stop to within a second of its end, with the
// heading the platform drove in before it; nothing else is a stand. So from the trajectory and,
// without it, from the points' centroids (less precisely: they lie off the platform).
TEST(Fragmenter, FragmentsRecordTheStandTheyHoldAndTheHeadingItFaced) {
  const Drive& dr = drive();
  const auto [s0, s1] = dr.d.stop_interval();
  // The heading: where the platform went over the 2 s before it stopped.
  const Eigen::Vector3d a = dr.traj.position_at(s0 - 2.5), b = dr.traj.position_at(s0 - 0.5);
  const Eigen::Vector2d heading = (b - a).head<2>().normalized();
  for (const bool with_traj : {true, false}) {
    SCOPED_TRACE(with_traj ? "with the trajectory" : "without it");
    auto f = fragment_drive(dr.cloud, with_traj ? &dr.traj : nullptr);
    ASSERT_TRUE(f.ok()) << f.status().to_string();
    std::vector<Stand> joined;  // the fragments' stands, joined where one fragment hands over to the next
    for (std::size_t k = 0; k < f->size(); ++k) {
      const Fragment& x = (*f)[k];
      for (const Stand& st : x.stands) {
        EXPECT_GE(st.t_begin, x.t_begin) << k;
        EXPECT_LE(st.t_end, x.t_end) << k;
        EXPECT_LT(st.t_begin, st.t_end) << k;
        EXPECT_NEAR(st.heading.norm(), 1.0f, 1e-5f);
        EXPECT_EQ(st.heading.z(), 0.0f);
        // Within 2.5 degrees of it from the trajectory, 8 from the points' centroids.
        EXPECT_GT(st.heading.head<2>().cast<double>().dot(heading), with_traj ? 0.999 : 0.99) << st.heading.transpose();
        if (!joined.empty() && joined.back().t_end == st.t_begin)
          joined.back().t_end = st.t_end;
        else
          joined.push_back(st);
      }
    }
    ASSERT_EQ(joined.size(), 1u) << "one stand";
    EXPECT_NEAR(joined.front().t_begin, s0, 1.0);
    EXPECT_NEAR(joined.front().t_end, s1, 1.0);
  }
  // Off (min_stand_s 0): none.
  FragmenterOptions off;
  off.min_stand_s = 0.0;
  auto f = fragment_drive(dr.cloud, &dr.traj, off);
  ASSERT_TRUE(f.ok());
  for (const auto& x : *f) EXPECT_TRUE(x.stands.empty());
}

TEST(Fragmenter, NoFragmentSpansARecordingGap) {
  // The tiny drive with its recording paused for half an hour after 20 s (its times and its
  // trajectory's moved on by 1800 s): before, the fragment at the pause grew through 180 empty
  // frames, its trajectory too short to stop it, and held points from both sides.
  // Also paused while the platform stands at the light, 2 s before it moves off: the stop then
  // ends at the gap, and joins the fragment before it without the frame after.
  const Drive& dr = drive();
  const double t0 = *std::min_element(dr.cloud.gps_time.begin(), dr.cloud.gps_time.end()), pause = 1800.0;
  struct Case {
    double cut;
    bool with_traj;
    double max_stop_join_s;
  };
  const double at_stop = dr.d.stop_interval().second - 2.0;
  for (const Case c : {Case{t0 + 20.0, true, 30.0}, Case{t0 + 20.0, false, 30.0}, Case{at_stop, true, 30.0}, Case{at_stop, true, 45.0}}) {
    const double cut = c.cut;
    const bool with_traj = c.with_traj;
    FragmenterOptions opts;
    opts.max_stop_join_s = c.max_stop_join_s;
    SCOPED_TRACE(::testing::Message() << "paused at " << cut - t0 << " s" << (with_traj ? ", with" : ", without")
                                      << " its trajectory, stops joined within " << c.max_stop_join_s << " s");
    cloud::Cloud paused = dr.cloud;
    io::Trajectory traj = dr.traj;
    for (auto& t : paused.gps_time)
      if (t >= cut) t += pause;
    for (auto& p : traj.poses)
      if (p.time_s >= cut) p.time_s += pause;
    auto f = fragment_drive(paused, with_traj ? &traj : nullptr, opts);
    ASSERT_TRUE(f.ok()) << f.status().to_string();
    expect_partition(*f, paused.size());
    std::size_t before_gap = 0;
    bool stop_at_gap = false;
    for (std::size_t k = 0; k < f->size(); ++k) {
      const Fragment& x = (*f)[k];
      const bool early = paused.gps_time[x.indices.front()] < cut;
      for (auto i : x.indices) ASSERT_EQ(paused.gps_time[i] < cut, early) << "fragment " << k << " spans the gap";
      EXPECT_EQ(x.ends_at_gap, early && k + 1 < f->size() && paused.gps_time[(*f)[k + 1].indices.front()] >= cut) << k;
      if (!x.ends_at_gap) continue;
      ++before_gap;
      EXPECT_NE(x.log.back().find("a recording gap of"), std::string::npos) << x.log.back();
      for (const auto& l : x.log) stop_at_gap = stop_at_gap || l.find("the stop ends at a recording gap: joined here") != std::string::npos;
      EXPECT_FALSE(meets_neighbour(*f, k, 1));
      EXPECT_FALSE(meets_neighbour(*f, k + 1, 0));
      EXPECT_GT((*f)[k + 1].t_begin, cut + pause - 10.0) << "the next fragment begins after the gap";
    }
    EXPECT_EQ(before_gap, 1u);
    // Within reach of the fragment before it, a stop cut off by the gap joins it (45 s here).
    EXPECT_EQ(stop_at_gap, c.max_stop_join_s > 40.0);
    EXPECT_FALSE((*f)[0].ends_at_gap && f->size() == 1);
    EXPECT_TRUE(meets_neighbour(*f, 0, 1) || (*f)[0].ends_at_gap);
  }
}

TEST(Fragmenter, EstimatedTrajectoryAgreesWithTheGivenOne) {
  const Drive& dr = drive();
  auto with = fragment_drive(dr.cloud, &dr.traj);
  auto without = fragment_drive(dr.cloud, nullptr);
  ASSERT_TRUE(with.ok() && without.ok());
  expect_partition(*without, dr.cloud.size());
  double a = 0, b = 0;
  for (const auto& x : *with) a += x.trajectory_length_m;
  for (const auto& x : *without) b += x.trajectory_length_m;
  EXPECT_NEAR(b / a, 1.0, 0.25) << "point centroids follow the platform roughly";
}

TEST(Fragmenter, FixedIntervalsAndDistanceFrames) {
  const Drive& dr = drive();
  FragmenterOptions fixed;
  fixed.mode = FragmenterOptions::Mode::kFixed;
  fixed.fixed_s = 30.0;
  auto f = fragment_drive(dr.cloud, &dr.traj, fixed);
  ASSERT_TRUE(f.ok());
  expect_partition(*f, dr.cloud.size());
  for (std::size_t i = 0; i + 1 < f->size(); ++i) EXPECT_NEAR((*f)[i].t_end - (*f)[i].t_begin, 30.0, 1e-6);
  // The drive's end: a last interval of at least half the length, else merged into the one before.
  const double last = f->back().t_end - f->back().t_begin;
  EXPECT_GE(last, 15.0);
  EXPECT_LT(last, 45.0 + 1e-6);
  FragmenterOptions odd = fixed;  // an interval that leaves a short tail on this drive
  const auto [tmin, tmax] = std::minmax_element(dr.cloud.gps_time.begin(), dr.cloud.gps_time.end());
  const double span = *tmax - *tmin;
  odd.fixed_s = span / 3.9;  // three intervals and a tail of 0.9 of one (kept), then ...
  auto g3 = fragment_drive(dr.cloud, &dr.traj, odd);
  ASSERT_TRUE(g3.ok());
  EXPECT_EQ(g3->size(), 4u) << "a tail of 0.9 intervals stands";
  odd.fixed_s = span / 3.2;  // ... a tail of 0.2 of one (merged)
  auto g2 = fragment_drive(dr.cloud, &dr.traj, odd);
  ASSERT_TRUE(g2.ok());
  expect_partition(*g2, dr.cloud.size());
  ASSERT_EQ(g2->size(), 3u) << "a tail of 0.2 intervals joins the one before";
  EXPECT_NE(g2->back().log.back().find("shorter than half an interval"), std::string::npos);
  EXPECT_FALSE((*f)[0].ssc_accepted) << "fixed intervals are not checked";
  // Without GPS time: 10 m frames along the main axis.
  cloud::Cloud no_time = dr.cloud;
  no_time.resize(no_time.size(), cloud::kNone);
  auto g = fragment_drive(no_time, nullptr);
  ASSERT_TRUE(g.ok()) << g.status().to_string();
  expect_partition(*g, no_time.size());
  EXPECT_TRUE((*g)[0].by_distance);
  EXPECT_GE((*g)[0].t_end - (*g)[0].t_begin, 10.0 - 1e-9);
  EXPECT_FALSE(fragment_drive(cloud::Cloud(), nullptr).ok());
}

}  // namespace
}  // namespace sscreg::fragment
