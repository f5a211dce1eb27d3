#pragma once
/// \file Statistical outlier removal [3.1]: a point whose mean distance to its k nearest
/// neighbours is far above what the cloud's points have is isolated (a return from dust,
/// rain or a bird, a multipath ghost in the open). Two tests on that mean distance d_i:
///  - global (PCL's StatisticalOutlierRemoval): d_i > mean + std_ratio * sd over the cloud;
///    it also takes sparse good points far from the scanner, whose spacing is that of range;
///  - local (density-aware): d_i > local_ratio * the median d_j of its k neighbours (a far
///    surface's points are as sparse as their neighbours, an isolated return is not); or
///    above the global limit with neighbours that are no surface (scattering
///    lambda_min / (lambda sum) of the point and its neighbours above max_scattering): returns
///    from the air near each other, which the ratio alone misses.

#include <cstdint>
#include <vector>

#include <Eigen/Core>


namespace sscreg::preprocess {

struct OutlierOptions {
  enum class Method { kLocal, kGlobal };
  Method method = Method::kLocal;
  int neighbors = 8;         ///< k
  double std_ratio = 3.0;    ///< global test
  double local_ratio = 3.0;  ///< local test
  double max_scattering = 0.05;  ///< local test: a neighbourhood scattered more is no surface
};

struct OutlierStats {
  std::size_t input = 0, removed = 0;
  double mean_distance_m = 0.0, sd_distance_m = 0.0;  ///< of d_i over the cloud
  double seconds = 0.0;
};

/// "local" | "global" (the report's and the benchmark's name).
const char* outlier_method_name(OutlierOptions::Method m);

/// Mask (true = kept) over `points` (any frame; float locals).
std::vector<bool> outlier_mask(const std::vector<Eigen::Vector3f>& points, const OutlierOptions& opts, OutlierStats* stats = nullptr);

}  // namespace sscreg::preprocess
