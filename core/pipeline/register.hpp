#pragma once
/// \file One registration job from files: read the drive, fragment it (SSC), find each
/// fragment's initial pose (the georeference, checked; ISS + FPFH + GROR where it fails),
/// register it to the reference (PV-GICP), write report.json and registered.las.

#include <functional>
#include <optional>
#include <memory>
#include <stop_token>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/base/status.hpp"
#include "core/coarse/coarse.hpp"
#include "core/drift/correction.hpp"
#include "core/fine/pv_gicp.hpp"
#include "core/fragment/fragmenter.hpp"
#include "core/preprocess/outliers.hpp"
#include "core/preprocess/static_filter.hpp"
#include "core/quality/stable_patches.hpp"
#include "core/reference/reference_index.hpp"

namespace sscreg::pipeline {

/// How each fragment finds its initial pose. Drives arrive georeferenced, so the georeference
/// (identity) is checked first: it is kept when enough of the fragment lies on the reference.
/// Otherwise coarse registration runs against the reference crop around the fragment and the
/// candidates (identity, the drive prior, the coarse pose) compete by overlap after a short
/// GICP at the coarse resolution. When the whole drive is off (most fragments fail the check),
/// a drive-level coarse registration first gives every fragment a prior.
struct CoarseStageOptions {
  enum class Mode { kAuto, kAlways, kOff };
  Mode mode = Mode::kAuto;         ///< always: coarse for every fragment (the choice still decides); off: identity only
  coarse::CoarseOptions fragment;  ///< per fragment (0.3 m)
  coarse::CoarseOptions drive = [] {
    coarse::CoarseOptions o;
    o.voxel_m = 0.6;
    o.max_keypoints = 5000;
    return o;
  }();
  double accept_overlap = 0.5;     ///< identity (or the prior) kept without coarse at or above
  double search_margin_m = 10.0;   ///< reference crop around a fragment for its coarse stage
  double drive_margin_m = 80.0;    ///< reference crop around the drive for the drive prior
  double min_overlap = 0.3;        ///< below, after the choice: the fragment failed
};

struct RegisterOptions {
  CoarseStageOptions coarse;
  fragment::FragmenterOptions fragmenter;
  fine::PvGicpOptions fine;
  reference::ReferenceOptions reference;
  /// Refuse a drive or a reference whose CRS declares coordinates in other units than metres
  /// (feet, degrees: core/io/crs.hpp); off when a file's declaration is known to be wrong.
  bool check_crs_units = true;
  /// Use the ASPRS classification, when the file has one, to keep only static classes
  /// (ground 2, building 6, road 11, and unclassified 0/1).
  bool use_classification = true;
  /// Without usable classes: drop points far from the reference and foliage scatter. Off by
  /// default: it lowers the error above the floor but makes SSC grow longer fragments, and
  /// the absolute error rises (docs/BENCHMARKS.md).
  bool geometric_filter = false;
  preprocess::StaticFilterOptions static_filter;
  /// Statistical outlier removal [3.1] on the working points (before the geometric filter and
  /// fragmentation); removed points are still written, corrected like their neighbours.
  bool remove_outliers = false;
  bool outliers_global_test = false;  ///< PCL's global test instead of the density-aware one
  preprocess::OutlierOptions outliers;
  double min_fitness = 0.3;  ///< below: the fragment failed
  /// Fewer planar voxels than this (1 m voxels: about as many m2 of planar surface seen by both
  /// clouds): the fragment failed, too little to register on (PV-GICP only).
  std::size_t min_planar_voxels = 100;
  /// The fragment's weakest translation standard deviation (the report's uncertainty, a lower
  /// bound) above this: failed, its shift is not determined (a park without facades; SSC
  /// fragments stay below 2 mm on the simulator, fixed 10 s ones in the park reach 10 mm).
  double max_translation_std_m = 0.005;
  /// A fragment whose translation information (rotation marginalised) has min/max eigenvalue
  /// below this is flagged `weak_translation` (e.g. a park: nothing constrains across the street).
  double weak_translation_ratio = 0.003;  ///< the same as fine.min_information_for_drift
  /// A Hessian mode (fine::hessian_modes) below this share of the largest is reported degenerate.
  double degenerate_mode_ratio = 5e-3;
  /// How registered.las is corrected: smooth (interpolated in time between fragment
  /// centres, no steps at boundaries) or piecewise (each point by its fragment).
  /// How registered.las is corrected (drift::ApplyMode). kDrift, the default: on 28 simulated
  /// drives of the street and coarse presets its static points' mean error is 5.4 mm against the
  /// smooth correction's 11.1 (docs/BENCHMARKS.md, "The corrected cloud follows each fragment's
  /// drift").
  drift::ApplyMode apply = drift::ApplyMode::kDrift;
  /// With apply kDrift: over this many seconds on either side of a join, a point's correction
  /// blends its fragment's pose with its neighbour's (drift::Correction); 1 and 4 s were no better.
  double drift_blend_s = 2.0;
  /// Also register with fixed-interval fragments of this many seconds (0: not) and put its
  /// drift beside SSC's in the report ("drift.fixed"), failed fixed fragments interpolated
  /// from their neighbours and marked.
  double compare_fixed_s = 0.0;
  /// Write registered.las (the comparison run does not).
  bool write_cloud = true;
  /// Write the corrected drive compressed, as registered.laz, instead of registered.las.
  bool compress_cloud = false;
  /// M3C2 on stable patches per fragment, after registration [4.2].
  bool quality = true;
  quality::QualityOptions quality_options;
};

struct RegisterInput {
  std::string source;
  std::vector<std::string> references;
  std::string trajectory;  ///< optional
  std::string out_dir;
  /// A reference index already built (the daemon keeps one in memory): used instead of
  /// reading `references`, and the job runs in its frame.
  std::shared_ptr<const reference::ReferenceIndex> reference;
  /// Seconds spent preparing `reference` for this job alone (sscreg register's cache load
  /// or build): reported in timing.reference_s with any tile assembly (the daemon's index,
  /// built once for all jobs, counts 0).
  double reference_prepared_s = 0.0;
  /// Further files of the same drive (a delivery split by size, time or tile), registered with
  /// `source` as one drive; each is written corrected to its own registered-NAME file.
  std::vector<std::string> more_sources = {};
};

/// `source` and `more_sources`, in order.
std::vector<std::string> source_files(const RegisterInput& in);
/// The corrected cloud's file name for each of source_files(in): registered.las (.laz) for a
/// single file, else registered-NAME.las (.laz) with NAME each file's own stem.
std::vector<std::string> cloud_names(const RegisterInput& in, const RegisterOptions& opts);

/// The corrected drive's file name in the output directory: registered.las or registered.laz.
std::string cloud_name(const RegisterOptions& opts);

/// The job flags users give, CLI and API alike ("" keeps a default).
struct JobFlags {
  std::string fragmentation;  ///< "ssc" | "fixed:SECONDS"
  std::string coarse;         ///< "auto" | "always" | "off"
  bool plain_gicp = false;
  std::string motion;         ///< "linear" | "rigid"
  std::string stops;          ///< "join" | "off"
};

/// Applies them to `opts`. Errors name the flag and what it accepts.
Status apply_job_flags(const JobFlags& flags, RegisterOptions& opts);

/// The settings a job runs with, in the config file's layout (core/pipeline/config.hpp): the
/// flags and every parameter; a valid --config file. The report records it as "options".
nlohmann::json registration_options_json(const RegisterOptions& opts);

/// The settings a reference is indexed with for jobs of these options: the reference's own,
/// its covariances regularised as the drive's (gicp.plane_epsilon).
reference::ReferenceOptions reference_options(const RegisterOptions& opts);

/// Progress: (stage, done, total, points): `points` the points the stage has finished so far
/// (fine and quality: those of the finished fragments), 0 where a stage does not count them.
using Progress = std::function<void(const std::string& stage, std::size_t done, std::size_t total, std::size_t points)>;

/// Runs the job; returns the report (also written to out_dir/report.json). A stop request
/// is honoured between stages and fragments: the result is then Code::kCancelled and
/// nothing is written to out_dir but partial temporaries that are removed.
Result<nlohmann::json> register_drive(const RegisterInput& in, const RegisterOptions& opts = {},
                                      const Progress& progress = {}, std::stop_token stop = {});

/// What a finished job's user must know though it finished (from register_drive's report):
/// that no fragment registered, that some did not, that some fail the quality check, that the
/// corrected cloud could not declare the reference's CRS. Empty when there is nothing to say. The CLI prints them, the daemon
/// keeps them with the job (Job.warning).
std::vector<std::string> outcome_warnings(const nlohmann::json& report);

/// True when the report has fragments and none of them registered: the corrected cloud is the
/// drive as delivered (`sscreg register` exits 4; a daemon job says so in its warning).
bool nothing_registered(const nlohmann::json& report);

}  // namespace sscreg::pipeline
