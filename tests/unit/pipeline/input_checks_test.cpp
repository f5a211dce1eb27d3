// The drive's own GPS times must advance, and a trajectory is checked against the drive it came
// with (core/pipeline/input_checks): its times must cover the drive's and its positions lie by the
// drive's points.
#include <gtest/gtest.h>

#include "core/pipeline/input_checks.hpp"

namespace sscreg::pipeline {
namespace {

// A straight 100 s drive along x at 10 m/s from t0, with points recorded every 0.1 s beside it.
struct Drive {
  io::Trajectory traj;
  std::vector<double> times;
  cloud::Box box;
};
Drive straight(double t0, double traj_shift_s = 0.0, double traj_offset_m = 0.0, double traj_span_s = 100.0) {
  Drive d;
  for (int i = 0; i <= 1000; ++i) {
    const double t = t0 + 0.1 * i;
    d.times.push_back(t);
    d.box.add(Eigen::Vector3d(10.0 * (t - t0), 8.0, 3.0));
    d.box.add(Eigen::Vector3d(10.0 * (t - t0), -8.0, -1.0));
  }
  for (int i = 0; i <= static_cast<int>(traj_span_s * 10); ++i) {
    const double t = t0 + 0.1 * i;
    io::Pose p;
    p.time_s = t + traj_shift_s;
    p.position = {10.0 * (t - t0) + traj_offset_m, 0.0, 2.0};
    d.traj.poses.push_back(p);
  }
  return d;
}

TEST(DriveTimes, TimesThatDoNotAdvanceOrComeFromElsewhereAreRefused) {
  std::vector<double> t;
  for (int i = 0; i < 100000; ++i) t.push_back(302400.0 + 1e-3 * i);  // 100 s
  EXPECT_TRUE(check_drive_times("d.las", t).ok());
  // A pause of half an hour in the recording: still one drive.
  std::vector<double> paused = t;
  for (auto& x : paused)
    if (x > 302450.0) x += 1800.0;
  EXPECT_TRUE(check_drive_times("d.las", paused).ok());
  // An export that wrote zeros.
  const Status zeros = check_drive_times("d.las", std::vector<double>(5000, 0.0));
  ASSERT_FALSE(zeros.ok());
  EXPECT_NE(zeros.message().find("all 5000 points carry GPS times within 0.000 s"), std::string::npos) << zeros.message();
  // 2 % of the points without their times, and a handful with times of another week.
  std::vector<double> mixed = t;
  for (int i = 0; i < 2000; ++i) mixed[static_cast<std::size_t>(50 * i)] = 0.0;
  for (int i = 0; i < 3; ++i) mixed[static_cast<std::size_t>(777 + i)] = 302400.0 + 7 * 86400.0;
  const Status st = check_drive_times("d.las", mixed);
  ASSERT_FALSE(st.ok());
  for (const char* needle : {"d.las", "3 runs", "2000 points in [0.000, 0.000] s", "97997 points in [302400.001", "3 points in [907200.000, 907200.000] s"})
    EXPECT_NE(st.message().find(needle), std::string::npos) << needle << " in " << st.message();
}

TEST(DriveTimes, AFirstLookRefusesOnlyAnExportThatWroteNoTimes) {
  // A scanner's first points may lie within milliseconds of each other: they pass.
  std::vector<double> first;
  for (int i = 0; i < 65536; ++i) first.push_back(302400.0 + 2.5e-7 * i);  // 4 M points/s: 16 ms
  EXPECT_TRUE(check_first_times("d.las", first).ok());
  // One point apart from the rest is enough, and too few points say nothing. Times rounded to
  // the second give a batch one value that is not zero: the whole-drive test judges those.
  std::vector<double> one_apart(4000, 0.0);
  one_apart.back() = 1e-6;
  EXPECT_TRUE(check_first_times("d.las", one_apart).ok());
  EXPECT_TRUE(check_first_times("d.las", std::vector<double>(65536, 302400.0)).ok());
  EXPECT_TRUE(check_first_times("d.las", {0.0}).ok());
  EXPECT_TRUE(check_first_times("d.las", {}).ok());
  // An export that wrote zeros, named by the file.
  const Status zeros = check_first_times("file 'a.las' of upload 'u'", std::vector<double>(4000, 0.0));
  ASSERT_FALSE(zeros.ok());
  EXPECT_EQ(zeros.code(), Code::kInvalidArgument);
  EXPECT_NE(zeros.message().find("file 'a.las' of upload 'u': its first 4000 points all carry GPS time 0.000 s"), std::string::npos)
      << zeros.message();
}

TEST(TrajectoryCheck, TheDrivesOwnTrajectoryPassesAndAPartOfItToo) {
  Drive d = straight(302400.0);
  TrajectoryFit f = trajectory_fit(d.traj, d.times, d.box);
  EXPECT_DOUBLE_EQ(f.time_coverage, 1.0);
  EXPECT_DOUBLE_EQ(f.near_share, 1.0);
  EXPECT_TRUE(check_trajectory("t.csv", f).ok());
  EXPECT_EQ(f.to_json()["trajectory_gps_time"][0].get<double>(), 302400.0);
  // 70 s of the 100: still the drive's (the ends fall back on the nearest pose).
  d = straight(302400.0, 0.0, 0.0, 70.0);
  f = trajectory_fit(d.traj, d.times, d.box);
  EXPECT_NEAR(f.time_coverage, 0.7, 1e-9);
  EXPECT_TRUE(check_trajectory("t.csv", f).ok());
}

TEST(TrajectoryCheck, TimesInAnotherConventionAreRefusedNamingBoth) {
  // The drive in week seconds, the trajectory in adjusted standard GPS time (a 2020 date).
  const Drive d = straight(302400.0, 3.1e8);
  const TrajectoryFit f = trajectory_fit(d.traj, d.times, d.box);
  EXPECT_EQ(f.time_coverage, 0.0);
  const Status st = check_trajectory("traj.csv", f);
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.code(), Code::kInvalidArgument);
  for (const char* needle : {"traj.csv", "cover 0 %", "week seconds", "adjusted standard GPS time", "302400.000"})
    EXPECT_NE(st.message().find(needle), std::string::npos) << needle << " in " << st.message();
  // The same convention but no overlap: another drive's.
  const Drive other = straight(302400.0, 5000.0);
  const Status st2 = check_trajectory("traj.csv", trajectory_fit(other.traj, other.times, other.box));
  EXPECT_NE(st2.message().find("another drive"), std::string::npos) << st2.message();
  // A third of the drive: refused too.
  const Drive third = straight(302400.0, 0.0, 0.0, 30.0);
  EXPECT_FALSE(check_trajectory("traj.csv", trajectory_fit(third.traj, third.times, third.box)).ok());
}

TEST(TrajectoryCheck, AFirstLookRefusesTimesADayAwayAndPassesWhatOnlyTheWholeDriveCanJudge) {
  // The drive's first points against its own trajectory, against one that starts later or
  // covers a third of it (the whole-drive check's to refuse), and against one two days away.
  const Drive d = straight(302400.0);
  std::vector<double> head(d.times.begin(), d.times.begin() + 50);
  EXPECT_TRUE(check_trajectory_times("t.csv", d.traj, head).ok());
  EXPECT_TRUE(check_trajectory_times("t.csv", straight(302400.0, 5000.0).traj, head).ok());
  EXPECT_TRUE(check_trajectory_times("t.csv", straight(302400.0, 0.0, 0.0, 30.0).traj, head).ok());
  const Status days = check_trajectory_times("t.csv", straight(302400.0, 2 * 86400.0).traj, head);
  ASSERT_FALSE(days.ok());
  EXPECT_NE(days.message().find("another drive"), std::string::npos) << days.message();
  // Another GPS time convention: both named.
  const Status st = check_trajectory_times("the trajectory of upload 'u'", straight(302400.0, 3.1e8).traj, head);
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.code(), Code::kInvalidArgument);
  for (const char* needle : {"the trajectory of upload 'u'", "more than a day", "[302400.000, 302404.900] s", "week seconds",
                             "adjusted standard GPS time"})
    EXPECT_NE(st.message().find(needle), std::string::npos) << needle << " in " << st.message();
}

TEST(ReferenceOverlap, AReferenceOfAnotherPlaceIsRefusedNamingBothBounds) {
  cloud::Box drive, ref;
  drive.add(Eigen::Vector3d(691000.0, 5334000.0, 500.0));
  drive.add(Eigen::Vector3d(691300.0, 5334200.0, 540.0));
  ref.add(Eigen::Vector3d(690900.0, 5333950.0, 480.0));
  ref.add(Eigen::Vector3d(691400.0, 5334300.0, 560.0));
  EXPECT_TRUE(check_reference_overlap("d.las", drive, ref).ok());
  // A reference beside the drive (a drive delivered tens of metres off is the coarse stage's)
  // and one 400 m away pass; 3 km away is refused.
  cloud::Box beside = ref, far = ref;
  for (cloud::Box* b : {&beside, &far}) {
    b->min.x() += b == &beside ? 800.0 : 3800.0;
    b->max.x() += b == &beside ? 800.0 : 3800.0;
  }
  EXPECT_TRUE(check_reference_overlap("d.las", drive, beside).ok());
  const Status st = check_reference_overlap("d.las", drive, far);
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.code(), Code::kInvalidArgument);
  for (const char* needle : {"d.las: the drive (x 691000.0..691300.0", "lies 3400 m from the reference (x 694700.0..695200.0",
                             "another place, projection or zone"})
    EXPECT_NE(st.message().find(needle), std::string::npos) << needle << " in " << st.message();
  // Heights do not count (a reference in ellipsoidal heights, the drive in another datum).
  cloud::Box high = ref;
  high.min.z() += 5000.0;
  high.max.z() += 5000.0;
  EXPECT_TRUE(check_reference_overlap("d.las", drive, high).ok());
}

TEST(TrajectoryCheck, PositionsAwayFromTheDriveAreRefused) {
  // 5 km off (another zone or projection): refused; 50 m off (a lever arm, a datum shift) is not.
  Drive d = straight(302400.0, 0.0, 5000.0);
  TrajectoryFit f = trajectory_fit(d.traj, d.times, d.box);
  EXPECT_LT(f.near_share, 0.5);
  const Status st = check_trajectory("traj.csv", f);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find("within 100 m of the drive's points"), std::string::npos) << st.message();
  d = straight(302400.0, 0.0, 50.0);
  EXPECT_TRUE(check_trajectory("traj.csv", trajectory_fit(d.traj, d.times, d.box)).ok());
}

}  // namespace
}  // namespace sscreg::pipeline
