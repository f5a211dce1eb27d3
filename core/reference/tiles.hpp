#pragma once
/// \file A reference too large for memory, as square tiles in a cache file: built in
/// passes that hold only a few tiles at a time, then served tile by tile within a memory
/// budget (least recently used tiles not in use are dropped, and read again from the cache
/// when a job needs them).
///
/// Build (bounded memory): the points are binned into per-tile spill files as they are
/// read; each tile is thinned to the working resolution on its own (the voxel lattice is
/// the absolute one, so tiles agree at their seams); then each tile's normals and
/// covariances are estimated with the neighbouring tiles' points within a halo, so points
/// at a seam see the same neighbours as in one big cloud.

#include <cstdint>
#include <list>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "core/base/status.hpp"
#include "core/cloud/cloud.hpp"

namespace sscreg::reference {

struct ReferenceOptions;

/// The extent of `files`: their headers' bounds, or their points where a header has none.
Result<cloud::Box> bounds_of_files(const std::vector<std::string>& files);
/// What identifies the inputs of a cache: path, size and modification time of each file.
Result<nlohmann::json> file_stamps(const std::vector<std::string>& files);

struct TileOptions {
  double tile_size_m = 200.0;  ///< square tiles in x/y (an even number of metres)
  double halo_m = 1.0;         ///< neighbours taken from adjacent tiles for normals/covariances
  /// Around a drive's bounds, the reference it registers against (covers the georeference
  /// error the coarse stage may have to undo).
  double margin_m = 60.0;
  std::uint64_t memory_budget_bytes = 2ull << 30;  ///< tiles held in memory at most
};

/// One tile: points, normals and covariances in the frame of `origin`.
struct Tile {
  int ix = 0, iy = 0;
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3f> points, normals;
  std::vector<Eigen::Matrix3f> covariances;
  std::size_t memory_bytes() const { return points.size() * (12 + 12 + 36) + sizeof(Tile); }
};

struct TileStats {
  std::size_t tiles = 0;          ///< in the cache
  std::size_t loaded = 0;         ///< in memory now
  std::uint64_t memory_bytes = 0; ///< held by the loaded tiles
  std::uint64_t budget_bytes = 0;
  std::uint64_t loads = 0, hits = 0, evictions = 0;
  double tile_size_m = 0.0;
};

/// Threading: all methods from any thread (one mutex; tile reads happen under it).
class TileStore {
 public:
  /// Builds the tile cache `cache` from `files` (spill files go beside it and are removed).
  static Status build(const std::vector<std::string>& files, const std::string& cache, const ReferenceOptions& ref,
                      const TileOptions& tiles);
  /// Opens a tile cache built from the same files (sizes and times unchanged) and options;
  /// NOT_FOUND without one, FAILED_PRECONDITION when stale, DATA_LOSS when damaged.
  static Result<std::shared_ptr<TileStore>> open(const std::string& cache, const std::vector<std::string>& files,
                                                 const ReferenceOptions& ref, const TileOptions& tiles);

  /// The tiles whose squares meet `box` (absolute x/y), loaded as needed; they stay
  /// in memory while the caller holds them, then count against the budget.
  Result<std::vector<std::shared_ptr<const Tile>>> acquire(const cloud::Box& box);

  TileStats stats() const;
  const cloud::Box& bounds() const { return bounds_; }
  std::uint64_t input_points() const { return input_points_; }
  std::uint64_t working_points() const { return working_points_; }
  const TileOptions& options() const { return opts_; }
  const std::string& path() const { return cache_; }

 private:
  struct Entry {
    int ix, iy;
    std::uint64_t offset, points;
    Eigen::Vector3d origin;
  };
  Result<std::shared_ptr<const Tile>> load(const Entry& e) const;
  void evict_locked();

  std::string cache_;
  TileOptions opts_;
  cloud::Box bounds_;
  std::uint64_t input_points_ = 0, working_points_ = 0;
  std::map<std::pair<int, int>, Entry> entries_;
  double x0_ = 0, y0_ = 0;

  mutable std::mutex mu_;
  std::list<std::pair<int, int>> lru_;  ///< most recent first
  struct Loaded {
    std::shared_ptr<const Tile> tile;
    std::list<std::pair<int, int>>::iterator at;
  };
  std::map<std::pair<int, int>, Loaded> loaded_;
  std::uint64_t memory_ = 0, loads_ = 0, hits_ = 0, evictions_ = 0;
};

}  // namespace sscreg::reference
