// The geometric static-structure filter measured against the simulator's labels.
#include <gtest/gtest.h>

#include "core/preprocess/static_filter.hpp"
#include "core/sim/urban_drive.hpp"

namespace sscreg::preprocess {
namespace {

TEST(StaticFilter, RemovesCarsPedestriansAndFoliageKeepsBuildingsAndGround) {
  const sim::UrbanDrive d(*sim::preset("tiny", 6));
  std::vector<sim::SimPoint> src, ref;
  d.scan_source(0, d.profile_count(), src);
  for (std::size_t s = 0; s < d.als_strip_count(); ++s) d.scan_als(s, ref);
  d.scan_ref_mls(0, d.ref_mls_profile_count(), ref);
  const Eigen::Vector3d o = src.front().true_abs.array().round();
  std::vector<Eigen::Vector3f> pts, target;
  for (const auto& p : src) pts.push_back((p.recorded_abs - o).cast<float>());
  for (const auto& p : ref) target.push_back((p.true_abs - o).cast<float>());
  fine::KdTree tree(target);
  StaticFilterStats stats;
  const auto mask = geometric_static_mask(pts, tree, {}, &stats);
  ASSERT_EQ(mask.size(), pts.size());
  // Against the truth: transient = dynamic objects and foliage; "covered" static points are
  // those whose true position has a reference point within 0.3 m (the rest cannot be
  // registered anyway, and the filter removes them as "not in the reference").
  std::size_t tp = 0, fp = 0, fn = 0, dyn = 0, dyn_removed = 0, crown = 0, crown_removed = 0, covered = 0, covered_kept = 0;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const bool transient = sim::is_dynamic(src[i].label) || src[i].label == sim::Label::kCrown;
    const bool removed = !mask[i];
    tp += removed && transient;
    fp += removed && !transient;
    fn += !removed && transient;
    if (sim::is_dynamic(src[i].label)) {
      ++dyn;
      dyn_removed += removed;
    }
    if (src[i].label == sim::Label::kCrown) {
      ++crown;
      crown_removed += removed;
    }
    if (!transient && !sim::is_vegetation(src[i].label)) {
      std::uint32_t j;
      float d2;
      if (tree.nearest((src[i].true_abs - o).cast<float>(), 0.09f, j, d2)) {
        ++covered;
        covered_kept += !removed;
      }
    }
  }
  const double precision = static_cast<double>(tp) / static_cast<double>(tp + fp);
  const double recall = static_cast<double>(tp) / static_cast<double>(tp + fn);
  std::printf("static filter (tiny, seed 6): removed %zu of %zu (far from reference %zu, scattered %zu); precision %.3f, "
              "recall %.3f; dynamic recall %.3f, foliage recall %.3f; covered static kept %.3f\n",
              stats.input - stats.kept, stats.input, stats.far_from_reference, stats.scattered, precision, recall,
              static_cast<double>(dyn_removed) / static_cast<double>(dyn), static_cast<double>(crown_removed) / static_cast<double>(crown),
              static_cast<double>(covered_kept) / static_cast<double>(covered));
  EXPECT_GT(static_cast<double>(dyn_removed) / static_cast<double>(dyn), 0.9) << "cars and pedestrians";
  EXPECT_GT(static_cast<double>(crown_removed) / static_cast<double>(crown), 0.9) << "foliage";
  EXPECT_GT(static_cast<double>(covered_kept) / static_cast<double>(covered), 0.9) << "static surfaces the reference has";
  EXPECT_GT(recall, 0.9);
}

}  // namespace
}  // namespace sscreg::preprocess
