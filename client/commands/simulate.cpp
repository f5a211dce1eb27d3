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
  int threads = 0;
};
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
  sub->add_option("--threads", a->threads, "Worker threads (default: all cores)");
  return {sub, [a] {
            auto cfg = sim::preset(a->preset, a->seed);
            if (!cfg.ok()) {
              print_error(cfg.status().message());
              return static_cast<int>(kUsage);
            }
            cfg->classify_source = a->classify;
            cfg->noise_returns = a->noise_returns;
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
