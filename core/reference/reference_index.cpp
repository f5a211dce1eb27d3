#include "core/reference/reference_index.hpp"

#include <chrono>

#include "core/fine/gicp.hpp"
#include "core/io/point_io.hpp"
#include "core/preprocess/voxel_grid.hpp"

namespace sscreg::reference {

namespace {
constexpr double kMaxLocalM = 30'000.0;
}  // namespace

Result<std::shared_ptr<const ReferenceIndex>> ReferenceIndex::build(const std::vector<std::string>& files,
                                                                    const Eigen::Vector3d& origin,
                                                                    const ReferenceOptions& opts) {
  const auto t0 = std::chrono::steady_clock::now();
  auto index = std::make_shared<ReferenceIndex>();
  index->origin_ = origin;
  index->files_ = files;
  cloud::Cloud all;
  all.origin = origin;
  all.resize(0, cloud::kNone);
  for (const auto& f : files) {
    SSCREG_ASSIGN_OR_RETURN(auto reader, io::open_reader(f));
    cloud::Cloud batch;
    while (true) {
      SSCREG_ASSIGN_OR_RETURN(std::size_t n, reader->read(batch, 1u << 20));
      if (n == 0) break;
      index->input_points_ += n;
      const Eigen::Vector3d shift = batch.origin - origin;
      for (const auto& p : batch.xyz) {
        const Eigen::Vector3d q = p.cast<double>() + shift;
        // float32 locals keep ~2 mm at 30 km from the origin; farther is a wrong frame.
        if (q.cwiseAbs().maxCoeff() > kMaxLocalM)
          return invalid_argument("{}: a point lies {:.0f} m from the job frame's origin ({:.3f}, {:.3f}, {:.3f}); float32 "
                                  "coordinates would lose millimetres: use an origin near the data", f, q.cwiseAbs().maxCoeff(),
                                  origin.x(), origin.y(), origin.z());
        all.xyz.push_back(q.cast<float>());
      }
    }
  }
  if (all.empty()) return invalid_argument("the reference files hold no points");
  index->points_ = preprocess::voxel_downsample(all, {opts.voxel_size_m, 1}).cloud.xyz;
  index->tree_ = std::make_unique<fine::KdTree>(index->points_);
  fine::CovarianceOptions cov;
  cov.num_neighbors = opts.normal_neighbors;
  fine::estimate_normals_and_covariances(index->points_, *index->tree_, cov, index->normals_, index->covariances_);
  index->build_seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return std::shared_ptr<const ReferenceIndex>(std::move(index));
}

Result<Eigen::Vector3d> ReferenceIndex::origin_for_files(const std::vector<std::string>& files) {
  cloud::Box box;
  for (const auto& f : files) {
    SSCREG_ASSIGN_OR_RETURN(auto reader, io::open_reader(f));
    if (reader->info().header_bounds && !reader->info().header_bounds->empty()) {
      box.add(*reader->info().header_bounds);
      continue;
    }
    cloud::Cloud batch;
    while (true) {
      SSCREG_ASSIGN_OR_RETURN(std::size_t n, reader->read(batch, 1u << 20));
      if (n == 0) break;
      box.add(batch.bounds());
    }
  }
  if (box.empty()) return invalid_argument("the reference files hold no points");
  return cloud::origin_for(box);
}

cloud::Box ReferenceIndex::bounds() const {
  cloud::Box b;
  for (const auto& p : points_) b.add(origin_ + p.cast<double>());
  return b;
}

std::size_t ReferenceIndex::memory_bytes() const {
  // points + normals (12 B each), covariances (36 B), kd-tree (~ index + nodes, ~8 B/point).
  return points_.size() * (12 + 12 + 36 + 8);
}

}  // namespace sscreg::reference
