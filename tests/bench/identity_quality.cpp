// For each fragment of a registration report, the quality the same fragment gets unregistered
// (identity): how the verdict separates registered from unregistered fragments.
// Usage: bench_identity_quality SIMDIR REPORT.json
#include <cstdio>
#include <fstream>
#include "core/io/point_io.hpp"
#include "core/quality/stable_patches.hpp"
#include "core/reference/reference_index.hpp"
using namespace sscreg;
int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: bench_identity_quality SIMDIR REPORT.json\n");
    return 2;
  }
  std::string sim = argv[1], rep_path = argv[2];
  nlohmann::json rep = nlohmann::json::parse(std::ifstream(rep_path));
  auto origin = reference::ReferenceIndex::origin_for_files({sim + "/reference.las"});
  auto ref = reference::ReferenceIndex::build({sim + "/reference.las"}, *origin);
  auto src = io::read_cloud(sim + "/source.las");
  src->rebase((*ref)->origin());
  int bad = 0, n = 0;
  for (const auto& f : rep["fragments"]) {
    std::vector<Eigen::Vector3f> pts;
    for (std::size_t i = 0; i < src->size(); ++i)
      if (src->gps_time[i] >= f["gps_time"][0].get<double>() && src->gps_time[i] < f["gps_time"][1].get<double>()) pts.push_back(src->xyz[i]);
    fine::KdTree tree(pts);
    const auto& sd = f["quality"]["street_direction"];
    auto q = quality::fragment_quality({&pts, &tree}, {&(*ref)->points(), &(*ref)->tree()}, Eigen::Vector3d(sd[0], sd[1], sd[2]), (*ref)->origin());
    std::printf("fragment %d: registered %.1f mm %s, identity %.1f mm %s\n", f["index"].get<int>(), 1e3 * f["quality"]["mean_abs_m"].get<double>(),
                f["quality"]["verdict"].get<std::string>().c_str(), 1e3 * q["mean_abs_m"].get<double>(), q["verdict"].get<std::string>().c_str());
    bad += q["verdict"] == "bad";
    ++n;
  }
  std::printf("identity flagged bad: %d of %d\n", bad, n);
}
