// sscreg info FILE...: a JSON summary per file.
#include <cstdio>

#include "client/commands/commands.hpp"
#include "client/commands/progress.hpp"
#include "core/io/info.hpp"

namespace sscreg::cli {

Command add_info(CLI::App& app) {
  auto* sub = app.add_subcommand("info", "Print a JSON summary of point cloud files (header and recomputed figures) and SBET trajectories");
  auto files = std::make_shared<std::vector<std::string>>();
  auto columns = std::make_shared<std::string>();
  auto brief = std::make_shared<bool>(false);
  sub->add_option("files", *files, "LAS, LAZ, PLY, PCD or XYZ/CSV/TXT files, or SBET trajectories")->required();
  sub->add_option("--columns", *columns, "Text files: column names, e.g. x,y,z,intensity,gps_time (- skips one)");
  sub->add_flag("--brief", *brief, "One line per file instead of JSON");
  return {sub, [files, columns, brief] {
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
              if (*brief && info->contains("poses")) {  // a trajectory (SBET)
                const auto& j = *info;
                std::printf("%s\n", fmt::format("{}: {}, {} poses, GPS time {:.3f} .. {:.3f} s, latitude {:.6f}, longitude {:.6f} deg",
                                                f, j["format"].get<std::string>(), j["poses"].get<std::size_t>(),
                                                j["gps_time"]["min"].get<double>(), j["gps_time"]["max"].get<double>(),
                                                j["latitude_deg"][0].get<double>(), j["longitude_deg"][0].get<double>())
                                        .c_str());
              } else if (*brief) {
                const auto& j = *info;
                std::string line = fmt::format("{}: {} points, {} {}", f, j["points"].get<std::uint64_t>(),
                                               j["format"].get<std::string>(), j.value("encoding", ""));
                if (j.contains("gps_time"))
                  line += fmt::format(", GPS time {:.3f} .. {:.3f} s", j["gps_time"]["min"].get<double>(), j["gps_time"]["max"].get<double>());
                if (!j["bounds"].is_null())
                  line += fmt::format(", extent {:.1f} x {:.1f} x {:.1f}",
                                      j["bounds"]["max"][0].get<double>() - j["bounds"]["min"][0].get<double>(),
                                      j["bounds"]["max"][1].get<double>() - j["bounds"]["min"][1].get<double>(),
                                      j["bounds"]["max"][2].get<double>() - j["bounds"]["min"][2].get<double>());
                if (j.value("header_bounds_match", true) == false) line += " (header bounds disagree with the points)";
                std::printf("%s\n", line.c_str());
              }
              all.push_back(*info);
            }
            if (!all.empty() && !*brief) std::printf("%s\n", (all.size() == 1 ? all[0] : all).dump(2, ' ', false, nlohmann::json::error_handler_t::replace).c_str());
            return rc;
          }};
}

}  // namespace sscreg::cli
