#include "core/pipeline/config.hpp"

#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <variant>
#include <vector>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

namespace sscreg::pipeline {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// One parameter: where it sits in the file, what it sets and which values it accepts.
struct Field {
  const char* section;
  const char* key;
  std::variant<double*, int*, std::size_t*, bool*> target;
  double min = 0.0, max = kInf;
  bool min_open = false;  ///< min itself not accepted (> min)
};

// The parameters of `o`, in the file's layout. One table for reading and printing.
std::vector<Field> fields(RegisterOptions& o) {
  auto& fr = o.fragmenter;
  auto& ssc = fr.ssc;
  auto& f = o.fine;
  auto& cs = o.coarse;
  return {
      {"fragmenter", "frame_s", &fr.frame_s, 0, kInf, true},
      {"fragmenter", "frame_m", &fr.frame_m, 0, kInf, true},
      {"fragmenter", "min_length_m", &fr.min_length_m},
      {"fragmenter", "max_duration_s", &fr.max_duration_s, 0, kInf, true},
      {"fragmenter", "stationary_frame_m", &fr.stationary_frame_m},
      {"fragmenter", "max_stop_join_s", &fr.max_stop_join_s},
      {"fragmenter", "stand_speed_mps", &fr.stand_speed_mps, 0, kInf, true},
      {"fragmenter", "min_stand_s", &fr.min_stand_s, 0, kInf},
      {"ssc", "voxel_size_m", &ssc.voxel_size_m, 0, kInf, true},
      {"ssc", "normal_neighbors", &ssc.normal_neighbors, 3, 1000},
      {"ssc", "max_iterations", &ssc.max_iterations, 1, 10000},
      {"ssc", "max_mean_displacement", &ssc.max_mean_displacement},
      {"ssc", "min_seed_area_m2", &ssc.min_seed_area_m2},
      {"ssc", "min_seed_share", &ssc.min_seed_share, 0, 1},
      {"ssc", "min_seed_points", &ssc.min_seed_points},
      {"ssc", "axis_band", &ssc.axis_band},
      {"ssc", "band_angle_deg", &ssc.band_angle_deg, 0, 90, true},
      {"reference", "voxel_size_m", &o.reference.voxel_size_m, 0, kInf, true},
      {"reference", "normal_neighbors", &o.reference.normal_neighbors, 3, 1000},
      {"fine", "source_voxel_m", &f.source_voxel_m, 0, kInf, true},
      {"fine", "target_margin_m", &f.target_margin_m},
      {"fine", "normal_neighbors", &f.normal_neighbors, 3, 1000},
      {"fine", "poles", &f.poles},
      {"fine", "min_poles", &f.min_poles, 1, kInf},
      {"fine", "max_pole_spread_m", &f.max_pole_spread_m, 0, kInf, true},
      {"fine", "min_pole_time_gap_s", &f.min_pole_time_gap_s, 0, kInf},
      {"fine", "min_pole_time_cover", &f.min_pole_time_cover, 0, 1},
      {"fine", "pole_time_reach_s", &f.pole_time_reach_s, 0, kInf},
      {"fine", "min_pole_coverage", &f.min_pole_coverage, 0, 1},
      {"fine", "pole_across", &f.pole_across},
      {"fine", "pole_curve", &f.pole_curve},
      {"fine", "min_poles_for_curve", &f.min_poles_for_curve, 3, kInf},
      {"fine", "rate_prior", &f.rate_prior},
      {"fine", "max_drift_span_s", &f.max_drift_span_s},
      {"fine", "stop_drift_order", &f.stop_drift_order, 1, 3},
      {"fine", "stop_refit_lower_order", &f.stop_refit_lower_order},
      {"fine", "stop_poles_choose", &f.stop_poles_choose},
      {"fine", "stop_ends_choose", &f.stop_ends_choose},
      {"fine", "stop_pole_gain", &f.stop_pole_gain, 0, 1},
      {"fine", "stop_anchor_weight", &f.stop_anchor_weight, 0, kInf},
      {"fine", "stop_anchored_always", &f.stop_anchored_always},
      {"fine", "stop_anchor_neighbour_side", &f.stop_anchor_neighbour_side},
      {"fine", "stop_blind_heading", &f.stop_blind_heading},
      {"fine", "long_blind_heading", &f.long_blind_heading},
      {"fine", "long_static_filter", &f.long_static_filter},
      {"fine", "stop_knot_s", &f.stop_knot_s, 0, kInf},
      {"fine", "stop_knot_smoothing", &f.stop_knot_smoothing, 0, kInf},
      {"fine", "long_knot_s", &f.long_knot_s, 0, kInf},
      {"fine", "long_from_s", &f.long_from_s, 0, kInf},
      {"fine", "stop_neighbour_window_s", &f.stop_neighbour_window_s, 0, 20},
      {"fine", "min_information_for_drift", &f.min_information_for_drift, 0, 1},
      {"fine", "drift_time_slice_s", &f.drift_time_slice_s},
      {"poles", "cell_m", &f.pole.cell_m, 0, kInf, true},
      {"poles", "slice_m", &f.pole.slice_m, 0, kInf, true},
      {"poles", "max_footprint_m", &f.pole.max_footprint_m, 0, kInf, true},
      {"poles", "clearance_m", &f.pole.clearance_m, 0, kInf},
      {"poles", "min_slice_points", &f.pole.min_slice_points, 1, kInf},
      {"poles", "min_height_m", &f.pole.min_height_m, 0, kInf, true},
      {"poles", "max_offset_m", &f.pole.max_offset_m, 0, kInf, true},
      {"planar_voxels", "voxel_size_m", &f.voxels.voxel_size_m, 0, kInf, true},
      {"planar_voxels", "min_points", &f.voxels.min_points},
      {"planar_voxels", "max_angle_deg", &f.voxels.max_angle_deg, 0, 90, true},
      {"planar_voxels", "min_consistency", &f.voxels.min_consistency, 0, 1},
      {"planar_voxels", "reselect_at_fit", &f.reselect_at_fit},
      {"gicp", "max_iterations", &f.gicp.max_iterations, 1, 10000},
      {"gicp", "max_correspondence_distance_m", &f.gicp.max_correspondence_distance_m, 0, kInf, true},
      {"gicp", "rotation_eps_rad", &f.gicp.rotation_eps_rad, 0, kInf, true},
      {"gicp", "translation_eps_m", &f.gicp.translation_eps_m, 0, kInf, true},
      {"gicp", "to_fixed_point", &f.gicp.to_fixed_point},
      {"gicp", "covariance_neighbors", &f.covariance.num_neighbors, 3, 1000},
      {"gicp", "plane_epsilon", &f.covariance.plane_epsilon, 0, 1, true},
      {"coarse_stage", "accept_overlap", &cs.accept_overlap, 0, 1},
      {"coarse_stage", "search_margin_m", &cs.search_margin_m},
      {"coarse_stage", "drive_margin_m", &cs.drive_margin_m},
      {"coarse_stage", "min_overlap", &cs.min_overlap, 0, 1},
      {"coarse_fragment", "voxel_m", &cs.fragment.voxel_m, 0, kInf, true},
      {"coarse_fragment", "max_keypoints", &cs.fragment.max_keypoints, 3, kInf},
      {"coarse_fragment", "top_k", &cs.fragment.top_k, 3, kInf},
      {"coarse_fragment", "min_overlap", &cs.fragment.min_overlap, 0, 1},
      {"coarse_drive", "voxel_m", &cs.drive.voxel_m, 0, kInf, true},
      {"coarse_drive", "max_keypoints", &cs.drive.max_keypoints, 3, kInf},
      {"coarse_drive", "top_k", &cs.drive.top_k, 3, kInf},
      {"input", "check_crs_units", &o.check_crs_units},
      {"outliers", "enabled", &o.remove_outliers},
      {"outliers", "global_test", &o.outliers_global_test},
      {"outliers", "neighbors", &o.outliers.neighbors, 1, 1000},
      {"outliers", "std_ratio", &o.outliers.std_ratio, 0, kInf, true},
      {"outliers", "local_ratio", &o.outliers.local_ratio, 1, kInf, true},
      {"outliers", "max_scattering", &o.outliers.max_scattering, 0, 1},
      {"static_filter", "enabled", &o.geometric_filter},
      {"static_filter", "max_reference_distance_m", &o.static_filter.max_reference_distance_m, 0, kInf, true},
      {"static_filter", "max_scattering", &o.static_filter.max_scattering, 0, 1},
      {"static_filter", "thinning_voxel_m", &o.static_filter.thinning_voxel_m, 0, kInf, true},
      {"failure", "min_fitness", &o.min_fitness, 0, 1},
      {"failure", "min_planar_voxels", &o.min_planar_voxels},
      {"failure", "max_translation_std_m", &o.max_translation_std_m, 0, kInf, true},
      {"failure", "weak_translation_ratio", &o.weak_translation_ratio, 0, 1},
      {"failure", "degenerate_mode_ratio", &o.degenerate_mode_ratio, 0, 1},
      {"quality", "enabled", &o.quality},
      {"quality", "bad_mean_abs_m", &o.quality_options.bad_mean_abs_m, 0, kInf, true},
  };
}

std::string accepted(const Field& f, const char* kind) {
  if (std::holds_alternative<bool*>(f.target)) return "true or false";
  std::string s = fmt::format("{} {} {}", kind, f.min_open ? ">" : ">=", f.min);
  if (f.max < kInf) s += fmt::format(" and <= {}", f.max);
  return s;
}

template <typename T>
Status read_number(const YAML::Node& v, const Field& f, const std::string& where, T* out) {
  double d = 0.0;
  try {
    d = v.as<double>();
  } catch (const YAML::Exception&) {
    return invalid_argument("{}: expected {}, got '{}'", where, accepted(f, std::is_integral_v<T> ? "an integer" : "a number"),
                            v.IsScalar() ? v.Scalar() : std::string("a ") + (v.IsMap() ? "mapping" : "list"));
  }
  const bool integral = std::is_integral_v<T>;
  // An integer field also stops where its type does (casting beyond it is undefined).
  const double max = integral ? std::min(f.max, static_cast<double>(std::numeric_limits<T>::max())) : f.max;
  const bool in_range = std::isfinite(d) && (f.min_open ? d > f.min : d >= f.min) && d <= max;
  if (!in_range || (integral && d != std::floor(d)))
    return invalid_argument("{}: expected {}, got {}", where, accepted(f, integral ? "an integer" : "a number"), v.Scalar());
  *out = static_cast<T>(d);
  return {};
}

Status read_field(const YAML::Node& v, const Field& f, const std::string& where) {
  return std::visit(
      [&](auto* p) -> Status {
        if constexpr (!std::is_same_v<decltype(p), bool*>) {
          return read_number(v, f, where, p);
        } else {
          try {
            *p = v.as<bool>();
          } catch (const YAML::Exception&) {
            return invalid_argument("{}: expected true or false, got '{}'", where, v.IsScalar() ? v.Scalar() : "a mapping or list");
          }
          return {};
        }
      },
      f.target);
}

Status read_string(const YAML::Node& v, const std::string& where, std::string& out) {
  if (!v.IsScalar()) return invalid_argument("{}: expected a string", where);
  out = v.Scalar();
  return {};
}

}  // namespace

Status parse_register_config(const std::string& text, const std::string& name, RegisterOptions& opts, RegisterConfig& config) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    return invalid_argument("{}: not valid YAML: {}", name, e.what());
  }
  if (root.IsNull()) return {};
  if (!root.IsMap()) return invalid_argument("{}: expected a mapping of sections and keys (sscreg register --print-config)", name);
  RegisterOptions o = opts;  // applied only when the whole file is good
  RegisterConfig c = config;
  const std::vector<Field> table = fields(o);
  std::vector<std::string> sections;
  for (const auto& f : table)
    if (sections.empty() || sections.back() != f.section) sections.emplace_back(f.section);
  for (const auto& kv : root) {
    if (!kv.first.IsScalar()) return invalid_argument("{}: line {}: a key must be a name", name, kv.first.Mark().line + 1);
    const std::string key = kv.first.Scalar();
    const YAML::Node& v = kv.second;
    const std::string where = fmt::format("{}: '{}' (line {})", name, key, kv.first.Mark().line + 1);
    if (key == "fragmentation") SSCREG_TRY(read_string(v, where, c.flags.fragmentation));
    else if (key == "coarse") SSCREG_TRY(read_string(v, where, c.flags.coarse));
    else if (key == "motion") SSCREG_TRY(read_string(v, where, c.flags.motion));
    else if (key == "stops") SSCREG_TRY(read_string(v, where, c.flags.stops));
    else if (key == "apply") SSCREG_TRY(read_string(v, where, c.apply));
    else if (key == "plain_gicp") {
      try {
        c.flags.plain_gicp = v.as<bool>();
      } catch (const YAML::Exception&) {
        return invalid_argument("{}: expected true or false", where);
      }
    } else if (std::find(sections.begin(), sections.end(), key) != sections.end()) {
      if (!v.IsMap()) return invalid_argument("{}: expected a mapping of the section's keys", where);
      for (const auto& kv2 : v) {
        if (!kv2.first.IsScalar()) return invalid_argument("{}: line {}: a key must be a name", name, kv2.first.Mark().line + 1);
        const std::string k2 = kv2.first.Scalar();
        const std::string where2 = fmt::format("{}: '{}.{}' (line {})", name, key, k2, kv2.first.Mark().line + 1);
        const Field* field = nullptr;
        std::string known;
        for (const auto& f : table) {
          if (key != f.section) continue;
          if (k2 == f.key) field = &f;
          known += (known.empty() ? "" : ", ") + std::string(f.key);
        }
        if (!field) return invalid_argument("{}: unknown key, '{}' has: {}", where2, key, known);
        SSCREG_TRY(read_field(kv2.second, *field, where2));
      }
    } else {
      std::string known = "fragmentation, coarse, motion, stops, plain_gicp, apply";
      for (const auto& s : sections) known += ", " + s;
      return invalid_argument("{}: unknown key, expected one of: {}", where, known);
    }
  }
  if (!c.apply.empty() && !drift::apply_mode_from(c.apply))
    return invalid_argument("{}: 'apply' must be 'smooth', 'piecewise' or 'drift', got '{}'", name, c.apply);
  // The flags' values are checked where they are applied; check them now so that a bad file
  // fails here, naming the file.
  RegisterOptions probe = o;
  if (const Status st = apply_job_flags(c.flags, probe); !st.ok()) return invalid_argument("{}: {}", name, st.message());
  opts = o;
  config = c;
  return {};
}

Status load_register_config(const std::string& path, RegisterOptions& opts, RegisterConfig& config) {
  std::ifstream in(path);
  if (!in) return not_found("{}: cannot read the config file", path);
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_register_config(ss.str(), path, opts, config);
}

Status check_reference_settings(const RegisterOptions& daemon, const RegisterOptions& job, const std::string& name) {
  auto differs = [&](const char* key, double d, double j) -> Status {
    if (d == j) return {};
    return invalid_argument("{}: '{}' is {:g} but the daemon's reference is indexed with {:g}: the reference is indexed "
                            "once for every job, so set it in the daemon's registration settings (sscregd "
                            "--registration-config), or leave it out",
                            name, key, j, d);
  };
  SSCREG_TRY(differs("reference.voxel_size_m", daemon.reference.voxel_size_m, job.reference.voxel_size_m));
  SSCREG_TRY(differs("reference.normal_neighbors", daemon.reference.normal_neighbors, job.reference.normal_neighbors));
  return differs("gicp.plane_epsilon", daemon.fine.covariance.plane_epsilon, job.fine.covariance.plane_epsilon);
}

nlohmann::json register_parameters_json(const RegisterOptions& opts) {
  RegisterOptions copy = opts;
  nlohmann::json j = nlohmann::json::object();
  for (const auto& f : fields(copy))
    std::visit([&](auto* p) { j[f.section][f.key] = *p; }, f.target);
  return j;
}

}  // namespace sscreg::pipeline
