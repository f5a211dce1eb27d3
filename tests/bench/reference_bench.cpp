// Reference loading (docs/BENCHMARKS.md): the whole index from the files and from its cache,
// and the tiled reference (build its tile cache, open it, assemble a drive's index), with
// time and peak memory. One mode per process so peak RSS belongs to that mode.
//   bench_reference whole CACHE FILE...           build, save the cache, load it back
//   bench_reference tiled CACHE BUDGET_MB TILE_M FILE...
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include "core/reference/reference_index.hpp"

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

long status_kb(const char* key) {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind(key, 0) == 0) return std::atol(line.c_str() + std::string(key).size());
  return -1;
}

int fail(const sscreg::Status& s) {
  std::fprintf(stderr, "%s\n", s.to_string().c_str());
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace sscreg;
  if (argc < 4) {
    std::fprintf(stderr, "usage: bench_reference whole CACHE FILE... | tiled CACHE BUDGET_MB TILE_M FILE...\n");
    return 2;
  }
  const std::string mode = argv[1], cache = argv[2];
  if (mode == "whole") {
    const std::vector<std::string> files(argv + 3, argv + argc);
    auto origin = reference::ReferenceIndex::origin_for_files(files);
    if (!origin.ok()) return fail(origin.status());
    auto t = Clock::now();
    auto idx = reference::ReferenceIndex::build(files, *origin);
    if (!idx.ok()) return fail(idx.status());
    const double build_s = since(t);
    const long rss_build = status_kb("VmRSS:");
    if (Status s = (*idx)->save_cache(cache); !s.ok()) return fail(s);
    const std::uint64_t input = (*idx)->input_points(), kept = (*idx)->points().size();
    idx = Status(Code::kNotFound, "released");
    t = Clock::now();
    auto again = reference::ReferenceIndex::load_cache(cache, files);
    if (!again.ok()) return fail(again.status());
    const double load_s = since(t);
    std::printf("whole: %llu points read, %llu kept; build %.1f s (%.2f M input points/s), RSS %.0f MB (%.1f B per kept "
                "point); from the cache %.1f s; peak RSS %.0f MB\n",
                static_cast<unsigned long long>(input), static_cast<unsigned long long>(kept), build_s, input / build_s / 1e6,
                rss_build / 1024.0, rss_build * 1024.0 / static_cast<double>(kept), load_s, status_kb("VmHWM:") / 1024.0);
    return 0;
  }
  if (mode == "tiled" && argc >= 6) {
    reference::TileOptions t;
    t.memory_budget_bytes = static_cast<std::uint64_t>(std::atof(argv[3]) * (1 << 20));
    t.tile_size_m = std::atof(argv[4]);
    const std::vector<std::string> files(argv + 5, argv + argc);
    auto t0 = Clock::now();
    auto idx = reference::ReferenceIndex::open_tiled(cache, files, {}, t);
    if (!idx.ok()) return fail(idx.status());
    const double open_s = since(t0);
    const auto st = (*idx)->tile_stats();
    std::printf("tiled: %s %.1f s (%zu tiles of %.0f m, %llu points read, %llu kept), RSS %.0f MB, peak %.0f MB\n",
                (*idx)->from_cache() ? "opened the tile cache in" : "built the tile cache in", open_s, st.tiles,
                st.tile_size_m, static_cast<unsigned long long>((*idx)->input_points()),
                static_cast<unsigned long long>((*idx)->working_points()), status_kb("VmRSS:") / 1024.0,
                status_kb("VmHWM:") / 1024.0);
    // A drive's index: a 300 m x 300 m box at the centre, one beside it, and that one again
    // (reused when it fits the budget beside the tiles).
    const cloud::Box b = (*idx)->bounds();
    for (double dx : {0.0, 250.0, 250.0}) {
      cloud::Box drive;
      const Eigen::Vector3d c = b.center() + Eigen::Vector3d(dx, 0, 0);
      drive.add(c - Eigen::Vector3d(150, 150, 10));
      drive.add(c + Eigen::Vector3d(150, 150, 10));
      t0 = Clock::now();
      auto job = (*idx)->for_drive(drive);
      if (!job.ok()) return fail(job.status());
      const auto s = (*idx)->tile_stats();
      std::printf("  drive index (300 m box + %.0f m margin, offset %.0f m): %zu points in %.2f s; tiles loaded %zu, "
                  "loads %llu, hits %llu, held %.0f MB of a %.0f MB budget; RSS %.0f MB\n",
                  t.margin_m, dx, (*job)->points().size(), since(t0), s.loaded, static_cast<unsigned long long>(s.loads),
                  static_cast<unsigned long long>(s.hits), s.memory_bytes / 1048576.0, s.budget_bytes / 1048576.0,
                  status_kb("VmRSS:") / 1024.0);
    }
    return 0;
  }
  std::fprintf(stderr, "unknown mode %s\n", mode.c_str());
  return 2;
}
