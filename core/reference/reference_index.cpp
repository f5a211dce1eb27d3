#include "core/reference/reference_index.hpp"

#include <algorithm>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <span>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "core/fine/gicp.hpp"
#include "core/io/atomic_file.hpp"
#include "core/io/byte_source.hpp"
#include "core/io/crs.hpp"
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
  index->opts_ = opts;
  cloud::Cloud all;
  all.origin = origin;
  all.resize(0, cloud::kNone);
  for (const auto& f : files) {
    SSCREG_ASSIGN_OR_RETURN(auto reader, io::open_reader(f));
    if (opts.check_crs_units) SSCREG_TRY(io::require_metres(f, reader->info()));
    if (const auto count = io::trusted_point_count(f, *reader)) all.xyz.reserve(all.xyz.size() + *count);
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
          return invalid_argument("{}: a point lies {:.0f} m from the job frame's origin ({:.3f}, {:.3f}, {:.3f}), the centre of "
                                  "the drive or of the reference; a drive and its reference, of one area in one CRS, lie within "
                                  "{:.0f} km of it (a reference of another place, projection or zone?)",
                                  f, q.cwiseAbs().maxCoeff(), origin.x(), origin.y(), origin.z(), kMaxLocalM / 1000.0);
        all.xyz.push_back(q.cast<float>());
      }
    }
  }
  if (all.empty()) return invalid_argument("the reference files hold no points");
  index->points_ = preprocess::voxel_downsample(all, {opts.voxel_size_m, 1}).cloud.xyz;
  index->tree_ = std::make_unique<fine::KdTree>(index->points_);
  fine::CovarianceOptions cov;
  cov.num_neighbors = opts.normal_neighbors;
  cov.plane_epsilon = opts.plane_epsilon;
  fine::estimate_normals_and_covariances(index->points_, *index->tree_, cov, index->normals_, index->covariances_);
  for (const auto& p : index->points_) index->bounds_.add(index->origin_ + p.cast<double>());
  index->build_seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return std::shared_ptr<const ReferenceIndex>(std::move(index));
}

Result<Eigen::Vector3d> ReferenceIndex::origin_for_files(const std::vector<std::string>& files) {
  SSCREG_ASSIGN_OR_RETURN(const cloud::Box box, bounds_of_files(files));
  return cloud::origin_for(box);
}

namespace {

constexpr char kMagic[8] = {'S', 'S', 'C', 'R', 'E', 'F', 'C', '1'};

}  // namespace

Status ReferenceIndex::save_cache(const std::string& cache) const {
  SSCREG_ASSIGN_OR_RETURN(nlohmann::json files, file_stamps(files_));
  const nlohmann::json header = {{"files", files},
                                 {"voxel_size_m", opts_.voxel_size_m},
                                 {"normal_neighbors", opts_.normal_neighbors},
                                 {"plane_epsilon", opts_.plane_epsilon},
                                 {"origin", {origin_.x(), origin_.y(), origin_.z()}},
                                 {"input_points", input_points_},
                                 {"points", points_.size()}};
  const std::string h = header.dump();
  SSCREG_ASSIGN_OR_RETURN(io::AtomicFile f, io::AtomicFile::create(cache));
  auto bytes = [](const void* p, std::size_t n) { return std::span<const std::byte>(static_cast<const std::byte*>(p), n); };
  const std::uint64_t hl = h.size();
  SSCREG_TRY(f.write(bytes(kMagic, 8)));
  SSCREG_TRY(f.write(bytes(&hl, 8)));
  SSCREG_TRY(f.write(h));
  SSCREG_TRY(f.write(bytes(points_.data(), points_.size() * sizeof(Eigen::Vector3f))));
  SSCREG_TRY(f.write(bytes(normals_.data(), normals_.size() * sizeof(Eigen::Vector3f))));
  SSCREG_TRY(f.write(bytes(covariances_.data(), covariances_.size() * sizeof(Eigen::Matrix3f))));
  return f.commit();
}

Result<std::shared_ptr<const ReferenceIndex>> ReferenceIndex::load_or_build(const std::string& cache,
                                                                            const std::vector<std::string>& files,
                                                                            const ReferenceOptions& opts,
                                                                            const std::function<void(const std::string&)>& warn) {
  auto idx = load_cache(cache, files, opts);
  if (idx.ok()) return idx;
  if (idx.status().code() != Code::kNotFound) warn("reference cache not used: " + idx.status().message());
  SSCREG_ASSIGN_OR_RETURN(const Eigen::Vector3d origin, origin_for_files(files));
  SSCREG_ASSIGN_OR_RETURN(auto built, build(files, origin, opts));
  if (const Status st = built->save_cache(cache); !st.ok()) warn("reference cache not written: " + st.message());
  return built;
}

Result<std::shared_ptr<const ReferenceIndex>> ReferenceIndex::load_cache(const std::string& cache, const std::vector<std::string>& files,
                                                                         const ReferenceOptions& opts) {
  const auto t0 = std::chrono::steady_clock::now();
  if (!std::filesystem::exists(cache)) return not_found("{}: no reference cache", cache);
  SSCREG_ASSIGN_OR_RETURN(auto src, io::open_file_source(cache));
  char magic[8];
  std::uint64_t hl = 0;
  SSCREG_TRY(src->read_exact(0, std::as_writable_bytes(std::span<char>(magic, 8)), "cache magic"));
  if (std::memcmp(magic, kMagic, 8) != 0) return make_status(Code::kDataLoss, "{}: not a reference cache (offset 0)", cache);
  SSCREG_TRY(src->read_exact(8, std::as_writable_bytes(std::span<std::uint64_t>(&hl, 1)), "cache header length"));
  if (hl > (1u << 26) || 16 + hl > src->size()) return make_status(Code::kDataLoss, "{}: header length {} at offset 8 is impossible", cache, hl);
  std::string h(hl, '\0');
  SSCREG_TRY(src->read_exact(16, std::as_writable_bytes(std::span<char>(h.data(), h.size())), "cache header"));
  const auto header = nlohmann::json::parse(h, nullptr, false);
  if (header.is_discarded()) return make_status(Code::kDataLoss, "{}: header at offset 16 is not JSON", cache);
  SSCREG_ASSIGN_OR_RETURN(nlohmann::json now, file_stamps(files));
  if (header.value("files", nlohmann::json()) != now || header.value("voxel_size_m", 0.0) != opts.voxel_size_m ||
      header.value("normal_neighbors", 0) != opts.normal_neighbors ||
      header.value("plane_epsilon", 1e-3) != opts.plane_epsilon)  // caches before the key: 1e-3
    return make_status(Code::kFailedPrecondition, "{}: stale (the reference files or options changed)", cache);
  const std::size_t n = header.value("points", std::size_t{0});
  const std::uint64_t need = 16 + hl + n * (12 + 12 + 36);
  if (src->size() != need)
    return make_status(Code::kDataLoss, "{}: {} bytes, expected {} for {} points (truncated?)", cache, src->size(), need, n);
  auto index = std::make_shared<ReferenceIndex>();
  index->files_ = files;
  index->opts_ = opts;
  index->origin_ = Eigen::Vector3d(header["origin"][0], header["origin"][1], header["origin"][2]);
  index->input_points_ = header.value("input_points", std::uint64_t{0});
  index->points_.resize(n);
  index->normals_.resize(n);
  index->covariances_.resize(n);
  std::uint64_t off = 16 + hl;
  SSCREG_TRY(src->read_exact(off, std::as_writable_bytes(std::span(index->points_)), "cache points"));
  off += n * 12;
  SSCREG_TRY(src->read_exact(off, std::as_writable_bytes(std::span(index->normals_)), "cache normals"));
  off += n * 12;
  SSCREG_TRY(src->read_exact(off, std::as_writable_bytes(std::span(index->covariances_)), "cache covariances"));
  index->tree_ = std::make_unique<fine::KdTree>(index->points_);
  index->from_cache_ = true;
  for (const auto& p : index->points_) index->bounds_.add(index->origin_ + p.cast<double>());
  index->build_seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return std::shared_ptr<const ReferenceIndex>(std::move(index));
}

Result<std::shared_ptr<const ReferenceIndex>> ReferenceIndex::open_tiled(const std::string& cache,
                                                                         const std::vector<std::string>& files,
                                                                         const ReferenceOptions& opts, const TileOptions& t) {
  const auto t0 = std::chrono::steady_clock::now();
  auto store = TileStore::open(cache, files, opts, t);
  bool built = false;
  if (!store.ok() && (store.status().code() == Code::kNotFound || store.status().code() == Code::kFailedPrecondition)) {
    if (store.status().code() == Code::kFailedPrecondition) spdlog::info("{}", store.status().message());
    SSCREG_TRY(TileStore::build(files, cache, opts, t));
    built = true;
    store = TileStore::open(cache, files, opts, t);
  }
  if (!store.ok()) return store.status();
  auto index = std::make_shared<ReferenceIndex>();
  index->files_ = files;
  index->opts_ = opts;
  index->tiles_ = *store;
  index->bounds_ = (*store)->bounds();
  index->origin_ = cloud::origin_for(index->bounds_);
  index->input_points_ = (*store)->input_points();
  index->from_cache_ = !built;
  index->build_seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return std::shared_ptr<const ReferenceIndex>(std::move(index));
}

Result<std::shared_ptr<const ReferenceIndex>> ReferenceIndex::for_drive(const cloud::Box& drive) const {
  if (!tiles_) return internal_error("for_drive on an untiled reference");
  const auto t0 = std::chrono::steady_clock::now();
  const double m = tiles_->options().margin_m;
  cloud::Box around = drive;
  around.min -= Eigen::Vector3d(m, m, m);
  around.max += Eigen::Vector3d(m, m, m);
  SSCREG_ASSIGN_OR_RETURN(auto tiles, tiles_->acquire(around));
  if (tiles.empty()) {
    return invalid_argument("the drive (x {:.1f}..{:.1f}, y {:.1f}..{:.1f}) is more than {:.0f} m from every reference tile "
                            "(reference x {:.1f}..{:.1f}, y {:.1f}..{:.1f})",
                            drive.min.x(), drive.max.x(), drive.min.y(), drive.max.y(), m, bounds_.min.x(), bounds_.max.x(),
                            bounds_.min.y(), bounds_.max.y());
  }
  std::vector<std::pair<int, int>> keys;
  cloud::Box squares;
  const double half = tiles_->options().tile_size_m / 2;
  for (const auto& t : tiles) {
    keys.emplace_back(t->ix, t->iy);
    squares.add(t->origin - Eigen::Vector3d(half, half, 0));
    squares.add(t->origin + Eigen::Vector3d(half, half, 0));
  }
  std::sort(keys.begin(), keys.end());
  std::lock_guard lock(assembled_mu_);
  if (assembled_.keys == keys) {
    if (auto same = assembled_.shared.lock()) return same;  // the same tiles: no second assembly
  }
  auto index = std::make_shared<ReferenceIndex>();
  index->files_ = files_;
  index->opts_ = opts_;
  index->origin_ = cloud::origin_for(squares);  // the tiles' centre: the same for every drive on them
  index->input_points_ = input_points_;
  index->from_cache_ = true;
  std::size_t n = 0;
  for (const auto& t : tiles) n += t->points.size();
  index->points_.reserve(n);
  index->normals_.reserve(n);
  index->covariances_.reserve(n);
  for (const auto& t : tiles) {
    const Eigen::Vector3f shift = (t->origin - index->origin_).cast<float>();
    for (const auto& p : t->points) {
      index->points_.push_back(p + shift);
      index->bounds_.add(index->origin_ + index->points_.back().cast<double>());
    }
    index->normals_.insert(index->normals_.end(), t->normals.begin(), t->normals.end());
    index->covariances_.insert(index->covariances_.end(), t->covariances.begin(), t->covariances.end());
  }
  index->tree_ = std::make_unique<fine::KdTree>(index->points_);
  index->build_seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::shared_ptr<const ReferenceIndex> out = std::move(index);
  assembled_.keys = std::move(keys);
  assembled_.shared = out;
  // Kept for the next drive only while it fits the budget beside the loaded tiles.
  const TileStats s = tiles_->stats();
  assembled_.kept = s.memory_bytes + out->memory_bytes() <= s.budget_bytes ? out : nullptr;
  return out;
}

TileStats ReferenceIndex::tile_stats() const { return tiles_ ? tiles_->stats() : TileStats{}; }

std::uint64_t ReferenceIndex::working_points() const { return tiles_ ? tiles_->working_points() : points_.size(); }

std::size_t ReferenceIndex::memory_bytes() const {
  if (tiles_) return static_cast<std::size_t>(tiles_->stats().memory_bytes);
  // points + normals (12 B each), covariances (36 B), kd-tree (~ index + nodes, ~8 B/point).
  return points_.size() * (12 + 12 + 36 + 8);
}

}  // namespace sscreg::reference
