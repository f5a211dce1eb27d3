#include "core/pipeline/register.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <map>
#include <optional>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <tbb/parallel_for.h>

#include "core/drift/correction.hpp"
#include "core/drift/drift_analysis.hpp"
#include "core/io/atomic_file.hpp"
#include "core/report/html_report.hpp"
#include "core/io/las_header.hpp"
#include "core/io/crs.hpp"
#include "core/io/point_io.hpp"
#include "core/io/trajectory.hpp"
#include "core/pipeline/config.hpp"
#include "core/pipeline/initial_pose.hpp"
#include "core/pipeline/stop_choice.hpp"
#include "core/pipeline/stop_refits.hpp"
#include "core/pipeline/input_checks.hpp"
#include "core/pipeline/stand_in.hpp"
#include "core/preprocess/static_filter.hpp"
#include "core/preprocess/voxel_grid.hpp"

namespace sscreg::pipeline {

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

bool static_class(std::uint8_t c) { return c == 0 || c == 1 || c == 2 || c == 6 || c == 11; }

// The fragment's motion model and, when it drifts, how much across the fragment: the pose
// rate per second and the shift and turn between its start and end at its centroid.
nlohmann::json motion_json(const fine::PvGicpResult& r) {
  if (!r.drifting) return r.motion_note.empty() ? nlohmann::json{{"model", "rigid"}} : nlohmann::json{{"model", "rigid"}, {"why", r.motion_note}};
  const Eigen::Vector3d w = r.drift.rate.head<3>(), v = r.drift.rate.tail<3>();
  // The rate is about the pose's centre in the reference's frame; the fragment's centroid is a
  // source point: placed first (a drive that arrives metres and degrees off its georeference
  // would otherwise take the turn rate times that offset as a shift rate).
  const Eigen::Vector3d placed = (r.gicp.T_target_source * r.drift_centre.homogeneous()).head<3>();
  const Eigen::Vector3d at_centre = w.cross(placed - r.drift.centre) + v;  // displacement per unit tau
  const double h = r.half_duration_s;
  if (!r.drift.knots.empty()) {  // knotted (fine.stop_knot_s): the shift and turn between its ends at its centroid
    const Eigen::Matrix4d D = r.drift.at(1.0) * r.drift.at(-1.0).inverse();
    const Eigen::Vector3d shift = (D * placed.homogeneous()).head<3>() - placed;
    return {{"model", "knots"},
            {"knots", r.drift.knots.size()},
            {"knot_s", r.drift.knot_dtau * h},
            {"iterations", r.drift_iterations},
            {"t_mid", r.t_mid},
            {"half_duration_s", h},
            {"start_to_end_turn_deg", Eigen::AngleAxisd(Eigen::Matrix3d(D.topLeftCorner<3, 3>())).angle() * 180.0 / M_PI},
            {"start_to_end_shift_m", shift.norm()}};
  }
  static const char* models[4] = {"linear", "linear", "quadratic", "cubic"};
  nlohmann::json j = {{"model", models[std::clamp(r.drift_order, 1, 3)]},
          {"iterations", r.drift_iterations},
          {"rate_information_ratio", r.rate_information_ratio},
          {"t_mid", r.t_mid},
          {"half_duration_s", h},
          {"rotation_rate_deg_per_s", {w.x() / h * 180.0 / M_PI, w.y() / h * 180.0 / M_PI, w.z() / h * 180.0 / M_PI}},
          {"shift_rate_m_per_s", {at_centre.x() / h, at_centre.y() / h, at_centre.z() / h}},
          {"start_to_end_turn_deg", 2.0 * w.norm() * 180.0 / M_PI},
          {"start_to_end_shift_m", 2.0 * at_centre.norm()}};
  // The curve: how far the middle of the span lies off the straight line between its ends.
  if (r.drift_order >= 2) {
    const Eigen::Vector3d w2 = r.drift.curve.head<3>(), bend = w2.cross(placed - r.drift.centre) + r.drift.curve.tail<3>();
    j["curve_at_middle_m"] = {-bend.x(), -bend.y(), -bend.z()};
    j["curve_turn_at_middle_deg"] = w2.norm() * 180.0 / M_PI;
    const Eigen::Matrix3d& cc = r.curve_covariance;
    j["curve_std_m"] = {std::sqrt(std::max(0.0, cc(0, 0))), std::sqrt(std::max(0.0, cc(1, 1))), std::sqrt(std::max(0.0, cc(2, 2)))};
  }
  return j;
}

// The pole correction: what was found and what it did.
nlohmann::json poles_json(const fine::PvGicpResult& r, bool enabled, const Eigen::Vector3d& origin) {
  if (!enabled) return {{"applied", false}, {"why", "fine.poles is off"}};
  nlohmann::json found = nlohmann::json::array();
  for (std::size_t i = 0; i < r.poles.size(); ++i) {
    const auto& p = r.poles[i];
    const Eigen::Vector2d ref = p.target_centre + origin.head<2>(), frag = p.source_centre + origin.head<2>();
    found.push_back({{"axis_xy", {ref.x(), ref.y()}},
                     {"fragment_axis_xy", {frag.x(), frag.y()}},
                     {"gps_time", p.time},
                     {"height_m", p.height_m},
                     {"radius_m", p.radius},
                     {"rms_m", p.rms_m},
                     {"points", {p.source_points, p.target_points}},
                     {"offset_m", i < r.pole_offsets_m.size() ? r.pole_offsets_m[i] : 0.0}});
  }
  return {{"applied", r.pole_applied},
          {"shift_m", r.pole_shift_m},
          {"across_shift_m", r.pole_across_shift_m},
          {"rate_m_per_s", r.pole_rate_m_per_s},
          {"curve_m_per_s2", r.pole_curve_m_per_s2},
          {"across_curve_m_per_s2", r.pole_across_curve_m_per_s2},
          {"across_rate_m_per_s", r.pole_across_rate_m_per_s},
          {"coverage", r.pole_coverage},
          {"direction", {r.pole_direction.x(), r.pole_direction.y(), r.pole_direction.z()}},
          {"poles", found},
          {"why", r.pole_note}};
}

// The fragment's pose uncertainty: Cov = s^2 H^-1 with the a-posteriori variance factor
// s^2 = cost / (N - 6) (our covariances are shape-only), moved from the job origin to the
// fragment centroid (the translation then means "at the fragment"). Neighbouring residuals are
// correlated, so this is a lower bound on the true uncertainty.
struct Uncertainty {
  Eigen::Matrix<double, 6, 6> cov = Eigen::Matrix<double, 6, 6>::Zero();
  double weakest_std = 0.0;  ///< m, the largest translation standard deviation
  Eigen::Vector3d weakest_dir = Eigen::Vector3d::Zero();
};

Uncertainty uncertainty_at(const fine::GicpResult& g, const Eigen::Vector3d& centroid) {
  Uncertainty u;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> es(g.hessian);
  const auto ev = es.eigenvalues();
  if (g.correspondences > 6 && ev(5) > 0) {
    Eigen::Matrix<double, 6, 6> Hinv = Eigen::Matrix<double, 6, 6>::Zero();
    for (int e = 0; e < 6; ++e)
      if (ev(e) > 1e-12 * ev(5)) Hinv += es.eigenvectors().col(e) * es.eigenvectors().col(e).transpose() / ev(e);
    const double s2 = g.error / static_cast<double>(g.correspondences - 6);
    Eigen::Matrix<double, 6, 6> J = Eigen::Matrix<double, 6, 6>::Identity();
    J.bottomLeftCorner<3, 3>() = -fine::skew(centroid);
    u.cov = J * (s2 * Hinv) * J.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> ct(u.cov.bottomRightCorner<3, 3>());
  u.weakest_std = std::sqrt(std::max(0.0, ct.eigenvalues()(2)));
  u.weakest_dir = ct.eigenvectors().col(2);
  return u;
}

// Fragment k's "fine" record: the fit, and its Hessian's modes, information and uncertainty about
// the centroid where the fit places it (`placed`; `radius` the points' RMS distance from it).
nlohmann::json fine_json(const fine::PvGicpResult& r, const RegisterOptions& opts, const Eigen::Vector3d& placed, double radius,
                         const Uncertainty& un, const Eigen::Vector3d& origin) {
  // The Hessian's modes about the centroid, rotations as movement at the fragment's radius.
  const fine::HessianModes modes = fine::hessian_modes(r.gicp.hessian, placed, radius, opts.degenerate_mode_ratio);
  nlohmann::json mode_vectors = nlohmann::json::array();
  for (int e = 0; e < 6; ++e) {
    const Eigen::Matrix<double, 6, 1> v = modes.vectors.col(e);
    mode_vectors.push_back(std::vector<double>(v.data(), v.data() + 6));
  }
  // Translation information with the rotation marginalised: how well each direction of
  // the shift is constrained.
  Eigen::Vector3d weakest;
  const double t_ratio = fine::translation_information_ratio(r.gicp.hessian, placed, &weakest);
  const Eigen::Matrix<double, 6, 6>& cov = un.cov;
  std::vector<double> cov_rm(36);
  for (int a = 0; a < 6; ++a)
    for (int b = 0; b < 6; ++b) cov_rm[static_cast<std::size_t>(6 * a + b)] = cov(a, b);
  return {{"method", opts.fine.planar_only ? "pv-gicp" : "gicp"},
          {"motion", motion_json(r)},
          {"poles", poles_json(r, opts.fine.poles, origin)},
          {"iterations", r.gicp.iterations},
          {"converged", r.gicp.converged},
          {"stop_reason", r.gicp.reason},
          {"correspondences", r.gicp.correspondences},
          {"rmse_m", r.gicp.rmse_m},
          {"fitness", r.gicp.fitness},
          {"source_points", r.source_points},
          {"target_points", r.target_points},
          {"planar_voxels", r.voxels.voxels_planar},
          {"considered_voxels", r.voxels.voxels_considered},
          {"planar_share", r.voxels.planar_share()},
          {"initial_selection_points", r.initial_selection_points},
          {"reselection_changed_points", r.reselection_changed_points},
          {"hessian_eigenvalues", std::vector<double>(modes.eigenvalues.data(), modes.eigenvalues.data() + 6)},
          {"hessian_eigenvectors", mode_vectors},
          {"hessian_length_m", modes.length_m},
          {"translation_information_ratio", t_ratio},
          {"weak_translation", t_ratio < opts.weak_translation_ratio},
          {"weakest_translation_direction", {weakest.x(), weakest.y(), weakest.z()}},
          {"degenerate_eigen_directions", modes.degenerate},
          {"uncertainty",
           {{"covariance", cov_rm},
            {"parameters", "rotation rx, ry, rz (rad), translation tx, ty, tz (m) at the fragment centroid where the transform places it"},
            {"std_rotation_deg",
             {std::sqrt(cov(0, 0)) * 180.0 / M_PI, std::sqrt(cov(1, 1)) * 180.0 / M_PI, std::sqrt(cov(2, 2)) * 180.0 / M_PI}},
            {"std_translation_m", {std::sqrt(cov(3, 3)), std::sqrt(cov(4, 4)), std::sqrt(cov(5, 5))}},
            {"weakest_translation_std_m", un.weakest_std},
            {"weakest_translation_std_direction", {un.weakest_dir.x(), un.weakest_dir.y(), un.weakest_dir.z()}},
            {"note", "a lower bound: neighbouring residuals are correlated"}}},
          {"seconds", r.seconds_selection + r.seconds_gicp},
          {"seconds_selection", r.seconds_selection},
          {"seconds_gicp", r.seconds_gicp}};
}

// How long the platform stood within the fragment (its stands).
double standing_s(const fragment::Fragment& f) {
  double s = 0.0;
  for (const auto& st : f.stands) s += st.t_end - st.t_begin;
  return s;
}

nlohmann::json ssc_json(const fragment::Fragment& f) {
  nlohmann::json seeds = nlohmann::json::array();
  static const char* names[5] = {"+X", "-X", "+Y", "-Y", "+Z"};
  for (std::size_t k = 0; k < 5; ++k) {
    const auto& s = f.ssc.seeds[k];
    seeds.push_back({{"seed", names[k]},
                     {"converged", {s.converged.x(), s.converged.y(), s.converged.z()}},
                     {"population", s.population},
                     {"displacement", s.displacement},
                     {"populated", s.populated}});
  }
  return {{"accepted", f.ssc_accepted}, {"reason", f.ssc.reason},     {"normals", f.ssc.normals},
          {"seeds", seeds},             {"mean_displacement", f.ssc.mean_displacement},
          {"std_displacement", f.ssc.std_displacement}, {"frames", f.frames},
          {"trajectory_length_m", f.trajectory_length_m}, {"holds_stop", f.holds_stop}, {"standing_s", standing_s(f)}, {"log", f.log}};
}

// The CRS the reference declares: its first LAS file that declares one.
io::CrsDeclaration reference_crs(const std::vector<std::string>& files) {
  for (const auto& f : files) {
    auto reader = io::open_reader(f);
    if (!reader.ok() || !(*reader)->info().las) continue;
    io::CrsDeclaration d = io::las_crs_declaration(*(*reader)->info().las);
    if (d.declared()) return d;
  }
  return {};
}

// 6. Each source file read again and written corrected to out_dir/outputs[k] (without
// opts.write_cloud only read): the recorded points of each fragment counted into `all_points`.
// The corrected points lie in the reference's frame, so a drive delivered in another CRS
// (another datum, another height system) or in none is written declaring `ref_crs`;
// `crs_json` says what each declared and what was written.
Status write_clouds(const std::vector<std::string>& sources, const std::vector<std::string>& outputs, const std::string& out_dir,
                    const RegisterOptions& opts, const drift::Correction& correction, std::vector<std::size_t>& all_points,
                    const io::CrsDeclaration& ref_crs, nlohmann::json& crs_json) {
  crs_json = {{"reference", ref_crs.to_json()}, {"drive", nullptr}, {"written", nullptr}};
  for (std::size_t part = 0; part < sources.size(); ++part) {
    SSCREG_ASSIGN_OR_RETURN(auto reader, io::open_reader(sources[part]));
    const io::CloudInfo& info = reader->info();
    const io::CrsDeclaration drive_crs = info.las ? io::las_crs_declaration(*info.las) : io::CrsDeclaration{};
    if (part == 0) crs_json["drive"] = drive_crs.to_json();
    std::unique_ptr<io::PointWriter> writer;
    if (opts.write_cloud) {
      const bool differ = ref_crs.declared() && (!drive_crs.declared() || !io::same_crs(drive_crs, ref_crs));
      io::las::LasHeader layout = info.las ? io::las::writable_layout(*info.las)
                                           : io::las::choose_layout(info.attrs, (info.origin / 1000.0).array().round() * 1000.0);
      std::string written = drive_crs.declared() ? "the drive's" : "none";
      if (differ) {
        if (io::redeclare_crs(layout, ref_crs))
          written = "the reference's";
        else
          crs_json["warning"] = fmt::format("{} is written declaring {}: the reference's CRS '{}' has no WKT PROJ could give for LAS 1.4",
                                            outputs[part], drive_crs.declared() ? "the drive's CRS" : "no CRS", ref_crs.name);
      }
      if (part == 0) crs_json["written"] = written;
      if (differ && drive_crs.declared() && written == "the reference's")
        crs_json["note"] = fmt::format("the drive declares '{}', the reference '{}': the corrected cloud lies in the reference's frame "
                                       "and declares its CRS",
                                       drive_crs.name, ref_crs.name);
      io::WriteOptions o;
      o.format = opts.compress_cloud ? io::Format::kLaz : io::Format::kLas;
      o.las = layout;
      SSCREG_ASSIGN_OR_RETURN(writer, io::open_writer(out_dir + "/" + outputs[part], o));
    }
    cloud::Cloud batch;
    while (true) {
      SSCREG_ASSIGN_OR_RETURN(std::size_t n, reader->read(batch, 1u << 20));
      if (n == 0) break;
      for (std::size_t i = 0; i < n; ++i) ++all_points[correction.fragment_of(batch.gps_time[i])];
      if (!writer) continue;  // points per fragment only
      correction.apply(batch);
      SSCREG_TRY(writer->write(batch));
    }
    if (writer) SSCREG_TRY(writer->close());
  }
  return {};
}

}  // namespace

nlohmann::json registration_options_json(const RegisterOptions& opts) {
  nlohmann::json j = register_parameters_json(opts);
  using FMode = fragment::FragmenterOptions::Mode;
  using CMode = CoarseStageOptions::Mode;
  j["fragmentation"] = opts.fragmenter.mode == FMode::kSsc ? std::string("ssc") : fmt::format("fixed:{}", opts.fragmenter.fixed_s);
  j["coarse"] = opts.coarse.mode == CMode::kAuto ? "auto" : opts.coarse.mode == CMode::kAlways ? "always" : "off";
  j["motion"] = opts.fine.motion == fine::PvGicpOptions::Motion::kLinear ? "linear" : "rigid";
  j["stops"] = opts.fragmenter.stationary_frame_m > 0 ? "join" : "off";
  j["plain_gicp"] = !opts.fine.planar_only;
  j["apply"] = drift::apply_mode_name(opts.apply);
  return j;
}

std::string cloud_name(const RegisterOptions& opts) { return opts.compress_cloud ? "registered.laz" : "registered.las"; }

std::vector<std::string> source_files(const RegisterInput& in) {
  std::vector<std::string> files = {in.source};
  files.insert(files.end(), in.more_sources.begin(), in.more_sources.end());
  return files;
}

std::vector<std::string> cloud_names(const RegisterInput& in, const RegisterOptions& opts) {
  if (in.more_sources.empty()) return {cloud_name(opts)};
  std::vector<std::string> names;
  for (const auto& f : source_files(in))
    names.push_back("registered-" + std::filesystem::path(f).stem().string() + (opts.compress_cloud ? ".laz" : ".las"));
  return names;
}

Status apply_job_flags(const JobFlags& flags, RegisterOptions& opts) {
  const std::string& fragmentation = flags.fragmentation;
  const std::string& coarse = flags.coarse;
  if (fragmentation.rfind("fixed:", 0) == 0) {
    double s = 0;
    try {
      std::size_t used = 0;
      s = std::stod(fragmentation.substr(6), &used);
      if (used != fragmentation.size() - 6) throw std::invalid_argument("trailing");
    } catch (...) {
      return invalid_argument("fragmentation 'fixed:SECONDS' needs a number of seconds, got '{}'", fragmentation);
    }
    if (!(s > 0)) return invalid_argument("fragmentation 'fixed:SECONDS' needs a positive duration, got '{}'", fragmentation);
    opts.fragmenter.mode = fragment::FragmenterOptions::Mode::kFixed;
    opts.fragmenter.fixed_s = s;
  } else if (fragmentation == "ssc" || fragmentation.empty()) {
    opts.fragmenter.mode = fragment::FragmenterOptions::Mode::kSsc;
  } else {
    return invalid_argument("fragmentation must be 'ssc' or 'fixed:SECONDS', got '{}'", fragmentation);
  }
  using Mode = CoarseStageOptions::Mode;
  if (coarse == "auto" || coarse.empty()) opts.coarse.mode = Mode::kAuto;
  else if (coarse == "always") opts.coarse.mode = Mode::kAlways;
  else if (coarse == "off") opts.coarse.mode = Mode::kOff;
  else return invalid_argument("coarse must be 'auto', 'always' or 'off', got '{}'", coarse);
  opts.fine.planar_only = !flags.plain_gicp;
  if (flags.motion == "linear" || flags.motion.empty()) opts.fine.motion = fine::PvGicpOptions::Motion::kLinear;
  else if (flags.motion == "rigid") opts.fine.motion = fine::PvGicpOptions::Motion::kRigid;
  else return invalid_argument("motion must be 'linear' or 'rigid', got '{}'", flags.motion);
  // "" keeps what a config file set; "join" restores the rule if it was off.
  if (flags.stops.empty()) {
  } else if (flags.stops == "join") {
    if (opts.fragmenter.stationary_frame_m <= 0) opts.fragmenter.stationary_frame_m = fragment::FragmenterOptions{}.stationary_frame_m;
  } else if (flags.stops == "off") opts.fragmenter.stationary_frame_m = 0.0;
  else return invalid_argument("stops must be 'join' or 'off', got '{}'", flags.stops);
  return {};
}

reference::ReferenceOptions reference_options(const RegisterOptions& opts) {
  reference::ReferenceOptions ro = opts.reference;
  ro.plane_epsilon = opts.fine.covariance.plane_epsilon;  // both clouds' covariances alike
  ro.check_crs_units = opts.check_crs_units;
  return ro;
}

Result<nlohmann::json> register_drive(const RegisterInput& in, const RegisterOptions& opts, const Progress& progress,
                                      std::stop_token stop) {
  const auto t_total = Clock::now();
  const Status cancelled(Code::kCancelled, "the job was cancelled");
  auto report = [&](const std::string& stage, std::size_t done, std::size_t total, std::size_t points = 0) {
    if (progress) progress(stage, done, total, points);
  };
  std::error_code ec;
  std::filesystem::create_directories(in.out_dir, ec);
  if (ec) return make_status(Code::kPermissionDenied, "{}: cannot create the output directory: {}", in.out_dir, ec.message());

  // 1. The drive, read batch by batch into what registration needs (positions, times and
  // classes; every other attribute is read again when the corrected cloud is written), so a
  // delivery is never held whole with all its attributes.
  auto t = Clock::now();
  report("read", 0, 1);
  const std::vector<std::string> sources = source_files(in);
  const std::vector<std::string> outputs = cloud_names(in, opts);
  // How the messages about the drive as a whole name it.
  const std::string drive_name =
      sources.size() == 1 ? in.source : fmt::format("the drive in {} and {} more file(s)", in.source, sources.size() - 1);
  for (std::size_t a = 0; a < outputs.size(); ++a)
    for (std::size_t b = 0; b < a; ++b)
      if (outputs[a] == outputs[b])
        return invalid_argument("{} and {}: two source files of one name would write one {}: rename one", sources[b], sources[a],
                                outputs[a]);
  // Every file checked before any is read; the classes are used only when every file has them.
  bool has_classes = true;
  std::uint64_t declared = 0;
  bool counted = true;
  std::vector<std::unique_ptr<io::PointReader>> readers;  // opened once: checked, then read
  for (const auto& f : sources) {
    SSCREG_ASSIGN_OR_RETURN(auto reader, io::open_reader(f));
    if (opts.check_crs_units) SSCREG_TRY(io::require_metres(f, reader->info()));
    if (!(reader->info().attrs & cloud::kGpsTime))
      return invalid_argument("{}: the source has no GPS time; registration by distance frames is not available yet", f);
    has_classes = has_classes && (reader->info().attrs & cloud::kClassification) != 0;
    if (const auto count = io::trusted_point_count(f, *reader))
      declared += *count;
    else
      counted = false;
    readers.push_back(std::move(reader));
  }
  cloud::Cloud work;  // the drive's points (all of them until the filters below) and its frame
  work.resize(0, cloud::kGpsTime);
  std::vector<std::uint8_t> work_class;
  std::size_t source_points = 0;
  if (counted) {
    work.reserve(declared);
    if (has_classes) work_class.reserve(declared);
  }
  work.origin = readers.front()->info().origin;  // the first file's frame for all of them
  for (auto& reader : readers) {
    cloud::Cloud batch;
    while (true) {
      SSCREG_ASSIGN_OR_RETURN(std::size_t n, reader->read(batch, 1u << 20));
      if (n == 0) break;
      if (batch.origin != work.origin) batch.rebase(work.origin);
      work.xyz.insert(work.xyz.end(), batch.xyz.begin(), batch.xyz.end());
      work.gps_time.insert(work.gps_time.end(), batch.gps_time.begin(), batch.gps_time.end());
      if (has_classes) work_class.insert(work_class.end(), batch.classification.begin(), batch.classification.end());
      source_points += n;
      if (stop.stop_requested()) return cancelled;
    }
    reader.reset();
  }
  if (source_points == 0) return invalid_argument("{}: the source drive has no points", drive_name);
  const cloud::Box drive_box = work.bounds();  // absolute, all the drive's points
  // The job frame: the prebuilt reference's, else the drive's own origin. A tiled
  // reference gives the index over the tiles around this drive.
  std::shared_ptr<const reference::ReferenceIndex> served = in.reference;
  double assemble_s = 0.0;
  if (served && served->tiled()) {
    const auto ta = Clock::now();
    SSCREG_ASSIGN_OR_RETURN(served, served->for_drive(drive_box));
    assemble_s = since(ta);
  }
  if (served) work.rebase(served->origin());
  SSCREG_TRY(check_drive_times(drive_name, work.gps_time));
  std::optional<io::Trajectory> traj;
  TrajectoryFit traj_fit;
  if (!in.trajectory.empty()) {
    SSCREG_ASSIGN_OR_RETURN(io::Trajectory tr, io::read_trajectory(in.trajectory));
    io::project_to_utm(tr);
    for (auto& p : tr.poses) p.position -= work.origin;
    traj = std::move(tr);
    cloud::Box local = drive_box;  // absolute: into the frame of the poses
    local.min -= work.origin;
    local.max -= work.origin;
    traj_fit = trajectory_fit(*traj, work.gps_time, local);
    SSCREG_TRY(check_trajectory(in.trajectory, traj_fit));
  }
  const bool classified = opts.use_classification && has_classes &&
                          std::any_of(work_class.begin(), work_class.end(), [](std::uint8_t c) { return c > 1; });
  if (classified) {  // the static classes only, in place
    std::size_t w = 0;
    for (std::size_t i = 0; i < source_points; ++i) {
      if (!static_class(work_class[i])) continue;
      work.xyz[w] = work.xyz[i];
      work.gps_time[w] = work.gps_time[i];
      ++w;
    }
    work.xyz.resize(w);
    work.gps_time.resize(w);
  }
  std::vector<std::uint8_t>().swap(work_class);
  const double read_s = since(t) - assemble_s;
  if (stop.stop_requested()) return cancelled;

  // 2. The reference, in the drive's frame.
  t = Clock::now();
  report("reference", 0, 1);
  std::shared_ptr<const reference::ReferenceIndex> ref = served;
  if (!ref) {
    SSCREG_ASSIGN_OR_RETURN(ref, reference::ReferenceIndex::build(in.references, work.origin, reference_options(opts)));
  }
  SSCREG_TRY(check_reference_overlap(drive_name, drive_box, ref->bounds()));
  const double reference_s = since(t) + assemble_s + in.reference_prepared_s;
  if (stop.stop_requested()) return cancelled;

  // The working points a filter keeps (mask true), in place.
  auto keep_working = [&](const std::vector<bool>& mask) {
    std::size_t w = 0;
    for (std::size_t i = 0; i < work.size(); ++i) {
      if (!mask[i]) continue;
      work.xyz[w] = work.xyz[i];
      work.gps_time[w] = work.gps_time[i];
      ++w;
    }
    work.xyz.resize(w);
    work.gps_time.resize(w);
  };

  // Isolated returns (dust, rain, birds) out of the working points.
  preprocess::OutlierOptions outlier_opts = opts.outliers;
  outlier_opts.method = opts.outliers_global_test ? preprocess::OutlierOptions::Method::kGlobal : preprocess::OutlierOptions::Method::kLocal;
  preprocess::OutlierStats outlier_stats;
  if (opts.remove_outliers) {
    report("outliers", 0, 1);
    keep_working(preprocess::outlier_mask(work.xyz, outlier_opts, &outlier_stats));
  }

  // The drive prior, when the drive as a whole is off the reference (before the geometric
  // filter, whose test "near the reference" needs the drive where the reference is).
  t = Clock::now();
  if (opts.coarse.mode != CoarseStageOptions::Mode::kOff) report("coarse", 0, 1);
  const DrivePrior prior = drive_prior(work.xyz, *ref, opts.coarse, work.origin);
  const double drive_coarse_s = since(t);

  // Without classes, the geometric filter (not in the reference; foliage scatter), on the drive
  // where the prior puts it.
  preprocess::StaticFilterStats filter_stats;
  if (!classified && opts.geometric_filter) {
    std::vector<Eigen::Vector3f> placed;  // only when the prior moves the drive
    if (prior.moved) placed = cloud::placed_by(prior.T, work.xyz);
    keep_working(preprocess::geometric_static_mask(prior.moved ? placed : work.xyz, ref->tree(), opts.static_filter, &filter_stats));
  }

  // 3. Fragments.
  t = Clock::now();
  report("fragment", 0, 1);
  SSCREG_ASSIGN_OR_RETURN(std::vector<fragment::Fragment> frags,
                          fragment::fragment_drive(work, traj ? &*traj : nullptr, opts.fragmenter));
  const double fragment_s = since(t);
  if (stop.stop_requested()) return cancelled;

  // 4. Per fragment: check the prior; coarse where it fails; then PV-GICP from the winner.
  t = Clock::now();
  const FragmentStarts start_of(*ref, opts.coarse, prior, work.origin);
  std::vector<fine::PvGicpResult> fine(frags.size());
  std::vector<nlohmann::json> coarse_json(frags.size());
  std::vector<std::string> coarse_failure(frags.size());
  // A fragment holding a stop is fitted again (stop_refits.hpp): in this pass unanchored, once
  // every first fit is in held to its neighbours' (4a'), then the rule picks the fit it keeps (4a).
  StopRefits stops(opts, frags, work, *ref, fine, !classified && !opts.geometric_filter);
  std::vector<nlohmann::json> long_json(frags.size());  // fine.long_fit of the fragments fitted as long ones
  std::atomic<std::size_t> done{0}, fine_points{0};
  tbb::parallel_for(std::size_t(0), frags.size(), [&](std::size_t k) {
    if (stop.stop_requested()) return;
    std::vector<Eigen::Vector3f> pts;
    std::vector<double> times;
    pts.reserve(frags[k].indices.size());
    times.reserve(frags[k].indices.size());
    for (auto i : frags[k].indices) {
      pts.push_back(work.xyz[i]);
      times.push_back(work.gps_time[i]);
    }
    FragmentStart start = start_of(pts);
    const Eigen::Matrix4d initial = start.initial;
    coarse_json[k] = std::move(start.record);
    coarse_failure[k] = std::move(start.failure);
    fine::PvGicpOptions fo = opts.fine;
    fo.drift_order = 1;
    // A fragment longer than a single rate models (a long stand, mostly), or one without a stand
    // longer than fine.long_from_s (SSC grew it through a U-turn or a stretch that one frame saw
    // too little of), is fitted on knots, its stands blind along their headings with
    // fine.long_blind_heading, and on its points without trees and cars when the drive is not
    // filtered as a whole (as a stop's refits: standing, the scanner records both for many
    // seconds). Its stop's refits, if any, take all its points. A shorter fragment with a stand
    // keeps its single rate: the knots would follow the drift along the street over the stand
    // from one side only.
    std::optional<StaticPoints> kept;
    const double span = frags[k].t_end - frags[k].t_begin;
    const bool long_fit = opts.fine.long_knot_s > 0 && opts.fine.motion == fine::PvGicpOptions::Motion::kLinear &&
                          (span > opts.fine.max_drift_span_s || (span > opts.fine.long_from_s && frags[k].stands.empty()));
    const fine::PvGicpOptions one_rate = fo;
    if (long_fit) {
      fo.drift_knot_s = opts.fine.long_knot_s;
      fo.drift_knot_smoothing = opts.fine.stop_knot_smoothing;
      fo.max_drift_span_s = std::numeric_limits<double>::infinity();
      if (opts.fine.long_blind_heading)
        for (const auto& st : frags[k].stands) fo.blind.push_back({st.t_begin, st.t_end, st.heading});
      nlohmann::json& j = long_json[k];
      j = {{"knot_s", fo.drift_knot_s},
           {"standing_s", standing_s(frags[k])},
           {"static_filter", false},
           {"blind_along_heading", opts.fine.long_blind_heading}};
      if (opts.fine.long_static_filter && !classified && !opts.geometric_filter) {
        kept = static_points(pts, times, initial, *ref, opts.static_filter);
        j["static_filter"] = true;
        j["removed_far_from_reference"] = kept->stats.far_from_reference;
        j["removed_scattered"] = kept->stats.scattered;
      }
      j["points"] = kept ? kept->points.size() : pts.size();
    }
    fine[k] = fine::pv_gicp(kept ? kept->points : pts, ref->points(), ref->normals(), initial, fo, &ref->covariances(),
                            kept ? &kept->times : &times, &ref->tree());
    if (long_fit && span <= opts.fine.max_drift_span_s && !fine[k].drifting) {
      // A grown fragment whose shift is too weakly constrained to drift: fitted as before, on
      // all its points. Rigid on fewer points, a sparse one moved by millimetres with the few
      // points the filter's verdict changed (the tiny preset against a tiled reference).
      fine[k] = fine::pv_gicp(pts, ref->points(), ref->normals(), initial, one_rate, &ref->covariances(), &times, &ref->tree());
      long_json[k] = nullptr;
    }
    if (stops.wants(k)) stops.refit(k, std::move(pts), std::move(times), initial);
    const std::size_t covered = fine_points += frags[k].indices.size();
    report("fine", ++done, frags.size(), covered);
  });
  if (stop.stop_requested()) return cancelled;

  if (!stops.finish(stop)) return cancelled;
  const double fine_s = since(t);

  // 5. Status, transforms (failed fragments take their neighbours' blend), report.
  std::vector<Eigen::Vector3d> centroids(frags.size(), Eigen::Vector3d::Zero());
  std::vector<double> radius(frags.size(), 0.0);  // RMS distance of the points from the centroid
  // The centroid where the fit places it: GICP's Hessian perturbs the pose in the reference's
  // frame, so its uncertainty and modes are taken about this point (about the centroid as
  // delivered, a drive tens of metres off had the rotation's uncertainty times that lever in its
  // shift's: the coarse preset's height std read 0.4 mm instead of 0.02).
  std::vector<Eigen::Vector3d> placed(frags.size(), Eigen::Vector3d::Zero());
  std::vector<Uncertainty> uncertainty(frags.size());
  std::vector<bool> ok(frags.size());
  std::vector<std::string> reason(frags.size());
  for (std::size_t k = 0; k < frags.size(); ++k) {
    for (auto i : frags[k].indices) centroids[k] += work.xyz[i].cast<double>();
    if (!frags[k].indices.empty()) centroids[k] /= static_cast<double>(frags[k].indices.size());
    for (auto i : frags[k].indices) radius[k] += (work.xyz[i].cast<double>() - centroids[k]).squaredNorm();
    if (!frags[k].indices.empty()) radius[k] = std::sqrt(radius[k] / static_cast<double>(frags[k].indices.size()));
    const auto& g = fine[k].gicp;
    const auto& v = fine[k].voxels;
    placed[k] = g.T_target_source.allFinite() ? (g.T_target_source * centroids[k].homogeneous()).head<3>() : centroids[k];
    uncertainty[k] = uncertainty_at(g, placed[k]);
    const Eigen::Vector3d& d = uncertainty[k].weakest_dir;
    if (!coarse_failure[k].empty()) reason[k] = coarse_failure[k];
    else if (fine[k].source_points < 100)
      reason[k] = v.voxels_considered == 0 && opts.fine.planar_only
                      ? fmt::format("too few planar points ({}): none of the {} voxels of {:g} m holding fragment points holds {} "
                                    "points of both clouds (a sparse cloud, e.g. airborne, needs planar_voxels.min_points lower)",
                                    fine[k].source_points, v.voxels_occupied, opts.fine.voxels.voxel_size_m, opts.fine.voxels.min_points)
                      : fmt::format("too few planar points ({})", fine[k].source_points);
    else if (opts.fine.planar_only && v.voxels_planar < opts.min_planar_voxels)
      reason[k] = fmt::format("too few planar voxels ({} of {} considered, need {})", v.voxels_planar, v.voxels_considered,
                              opts.min_planar_voxels);
    else if (g.fitness < opts.min_fitness) reason[k] = fmt::format("fitness {:.2f} below {:.2f}", g.fitness, opts.min_fitness);
    else if (!g.T_target_source.allFinite()) reason[k] = "GICP diverged";
    else if (uncertainty[k].weakest_std > opts.max_translation_std_m)
      reason[k] = fmt::format("the shift is not determined: standard deviation {:.1f} mm along ({:.2f}, {:.2f}, {:.2f}) "
                              "(a lower bound), above {:.1f} mm",
                              1e3 * uncertainty[k].weakest_std, d.x(), d.y(), d.z(), 1e3 * opts.max_translation_std_m);
    ok[k] = reason[k].empty();
  }
  std::vector<Eigen::Matrix4d> T_abs(frags.size(), Eigen::Matrix4d::Identity());
  for (std::size_t k = 0; k < frags.size(); ++k)
    if (ok[k]) T_abs[k] = cloud::local_to_absolute(fine[k].gicp.T_target_source, work.origin);
  std::vector<std::string> taken(frags.size());  // where a failed fragment's transform came from
  for (std::size_t k = 0; k < frags.size(); ++k) {
    if (ok[k]) continue;
    const StandIn s = stand_in(k, ok, frags);
    taken[k] = s.describe();
    if (s.before >= 0 && s.after >= 0) {
      const auto a = static_cast<std::size_t>(s.before), b = static_cast<std::size_t>(s.after);
      const double ta = 0.5 * (frags[a].t_begin + frags[a].t_end), tb = 0.5 * (frags[b].t_begin + frags[b].t_end);
      const double tk = 0.5 * (frags[k].t_begin + frags[k].t_end);
      // Blend in the job frame: at absolute UTM magnitudes the blend would be metres off.
      const Eigen::Matrix4d la = cloud::absolute_to_local(T_abs[a], work.origin);
      const Eigen::Matrix4d lb = cloud::absolute_to_local(T_abs[b], work.origin);
      T_abs[k] = cloud::local_to_absolute(drift::interpolate(la, lb, (tk - ta) / (tb - ta)), work.origin);
    } else if (s.before >= 0) {
      T_abs[k] = T_abs[static_cast<std::size_t>(s.before)];
    } else if (s.after >= 0) {
      T_abs[k] = T_abs[static_cast<std::size_t>(s.after)];
    }
  }

  // 5a. Drift: each correction at its fragment's centroid, along time and distance; and the
  // platform's path per fragment (0.5 s slice centroids) for the plan views.
  std::vector<nlohmann::json> paths(frags.size());
  std::vector<std::vector<Eigen::Vector3f>> path_local(frags.size());  // uncorrected, job frame
  std::vector<drift::FragmentPose> poses(frags.size());
  for (std::size_t k = 0; k < frags.size(); ++k) {
    std::map<long, std::pair<Eigen::Vector3d, std::size_t>> slices;
    for (auto i : frags[k].indices) {
      auto& sl = slices[static_cast<long>(std::floor(work.gps_time[i] / 0.5))];
      if (sl.second == 0) sl.first.setZero();
      sl.first += work.xyz[i].cast<double>();
      ++sl.second;
    }
    paths[k] = nlohmann::json::array();
    for (const auto& [key, sl] : slices) {
      const Eigen::Vector3d c = sl.first / static_cast<double>(sl.second);
      path_local[k].push_back(c.cast<float>());
      const Eigen::Vector3d p = work.origin + c;
      paths[k].push_back({std::round(p.x() * 10) / 10, std::round(p.y() * 10) / 10});
    }
    poses[k] = {frags[k].t_begin, frags[k].t_end, frags[k].trajectory_length_m, centroids[k],
                cloud::absolute_to_local(T_abs[k], work.origin), !ok[k]};
  }
  nlohmann::json drift_json = {{"ssc", drift::analyse(poses, work.origin)}};

  // The correction of every point: its fragment's transform, or interpolated in time.
  std::vector<double> starts, ends;
  for (const auto& f : frags) {
    starts.push_back(f.t_begin);
    // A fragment before a recording gap ends with its points: its correction is not blended
    // with the next one's across the gap, nor sampled through it.
    double end = f.t_end;
    if (f.ends_at_gap && !f.indices.empty()) {
      double last = f.t_begin;
      for (auto i : f.indices) last = std::max(last, work.gps_time[i]);
      end = std::min(f.t_end, last + drift::Correction::kSampleStepS);
    }
    ends.push_back(end);
  }
  // With --apply drift, a drifting fragment's fitted pose at the point's time (held at the ends
  // of its span); a rigid or failed one has none (the smooth correction there).
  auto pose_in_time = [&](std::size_t k, double time) -> std::optional<Eigen::Matrix4d> {
    if (!ok[k] || !fine[k].drifting) return std::nullopt;
    return pose_at_time(fine[k], time);
  };
  const drift::Correction correction(starts, ends, T_abs, work.origin, opts.apply, pose_in_time, opts.drift_blend_s);
  // 5b. Quality: M3C2 on stable patches between each fragment as registered.las delivers it (the
  // correction above at each point's own time) and the reference.
  t = Clock::now();
  std::vector<nlohmann::json> quality_json(frags.size());
  if (opts.quality) {
    report("quality", 0, frags.size());
    std::atomic<std::size_t> qdone{0}, qpoints{0};
    const quality::IndexedCloud refc{&ref->points(), &ref->tree()};
    tbb::parallel_for(std::size_t(0), frags.size(), [&](std::size_t k) {
      if (stop.stop_requested()) return;
      const Eigen::Matrix4d Tl = cloud::absolute_to_local(T_abs[k], work.origin);
      const Eigen::Matrix3f R = Tl.topLeftCorner<3, 3>().cast<float>();
      const Eigen::Vector3f tt = Tl.topRightCorner<3, 1>().cast<float>();
      std::vector<Eigen::Vector3f> pts;
      pts.reserve(frags[k].indices.size());
      double last_t = std::numeric_limits<double>::quiet_NaN();
      Eigen::Matrix<double, 3, 4> P = Eigen::Matrix<double, 3, 4>::Identity();
      for (auto i : frags[k].indices) {
        const double time = work.gps_time[i];
        if (!(time == last_t)) {  // a profile's points share their time
          P = correction.point_transform(time);
          last_t = time;
        }
        pts.push_back((P.leftCols<3>() * work.xyz[i].cast<double>() + P.col(3)).cast<float>());
      }
      const fine::KdTree tree(pts);
      // The street direction: the path of the platform (the 0.5 s slice centroids of 5a,
      // corrected; the profilers see both sides of the vehicle); the points' main axis when
      // the platform barely moved (a stop).
      std::vector<Eigen::Vector3f> path;
      for (const auto& q : path_local[k]) path.push_back(R * q + tt);
      Eigen::Vector3f lo = Eigen::Vector3f::Constant(1e30f), hi = -lo;
      for (const auto& q : path) {
        lo = lo.cwiseMin(q);
        hi = hi.cwiseMax(q);
      }
      const bool moved = path.size() >= 3 && (hi - lo).head<2>().norm() > 3.0f;
      const Eigen::Vector3d street = quality::main_horizontal_direction(moved ? path : pts);
      quality_json[k] = quality::fragment_quality({&pts, &tree}, refc, street, work.origin, opts.quality_options);
      const std::size_t covered = qpoints += frags[k].indices.size();
      report("quality", ++qdone, frags.size(), covered);
    });
  }
  const double quality_s = since(t);
  if (stop.stop_requested()) return cancelled;

  // All drive points per fragment, counted while writing (registration used the static
  // subset in `indices`).
  std::vector<std::size_t> all_points(frags.size(), 0);

  // 6. registered.las: every input point, corrected (drift, smooth or piecewise).
  t = Clock::now();
  report("write", 0, 1);
  nlohmann::json crs_json;
  SSCREG_TRY(write_clouds(sources, outputs, in.out_dir, opts, correction, all_points,
                          reference_crs(ref->files().empty() ? in.references : ref->files()), crs_json));
  const double write_s = since(t);

  nlohmann::json fragments = nlohmann::json::array();
  std::size_t n_ok = 0;
  for (std::size_t k = 0; k < frags.size(); ++k) {
    const auto& f = frags[k];
    const auto& r = fine[k];
    n_ok += ok[k];
    fragments.push_back(
        {{"index", k},
         {"gps_time", {f.t_begin, f.t_end}},
         {"points", all_points[k]},
         {"static_points", f.indices.size()},
         {"status", ok[k] ? "ok" : "failed"},
         {"reason", ok[k] ? "" : reason[k] + "; " + taken[k]},
         {"transform", cloud::to_row_major(T_abs[k])},
         {"ssc", ssc_json(f)},
         {"coarse", coarse_json[k]},
         {"quality", quality_json[k]},
         {"path", paths[k]},
         {"fine", fine_json(r, opts, placed[k], radius[k], uncertainty[k], work.origin)}});
    stops.add_records(k, fragments.back()["fine"]);
    if (!long_json[k].is_null()) fragments.back()["fine"]["long_fit"] = std::move(long_json[k]);
  }
  nlohmann::json quality_summary = {{"computed", opts.quality}};
  if (opts.quality) {
    double sum = 0;
    std::size_t n = 0, bad = 0;
    for (const auto& q : quality_json) {
      if (q.is_null()) continue;
      if (q["patches"].get<std::size_t>() > 0) {
        sum += q["mean_abs_m"].get<double>();
        ++n;
      }
      bad += q["verdict"] == "bad";
    }
    quality_summary = {{"computed", true}, {"mean_abs_m3c2_m", n ? sum / static_cast<double>(n) : 0.0}, {"fragments_bad", bad}};
  }
  // The corrected cloud: `cloud` for a single source file, `clouds` (one per file) for several.
  nlohmann::json outputs_json = {{"cloud", opts.write_cloud && sources.size() == 1 ? nlohmann::json(outputs[0]) : nlohmann::json()}};
  if (sources.size() > 1) outputs_json["clouds"] = opts.write_cloud ? nlohmann::json(outputs) : nlohmann::json::array();
  nlohmann::json rep = {{"schema", "sscreg.report/1"},
                        {"source", in.source},
                        {"sources", sources},
                        {"references", in.references},
                        {"fragments", fragments},
                        {"apply", drift::apply_mode_name(opts.apply)},
                        {"options", registration_options_json(opts)},
                        {"outputs", outputs_json},
                        {"drift", drift_json},
                        {"summary",
                         {{"fragments", frags.size()},
                          {"ok", n_ok},
                          {"failed", frags.size() - n_ok},
                          {"source_points", source_points},
                          {"static_points", work.size()},
                          {"trajectory", traj ? traj_fit.to_json() : nlohmann::json()},
                          {"classification_filter", classified},
                          {"crs", crs_json},
                          {"outliers",
                           {{"applied", opts.remove_outliers},
                            {"test", preprocess::outlier_method_name(outlier_opts.method)},
                            {"removed", outlier_stats.removed},
                            {"mean_neighbour_distance_m", outlier_stats.mean_distance_m},
                            {"seconds", outlier_stats.seconds}}},
                          {"geometric_filter",
                           {{"applied", !classified && opts.geometric_filter},
                            {"removed_far_from_reference", filter_stats.far_from_reference},
                            {"removed_scattered", filter_stats.scattered}}},
                          {"drive_coarse", prior.record},
                          {"quality", quality_summary},
                          {"reference_points", ref->input_points()},
                          {"reference_working_points", ref->points().size()}}},
                        {"timing",
                         {{"read_s", read_s},
                          {"reference_s", reference_s},
                          {"fragment_s", fragment_s},
                          {"drive_coarse_s", drive_coarse_s},
                          {"fine_s", fine_s},
                          {"quality_s", quality_s},
                          {"write_s", write_s},
                          {"total_s", since(t_total) + in.reference_prepared_s}}}};
  if (opts.compare_fixed_s > 0) {
    report("compare-fixed", 0, 1);
    RegisterOptions fixed = opts;
    fixed.fragmenter.mode = fragment::FragmenterOptions::Mode::kFixed;
    fixed.fragmenter.fixed_s = opts.compare_fixed_s;
    fixed.compare_fixed_s = 0;
    fixed.quality = false;
    fixed.write_cloud = false;
    RegisterInput fin = in;
    fin.out_dir = in.out_dir + "/fixed";
    fin.reference = ref;
    SSCREG_ASSIGN_OR_RETURN(nlohmann::json frep, register_drive(fin, fixed, {}, stop));
    rep["drift"]["fixed"] = frep["drift"]["ssc"];
    rep["drift"]["fixed_interval_s"] = opts.compare_fixed_s;
    rep["drift"]["fixed"]["failed"] = frep["summary"]["failed"];
    rep["timing"]["compare_fixed_s"] = frep["timing"]["total_s"];
  }
  SSCREG_ASSIGN_OR_RETURN(io::AtomicFile f, io::AtomicFile::create(in.out_dir + "/report.json"));
  // Strings from the files (CRS names, paths) need not be UTF-8: JSON gets U+FFFD for what is not.
  SSCREG_TRY(f.write(rep.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n"));
  SSCREG_TRY(f.commit());
  if (opts.write_cloud) SSCREG_TRY(report::write_html(rep, in.out_dir + "/report.html"));
  report("done", 1, 1);
  return rep;
}

bool nothing_registered(const nlohmann::json& report) {
  const auto& s = report.at("summary");
  return s.value("fragments", std::size_t{0}) > 0 && s.value("ok", std::size_t{0}) == 0;
}

std::vector<std::string> outcome_warnings(const nlohmann::json& report) {
  std::vector<std::string> out;
  const auto& s = report.at("summary");
  const std::size_t n = s.value("fragments", std::size_t{0}), failed = s.value("failed", std::size_t{0});
  if (nothing_registered(report))
    out.push_back(fmt::format("no fragment of the drive was registered ({} failed; their reasons in report.json): the drive is "
                              "written as delivered",
                              failed));
  else if (failed > 0)
    out.push_back(fmt::format("{} of {} fragments were not registered (their reasons in report.json): their points carry the "
                              "correction of registered neighbours",
                              failed, n));
  if (s.contains("quality") && s["quality"].is_object() && s["quality"].value("fragments_bad", std::size_t{0}) > 0)
    out.push_back(fmt::format("{} of {} fragments fail the quality check (more than 1 cm from the reference over their stable patches "
                              "or on one axis; fragments[].quality.why in report.json)",
                              s["quality"]["fragments_bad"].get<std::size_t>(), n));
  // Registered fragments that mostly stood (fine.long_fit): their along-street drift over the
  // stand rests on the little a standing profiler sees there (docs/BENCHMARKS.md, "A long stand
  // on knots": up to 65 mm on the simulator's stand drives, across and up within a millimetre).
  constexpr double kLongStandS = 30.0;
  std::vector<std::string> stood;
  double most = 0.0;
  if (report.contains("fragments") && report["fragments"].is_array())
    for (const auto& f : report["fragments"]) {
      if (f.value("status", "") != "ok" || !f.contains("fine") || !f["fine"].contains("long_fit")) continue;
      const double standing = f["fine"]["long_fit"].value("standing_s", 0.0);
      if (standing < kLongStandS) continue;
      stood.push_back(fmt::format("{}", f.value("index", std::size_t{0})));
      most = std::max(most, standing);
    }
  if (!stood.empty())
    out.push_back(fmt::format("{} {} stood for {:.0f} s or more (up to {:.0f} s; fine.long_fit in report.json): a standing scanner "
                              "sees little along the street, so the drift along it over the stand may be centimetres off",
                              stood.size() == 1 ? "fragment" : "fragments", fmt::join(stood, ", "), kLongStandS, most));
  if (s.contains("crs") && s["crs"].is_object() && s["crs"].contains("warning")) out.push_back(s["crs"]["warning"].get<std::string>());
  return out;
}

}  // namespace sscreg::pipeline
