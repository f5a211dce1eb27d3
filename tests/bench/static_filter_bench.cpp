// The geometric static-structure filter (`--static-filter`, for drives without ASPRS classes)
// on a whole simulated drive against its truth's classes: what it removes per class, and its
// precision and recall for what should go (cars, pedestrians, trees: the paper's RandLA-Net
// removes dynamic objects and vegetation). Usage: bench_static_filter SIMDIR (from
// `sscreg simulate`), with the default settings and a few others.
#include <chrono>
#include <cstdio>
#include <map>
#include <string>

#include "core/preprocess/static_filter.hpp"
#include "core/reference/reference_index.hpp"
#include "core/sim/evaluate.hpp"
#include "core/sim/scene.hpp"

using namespace sscreg;

namespace {
bool should_go(std::uint8_t c) {
  return c == sim::asprs_class(sim::Label::kCarParked) || c == sim::asprs_class(sim::Label::kCarMoving) ||
         c == sim::asprs_class(sim::Label::kPedestrian) || c == sim::asprs_class(sim::Label::kCrown);  // 5: trunks and crowns
}
const char* class_name(std::uint8_t c) {
  switch (c) {
    case 2: return "ground (sidewalk, curb)";
    case 3: return "grass";
    case 5: return "trees (trunks, crowns)";
    case 6: return "buildings";
    case 7: return "air returns";
    case 11: return "road";
    case 64: return "parked cars";
    case 65: return "moving cars";
    case 66: return "pedestrians";
    case 67: return "poles";
  }
  return "other";
}
}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s SIMDIR\n", argv[0]);
    return 2;
  }
  const std::string dir = argv[1];
  auto sim = sim::load_truth(dir);
  if (!sim.ok()) {
    std::fprintf(stderr, "%s\n", sim.status().to_string().c_str());
    return 1;
  }
  const std::vector<std::string> files{dir + "/reference.las"};
  auto origin = reference::ReferenceIndex::origin_for_files(files);
  if (!origin.ok()) {
    std::fprintf(stderr, "%s\n", origin.status().to_string().c_str());
    return 1;
  }
  auto ref = reference::ReferenceIndex::build(files, *origin);
  if (!ref.ok()) {
    std::fprintf(stderr, "%s\n", ref.status().to_string().c_str());
    return 1;
  }
  // The recorded points at their georeference, in the reference's local frame (as the
  // pipeline filters them).
  const auto& rec = sim->recorded;
  const auto& cls = sim->truth.classification;
  std::vector<Eigen::Vector3f> pts(rec.size());
  for (std::size_t i = 0; i < rec.size(); ++i) pts[i] = (rec.absolute(i) - (*ref)->origin()).cast<float>();
  std::map<std::uint8_t, std::size_t> total;
  for (auto c : cls) ++total[c];
  std::printf("%zu points, reference %zu working points\n\n", pts.size(), (*ref)->points().size());

  struct Setting {
    const char* name;
    preprocess::StaticFilterOptions o;
  };
  auto with = [](double thin, double scatter, double dist = 0.5) {
    preprocess::StaticFilterOptions o;
    o.thinning_voxel_m = thin;
    o.max_scattering = scatter;
    o.max_reference_distance_m = dist;
    return o;
  };
  for (const Setting& s : {Setting{"default: 20 cm, scattering 0.15", {}}, Setting{"10 cm, 0.15 (the default before)", with(0.1, 0.15)},
                           Setting{"10 cm, 0.20", with(0.1, 0.2)}, Setting{"20 cm, 0.20", with(0.2, 0.2)},
                           Setting{"20 cm, 0.10", with(0.2, 0.1)}, Setting{"5 cm, 0.15", with(0.05, 0.15)},
                           Setting{"30 cm, 0.15", with(0.3, 0.15)}, Setting{"20 cm, 0.15, reference within 0.3 m", with(0.2, 0.15, 0.3)}}) {
    const auto t0 = std::chrono::steady_clock::now();
    preprocess::StaticFilterStats st;
    const auto keep = preprocess::geometric_static_mask(pts, (*ref)->tree(), s.o, &st);
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::map<std::uint8_t, std::size_t> removed;
    std::size_t tp = 0, fp = 0, fn = 0;
    for (std::size_t i = 0; i < pts.size(); ++i) {
      const bool go = should_go(cls[i]);
      if (!keep[i]) ++removed[cls[i]];
      tp += !keep[i] && go;
      fp += !keep[i] && !go;
      fn += keep[i] && go;
    }
    std::printf("### %s: removed %zu (%zu far from the reference, %zu scattered), %.1f s\n", s.name, st.input - st.kept,
                st.far_from_reference, st.scattered, secs);
    std::printf("precision %.3f (removed points that are cars, pedestrians or trees), recall %.3f (of those, removed)\n\n",
                tp + fp ? static_cast<double>(tp) / static_cast<double>(tp + fp) : 0.0,
                tp + fn ? static_cast<double>(tp) / static_cast<double>(tp + fn) : 0.0);
    std::printf("| class | points | removed | share removed |\n|---|---|---|---|\n");
    for (const auto& [c, n] : total)
      std::printf("| %s%s | %zu | %zu | %.1f %% |\n", class_name(c), should_go(c) ? " (should go)" : "", n, removed[c],
                  100.0 * static_cast<double>(removed[c]) / static_cast<double>(n));
    auto share = [&](std::initializer_list<std::uint8_t> cs) {
      std::size_t r = 0, n = 0;
      for (auto c : cs) {
        r += removed[c];
        n += total[c];
      }
      return n ? 100.0 * static_cast<double>(r) / static_cast<double>(n) : 0.0;
    };
    std::printf("\nSUMMARY | %s | %.3f | %.3f | %.1f %% | %.1f %% | %.1f %% | %.1f %% |\n\n", s.name,
                tp + fp ? static_cast<double>(tp) / static_cast<double>(tp + fp) : 0.0,
                tp + fn ? static_cast<double>(tp) / static_cast<double>(tp + fn) : 0.0, share({6}), share({2, 11}), share({5}),
                share({64, 65, 66}));
  }
  return 0;
}
