#pragma once
/// \file The reference index: the reference cloud(s) at the working resolution in one local
/// frame, with a kd-tree, per-point normals and GICP covariances, built once and shared read-only by every
/// fragment of a job (the daemon will keep it in memory across jobs).

#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/base/status.hpp"
#include "core/cloud/cloud.hpp"
#include "core/fine/gicp.hpp"
#include "core/fine/kdtree.hpp"
#include "core/reference/tiles.hpp"

namespace sscreg::reference {

struct ReferenceOptions {
  double voxel_size_m = 0.05;  ///< working resolution (centroids)
  int normal_neighbors = 20;
  double plane_epsilon = fine::CovarianceOptions{}.plane_epsilon;  ///< of the prebuilt covariances
  bool check_crs_units = true;  ///< refuse a file whose CRS declares other units than metres
};

/// Threading: immutable after build(); shared by const pointer.
class ReferenceIndex {
 public:
  /// Reads `files` (any readable format) into the frame of `origin`, thins and indexes them.
  static Result<std::shared_ptr<const ReferenceIndex>> build(const std::vector<std::string>& files,
                                                             const Eigen::Vector3d& origin,
                                                             const ReferenceOptions& opts = {});

  /// The index saved by save_cache() for the same files (sizes and modification times
  /// unchanged) and options; NOT_FOUND when there is none, FAILED_PRECONDITION when it is
  /// stale, DATA_LOSS when it is damaged. Loading skips reading, thinning and the PCA.
  static Result<std::shared_ptr<const ReferenceIndex>> load_cache(const std::string& cache, const std::vector<std::string>& files,
                                                                  const ReferenceOptions& opts = {});
  /// Writes the index (points, normals, covariances, the file stamps) atomically.
  Status save_cache(const std::string& cache) const;
  /// The cached index when `cache` holds a fresh one, else built in the files' own frame
  /// (origin_for_files) and saved there. A stale or damaged cache, or one that cannot be
  /// written, is not an error: `warn` is told why, and the index is built (or kept unsaved).
  static Result<std::shared_ptr<const ReferenceIndex>> load_or_build(const std::string& cache, const std::vector<std::string>& files,
                                                                     const ReferenceOptions& opts,
                                                                     const std::function<void(const std::string&)>& warn);

  /// A tiled reference for references larger than memory: opens the tile cache `cache`
  /// (building it first when it is missing or stale). It holds only the tile directory;
  /// for_drive() assembles the index a drive registers against from the tiles around it,
  /// read on demand and kept within tiles.memory_budget_bytes.
  static Result<std::shared_ptr<const ReferenceIndex>> open_tiled(const std::string& cache, const std::vector<std::string>& files,
                                                                  const ReferenceOptions& opts, const TileOptions& tiles);
  bool tiled() const { return tiles_ != nullptr; }
  /// Tiled: an (untiled) index over the tiles within the tile margin of `drive_bounds`
  /// (absolute), in a frame centred on those tiles. INVALID_ARGUMENT when no tile is near.
  /// The last index assembled is kept and given to the next drive needing the same tiles
  /// (no second assembly) while it fits the memory budget beside the loaded tiles, and
  /// shared for as long as any job holds it.
  Result<std::shared_ptr<const ReferenceIndex>> for_drive(const cloud::Box& drive_bounds) const;
  /// Tiled: what is loaded (empty stats otherwise).
  TileStats tile_stats() const;
  /// Points at the working resolution (all tiles' when tiled).
  std::uint64_t working_points() const;

  /// A frame for `files`: the centre of their declared bounds (read when a header has
  /// none), rounded to whole metres.
  static Result<Eigen::Vector3d> origin_for_files(const std::vector<std::string>& files);

  const Eigen::Vector3d& origin() const { return origin_; }
  /// The files it was built from.
  const std::vector<std::string>& files() const { return files_; }
  /// Bounds of the working points, absolute.
  const cloud::Box& bounds() const { return bounds_; }
  /// Read from a cache file rather than built.
  bool from_cache() const { return from_cache_; }
  /// Memory held by the points, normals, covariances and tree (estimate), bytes; tiled:
  /// by the tiles loaded now.
  std::size_t memory_bytes() const;
  const std::vector<Eigen::Vector3f>& points() const { return points_; }
  const std::vector<Eigen::Vector3f>& normals() const { return normals_; }
  const std::vector<Eigen::Matrix3f>& covariances() const { return covariances_; }
  const fine::KdTree& tree() const { return *tree_; }
  std::uint64_t input_points() const { return input_points_; }
  double build_seconds() const { return build_seconds_; }

 private:
  Eigen::Vector3d origin_ = Eigen::Vector3d::Zero();
  std::vector<std::string> files_;
  ReferenceOptions opts_;
  cloud::Box bounds_;
  bool from_cache_ = false;
  std::vector<Eigen::Vector3f> points_, normals_;
  std::vector<Eigen::Matrix3f> covariances_;
  std::unique_ptr<fine::KdTree> tree_;
  std::uint64_t input_points_ = 0;
  double build_seconds_ = 0.0;
  std::shared_ptr<TileStore> tiles_;  ///< tiled: the store (points_ etc. stay empty)
  struct Assembled {
    std::vector<std::pair<int, int>> keys;
    std::weak_ptr<const ReferenceIndex> shared;
    std::shared_ptr<const ReferenceIndex> kept;  ///< while it fits the budget
  };
  mutable std::mutex assembled_mu_;
  mutable Assembled assembled_;
};

}  // namespace sscreg::reference
