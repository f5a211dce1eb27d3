// Where registration starts (core/pipeline/initial_pose): a fragment on the reference keeps its
// georeference; one moved off it gets the coarse pose back; one with nothing of the reference
// near it has no initial pose and says why; the drive prior places a drive that arrives off
// the reference as a whole. Against the tiny simulated drive's truth.
#include <gtest/gtest.h>

#include <cmath>

#include <Eigen/Geometry>

#include "core/io/point_io.hpp"
#include "core/pipeline/initial_pose.hpp"
#include "core/reference/reference_index.hpp"
#include "core/sim/urban_drive.hpp"
#include "tests/support/test_support.hpp"

namespace sscreg::pipeline {
namespace {

class InitialPose : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::TempDir();
    ASSERT_TRUE(sim::write_drive(*sim::preset("tiny", 6), dir_->path("sim")).ok());
    const std::vector<std::string> files{dir_->path("sim") + "/reference.las"};
    auto origin = reference::ReferenceIndex::origin_for_files(files);
    ASSERT_TRUE(origin.ok());
    auto ref = reference::ReferenceIndex::build(files, *origin);
    ASSERT_TRUE(ref.ok()) << ref.status().to_string();
    ref_ = new std::shared_ptr<const reference::ReferenceIndex>(*ref);
    // The truth (the points where they are) in the index's frame: 10 s of it as a fragment.
    auto truth = io::read_cloud(dir_->path("sim") + "/truth.las");
    ASSERT_TRUE(truth.ok()) << truth.status().to_string();
    truth->rebase((*ref)->origin());
    drive_ = new std::vector<Eigen::Vector3f>(truth->xyz);
    fragment_ = new std::vector<Eigen::Vector3f>();
    const double t0 = truth->gps_time.front();
    for (std::size_t i = 0; i < truth->size(); ++i)
      if (truth->gps_time[i] >= t0 + 5.0 && truth->gps_time[i] < t0 + 15.0) fragment_->push_back(truth->xyz[i]);
  }
  static void TearDownTestSuite() {
    delete fragment_;
    delete drive_;
    delete ref_;
    delete dir_;
  }
  static Eigen::Matrix4d motion(double deg, const Eigen::Vector3d& shift, const Eigen::Vector3f& about) {
    Eigen::Affine3d a = Eigen::Translation3d(shift + about.cast<double>()) * Eigen::AngleAxisd(deg * M_PI / 180.0, Eigen::Vector3d::UnitZ()) *
                        Eigen::Translation3d(-about.cast<double>());
    return a.matrix();
  }
  static std::vector<Eigen::Vector3f> moved(const Eigen::Matrix4d& M, const std::vector<Eigen::Vector3f>& pts) {
    std::vector<Eigen::Vector3f> out;
    for (const auto& p : pts) out.push_back((M * p.cast<double>().homogeneous()).head<3>().cast<float>());
    return out;
  }
  static Eigen::Vector3f centre(const std::vector<Eigen::Vector3f>& pts) {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (const auto& p : pts) c += p.cast<double>();
    return (c / static_cast<double>(pts.size())).cast<float>();
  }
  // How far T moves the points of `pts` from where `truth` has them (RMS over every 50th, m).
  static double miss_m(const Eigen::Matrix4d& T, const std::vector<Eigen::Vector3f>& pts, const std::vector<Eigen::Vector3f>& truth) {
    double s2 = 0;
    std::size_t n = 0;
    for (std::size_t i = 0; i < pts.size(); i += 50, ++n)
      s2 += ((T * pts[i].cast<double>().homogeneous()).head<3>() - truth[i].cast<double>()).squaredNorm();
    return std::sqrt(s2 / static_cast<double>(n));
  }
  static test::TempDir* dir_;
  static std::shared_ptr<const reference::ReferenceIndex>* ref_;
  static std::vector<Eigen::Vector3f>* drive_;
  static std::vector<Eigen::Vector3f>* fragment_;
};
test::TempDir* InitialPose::dir_ = nullptr;
std::shared_ptr<const reference::ReferenceIndex>* InitialPose::ref_ = nullptr;
std::vector<Eigen::Vector3f>* InitialPose::drive_ = nullptr;
std::vector<Eigen::Vector3f>* InitialPose::fragment_ = nullptr;

TEST_F(InitialPose, AFragmentOnTheReferenceKeepsItsGeoreferenceAndOneMovedOffItGetsTheCoarsePose) {
  ASSERT_GT(fragment_->size(), 10000u);
  const reference::ReferenceIndex& ref = **ref_;
  const CoarseStageOptions cs;
  const DrivePrior prior = drive_prior(*drive_, ref, cs, ref.origin());
  EXPECT_FALSE(prior.moved) << prior.record.dump();
  EXPECT_FALSE(prior.record["applied"].get<bool>()) << "the drive lies on the reference: no drive-wide search";
  EXPECT_GT(prior.record["identity_overlap"].get<double>(), cs.accept_overlap);
  const FragmentStarts start_of(ref, cs, prior, ref.origin());

  const FragmentStart in_place = start_of(*fragment_);
  EXPECT_EQ(in_place.record["method"], "identity") << in_place.record.dump();
  EXPECT_TRUE(in_place.failure.empty());
  EXPECT_TRUE(in_place.initial.isApprox(Eigen::Matrix4d::Identity()));
  EXPECT_FALSE(in_place.record.contains("coarse")) << "no search when the georeference holds";

  // 20 degrees and 15 m off: the prior fails the overlap check, and the coarse pose wins.
  const Eigen::Matrix4d M = motion(20.0, {15.0, -9.0, 0.5}, centre(*fragment_));
  const std::vector<Eigen::Vector3f> off = moved(M, *fragment_);
  const FragmentStart found = start_of(off);
  EXPECT_LT(found.record["check_overlap"].get<double>(), cs.accept_overlap) << found.record.dump();
  EXPECT_EQ(found.record["method"], "coarse") << found.record.dump();
  EXPECT_TRUE(found.failure.empty()) << found.failure;
  EXPECT_LT(miss_m(found.initial, off, *fragment_), 0.3) << found.record.dump();
  // Its record says what the search saw.
  EXPECT_TRUE(found.record["coarse"]["found"].get<bool>());
  EXPECT_GT(found.record["coarse"]["inliers"].get<int>(), 0);
  EXPECT_EQ(found.record["candidates"].size(), 2u) << "identity (the prior) and the coarse pose";

  // With the coarse stage off the fragment starts where it is, and says so.
  CoarseStageOptions off_opts;
  off_opts.mode = CoarseStageOptions::Mode::kOff;
  const FragmentStarts as_is(ref, off_opts, prior, ref.origin());
  const FragmentStart kept = as_is(off);
  EXPECT_EQ(kept.record["why"], "coarse stage off");
  EXPECT_TRUE(kept.initial.isApprox(Eigen::Matrix4d::Identity()));
}

TEST_F(InitialPose, AFragmentWithNothingOfTheReferenceNearHasNoInitialPoseAndSaysWhy) {
  const reference::ReferenceIndex& ref = **ref_;
  const CoarseStageOptions cs;
  const DrivePrior prior = drive_prior(*drive_, ref, cs, ref.origin());
  const FragmentStarts start_of(ref, cs, prior, ref.origin());
  // 2 km away: nothing of the reference within the search margin.
  const std::vector<Eigen::Vector3f> far = moved(motion(0.0, {2000.0, 0.0, 0.0}, Eigen::Vector3f::Zero()), *fragment_);
  const FragmentStart none = start_of(far);
  EXPECT_NE(none.failure.find("no initial pose"), std::string::npos) << none.failure;
  EXPECT_LT(none.record["check_overlap"].get<double>(), 0.01);
}

TEST_F(InitialPose, ADriveThatArrivesOffTheReferenceIsPlacedByTheDrivePrior) {
  const reference::ReferenceIndex& ref = **ref_;
  const CoarseStageOptions cs;
  const Eigen::Matrix4d M = motion(25.0, {30.0, 25.0, 1.0}, centre(*drive_));
  const std::vector<Eigen::Vector3f> off = moved(M, *drive_);
  const DrivePrior prior = drive_prior(off, ref, cs, ref.origin());
  ASSERT_TRUE(prior.moved) << prior.record.dump();
  EXPECT_EQ(prior.record["chosen"], "coarse");
  EXPECT_LT(prior.record["identity_overlap"].get<double>(), cs.accept_overlap);
  EXPECT_LT(miss_m(prior.T, off, *drive_), 0.5) << prior.record.dump();
  // The prior's record holds it in absolute coordinates: the local one moved to the origin.
  const Eigen::Matrix4d abs = cloud::local_to_absolute(prior.T, ref.origin());
  EXPECT_NEAR(prior.record["prior"][3].get<double>(), abs(0, 3), 1e-6);
  // The fragments then start from it, without a search of their own.
  const FragmentStarts start_of(ref, cs, prior, ref.origin());
  const std::vector<Eigen::Vector3f> fragment_off = moved(M, *fragment_);
  const FragmentStart s = start_of(fragment_off);
  EXPECT_EQ(s.record["method"], "drive-prior") << s.record.dump();
  EXPECT_LT(miss_m(s.initial, fragment_off, *fragment_), 0.5);
}

}  // namespace
}  // namespace sscreg::pipeline
