#include "core/reference/tiles.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <span>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "core/fine/gicp.hpp"
#include "core/fine/kdtree.hpp"
#include "core/io/atomic_file.hpp"
#include "core/io/byte_source.hpp"
#include "core/io/crs.hpp"
#include "core/io/point_io.hpp"
#include "core/preprocess/voxel_grid.hpp"
#include "core/reference/reference_index.hpp"

namespace sscreg::reference {

namespace {

namespace fs = std::filesystem;
constexpr char kMagic[8] = {'S', 'S', 'C', 'R', 'E', 'F', 'T', '1'};

std::string tile_name(int ix, int iy) { return std::to_string(ix) + "_" + std::to_string(iy); }

Status append_points(const std::string& path, const std::vector<Eigen::Vector3f>& pts) {
  std::FILE* f = std::fopen(path.c_str(), "ab");
  if (f == nullptr) return make_status(Code::kUnavailable, "{}: cannot open for writing", path);
  const std::size_t n = std::fwrite(pts.data(), sizeof(Eigen::Vector3f), pts.size(), f);
  const bool ok = std::fclose(f) == 0 && n == pts.size();
  if (!ok) return make_status(Code::kUnavailable, "{}: write failed (disk full?)", path);
  return {};
}

Result<std::vector<Eigen::Vector3f>> read_points(const std::string& path) {
  std::vector<Eigen::Vector3f> pts;
  std::error_code ec;
  if (!fs::exists(path, ec)) return pts;
  SSCREG_ASSIGN_OR_RETURN(auto src, io::open_file_source(path));
  pts.resize(static_cast<std::size_t>(src->size() / sizeof(Eigen::Vector3f)));
  SSCREG_TRY(src->read_exact(0, std::as_writable_bytes(std::span(pts)), "spilled points"));
  return pts;
}

template <typename T>
std::span<const std::byte> bytes_of(const std::vector<T>& v) {
  return std::as_bytes(std::span(v));
}

}  // namespace

Result<cloud::Box> bounds_of_files(const std::vector<std::string>& files) {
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
  return box;
}

Result<nlohmann::json> file_stamps(const std::vector<std::string>& files) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& f : files) {
    std::error_code ec;
    const auto size = fs::file_size(f, ec);
    if (ec) return not_found("{}: {}", f, ec.message());
    const auto mtime = fs::last_write_time(f, ec).time_since_epoch().count();
    out.push_back({{"path", fs::absolute(f).string()}, {"size", size}, {"mtime", static_cast<std::int64_t>(mtime)}});
  }
  return out;
}

Status TileStore::build(const std::vector<std::string>& files, const std::string& cache, const ReferenceOptions& ref,
                        const TileOptions& t) {
  const double size = t.tile_size_m;
  if (!(size >= 2.0) || std::fmod(size, 2.0) != 0.0)
    return invalid_argument("reference tile size {} m: expected an even number of metres, at least 2", size);
  // 1. The extent (headers, else the points).
  SSCREG_ASSIGN_OR_RETURN(const cloud::Box box, bounds_of_files(files));
  const double x0 = std::floor(box.min.x() / size) * size, y0 = std::floor(box.min.y() / size) * size;
  const int nx = std::max(1, static_cast<int>(std::ceil((box.max.x() - x0) / size)));
  const int ny = std::max(1, static_cast<int>(std::ceil((box.max.y() - y0) / size)));
  const double z_ref = std::round(box.center().z());
  auto origin_of = [&](int ix, int iy) {
    return Eigen::Vector3d(x0 + (ix + 0.5) * size, y0 + (iy + 0.5) * size, z_ref);
  };
  const std::string spill = cache + ".spill";
  std::error_code ec;
  fs::remove_all(spill, ec);
  fs::create_directories(spill, ec);
  if (ec) return make_status(Code::kUnavailable, "{}: cannot create: {}", spill, ec.message());
  struct Cleanup {
    std::string dir;
    ~Cleanup() {
      std::error_code e;
      fs::remove_all(dir, e);
    }
  } cleanup{spill};

  // 2. Bin the points into per-tile spill files (tile-local float coordinates).
  std::map<std::pair<int, int>, std::vector<Eigen::Vector3f>> buffers;
  std::size_t buffered = 0;
  std::uint64_t input_points = 0;
  auto flush = [&]() -> Status {
    for (auto& [key, pts] : buffers) {
      if (pts.empty()) continue;
      SSCREG_TRY(append_points(spill + "/" + tile_name(key.first, key.second) + ".raw", pts));
      pts.clear();
      pts.shrink_to_fit();
    }
    buffered = 0;
    return {};
  };
  for (const auto& f : files) {
    SSCREG_ASSIGN_OR_RETURN(auto reader, io::open_reader(f));
    if (ref.check_crs_units) SSCREG_TRY(io::require_metres(f, reader->info()));
    cloud::Cloud batch;
    while (true) {
      SSCREG_ASSIGN_OR_RETURN(std::size_t n, reader->read(batch, 1u << 20));
      if (n == 0) break;
      input_points += n;
      for (const auto& p : batch.xyz) {
        const Eigen::Vector3d a = batch.origin + p.cast<double>();
        const int ix = std::clamp(static_cast<int>(std::floor((a.x() - x0) / size)), 0, nx - 1);
        const int iy = std::clamp(static_cast<int>(std::floor((a.y() - y0) / size)), 0, ny - 1);
        buffers[{ix, iy}].push_back((a - origin_of(ix, iy)).cast<float>());
      }
      buffered += n;
      if (buffered > (8u << 20)) SSCREG_TRY(flush());
    }
  }
  SSCREG_TRY(flush());
  buffers.clear();

  // 3. Thin each tile to the working resolution (lattice of the tile frame = the absolute
  //    lattice: tile origins are whole metres).
  std::map<std::pair<int, int>, std::uint64_t> thinned;
  for (const auto& e : fs::directory_iterator(spill)) {
    if (e.path().extension() != ".raw") continue;
    int ix = 0, iy = 0;
    if (std::sscanf(e.path().stem().string().c_str(), "%d_%d", &ix, &iy) != 2) continue;
    SSCREG_ASSIGN_OR_RETURN(auto raw, read_points(e.path().string()));
    const auto thin = preprocess::voxel_centroids(raw, ref.voxel_size_m);
    raw = {};
    SSCREG_TRY(append_points(spill + "/" + tile_name(ix, iy) + ".thin", thin));
    fs::remove(e.path(), ec);
    thinned[{ix, iy}] = thin.size();
  }

  // 4. Normals and covariances with a halo from the neighbours; tiles written in order.
  SSCREG_ASSIGN_OR_RETURN(io::AtomicFile out, io::AtomicFile::create(cache));
  const std::uint64_t placeholder = 0;
  SSCREG_TRY(out.write(std::as_bytes(std::span(kMagic))));
  SSCREG_TRY(out.write(std::as_bytes(std::span(&placeholder, 1))));
  nlohmann::json tiles = nlohmann::json::array();
  cloud::Box bounds;
  std::uint64_t working = 0;
  const float half = static_cast<float>(size / 2 + t.halo_m);
  for (const auto& [key, n_own] : thinned) {
    const auto [ix, iy] = key;
    SSCREG_ASSIGN_OR_RETURN(auto all, read_points(spill + "/" + tile_name(ix, iy) + ".thin"));
    const std::size_t own = all.size();
    if (own == 0) continue;
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy) {
        if ((dx == 0 && dy == 0) || !thinned.count({ix + dx, iy + dy})) continue;
        SSCREG_ASSIGN_OR_RETURN(auto nb, read_points(spill + "/" + tile_name(ix + dx, iy + dy) + ".thin"));
        const Eigen::Vector3f shift = (origin_of(ix + dx, iy + dy) - origin_of(ix, iy)).cast<float>();
        for (const auto& p : nb) {
          const Eigen::Vector3f q = p + shift;
          if (std::abs(q.x()) <= half && std::abs(q.y()) <= half) all.push_back(q);
        }
      }
    fine::KdTree tree(all);
    std::vector<Eigen::Vector3f> normals;
    std::vector<Eigen::Matrix3f> covs;
    fine::CovarianceOptions cov;
    cov.num_neighbors = ref.normal_neighbors;
    cov.plane_epsilon = ref.plane_epsilon;
    fine::estimate_normals_and_covariances(all, tree, cov, normals, covs);
    all.resize(own);
    normals.resize(own);
    covs.resize(own);
    const std::uint64_t offset = out.bytes_written();
    SSCREG_TRY(out.write(bytes_of(all)));
    SSCREG_TRY(out.write(bytes_of(normals)));
    SSCREG_TRY(out.write(bytes_of(covs)));
    const Eigen::Vector3d o = origin_of(ix, iy);
    cloud::Box tb;
    for (const auto& p : all) tb.add(o + p.cast<double>());
    bounds.add(tb);
    working += own;
    tiles.push_back({{"ix", ix}, {"iy", iy}, {"offset", offset}, {"points", own}, {"origin", nlohmann::json::array({o.x(), o.y(), o.z()})}});
  }
  SSCREG_ASSIGN_OR_RETURN(nlohmann::json stamps, file_stamps(files));
  const nlohmann::json dir = {{"files", stamps},
                              {"voxel_size_m", ref.voxel_size_m},
                              {"normal_neighbors", ref.normal_neighbors},
                              {"plane_epsilon", ref.plane_epsilon},
                              {"tile_size_m", size},
                              {"halo_m", t.halo_m},
                              {"grid", nlohmann::json::array({x0, y0})},
                              {"input_points", input_points},
                              {"working_points", working},
                              {"bounds", nlohmann::json::array({bounds.min.x(), bounds.min.y(), bounds.min.z(), bounds.max.x(), bounds.max.y(),
                                                                 bounds.max.z()})},
                              {"tiles", tiles}};
  const std::uint64_t dir_at = out.bytes_written();
  SSCREG_TRY(out.write(dir.dump()));
  SSCREG_TRY(out.write_at(8, std::as_bytes(std::span(&dir_at, 1))));
  SSCREG_TRY(out.commit());
  spdlog::info("reference tiles: {} tiles of {} m, {} points read, {} kept, in {}", tiles.size(), size, input_points,
               working, cache);
  return {};
}

Result<std::shared_ptr<TileStore>> TileStore::open(const std::string& cache, const std::vector<std::string>& files,
                                                   const ReferenceOptions& ref, const TileOptions& t) {
  std::error_code ec;
  if (!fs::exists(cache, ec)) return not_found("{}: no reference tile cache", cache);
  SSCREG_ASSIGN_OR_RETURN(auto src, io::open_file_source(cache));
  char magic[8];
  std::uint64_t dir_at = 0;
  SSCREG_TRY(src->read_exact(0, std::as_writable_bytes(std::span(magic)), "tile cache magic"));
  if (std::memcmp(magic, kMagic, 8) != 0) return make_status(Code::kDataLoss, "{}: not a reference tile cache (offset 0)", cache);
  SSCREG_TRY(src->read_exact(8, std::as_writable_bytes(std::span(&dir_at, 1)), "tile directory offset"));
  if (dir_at < 16 || dir_at >= src->size())
    return make_status(Code::kDataLoss, "{}: tile directory offset {} at byte 8 is outside the file", cache, dir_at);
  std::string text(static_cast<std::size_t>(src->size() - dir_at), '\0');
  SSCREG_TRY(src->read_exact(dir_at, std::as_writable_bytes(std::span(text.data(), text.size())), "tile directory"));
  const auto dir = nlohmann::json::parse(text, nullptr, false);
  if (dir.is_discarded() || !dir.contains("tiles"))
    return make_status(Code::kDataLoss, "{}: the tile directory at byte {} is not valid JSON", cache, dir_at);
  SSCREG_ASSIGN_OR_RETURN(nlohmann::json now, file_stamps(files));
  if (dir.value("files", nlohmann::json()) != now || dir.value("voxel_size_m", 0.0) != ref.voxel_size_m ||
      dir.value("normal_neighbors", 0) != ref.normal_neighbors || dir.value("plane_epsilon", 1e-3) != ref.plane_epsilon || dir.value("tile_size_m", 0.0) != t.tile_size_m ||
      dir.value("halo_m", 0.0) != t.halo_m)
    return make_status(Code::kFailedPrecondition, "{}: stale (the reference files or tile options changed)", cache);
  auto store = std::shared_ptr<TileStore>(new TileStore());
  store->cache_ = cache;
  store->opts_ = t;
  store->x0_ = dir["grid"][0];
  store->y0_ = dir["grid"][1];
  store->input_points_ = dir.value("input_points", std::uint64_t{0});
  store->working_points_ = dir.value("working_points", std::uint64_t{0});
  const auto& b = dir["bounds"];
  store->bounds_.min = Eigen::Vector3d(b[0].get<double>(), b[1].get<double>(), b[2].get<double>());
  store->bounds_.max = Eigen::Vector3d(b[3].get<double>(), b[4].get<double>(), b[5].get<double>());
  for (const auto& e : dir["tiles"]) {
    const auto& o = e["origin"];
    Entry en{e["ix"].get<int>(), e["iy"].get<int>(), e["offset"].get<std::uint64_t>(), e["points"].get<std::uint64_t>(),
             Eigen::Vector3d(o[0].get<double>(), o[1].get<double>(), o[2].get<double>())};
    if (en.offset + en.points * 60 > dir_at)
      return make_status(Code::kDataLoss, "{}: tile {},{} ({} points at byte {}) runs past the directory", cache, en.ix,
                         en.iy, en.points, en.offset);
    store->entries_[{en.ix, en.iy}] = en;
  }
  return store;
}

Result<std::shared_ptr<const Tile>> TileStore::load(const Entry& e) const {
  SSCREG_ASSIGN_OR_RETURN(auto src, io::open_file_source(cache_));
  auto tile = std::make_shared<Tile>();
  tile->ix = e.ix;
  tile->iy = e.iy;
  tile->origin = e.origin;
  const std::size_t n = static_cast<std::size_t>(e.points);
  tile->points.resize(n);
  tile->normals.resize(n);
  tile->covariances.resize(n);
  std::uint64_t at = e.offset;
  SSCREG_TRY(src->read_exact(at, std::as_writable_bytes(std::span(tile->points)), "tile points"));
  at += n * 12;
  SSCREG_TRY(src->read_exact(at, std::as_writable_bytes(std::span(tile->normals)), "tile normals"));
  at += n * 12;
  SSCREG_TRY(src->read_exact(at, std::as_writable_bytes(std::span(tile->covariances)), "tile covariances"));
  return std::shared_ptr<const Tile>(std::move(tile));
}

Result<std::vector<std::shared_ptr<const Tile>>> TileStore::acquire(const cloud::Box& box) {
  const double s = opts_.tile_size_m;
  const int ix0 = static_cast<int>(std::floor((box.min.x() - x0_) / s)), ix1 = static_cast<int>(std::floor((box.max.x() - x0_) / s));
  const int iy0 = static_cast<int>(std::floor((box.min.y() - y0_) / s)), iy1 = static_cast<int>(std::floor((box.max.y() - y0_) / s));
  std::vector<std::shared_ptr<const Tile>> out;
  std::lock_guard lock(mu_);
  for (const auto& [key, e] : entries_) {
    if (key.first < ix0 || key.first > ix1 || key.second < iy0 || key.second > iy1) continue;
    if (auto it = loaded_.find(key); it != loaded_.end()) {
      ++hits_;
      lru_.splice(lru_.begin(), lru_, it->second.at);
      out.push_back(it->second.tile);
      continue;
    }
    SSCREG_ASSIGN_OR_RETURN(auto tile, load(e));
    ++loads_;
    lru_.push_front(key);
    loaded_[key] = {tile, lru_.begin()};
    memory_ += tile->memory_bytes();
    out.push_back(std::move(tile));
  }
  evict_locked();
  if (memory_ > opts_.memory_budget_bytes)
    spdlog::warn("reference tiles: {} MB in use exceed the budget of {} MB (tiles held by running jobs)", memory_ >> 20,
                 opts_.memory_budget_bytes >> 20);
  return out;
}

void TileStore::evict_locked() {
  // Oldest first; a tile a job still holds (use count > 1) stays.
  for (auto it = lru_.end(); memory_ > opts_.memory_budget_bytes && it != lru_.begin();) {
    --it;
    auto l = loaded_.find(*it);
    if (l->second.tile.use_count() > 1) continue;
    memory_ -= l->second.tile->memory_bytes();
    loaded_.erase(l);
    it = lru_.erase(it);
    ++evictions_;
  }
}

TileStats TileStore::stats() const {
  std::lock_guard lock(mu_);
  TileStats s;
  s.tiles = entries_.size();
  s.loaded = loaded_.size();
  s.memory_bytes = memory_;
  s.budget_bytes = opts_.memory_budget_bytes;
  s.loads = loads_;
  s.hits = hits_;
  s.evictions = evictions_;
  s.tile_size_m = opts_.tile_size_m;
  return s;
}

}  // namespace sscreg::reference
