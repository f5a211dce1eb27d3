// sscreg: the command line face of the pipeline (offline verbs) and the client of sscregd.
#include <unistd.h>

#include <cstdio>
#include <vector>

#include <spdlog/spdlog.h>

#include "client/commands/commands.hpp"

namespace sscreg::cli {

void print_error(const std::string& message) { std::fprintf(stderr, "sscreg: %s\n", message.c_str()); }
bool stderr_is_tty() { return ::isatty(STDERR_FILENO) == 1; }

}  // namespace sscreg::cli

int main(int argc, char** argv) {
  using namespace sscreg::cli;
  CLI::App app{"sscreg: register urban MLS drives to a reference cloud (SSC fragmentation, PV-GICP)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "sscreg 0.1.0");
  bool verbose = false;
  app.add_flag("-v,--verbose", verbose, "Debug logging on stderr");
  std::vector<Command> commands;
  for (auto add : {add_info, add_convert, add_simulate, add_register, add_config, add_evaluate, add_align, add_report, add_submit, add_list, add_status,
                   add_watch, add_fetch, add_cancel, add_reference, add_health})
    commands.push_back(add(app));
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? kOk : kUsage;
  }
  spdlog::set_level(verbose ? spdlog::level::debug : spdlog::level::warn);
  try {
    for (const auto& c : commands)
      if (c.sub->parsed()) return c.run();
  } catch (const std::exception& e) {  // a bug, or input no check foresaw: said, not an abort
    print_error(std::string("internal error: ") + e.what() + " (please report it with the command and its input)");
    return kFailure;
  }
  return kUsage;
}
