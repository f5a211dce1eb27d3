// sscreg info FILE...: a JSON summary per file.
#include <cstdio>

#include "client/commands/commands.hpp"
#include "client/commands/progress.hpp"
#include "core/io/info.hpp"

namespace sscreg::cli {

Command add_info(CLI::App& app) {
  auto* sub = app.add_subcommand("info", "Print a JSON summary of point cloud files (header and recomputed figures)");
  auto files = std::make_shared<std::vector<std::string>>();
  auto columns = std::make_shared<std::string>();
  sub->add_option("files", *files, "LAS, PLY, PCD or XYZ/CSV/TXT files")->required();
  sub->add_option("--columns", *columns, "Text files: column names, e.g. x,y,z,intensity,gps_time (- skips one)");
  return {sub, [files, columns] {
            int rc = kOk;
            io::ReadOptions opts;
            opts.text.columns = *columns;
            nlohmann::json all = nlohmann::json::array();
            for (const auto& f : *files) {
              ProgressLine bar(f, stderr_is_tty());
              auto info = io::file_info(f, opts, [&](std::uint64_t done, std::uint64_t total) { bar.update(done, total); });
              bar.finish();
              if (!info.ok()) {
                print_error(info.status().message());
                rc = kBadInput;
                continue;
              }
              all.push_back(*info);
            }
            if (!all.empty()) std::printf("%s\n", (all.size() == 1 ? all[0] : all).dump(2).c_str());
            return rc;
          }};
}

}  // namespace sscreg::cli
