// sscreg register: the whole pipeline in-process on local files; sscreg evaluate: its
// accuracy against a simulated drive's truth.
#include <cstdio>
#include <fstream>
#include <chrono>
#include <map>
#include <mutex>

#include "client/commands/commands.hpp"
#include "client/commands/progress.hpp"
#include "core/io/point_io.hpp"
#include "core/pipeline/config.hpp"
#include "core/pipeline/register.hpp"
#include "core/reference/reference_index.hpp"
#include "core/report/html_report.hpp"
#include "core/sim/evaluate.hpp"

namespace sscreg::cli {

namespace {
struct RegisterArgs {
  pipeline::RegisterInput in;
  std::vector<std::string> sources;  ///< --source: the drive, in one file or several
  std::string fragmentation = "ssc";
  bool plain_gicp = false;
  bool static_filter = false;
  bool ignore_crs_units = false;
  std::string coarse = "auto";
  std::string apply = "drift";
  double compare_fixed = 0;
  std::string output_format;  ///< "las", "laz" or "" (as the source)
  std::string motion = "linear";
  std::string stops = "join";
  double rate_prior = fine::PvGicpOptions{}.rate_prior;
  std::string config;
  std::string reference_cache;
  // Flags given on the command line override the config file.
  std::map<std::string, const CLI::Option*> given;
  bool has(const std::string& flag) const { return given.at(flag)->count() > 0; }
};

int run_register(const RegisterArgs& given) {
  RegisterArgs a = given;
  a.in.source = a.sources.front();  // required: at least one
  a.in.more_sources.assign(a.sources.begin() + 1, a.sources.end());
  pipeline::RegisterOptions opts;
  pipeline::RegisterConfig cfg;
  if (!a.config.empty()) {
    if (const Status st = pipeline::load_register_config(a.config, opts, cfg); !st.ok()) {
      print_error(st.message());
      return kBadInput;
    }
  }
  pipeline::JobFlags flags = cfg.flags;
  if (a.has("--fragmentation")) flags.fragmentation = a.fragmentation;
  if (a.has("--coarse")) flags.coarse = a.coarse;
  if (a.has("--plain-gicp")) flags.plain_gicp = a.plain_gicp;
  if (a.has("--motion")) flags.motion = a.motion;
  if (a.has("--stops")) flags.stops = a.stops;
  if (const Status st = pipeline::apply_job_flags(flags, opts); !st.ok()) {
    print_error("--" + st.message());
    return kUsage;
  }
  if (a.has("--static-filter")) opts.geometric_filter = a.static_filter;
  if (a.has("--ignore-crs-units")) opts.check_crs_units = !a.ignore_crs_units;
  const std::string apply = a.has("--apply") || cfg.apply.empty() ? a.apply : cfg.apply;
  opts.apply = *drift::apply_mode_from(apply);  // checked by the option and the config
  opts.compare_fixed_s = a.compare_fixed;
  if (a.has("--drift-rate-prior")) opts.fine.rate_prior = a.rate_prior;
  // A drive delivered as LAZ comes back as LAZ unless asked otherwise.
  opts.compress_cloud = a.output_format == "laz" ||
                        (a.output_format.empty() && io::format_from_extension(a.in.source) == io::Format::kLaz);
  const bool tty = stderr_is_tty();
  std::mutex pm;
  std::string stage_now;
  auto stage_start = std::chrono::steady_clock::now();
  auto progress = [&](const std::string& stage, std::size_t done, std::size_t total, std::size_t points) {
    if (!tty) return;
    std::lock_guard lock(pm);  // fragments finish on several threads
    const auto now = std::chrono::steady_clock::now();
    if (stage != stage_now) {
      stage_now = stage;
      stage_start = now;
    }
    const std::string line = stage_line(stage, done, total, points, std::chrono::duration<double>(now - stage_start).count());
    std::fprintf(stderr, "\r%-72s", line.c_str());
  };
  pipeline::RegisterInput in = a.in;
  if (!a.reference_cache.empty()) {
    // The reference indexed once and kept on disk: a later run with the same files (sizes
    // and modification times) and reference settings loads it instead of indexing again.
    const auto t0 = std::chrono::steady_clock::now();
    auto idx = reference::ReferenceIndex::load_or_build(a.reference_cache, in.references, pipeline::reference_options(opts),
                                                        [](const std::string& why) { std::fprintf(stderr, "sscreg: %s\n", why.c_str()); });
    if (!idx.ok()) {
      print_error(idx.status().message());
      return idx.status().code() == Code::kInvalidArgument || idx.status().code() == Code::kDataLoss ? kBadInput : kFailure;
    }
    in.reference_prepared_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::fprintf(stderr, "sscreg: reference %s in %.1f s (%s)\n", (*idx)->from_cache() ? "loaded from the cache" : "indexed and cached",
                 in.reference_prepared_s, a.reference_cache.c_str());
    in.reference = *idx;
  }
  auto rep = pipeline::register_drive(in, opts, progress);
  if (tty) std::fprintf(stderr, "\n");
  if (!rep.ok()) {
    print_error(rep.status().message());
    return rep.status().code() == Code::kInvalidArgument || rep.status().code() == Code::kDataLoss ? kBadInput : kFailure;
  }
  std::printf("%s\n", (*rep)["summary"].dump(2, ' ', false, nlohmann::json::error_handler_t::replace).c_str());
  std::string clouds;
  for (const auto& c : pipeline::cloud_names(a.in, opts)) clouds += (clouds.empty() ? "" : ", ") + a.in.out_dir + "/" + c;
  std::fprintf(stderr, "sscreg: report in %s/report.json, corrected drive in %s\n", a.in.out_dir.c_str(), clouds.c_str());
  for (const std::string& w : pipeline::outcome_warnings(*rep)) print_error(w);
  return pipeline::nothing_registered(*rep) ? kNothingRegistered : kOk;
}
}  // namespace

Command add_register(CLI::App& app) {
  auto* sub = app.add_subcommand("register",
                                 "Register a drive to the reference: SSC fragments, coarse where the georeference fails, PV-GICP");
  auto a = std::make_shared<RegisterArgs>();
  sub->add_option("--source", a->sources,
                  "The drive (LAS with GPS time): one file, or the files it was delivered in (split by size, time or "
                  "tile), registered as one drive and each written corrected to DIR/registered-NAME.las")
      ->required();
  sub->add_option("--reference", a->in.references, "Reference cloud file(s)")->required();
  sub->add_option("--trajectory", a->in.trajectory, "Trajectory (CSV or SBET)");
  sub->add_option("--out", a->in.out_dir, "Output directory (report.json, registered.las)")->required();
  a->given["--fragmentation"] = sub->add_option("--fragmentation", a->fragmentation, "ssc | fixed:SECONDS")->capture_default_str();
  a->given["--plain-gicp"] = sub->add_flag("--plain-gicp", a->plain_gicp, "GICP on all points instead of planar voxels (comparison)");
  a->given["--static-filter"] = sub->add_flag("--static-filter", a->static_filter,
                "Without ASPRS classes, drop points far from the reference and foliage scatter (geometric filter)");
  a->given["--ignore-crs-units"] = sub->add_flag("--ignore-crs-units", a->ignore_crs_units,
                "Register files whose CRS declares feet or degrees as if their coordinates were metres (for a wrong "
                "declaration; registration works in metres and refuses such files otherwise)");
  a->given["--coarse"] = sub->add_option("--coarse", a->coarse,
                  "auto: keep each fragment's georeference when it lies on the reference, else ISS+FPFH+GROR "
                  "(default); always: coarse for every fragment, the better pose by overlap; off")
      ->check(CLI::IsMember({"auto", "always", "off"}));
  a->given["--apply"] = sub->add_option("--apply", a->apply,
                  "drift: each point by its fragment's fitted drift at its own time, blended with the neighbour's over 2 s at "
                  "each join, the smooth correction where a fragment has no drift (default); smooth: the correction "
                  "interpolated in time between fragment centres; piecewise: by fragment")
      ->check(CLI::IsMember({"smooth", "piecewise", "drift"}));
  sub->add_option("--compare-fixed", a->compare_fixed,
                  "Also register with fixed fragments of SECONDS and report their drift beside SSC's (the paper's comparison)")
      ->check(CLI::PositiveNumber);
  a->given["--motion"] = sub->add_option("--motion", a->motion,
                  "linear: each fragment's pose drifts linearly in time while it is fitted, and its transform is the "
                  "best rigid one for the points so corrected (default); rigid: one pose per fragment (the paper)")
      ->check(CLI::IsMember({"linear", "rigid"}))
      ->capture_default_str();
  a->given["--stops"] = sub->add_option("--stops", a->stops,
                  "join: a stop that would open a fragment joins the fragment before it, with the frame the platform "
                  "moves off in (a stop too long for that is split between the two), so no fragment extrapolates its "
                  "drift across a stop (default); off: frames as the paper fragments them")
      ->check(CLI::IsMember({"join", "off"}))
      ->capture_default_str();
  a->given["--drift-rate-prior"] = sub->add_option("--drift-rate-prior", a->rate_prior,
                  "With --motion linear: ridge on the drift rate, relative to the mean diagonal of the pose's information")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  sub->add_option("--reference-cache", a->reference_cache,
                  "Keep the indexed reference in FILE: later runs on the same reference files and settings load it "
                  "instead of indexing again (rebuilt when the files or settings change)");
  sub->add_option("--config", a->config,
                  "Settings file (YAML or JSON): the flags above and the method's parameters by stage; flags given "
                  "here override it. `sscreg config` prints every key with its default")
      ->check(CLI::ExistingFile);
  sub->add_option("--output-format", a->output_format,
                  "The corrected drive as registered.las or registered.laz (default: LAZ when the source is .laz)")
      ->check(CLI::IsMember({"las", "laz"}));
  return {sub, [a] { return run_register(*a); }};
}

Command add_config(CLI::App& app) {
  auto* sub = app.add_subcommand("config",
                                 "Print the registration's settings as JSON, a valid `sscreg register --config` file: the "
                                 "defaults, or FILE's settings applied to them (checked as register checks them)");
  auto file = std::make_shared<std::string>();
  sub->add_option("--config", *file, "A settings file to check and show with the defaults it leaves")->check(CLI::ExistingFile);
  return {sub, [file] {
            pipeline::RegisterOptions opts;
            pipeline::RegisterConfig cfg;
            if (!file->empty()) {
              if (const Status st = pipeline::load_register_config(*file, opts, cfg); !st.ok()) {
                print_error(st.message());
                return static_cast<int>(kBadInput);
              }
            }
            if (const Status st = pipeline::apply_job_flags(cfg.flags, opts); !st.ok()) {
              print_error(st.message());
              return static_cast<int>(kBadInput);
            }
            if (!cfg.apply.empty()) opts.apply = *drift::apply_mode_from(cfg.apply);
            std::printf("%s\n", pipeline::registration_options_json(opts).dump(2).c_str());
            return static_cast<int>(kOk);
          }};
}

Command add_evaluate(CLI::App& app) {
  auto* sub = app.add_subcommand("evaluate", "Accuracy of a registration of a simulated drive against its truth");
  auto sim_dir = std::make_shared<std::string>(), out = std::make_shared<std::string>();
  sub->add_option("--truth", *sim_dir, "The simulator's output directory (source.las, truth.las)")->required();
  sub->add_option("--out", *out, "The registration's output directory (report.json)")->required();
  return {sub, [sim_dir, out] {
            std::ifstream f(*out + "/report.json");
            if (!f) {
              print_error(*out + "/report.json: cannot open");
              return static_cast<int>(kBadInput);
            }
            nlohmann::json rep;
            try {
              rep = nlohmann::json::parse(f);
            } catch (const std::exception& e) {
              print_error(*out + "/report.json: not JSON: " + e.what());
              return static_cast<int>(kBadInput);
            }
            auto truth = sim::load_truth(*sim_dir);  // read once for both evaluations
            if (!truth.ok()) {
              print_error(truth.status().message());
              return static_cast<int>(kBadInput);
            }
            auto ev = sim::evaluate_report(*truth, rep);
            if (!ev.ok()) {
              print_error(ev.status().message());
              return static_cast<int>(kBadInput);
            }
            // The corrected cloud as delivered, when it is there.
            std::string cloud = *out + "/registered.las";
            if (rep.contains("outputs") && rep["outputs"].value("cloud", nlohmann::json()).is_string())
              cloud = *out + "/" + rep["outputs"]["cloud"].get<std::string>();
            if (std::ifstream(cloud)) {
              auto cc = sim::evaluate_corrected(*truth, cloud, rep);
              if (!cc.ok()) {
                print_error(cc.status().message());
                return static_cast<int>(kBadInput);
              }
              (*ev)["corrected_cloud"] = *cc;
              (*ev)["corrected_cloud"]["apply"] = rep.value("apply", "piecewise");
            }
            std::printf("%s\n", ev->dump(2, ' ', false, nlohmann::json::error_handler_t::replace).c_str());
            return static_cast<int>(kOk);
          }};
}

Command add_report(CLI::App& app) {
  auto* sub = app.add_subcommand("report", "Re-render DIR/report.html from DIR/report.json (self-contained, no network)");
  auto dir = std::make_shared<std::string>();
  sub->add_option("dir", *dir, "A registration's output directory")->required();
  return {sub, [dir]() -> int {
            std::ifstream f(*dir + "/report.json");
            if (!f) {
              print_error(*dir + "/report.json: cannot open");
              return kBadInput;
            }
            nlohmann::json rep;
            try {
              rep = nlohmann::json::parse(f);
            } catch (const std::exception& e) {
              print_error(*dir + "/report.json: not JSON: " + e.what());
              return kBadInput;
            }
            const auto schema = rep.is_object() ? rep.find("schema") : rep.end();
            if (schema == rep.end() || !schema->is_string() || *schema != "sscreg.report/1") {
              print_error(*dir + "/report.json: schema " + (schema == rep.end() ? std::string("missing") : schema->dump()) +
                          ", expected \"sscreg.report/1\"");
              return kBadInput;
            }
            const Status s = report::write_html(rep, *dir + "/report.html");
            if (!s.ok()) {
              print_error(s.code() == Code::kInvalidArgument ? *dir + "/report.json: " + s.message() : s.message());
              return s.code() == Code::kInvalidArgument ? kBadInput : kFailure;
            }
            std::fprintf(stderr, "sscreg: %s/report.html\n", dir->c_str());
            return kOk;
          }};
}

}  // namespace sscreg::cli
