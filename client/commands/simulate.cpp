// sscreg simulate --preset NAME --seed N --out DIR: a synthetic urban drive with ground truth.
#include <cstdio>

#include <tbb/task_arena.h>

#include "client/commands/commands.hpp"
#include "core/sim/urban_drive.hpp"

namespace sscreg::cli {

namespace {
struct SimArgs {
  std::string preset = "street", out;
  std::uint64_t seed = 1;
  bool classify = false;
  double noise_returns = 0.0;
  std::vector<double> initial_error;  // along, across, up (m)
  double als_noise_m = -1.0;         // < 0: the preset's
  std::string reference_parts = "airborne,mobile";
  double stop_at = -1.0, stop_s = -1.0;  // < 0: the preset's
  int threads = 0;
};

// "airborne,mobile" (either or both) onto the configuration.
Status parse_reference_parts(const std::string& list, sim::DriveConfig& cfg) {
  cfg.reference_airborne = cfg.reference_mobile = false;
  std::size_t a = 0;
  while (a <= list.size()) {
    const std::size_t b = std::min(list.find(',', a), list.size());
    std::string part = list.substr(a, b - a);
    part.erase(0, part.find_first_not_of(' '));
    part.erase(part.find_last_not_of(' ') + 1);
    if (part == "airborne") cfg.reference_airborne = true;
    else if (part == "mobile") cfg.reference_mobile = true;
    else return invalid_argument("--reference-parts: unknown part '{}', expected airborne and/or mobile, comma-separated", part);
    a = b + 1;
  }
  return {};
}
}  // namespace

Command add_simulate(CLI::App& app) {
  auto* sub = app.add_subcommand("simulate", "Simulate an urban MLS drive, its reference and the ground truth");
  auto a = std::make_shared<SimArgs>();
  sub->add_option("--preset", a->preset, "tiny | street | park | coarse | city")->capture_default_str();
  sub->add_option("--seed", a->seed, "Random seed (same seed, same drive)")->capture_default_str();
  sub->add_option("--out", a->out, "Output directory")->required();
  sub->add_flag("--classify", a->classify, "Write ASPRS classes into source.las as well");
  sub->add_option("--noise-returns", a->noise_returns,
                  "Share of the drive's returns from the air (dust, rain, birds; label noise, ASPRS 7), 0 to 0.5")
      ->check(CLI::Range(0.0, 0.5))
      ->capture_default_str();
  sub->add_option("--initial-error", a->initial_error,
                  "A constant error of the recorded drive from its start on, ALONG,ACROSS,UP the street in m (a GNSS "
                  "bias; the simulated drift grows from zero on top of it)")
      ->delimiter(',')
      ->expected(3);
  sub->add_option("--als-noise-m", a->als_noise_m, "Range noise of the airborne reference scan, m (default: the preset's, 0.02)")
      ->check(CLI::Range(0.0, 1.0));
  sub->add_option("--reference-parts", a->reference_parts,
                  "What the reference holds: airborne, mobile or both (point_source_id 1 and 2)")
      ->capture_default_str();
  sub->add_option("--stop-at", a->stop_at,
                  "Where the drive stops at a traffic light, as a fraction of the outbound leg (0: standing at the start; "
                  "default: the preset's, 0.35)")
      ->check(CLI::Range(0.0, 1.0));
  sub->add_option("--stop-s", a->stop_s, "How long it stands there, s (default: the preset's, 20)")->check(CLI::Range(0.0, 3600.0));
  sub->add_option("--threads", a->threads, "Worker threads (default: all cores)");
  return {sub, [a] {
            auto cfg = sim::preset(a->preset, a->seed);
            if (!cfg.ok()) {
              print_error(cfg.status().message());
              return static_cast<int>(kUsage);
            }
            cfg->classify_source = a->classify;
            cfg->noise_returns = a->noise_returns;
            if (a->initial_error.size() == 3) cfg->initial_error_m = {a->initial_error[0], a->initial_error[1], a->initial_error[2]};
            if (a->als_noise_m >= 0) cfg->als_noise_m = a->als_noise_m;
            if (a->stop_at >= 0) cfg->stop_at = a->stop_at;
            if (a->stop_s >= 0) cfg->stop_s = a->stop_s;
            if (Status st = parse_reference_parts(a->reference_parts, *cfg); !st.ok()) {
              print_error(st.message());
              return static_cast<int>(kUsage);
            }
            const bool tty = stderr_is_tty();
            auto progress = [tty](const std::string& stage, double f) {
              if (tty) std::fprintf(stderr, "\r%-24s %5.1f%%", stage.c_str(), 100.0 * std::min(1.0, f));
            };
            Result<sim::SimulateSummary> sum = Status();
            tbb::task_arena arena(a->threads > 0 ? a->threads : tbb::task_arena::automatic);
            arena.execute([&] { sum = sim::write_drive(*cfg, a->out, progress); });
            if (tty) std::fprintf(stderr, "\n");
            if (!sum.ok()) {
              print_error(sum.status().message());
              return static_cast<int>(kFailure);
            }
            nlohmann::json j = sum->to_json();
            j["out"] = a->out;
            j["preset"] = a->preset;
            j["seed"] = a->seed;
            j["points_per_s"] = sum->seconds > 0 ? static_cast<double>(sum->source_points + sum->reference_points) / sum->seconds : 0.0;
            j["threads"] = arena.max_concurrency();
            std::printf("%s\n", j.dump(2).c_str());
            return static_cast<int>(kOk);
          }};
}

}  // namespace sscreg::cli
