// sscreg align --source A --target B: one scan pair, no fragmentation; JSON on stdout.
#include <cstdio>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "client/commands/commands.hpp"
#include "core/coarse/coarse.hpp"
#include "core/fine/gicp.hpp"
#include "core/io/crs.hpp"
#include "core/io/point_io.hpp"
#include "core/preprocess/voxel_grid.hpp"

namespace sscreg::cli {

namespace {
struct AlignArgs {
  std::string source, target;
  double voxel_m = 0.0;
  double coarse_voxel_m = 0.0;
  std::string coarse = "auto";
  std::vector<double> schedule = {2.0, 1.0, 0.5, 0.25};
  bool ignore_crs_units = false;
};

// Median nearest-neighbour spacing of a cloud (sampled): the density the defaults follow.
double spacing(const std::vector<Eigen::Vector3f>& p, const fine::KdTree& tree) {
  std::vector<float> d;
  std::uint32_t idx[2];
  float d2[2];
  for (std::size_t i = 0; i < p.size(); i += std::max<std::size_t>(1, p.size() / 2000))
    if (tree.knn(p[i], 2, idx, d2) == 2) d.push_back(std::sqrt(d2[1]));
  if (d.empty()) return 0.1;
  std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2), d.end());
  return d[d.size() / 2];
}

int run_align(const AlignArgs& a) {
  // Metres, as every length here (the voxels, the schedule) and the transform are.
  for (const std::string& f : {a.source, a.target}) {
    if (a.ignore_crs_units) break;
    auto reader = io::open_reader(f);
    const Status st = reader.ok() ? io::require_metres(f, (*reader)->info()) : reader.status();
    if (!st.ok()) {
      print_error(st.message());
      return kBadInput;
    }
  }
  auto src = io::read_cloud(a.source);
  auto tgt = io::read_cloud(a.target);
  if (!src.ok() || !tgt.ok()) {
    print_error((src.ok() ? tgt.status() : src.status()).message());
    return kBadInput;
  }
  // One frame: the target's origin.
  src->rebase(tgt->origin);
  fine::KdTree probe(tgt->xyz);
  // Density-aware working resolution: twice the target's median point spacing, at least 5 cm.
  const double voxel = a.voxel_m > 0 ? a.voxel_m : std::max(0.05, 2.0 * spacing(tgt->xyz, probe));
  const auto s = preprocess::voxel_downsample(*src, {voxel, 1}).cloud.xyz;
  const auto t = preprocess::voxel_downsample(*tgt, {voxel, 1}).cloud.xyz;
  // A pose needs points to stand on: refused rather than answered with the identity.
  constexpr std::size_t kMinPoints = 6;
  for (int k = 0; k < 2; ++k) {
    const std::string& path = k == 0 ? a.source : a.target;
    const std::size_t read = k == 0 ? src->size() : tgt->size(), kept = k == 0 ? s.size() : t.size();
    if (kept < kMinPoints) {
      print_error(fmt::format("{}: {} points ({} at the {:.3f} m working resolution); aligning needs at least {}{}", path, read, kept,
                              voxel, kMinPoints, read >= kMinPoints ? " (a smaller --voxel keeps more)" : ""));
      return kBadInput;
    }
  }
  fine::KdTree ts(s), tt(t);
  const auto cs = fine::estimate_covariances(s, ts), ct = fine::estimate_covariances(t, tt);

  // Coarse stage: identity (the scans' own frames) against ISS + FPFH + GROR, chosen by
  // overlap after a short GICP at the coarse resolution.
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  nlohmann::json coarse_json = {{"mode", a.coarse}};
  if (a.coarse != "off") {
    coarse::CoarseOptions co;
    co.voxel_m = a.coarse_voxel_m > 0 ? a.coarse_voxel_m : std::max(0.3, 3.0 * voxel);
    const coarse::Thinned cs_thin = coarse::thin(s, co.voxel_m), ct_thin = coarse::thin(t, co.voxel_m);
    const coarse::CoarseResult cr = coarse::coarse_register(cs_thin, ct_thin, co);
    coarse_json.update({{"voxel_m", co.voxel_m},
                        {"found", cr.found},
                        {"reason", cr.reason},
                        {"keypoints", {cr.source_keypoints, cr.target_keypoints}},
                        {"correspondences", cr.gror.correspondences},
                        {"inliers", cr.gror.inliers},
                        {"overlap", cr.overlap},
                        {"seconds", cr.seconds}});
    std::vector<coarse::Candidate> cands = {{"identity", Eigen::Matrix4d::Identity()}};
    if (cr.found) cands.push_back({"coarse", cr.T_target_source});
    if (a.coarse == "force" && cr.found) cands.erase(cands.begin());
    const coarse::Choice ch = coarse::choose_initial(cs_thin, ct_thin, cands, co);
    T = ch.candidates[ch.winner].refined;
    coarse_json["chosen"] = ch.candidates[ch.winner].name;
    coarse_json["why"] = ch.why;
  }
  fine::GicpResult r;
  int iterations = 0;
  for (double d : a.schedule) {  // coarse to fine correspondence distances
    fine::GicpOptions o;
    o.max_correspondence_distance_m = d;
    r = fine::gicp(s, cs, fine::GicpTarget{&t, &tt, &ct}, T, o);
    T = r.T_target_source;
    iterations += r.iterations;
  }
  const Eigen::Matrix4d Ta = cloud::local_to_absolute(T, tgt->origin);
  nlohmann::json j = {{"transform", cloud::to_row_major(Ta)},
                      {"fitness", r.fitness},
                      {"rmse_m", r.rmse_m},
                      {"iterations", iterations},
                      {"converged", r.converged},
                      {"stop_reason", r.reason},
                      {"voxel_m", voxel},
                      {"source_points", s.size()},
                      {"target_points", t.size()},
                      {"coarse", coarse_json},
                      {"rotation_deg", Eigen::AngleAxisd(Eigen::Matrix3d(Ta.topLeftCorner<3, 3>())).angle() * 180.0 / M_PI},
                      {"translation_m", Ta.topRightCorner<3, 1>().norm()}};
  std::printf("%s\n", j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace).c_str());
  return kOk;
}
}  // namespace

Command add_align(CLI::App& app) {
  auto* sub = app.add_subcommand("align", "Register one scan pair (coarse + GICP, no fragmentation); JSON with the 4x4 transform A->B");
  auto a = std::make_shared<AlignArgs>();
  sub->add_option("--source", a->source, "Scan A")->required();
  sub->add_option("--target", a->target, "Scan B")->required();
  sub->add_flag("--ignore-crs-units", a->ignore_crs_units,
                "Align files whose CRS declares feet or degrees as if their coordinates were metres (a wrong declaration)");
  sub->add_option("--voxel", a->voxel_m, "Working resolution, m (default: twice the median spacing of B, >= 5 cm)");
  sub->add_option("--coarse", a->coarse,
                  "auto: choose between identity and ISS+FPFH+GROR by overlap (default); force: the coarse pose when found; off")
      ->check(CLI::IsMember({"auto", "force", "off"}));
  sub->add_option("--coarse-voxel", a->coarse_voxel_m, "Coarse working resolution, m (default: 3x the fine one, >= 0.3 m)");
  return {sub, [a] { return run_align(*a); }};
}

}  // namespace sscreg::cli
