// The registration's settings file: every parameter reachable, bad files refused naming the
// key and line, nothing half-applied, and the report's "options" a valid file again.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/pipeline/config.hpp"

namespace sscreg::pipeline {
namespace {

using ::testing::HasSubstr;

TEST(RegisterConfig, SetsTheParametersItNamesAndLeavesTheRest) {
  RegisterOptions opts;
  RegisterConfig cfg;
  const Status st = parse_register_config(
      "fragmentation: fixed:20\nmotion: rigid\nssc:\n  axis_band: true\n  band_angle_deg: 25\n"
      "gicp: {max_iterations: 30, max_correspondence_distance_m: 0.5}\nplanar_voxels: {min_points: 60}\n"
      "static_filter: {enabled: true}\nquality: {enabled: false}\n",
      "cfg.yaml", opts, cfg);
  ASSERT_TRUE(st.ok()) << st.to_string();
  EXPECT_TRUE(opts.fragmenter.ssc.axis_band);
  EXPECT_EQ(opts.fragmenter.ssc.band_angle_deg, 25.0);
  EXPECT_EQ(opts.fine.gicp.max_iterations, 30);
  EXPECT_EQ(opts.fine.gicp.max_correspondence_distance_m, 0.5);
  EXPECT_EQ(opts.fine.voxels.min_points, 60u);
  EXPECT_TRUE(opts.geometric_filter);
  EXPECT_FALSE(opts.quality);
  const RegisterOptions defaults;
  EXPECT_EQ(opts.fine.source_voxel_m, defaults.fine.source_voxel_m);
  EXPECT_EQ(opts.fragmenter.frame_s, defaults.fragmenter.frame_s);
  // The flags wait for apply_job_flags (command-line flags may override them first).
  EXPECT_EQ(cfg.flags.fragmentation, "fixed:20");
  EXPECT_EQ(cfg.flags.motion, "rigid");
  EXPECT_EQ(opts.fragmenter.mode, fragment::FragmenterOptions::Mode::kSsc);
  ASSERT_TRUE(apply_job_flags(cfg.flags, opts).ok());
  EXPECT_EQ(opts.fragmenter.mode, fragment::FragmenterOptions::Mode::kFixed);
  EXPECT_EQ(opts.fragmenter.fixed_s, 20.0);
  EXPECT_EQ(opts.fine.motion, fine::PvGicpOptions::Motion::kRigid);
}

TEST(RegisterConfig, BadFilesAreRefusedNamingTheKeyAndNothingIsHalfApplied) {
  struct Case {
    const char* text;
    const char* expected;
  };
  const Case cases[] = {
      {"gicp:\n  max_iterations: 20\nssc:\n  axis_bnd: true\n", "'ssc.axis_bnd' (line 4): unknown key, 'ssc' has: voxel_size_m"},
      {"gicp:\n  max_iterations: 20\n  plane_epsilon: 2\n", "'gicp.plane_epsilon' (line 3): expected a number > 0 and <= 1, got 2"},
      {"gicp: {max_iterations: 2.5}\n", "'gicp.max_iterations' (line 1): expected an integer >= 1"},
      {"gicp: {max_iterations: many}\n", "expected an integer >= 1 and <= 10000, got 'many'"},
      {"ssc: {axis_band: maybe}\n", "'ssc.axis_band' (line 1): expected true or false, got 'maybe'"},
      {"fine: 3\n", "'fine' (line 1): expected a mapping"},
      {"finer: {a: 1}\n", "'finer' (line 1): unknown key, expected one of: fragmentation,"},
      {"gicp: {max_iterations: 20}\nmotion: curvy\n", "motion must be 'linear' or 'rigid', got 'curvy'"},
      {"gicp: {max_iterations: 20}\napply: sideways\n", "'apply' must be 'smooth', 'piecewise' or 'drift'"},
      {"gicp: [1, 2\n", "not valid YAML"},
      {"- a\n- b\n", "expected a mapping of sections and keys"},
      {"gicp: {max_iterations: 20}\n? [a, b]\n: 1\n", "line 2: a key must be a name"},
      {"planar_voxels: {min_points: 1e30}\n", "'planar_voxels.min_points' (line 1): expected an integer >= 0, got 1e30"},
      {"ssc: {normal_neighbors: 1e12}\n", "expected an integer >= 3 and <= 1000, got 1e12"},
  };
  for (const Case& c : cases) {
    RegisterOptions opts;
    RegisterConfig cfg;
    const Status st = parse_register_config(c.text, "bad.yaml", opts, cfg);
    ASSERT_FALSE(st.ok()) << c.text;
    EXPECT_EQ(st.code(), Code::kInvalidArgument) << c.text;
    EXPECT_THAT(st.message(), HasSubstr("bad.yaml")) << c.text;
    EXPECT_THAT(st.message(), HasSubstr(c.expected)) << c.text;
    EXPECT_EQ(opts.fine.gicp.max_iterations, RegisterOptions{}.fine.gicp.max_iterations) << "half-applied: " << c.text;
    EXPECT_TRUE(cfg.flags.motion.empty()) << c.text;
  }
  RegisterOptions opts;
  RegisterConfig cfg;
  const Status missing = load_register_config("/nonexistent/sscreg.yaml", opts, cfg);
  EXPECT_EQ(missing.code(), Code::kNotFound);
  EXPECT_THAT(missing.message(), HasSubstr("/nonexistent/sscreg.yaml"));
}

TEST(RegisterConfig, TheRecordedOptionsAreAValidFileThatReproducesThem) {
  RegisterOptions changed;
  changed.fragmenter.ssc.min_seed_area_m2 = 7.5;
  changed.fine.drift_time_slice_s = 0.0;
  changed.min_planar_voxels = 42;
  changed.fine.motion = fine::PvGicpOptions::Motion::kRigid;
  changed.fragmenter.stationary_frame_m = 0.0;
  const nlohmann::json recorded = registration_options_json(changed);
  EXPECT_EQ(recorded["ssc"]["min_seed_area_m2"], 7.5);
  EXPECT_EQ(recorded["motion"], "rigid");
  EXPECT_EQ(recorded["stops"], "off");
  RegisterOptions opts;
  RegisterConfig cfg;
  ASSERT_TRUE(parse_register_config(recorded.dump(), "report options", opts, cfg).ok());
  ASSERT_TRUE(apply_job_flags(cfg.flags, opts).ok());
  EXPECT_EQ(registration_options_json(opts), recorded);
}

TEST(RegisterConfig, AStopRuleSetInTheFileSurvivesTheDefaultFlagAndOffTurnsItOff) {
  RegisterOptions opts;
  RegisterConfig cfg;
  ASSERT_TRUE(parse_register_config("fragmenter: {stationary_frame_m: 2.5}\n", "f", opts, cfg).ok());
  RegisterOptions kept = opts;
  ASSERT_TRUE(apply_job_flags(cfg.flags, kept).ok());
  EXPECT_EQ(kept.fragmenter.stationary_frame_m, 2.5);
  JobFlags join = cfg.flags;
  join.stops = "join";
  ASSERT_TRUE(apply_job_flags(join, kept).ok());
  EXPECT_EQ(kept.fragmenter.stationary_frame_m, 2.5);
  JobFlags off = cfg.flags;
  off.stops = "off";
  ASSERT_TRUE(apply_job_flags(off, kept).ok());
  EXPECT_EQ(kept.fragmenter.stationary_frame_m, 0.0);
  ASSERT_TRUE(apply_job_flags(join, kept).ok());
  EXPECT_EQ(kept.fragmenter.stationary_frame_m, fragment::FragmenterOptions{}.stationary_frame_m) << "join after off: the default";
}

}  // namespace
}  // namespace sscreg::pipeline
