#pragma once
/// \file The sscreg command line's verbs. Each registers its options on the app and
/// returns the exit code when run.

#include <functional>

#include <CLI/CLI.hpp>

namespace sscreg::cli {

/// Exit codes scripts can rely on.
/// kNothingRegistered: `register` finished, but no fragment of the drive registered (the report
/// says why; the corrected cloud is the drive as delivered), so a script does not take it for done.
enum Exit : int { kOk = 0, kFailure = 1, kUsage = 2, kBadInput = 3, kNothingRegistered = 4 };

/// A registered verb: its subcommand and what runs when it was chosen.
struct Command {
  CLI::App* sub = nullptr;
  std::function<int()> run;
};

Command add_info(CLI::App& app);
Command add_convert(CLI::App& app);
Command add_simulate(CLI::App& app);
Command add_register(CLI::App& app);
Command add_evaluate(CLI::App& app);
Command add_config(CLI::App& app);
Command add_align(CLI::App& app);
Command add_report(CLI::App& app);
// Remote verbs (sscregd).
Command add_submit(CLI::App& app);
Command add_list(CLI::App& app);
Command add_status(CLI::App& app);
Command add_watch(CLI::App& app);
Command add_fetch(CLI::App& app);
Command add_cancel(CLI::App& app);
Command add_reference(CLI::App& app);
Command add_health(CLI::App& app);

/// Prints "sscreg: <message>" on stderr.
void print_error(const std::string& message);
/// True when stderr is a terminal (progress displays are shown only then).
bool stderr_is_tty();

}  // namespace sscreg::cli
