#pragma once
/// \file Synthetic urban MLS drives with ground truth (`sscreg simulate`): a street corridor
/// scene, a drifting MLS platform with rotating profilers, an airborne-like and an MLS
/// reference, all written as LAS with UTM-like coordinates. docs/SIMULATOR.md describes the
/// outputs and the truth.

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "core/base/status.hpp"
#include "core/sim/drift.hpp"
#include "core/sim/scene.hpp"

namespace sscreg::sim {

/// Everything that defines a drive. Presets fill it (see preset()).
struct DriveConfig {
  std::string preset = "street";
  std::uint64_t seed = 1;
  // Scene (street frame; x along the street).
  double street_length_m = 400.0;
  double park_from = 0.55, park_to = 0.7;  ///< stretch without buildings, as fractions of the length
  double block_min_m = 45.0, block_max_m = 80.0;  ///< building blocks between side streets
  int parked_cars_per_100m = 6;
  int moving_cars = 6;
  int pedestrians = 12;
  // Platform.
  double cruise_speed_mps = 6.0;
  double stop_at = 0.35;       ///< traffic light position, fraction of the outbound leg
  double stop_s = 20.0;        ///< waiting time at the light
  double sensor_height_m = 2.3;
  // Profilers (one per tilt; each tilted about the vertical away from the across-track plane).
  std::vector<double> head_tilt_deg = {25.0, -25.0};
  double profile_hz = 40.0;
  int points_per_profile = 450;
  double range_noise_m = 0.003;
  /// Share of the drive's returns that come from the air instead (dust, rain, birds: label
  /// noise, ASPRS 7), at a uniform range between 1 m and the surface the ray was cast at; their
  /// own random stream, so 0 leaves every other draw as it was.
  double noise_returns = 0.0;
  double max_range_m = 120.0;
  // Drift.
  double max_translation_m = 0.15;
  double max_rotation_deg = 0.15;
  double reset_ratio = 0.6;
  /// A constant error of the recorded positions from the drive's start on, along the street,
  /// across it and up (m): the drift above grows from zero, so without it the recorded drive is
  /// exact at its start.
  Eigen::Vector3d initial_error_m = Eigen::Vector3d::Zero();
  // Large initial error (coarse preset): applied to the whole recorded drive.
  bool global_offset = false;
  Eigen::Vector3d global_translation_m = Eigen::Vector3d(35.0, -22.0, 4.0);
  double global_yaw_deg = 25.0;
  // Reference.
  double als_points_per_m2 = 30.0;
  double als_noise_m = 0.02;
  /// Which parts the reference holds (point_source_id 1 and 2): the airborne scan, the mobile run.
  bool reference_airborne = true;
  bool reference_mobile = true;
  double ref_mls_speed_mps = 7.0;
  double ref_mls_profile_hz = 100.0;     ///< dense, like a Z+F profiler: 7 cm between profiles
  int ref_mls_points_per_profile = 1000;
  double ref_mls_noise_m = 0.004;
  // Placement.
  Eigen::Vector3d utm_origin = Eigen::Vector3d(691000.0, 5334000.0, 519.0);  ///< Munich-like, UTM 32N
  double street_azimuth_deg = 32.0;  ///< direction of the street's x axis, counter-clockwise from east
  double gps_start_s = 302400.0;     ///< GPS week seconds at the start of the drive
  bool classify_source = false;      ///< write ASPRS classes into source.las too

  nlohmann::json to_json() const;
};

/// Names of the presets: tiny, street, park, coarse, city.
std::vector<std::string> preset_names();
/// A preset's configuration with `seed`; fails for an unknown name.
Result<DriveConfig> preset(const std::string& name, std::uint64_t seed);

/// One sample of the platform trajectory (street frame).
struct TrajectorySample {
  double t = 0.0;                   ///< GPS time, s
  Eigen::Vector3d sensor = Eigen::Vector3d::Zero();  ///< sensor position, m
  double heading = 0.0;             ///< rad, counter-clockwise from the street's x axis
  double s = 0.0;                   ///< arc length travelled, m
};

/// A simulated return.
struct SimPoint {
  Eigen::Vector3d recorded_abs;  ///< as the drifting system records it (absolute)
  Eigen::Vector3d true_abs;      ///< where it really is (absolute, sensor noise included)
  double t = 0.0;                ///< GPS time
  float scan_angle_deg = 0.0f;
  std::uint16_t intensity = 0;
  std::uint32_t primitive = 0;   ///< scene primitive hit
  Label label = Label::kRoad;
  std::uint8_t head = 0;
  float noise_m = 0.0f;          ///< range noise added, m
  std::uint64_t ray_key = 0;     ///< seeds the volumetric draws of this ray (Scene::cast)
};

/// A drive: scene, trajectory, drift and the scanners. Deterministic in (config, seed);
/// immutable after construction; the scan functions are thread-safe.
class UrbanDrive {
 public:
  explicit UrbanDrive(DriveConfig config);

  const DriveConfig& config() const { return config_; }
  const Scene& scene() const { return scene_; }           ///< everything, dynamic objects included
  const Scene& static_scene() const { return static_scene_; }  ///< what the reference sees
  const std::vector<TrajectorySample>& trajectory() const { return traj_; }
  const DriftModel& drift() const { return drift_; }
  double t_begin() const { return traj_.front().t; }
  double t_end() const { return traj_.back().t; }
  double t_uturn_end() const { return t_uturn_end_; }
  std::pair<double, double> stop_interval() const { return stop_; }

  /// Street frame -> absolute (true) coordinates.
  const Eigen::Matrix4d& T_abs_local() const { return T_abs_local_; }
  /// The large initial error applied to recorded coordinates (identity unless global_offset).
  const Eigen::Matrix4d& T_offset() const { return T_offset_; }

  /// Sensor position and heading at time t (linear between 100 Hz samples; street frame).
  TrajectorySample pose_at(double t) const;

  /// True absolute position of a recorded absolute point taken at GPS time t (exact
  /// inverse of the drift and the global offset).
  Eigen::Vector3d true_position(const Eigen::Vector3d& recorded_abs, double t) const;
  /// Recorded absolute position of a true absolute point at time t.
  Eigen::Vector3d recorded_position(const Eigen::Vector3d& true_abs, double t) const;
  /// The rigid error at time t as a 4x4 (true absolute -> recorded absolute).
  Eigen::Matrix4d error_transform(double t) const;

  /// Number of source profiles (per head) and the time of profile j.
  std::size_t profile_count() const;
  double profile_time(std::size_t j) const;
  /// Source returns of profiles [j0, j1), in time order.
  void scan_source(std::size_t j0, std::size_t j1, std::vector<SimPoint>& out) const;

  /// Reference: the airborne scan of strip k of `als_strip_count()` (x slices) and the
  /// reference MLS profiles [j0, j1) of `ref_mls_profile_count()`. recorded == true.
  std::size_t als_strip_count() const;
  void scan_als(std::size_t strip, std::vector<SimPoint>& out) const;
  std::size_t ref_mls_profile_count() const;
  void scan_ref_mls(std::size_t j0, std::size_t j1, std::vector<SimPoint>& out) const;

 private:
  void build_scene();
  void build_trajectory();
  void scan_profile(const Scene& scene, const TrajectorySample& pose, double t0, double profile_dt, int points,
                    const std::vector<double>& tilts, double noise, std::uint64_t stream, std::size_t j,
                    bool drifted, std::vector<SimPoint>& out) const;
  Eigen::Vector3d to_abs(const Eigen::Vector3d& local) const;

  DriveConfig config_;
  Scene scene_, static_scene_;
  std::vector<TrajectorySample> traj_, ref_traj_;
  DriftModel drift_;
  double t_uturn_end_ = 0.0;
  std::pair<double, double> stop_{0.0, 0.0};
  Eigen::Matrix4d T_abs_local_ = Eigen::Matrix4d::Identity();
  Eigen::Matrix4d T_offset_ = Eigen::Matrix4d::Identity();
  double road_half_width_ = 5.0;
};

/// Road surface height of the scene at (x, y), street frame (for tests of the truth).
double road_height(double x, double y);

/// Progress callback: (stage, fraction done 0..1).
using SimProgress = std::function<void(const std::string&, double)>;

/// What write_drive produced.
struct SimulateSummary {
  std::uint64_t source_points = 0, reference_points = 0, als_points = 0, ref_mls_points = 0;
  double duration_s = 0.0, trajectory_length_m = 0.0;
  double seconds = 0.0;  ///< wall time
  nlohmann::json to_json() const;
};

/// Simulates the drive and writes source.las, truth.las, reference.las, trajectory.csv,
/// truth_trajectory.csv and truth.json into `out_dir` (created if missing), streaming.
Result<SimulateSummary> write_drive(const DriveConfig& config, const std::string& out_dir,
                                    const SimProgress& progress = {});

}  // namespace sscreg::sim
