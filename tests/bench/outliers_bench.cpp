// Statistical outlier removal on a simulated drive against its truth: which of the removed
// points are returns from the air (label noise) and which are surface points, for both tests
// and a few settings. Usage: bench_outliers SIMDIR (from `sscreg simulate --noise-returns F`).
#include <cstdio>

#include "core/preprocess/outliers.hpp"
#include "core/sim/evaluate.hpp"
#include "core/sim/scene.hpp"

using namespace sscreg;

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s SIMDIR\n", argv[0]);
    return 2;
  }
  auto sim = sim::load_truth(argv[1]);
  if (!sim.ok()) {
    std::fprintf(stderr, "%s\n", sim.status().to_string().c_str());
    return 1;
  }
  const auto& pts = sim->recorded.xyz;
  const auto noise_class = sim::asprs_class(sim::Label::kNoise);
  std::size_t noise = 0;
  for (auto c : sim->truth.classification) noise += c == noise_class;
  std::printf("%zu points, %zu returns from the air\n", pts.size(), noise);
  std::printf("| test | k | ratio | removed | of them noise (precision) | noise found (recall) | surface points removed | of them ground, building, road | s |\n|---|---|---|---|---|---|---|---|---|\n");
  struct Run {
    preprocess::OutlierOptions::Method m;
    int k;
    double ratio;
  };
  using M = preprocess::OutlierOptions::Method;
  for (const Run r : {Run{M::kGlobal, 8, 3.0}, Run{M::kGlobal, 8, 1.0}, Run{M::kLocal, 8, 3.0}, Run{M::kLocal, 8, 2.0},
                      Run{M::kLocal, 16, 3.0}}) {
    preprocess::OutlierOptions o;
    o.method = r.m;
    o.neighbors = r.k;
    o.std_ratio = o.local_ratio = r.ratio;
    preprocess::OutlierStats st;
    const auto keep = preprocess::outlier_mask(pts, o, &st);
    std::size_t hit = 0, wrong = 0, stable = 0;
    for (std::size_t i = 0; i < pts.size(); ++i) {
      if (keep[i]) continue;
      const auto c = sim->truth.classification[i];
      if (c == noise_class) ++hit;
      else ++wrong;
      stable += c == 2 || c == 6 || c == 11;
    }
    const double removed = static_cast<double>(st.removed);
    std::printf("| %s | %d | %.1f | %zu | %.3f | %.3f | %zu (%.2f %%) | %zu | %.1f |\n", preprocess::outlier_method_name(r.m), r.k,
                r.ratio, st.removed, removed > 0 ? hit / removed : 0.0, noise ? static_cast<double>(hit) / noise : 0.0, wrong,
                100.0 * static_cast<double>(wrong) / static_cast<double>(pts.size() - noise), stable, st.seconds);
  }
  return 0;
}
