#include "core/io/las_io.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include "core/io/atomic_file.hpp"
#include "core/io/field_map.hpp"
#include "core/io/las_header.hpp"
#include "core/io/laz/laz.hpp"

namespace sscreg::io::las {

namespace {

using cloud::Cloud;

// Field offsets inside a point record.
struct RecordLayout {
  int gps = -1, rgb = -1, nir = -1, wave = -1;
  bool extended = false;
  std::uint16_t standard = 0;
};

RecordLayout layout_of(unsigned f) {
  RecordLayout l;
  l.extended = f >= 6;
  l.standard = standard_record_length(f);
  switch (f) {
    case 1: l.gps = 20; break;
    case 2: l.rgb = 20; break;
    case 3: l.gps = 20; l.rgb = 28; break;
    case 4: l.gps = 20; l.wave = 28; break;
    case 5: l.gps = 20; l.rgb = 28; l.wave = 34; break;
    case 6: l.gps = 22; break;
    case 7: l.gps = 22; l.rgb = 30; break;
    case 8: l.gps = 22; l.rgb = 30; l.nir = 36; break;
    case 9: l.gps = 22; l.wave = 30; break;
    case 10: l.gps = 22; l.rgb = 30; l.nir = 36; l.wave = 38; break;
    default: break;
  }
  return l;
}

// Where the reader's point records come from: the file as it is (LAS), or decoded chunk
// by chunk (LAZ). Used sequentially: `first` is where the previous call ended.
class RecordFeed {
 public:
  virtual ~RecordFeed() = default;
  virtual Status read(std::uint64_t first, std::size_t n, std::byte* dst) = 0;
};

class LasFeed final : public RecordFeed {
 public:
  LasFeed(const ByteSource& src, const LasHeader& h) : src_(src), start_(h.offset_to_points), rl_(h.record_length) {}
  Status read(std::uint64_t first, std::size_t n, std::byte* dst) override {
    return src_.read_exact(start_ + first * rl_, std::span<std::byte>(dst, n * rl_), "point records");
  }

 private:
  const ByteSource& src_;
  std::uint64_t start_;
  std::size_t rl_;
};

const Vlr* find_laszip_vlr(const LasHeader& h) {
  for (const auto& v : h.vlrs)
    if (v.user_id == "laszip encoded" && v.record_id == 22204) return &v;
  return nullptr;
}

// LAZ: chunks are decoded in batches, several at once (one codec per thread).
class LazFeed final : public RecordFeed {
 public:
  static Result<std::unique_ptr<LazFeed>> open(const ByteSource& src, const LasHeader& h) {
    const std::string& file = src.name();
    const Vlr* vlr = find_laszip_vlr(h);
    if (vlr == nullptr) {
      return invalid_argument("{}: point format byte {} marks the points compressed but there is no laszip VLR "
                              "(user \"laszip encoded\", record 22204)",
                              file, h.point_format | 0x80);
    }
    SSCREG_ASSIGN_OR_RETURN(laz::LazVlr lv, laz::parse_vlr(vlr->data, file));
    SSCREG_TRY(laz::check_supported(lv, h.point_format, h.record_length, file));
    auto feed = std::unique_ptr<LazFeed>(new LazFeed(src, h, lv));
    SSCREG_TRY(feed->read_table());
    return feed;
  }

  const std::vector<laz::Chunk>& chunks() const { return chunks_; }
  const laz::LazVlr& vlr() const { return vlr_; }

  Status read(std::uint64_t first, std::size_t n, std::byte* dst) override {
    while (n > 0) {
      if (first < buffer_first_ || first >= buffer_first_ + buffer_points_) SSCREG_TRY(fill(first));
      const std::uint64_t at = first - buffer_first_;
      const std::size_t take = static_cast<std::size_t>(std::min<std::uint64_t>(n, buffer_points_ - at));
      std::memcpy(dst, buffer_.data() + at * rl_, take * rl_);
      dst += take * rl_;
      first += take;
      n -= take;
    }
    return {};
  }

 private:
  LazFeed(const ByteSource& src, const LasHeader& h, laz::LazVlr v)
      : src_(src), h_(h), vlr_(std::move(v)), rl_(h.record_length),
        codecs_([this] { return std::make_unique<laz::ChunkCodec>(vlr_); }) {}

  Status read_table() {
    const std::string& file = src_.name();
    const std::uint64_t first_chunk = std::uint64_t{h_.offset_to_points} + 8;
    if (h_.point_count == 0) return {};
    std::array<std::byte, 8> b{};
    SSCREG_TRY(src_.read_exact(h_.offset_to_points, b, "the LAZ chunk table offset"));
    std::int64_t table = load_le<std::int64_t>(b.data());
    if (table == -1) {  // written to a stream: the offset is the file's last 8 bytes
      if (src_.size() < 8) return make_status(Code::kDataLoss, "{}: too short for a LAZ chunk table offset", file);
      SSCREG_TRY(src_.read_exact(src_.size() - 8, b, "the LAZ chunk table offset at the end of the file"));
      table = load_le<std::int64_t>(b.data());
    }
    if (table < static_cast<std::int64_t>(first_chunk) || static_cast<std::uint64_t>(table) + 8 > src_.size()) {
      return make_status(Code::kDataLoss,
                         "{}: byte offset {}: the LAZ chunk table offset {} lies outside the file ({} bytes){}", file,
                         h_.offset_to_points, table, src_.size(),
                         static_cast<std::uint64_t>(table) == first_chunk - 8 || table == static_cast<std::int64_t>(first_chunk)
                             ? ": the writer was interrupted before it wrote the chunk table"
                             : ": truncated or corrupt file");
    }
    std::array<std::byte, 8> head{};
    SSCREG_TRY(src_.read_exact(static_cast<std::uint64_t>(table), head, "the LAZ chunk table header"));
    const auto version = load_le<std::uint32_t>(head.data());
    const auto count = load_le<std::uint32_t>(head.data() + 4);
    if (version != 0) {
      return make_status(Code::kDataLoss, "{}: byte offset {}: LAZ chunk table version {}, expected 0", file, table,
                         version);
    }
    std::uint64_t end = src_.size();
    if (h_.evlr_count > 0 && h_.evlr_start > static_cast<std::uint64_t>(table)) end = std::min(end, h_.evlr_start);
    std::vector<std::uint8_t> coded(static_cast<std::size_t>(end - static_cast<std::uint64_t>(table) - 8));
    SSCREG_TRY(src_.read_exact(static_cast<std::uint64_t>(table) + 8, std::as_writable_bytes(std::span(coded)),
                               "the LAZ chunk table"));
    const bool variable = vlr_.chunk_size == laz::LazVlr::kVariableChunks;
    SSCREG_ASSIGN_OR_RETURN(chunks_,
                            laz::decode_chunk_table(coded, count, variable, first_chunk, h_.point_count, vlr_.chunk_size,
                                                    static_cast<std::uint64_t>(table) - first_chunk, file));
    starts_.resize(chunks_.size());
    std::uint64_t p = 0;
    for (std::size_t i = 0; i < chunks_.size(); ++i) {
      starts_[i] = p;
      p += chunks_[i].points;
    }
    return {};
  }

  // Decodes the batch of chunks that starts with the one holding point `first`.
  Status fill(std::uint64_t first) {
    const auto it = std::upper_bound(starts_.begin(), starts_.end(), first);
    if (it == starts_.begin()) return internal_error("{}: LAZ point {} before the first chunk", src_.name(), first);
    const std::size_t c0 = static_cast<std::size_t>(it - starts_.begin()) - 1;
    // Up to 8 chunks (decoded in parallel), and not more than ~4M points at once.
    std::size_t c1 = c0 + 1;
    for (std::uint64_t n = chunks_[c0].points; c1 < chunks_.size() && c1 < c0 + 8 && n + chunks_[c1].points <= (4u << 20); ++c1)
      n += chunks_[c1].points;
    std::uint64_t points = 0;
    std::vector<std::uint64_t> at(c1 - c0);
    for (std::size_t c = c0; c < c1; ++c) {
      at[c - c0] = points;
      points += chunks_[c].points;
    }
    buffer_.resize(static_cast<std::size_t>(points) * rl_);
    std::vector<Status> status(c1 - c0);
    tbb::parallel_for(c0, c1, [&](std::size_t c) {
      const laz::Chunk& ch = chunks_[c];
      auto& bytes = scratch_.local();
      bytes.resize(static_cast<std::size_t>(ch.bytes));
      Status s = src_.read_exact(ch.offset, std::as_writable_bytes(std::span(bytes)), "a LAZ chunk");
      if (s.ok()) {
        s = codecs_.local()->decode(bytes, ch.points,
                                    reinterpret_cast<std::uint8_t*>(buffer_.data()) + at[c - c0] * rl_);
      }
      if (!s.ok()) {
        status[c - c0] = Status(s.code(), fmt::format("{}: LAZ chunk {} of {} (byte offset {}, {} bytes, {} points): {}",
                                                      src_.name(), c, chunks_.size(), ch.offset, ch.bytes, ch.points,
                                                      s.message()));
      }
    });
    for (auto& s : status)
      if (!s.ok()) return s;
    buffer_first_ = starts_[c0];
    buffer_points_ = points;
    return {};
  }

  const ByteSource& src_;
  LasHeader h_;
  laz::LazVlr vlr_;
  std::size_t rl_;
  std::vector<laz::Chunk> chunks_;
  std::vector<std::uint64_t> starts_;
  std::vector<std::byte> buffer_;
  std::uint64_t buffer_first_ = 0, buffer_points_ = 0;
  tbb::enumerable_thread_specific<std::unique_ptr<laz::ChunkCodec>> codecs_;
  tbb::enumerable_thread_specific<std::vector<std::uint8_t>> scratch_;
};

class LasReader final : public PointReader {
 public:
  LasReader(std::unique_ptr<ByteSource> src, LasHeader header)
      : src_(std::move(src)), header_(std::move(header)), layout_(layout_of(header_.point_format)) {
    info_.path = src_->name();
    info_.format = header_.compressed ? Format::kLaz : Format::kLas;
    info_.format_detail = fmt::format("{} {}.{} point format {}", header_.compressed ? "LAZ" : "LAS",
                                      header_.version_major, header_.version_minor, header_.point_format);
    info_.point_count = header_.point_count;
    info_.attrs = header_.attrs();
    info_.extra_bytes_per_point = header_.extra_bytes();
    info_.header_bounds = header_.bounds;
    info_.scale = header_.scale;
    info_.xyz_double = true;
    info_.las = header_;
  }

  Status init() {
    if (header_.compressed) {
      SSCREG_ASSIGN_OR_RETURN(auto laz, LazFeed::open(*src_, header_));
      const std::uint64_t bytes = src_->size();
      info_.format_detail += fmt::format(", {} chunk{} ({}), {:.1f}:1 compressed", laz->chunks().size(),
                                         laz->chunks().size() == 1 ? "" : "s",
                                         laz->vlr().chunk_size == laz::LazVlr::kVariableChunks
                                             ? std::string("variable size")
                                             : fmt::format("{} points each", laz->vlr().chunk_size),
                                         bytes > 0 ? static_cast<double>(header_.point_count) * header_.record_length /
                                                         static_cast<double>(bytes)
                                                   : 0.0);
      feed_ = std::move(laz);
    } else {
      feed_ = std::make_unique<LasFeed>(*src_, header_);
    }
    // Origin: the header's box centre when the first point lies near it (a stale header
    // box is common), else the first point itself.
    Eigen::Vector3d first = header_.offset;
    if (header_.point_count > 0) {
      std::vector<std::byte> rec(header_.record_length);
      SSCREG_TRY(feed_->read(0, 1, rec.data()));
      first = position(rec.data());
    }
    const cloud::Box& hb = header_.bounds;
    const bool header_ok = !hb.empty() && hb.min.allFinite() && hb.max.allFinite() &&
                           (hb.max - hb.min).maxCoeff() < 1e7 &&
                           ((first - hb.center()).cwiseAbs().array() < 0.5 * (hb.max - hb.min).array() + 1e4).all();
    info_.origin = cloud::origin_for(header_ok ? hb.center() : first);
    return {};
  }

  const CloudInfo& info() const override { return info_; }

  Result<std::size_t> read(Cloud& out, std::size_t max_points) override {
    const std::uint64_t remaining = header_.point_count - next_;
    const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(remaining, max_points));
    out.origin = info_.origin;
    out.extra_bytes_per_point = info_.extra_bytes_per_point;
    out.resize(n, info_.attrs);
    if (n == 0) return std::size_t{0};
    buffer_.resize(n * header_.record_length);
    SSCREG_TRY(feed_->read(next_, n, buffer_.data()));
    // Records to attribute arrays: independent per point, so in parallel for big batches.
    constexpr std::size_t kGrain = 1u << 16;
    if (n <= kGrain) {
      decode(buffer_.data(), 0, n, out);
    } else {
      tbb::parallel_for(std::size_t{0}, (n + kGrain - 1) / kGrain, [&](std::size_t b) {
        decode(buffer_.data(), b * kGrain, std::min(n, (b + 1) * kGrain), out);
      });
    }
    next_ += n;
    return n;
  }

 private:
  Eigen::Vector3d position(const std::byte* r) const {
    return {load_le<std::int32_t>(r) * header_.scale.x() + header_.offset.x(),
            load_le<std::int32_t>(r + 4) * header_.scale.y() + header_.offset.y(),
            load_le<std::int32_t>(r + 8) * header_.scale.z() + header_.offset.z()};
  }

  void decode(const std::byte* buf, std::size_t begin, std::size_t end, Cloud& out) const {
    const std::size_t rl = header_.record_length;
    const Eigen::Vector3d base = header_.offset - info_.origin;
    const Eigen::Vector3d& s = header_.scale;
    const std::uint16_t extra = info_.extra_bytes_per_point;
    for (std::size_t i = begin; i < end; ++i) {
      const std::byte* r = buf + i * rl;
      out.xyz[i] = Eigen::Vector3f(static_cast<float>(load_le<std::int32_t>(r) * s.x() + base.x()),
                                   static_cast<float>(load_le<std::int32_t>(r + 4) * s.y() + base.y()),
                                   static_cast<float>(load_le<std::int32_t>(r + 8) * s.z() + base.z()));
      out.intensity[i] = load_le<std::uint16_t>(r + 12);
      const auto b14 = static_cast<std::uint8_t>(r[14]);
      const auto b15 = static_cast<std::uint8_t>(r[15]);
      if (layout_.extended) {
        out.returns[i] = b14;
        out.flags[i] = b15;
        out.classification[i] = static_cast<std::uint8_t>(r[16]);
        out.user_data[i] = static_cast<std::uint8_t>(r[17]);
        out.scan_angle_deg[i] = static_cast<float>(load_le<std::int16_t>(r + 18)) * 0.006f;
        out.point_source_id[i] = load_le<std::uint16_t>(r + 20);
      } else {
        out.returns[i] = cloud::pack_returns(b14 & 0x07u, (b14 >> 3) & 0x07u);
        out.flags[i] = static_cast<std::uint8_t>(((b15 >> 5) & 0x07u) | (b14 & 0xC0u));
        out.classification[i] = b15 & 0x1Fu;
        out.scan_angle_deg[i] = static_cast<float>(static_cast<std::int8_t>(r[16]));
        out.user_data[i] = static_cast<std::uint8_t>(r[17]);
        out.point_source_id[i] = load_le<std::uint16_t>(r + 18);
      }
      if (layout_.gps >= 0) out.gps_time[i] = load_le<double>(r + layout_.gps);
      if (layout_.rgb >= 0)
        out.rgb[i] = {load_le<std::uint16_t>(r + layout_.rgb), load_le<std::uint16_t>(r + layout_.rgb + 2),
                      load_le<std::uint16_t>(r + layout_.rgb + 4)};
      if (layout_.nir >= 0) out.nir[i] = load_le<std::uint16_t>(r + layout_.nir);
      if (layout_.wave >= 0) std::memcpy(out.wave_packet[i].data(), r + layout_.wave, 29);
      if (extra > 0) std::memcpy(out.extra_bytes.data() + i * extra, r + layout_.standard, extra);
    }
  }

  std::unique_ptr<ByteSource> src_;
  LasHeader header_;
  RecordLayout layout_;
  CloudInfo info_;
  std::unique_ptr<RecordFeed> feed_;
  std::uint64_t next_ = 0;
  std::vector<std::byte> buffer_;
};

class LasWriter final : public PointWriter {
 public:
  LasWriter(AtomicFile file, LasHeader h) : file_(std::move(file)), h_(std::move(h)), layout_(layout_of(h_.point_format)) {
    h_.point_count = 0;
    h_.points_by_return.fill(0);
    h_.bounds = cloud::Box();
    std::erase_if(h_.vlrs, [](const Vlr& v) { return v.user_id == "laszip encoded" && v.record_id == 22204; });
    if (h_.compressed) {
      laz_vlr_ = laz::vlr_for(h_.point_format, h_.extra_bytes());
      Vlr v;
      v.user_id = "laszip encoded";
      v.record_id = 22204;
      v.description = "sscreg LAZ writer";
      v.data = laz::serialize_vlr(laz_vlr_);
      h_.vlrs.push_back(std::move(v));
    }
  }

  Status start() {
    LasHeader probe = h_;
    header_bytes_ = serialize_header(probe).size();
    // LAZ: the chunk table's offset follows the header; it is known only at the end.
    std::vector<std::byte> zeros(header_bytes_ + (h_.compressed ? 8 : 0));
    return file_.write(zeros);
  }

  Status write(const Cloud& c) override {
    if (!c.consistent()) return invalid_argument("{}: point batch with inconsistent attribute arrays", file_.path());
    const std::size_t rl = h_.record_length;
    const std::uint16_t extra = h_.extra_bytes();
    buffer_.assign(c.size() * rl, std::byte{0});
    const Eigen::Vector3d inv(1.0 / h_.scale.x(), 1.0 / h_.scale.y(), 1.0 / h_.scale.z());
    const Eigen::Vector3d base = c.origin - h_.offset;
    const bool max_returns_15 = layout_.extended;
    // A float "intensity" column of a PLY/PCD/text source becomes the LAS intensity.
    const int intensity_scalar = c.has(cloud::kIntensity) ? -1 : scalar_index(c, "intensity");
    for (std::size_t i = 0; i < c.size(); ++i) {
      std::byte* r = buffer_.data() + i * rl;
      std::int32_t q[3];
      for (int a = 0; a < 3; ++a) {
        const double v = std::round((static_cast<double>(c.xyz[i][a]) + base[a]) * inv[a]);
        if (!(v >= std::numeric_limits<std::int32_t>::min() && v <= std::numeric_limits<std::int32_t>::max())) {
          return invalid_argument(
              "{}: point {}: {} = {} cannot be stored with scale {} and offset {} (outside the 32-bit range)",
              file_.path(), h_.point_count + i, "xyz"[a], c.origin[a] + c.xyz[i][a], h_.scale[a], h_.offset[a]);
        }
        q[a] = static_cast<std::int32_t>(v);
        store_le<std::int32_t>(r + 4 * a, q[a]);
        const double back = q[a] * h_.scale[a] + h_.offset[a];
        h_.bounds.min[a] = std::min(h_.bounds.min[a], back);
        h_.bounds.max[a] = std::max(h_.bounds.max[a], back);
      }
      std::uint16_t intensity = c.has(cloud::kIntensity) ? c.intensity[i] : 0;
      if (intensity_scalar >= 0) {
        const double v = c.scalars[static_cast<std::size_t>(intensity_scalar)][i];
        intensity = std::isfinite(v) ? static_cast<std::uint16_t>(std::clamp(std::round(v), 0.0, 65535.0)) : 0;
      }
      store_le<std::uint16_t>(r + 12, intensity);
      const std::uint8_t ret = c.has(cloud::kReturns) ? c.returns[i] : cloud::pack_returns(1, 1);
      const std::uint8_t fl = c.has(cloud::kFlags) ? c.flags[i] : 0;
      const std::uint8_t cls = c.has(cloud::kClassification) ? c.classification[i] : 0;
      float angle = c.has(cloud::kScanAngle) ? c.scan_angle_deg[i] : 0.0f;
      if (!std::isfinite(angle)) angle = 0.0f;
      angle = std::clamp(angle, -200.0f, 200.0f);
      const std::uint8_t user = c.has(cloud::kUserData) ? c.user_data[i] : 0;
      const std::uint16_t psid = c.has(cloud::kPointSourceId) ? c.point_source_id[i] : 0;
      if (layout_.extended) {
        r[14] = std::byte{ret};
        r[15] = std::byte{fl};
        r[16] = std::byte{cls};
        r[17] = std::byte{user};
        const long raw = std::lround(angle / 0.006f);
        store_le<std::int16_t>(r + 18, static_cast<std::int16_t>(std::clamp(raw, -32768L, 32767L)));
        store_le<std::uint16_t>(r + 20, psid);
      } else {
        const unsigned rn = std::min(cloud::return_number(ret), 7u), nr = std::min(cloud::number_of_returns(ret), 7u);
        r[14] = std::byte(static_cast<std::uint8_t>(rn | (nr << 3) | (fl & 0xC0u)));
        r[15] = std::byte(static_cast<std::uint8_t>(std::min<unsigned>(cls, 31u) | ((fl & 0x07u) << 5)));
        r[16] = std::byte(static_cast<std::uint8_t>(static_cast<std::int8_t>(std::clamp(std::lround(angle), -128L, 127L))));
        r[17] = std::byte{user};
        store_le<std::uint16_t>(r + 18, psid);
      }
      if (layout_.gps >= 0) store_le<double>(r + layout_.gps, c.has(cloud::kGpsTime) ? c.gps_time[i] : 0.0);
      if (layout_.rgb >= 0 && c.has(cloud::kRgb))
        for (int k = 0; k < 3; ++k) store_le<std::uint16_t>(r + layout_.rgb + 2 * k, c.rgb[i][static_cast<std::size_t>(k)]);
      if (layout_.nir >= 0 && c.has(cloud::kNir)) store_le<std::uint16_t>(r + layout_.nir, c.nir[i]);
      if (extra > 0 && c.has(cloud::kExtraBytes))
        std::memcpy(r + layout_.standard, c.extra_bytes.data() + i * c.extra_bytes_per_point,
                    std::min<std::size_t>(extra, c.extra_bytes_per_point));
      const unsigned rn = cloud::return_number(ret);
      if (rn >= 1 && rn <= (max_returns_15 ? 15u : 5u)) ++h_.points_by_return[rn - 1];
    }
    h_.point_count += c.size();
    return emit(buffer_);
  }

  /// Writes records already in this layout unchanged; counts and bounds are taken from them.
  Status write_records(std::span<const std::byte> records) {
    const std::size_t rl = h_.record_length;
    const std::size_t n = records.size() / rl;
    for (std::size_t i = 0; i < n; ++i) {
      const std::byte* r = records.data() + i * rl;
      for (int a = 0; a < 3; ++a) {
        const double back = load_le<std::int32_t>(r + 4 * a) * h_.scale[a] + h_.offset[a];
        h_.bounds.min[a] = std::min(h_.bounds.min[a], back);
        h_.bounds.max[a] = std::max(h_.bounds.max[a], back);
      }
      const unsigned rn = layout_.extended ? (static_cast<unsigned>(r[14]) & 15u) : (static_cast<unsigned>(r[14]) & 7u);
      if (rn >= 1 && rn <= (layout_.extended ? 15u : 5u)) ++h_.points_by_return[rn - 1];
    }
    h_.point_count += n;
    return emit(records.first(n * rl));
  }

 private:
  Status emit(std::span<const std::byte> records) {
    if (!h_.compressed) return file_.write(records);
    pending_.insert(pending_.end(), records.begin(), records.end());
    const std::size_t batch = std::size_t{laz_vlr_.chunk_size} * h_.record_length * kChunksPerBatch;
    if (pending_.size() >= batch) SSCREG_TRY(compress(batch));
    return {};
  }

 public:

  Status close() override {
    if (h_.version_minor < 4 && h_.point_count > 0xFFFFFFFFull)
      return invalid_argument("{}: {} points do not fit LAS 1.2 (at most 4294967295); write LAS 1.4", file_.path(),
                              h_.point_count);
    if (h_.compressed) {
      SSCREG_TRY(compress(pending_.size()));
      const std::uint64_t table_at = file_.bytes_written();
      const std::vector<std::uint8_t> table = laz::encode_chunk_table(chunks_, false);
      SSCREG_TRY(file_.write(std::as_bytes(std::span(table))));
      std::array<std::byte, 8> at{};
      store_le<std::int64_t>(at.data(), static_cast<std::int64_t>(table_at));
      SSCREG_TRY(file_.write_at(header_bytes_, at));
    }
    if (!h_.evlrs.empty()) {
      h_.evlr_start = h_.compressed ? file_.bytes_written() : header_bytes_ + h_.point_count * h_.record_length;
      SSCREG_TRY(file_.write(serialize_evlrs(h_)));
    }
    const std::vector<std::byte> header = serialize_header(h_);
    if (header.size() != header_bytes_) return internal_error("{}: LAS header size changed while writing", file_.path());
    SSCREG_TRY(file_.write_at(0, header));
    return file_.commit();
  }

  /// Chunks compressed per batch (in parallel) while writing LAZ.
  static constexpr std::size_t kChunksPerBatch = 8;

  /// Compresses the first `bytes` of pending records (whole chunks, plus a last partial
  /// one only at the end) and appends them to the file.
  Status compress(std::size_t bytes) {
    const std::size_t rl = h_.record_length;
    const std::size_t chunk_bytes = std::size_t{laz_vlr_.chunk_size} * rl;
    const std::size_t n = (bytes + chunk_bytes - 1) / chunk_bytes;
    std::vector<std::vector<std::uint8_t>> out(n);
    tbb::parallel_for(std::size_t{0}, n, [&](std::size_t i) {
      auto& codec = codecs_.local();
      if (!codec) codec = std::make_unique<laz::ChunkCodec>(laz_vlr_);
      const std::size_t from = i * chunk_bytes, to = std::min(bytes, from + chunk_bytes);
      codec->encode(reinterpret_cast<const std::uint8_t*>(pending_.data()) + from, (to - from) / rl, out[i]);
    });
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t from = i * chunk_bytes, to = std::min(bytes, from + chunk_bytes);
      chunks_.push_back({file_.bytes_written(), out[i].size(), (to - from) / rl});
      SSCREG_TRY(file_.write(std::as_bytes(std::span(out[i]))));
    }
    pending_.erase(pending_.begin(), pending_.begin() + static_cast<std::ptrdiff_t>(bytes));
    return {};
  }

 private:
  AtomicFile file_;
  LasHeader h_;
  RecordLayout layout_;
  std::size_t header_bytes_ = 0;
  std::vector<std::byte> buffer_;
  // LAZ
  laz::LazVlr laz_vlr_;
  std::vector<std::byte> pending_;
  std::vector<laz::Chunk> chunks_;
  tbb::enumerable_thread_specific<std::unique_ptr<laz::ChunkCodec>> codecs_;
};

}  // namespace

Result<std::unique_ptr<PointReader>> open_reader(std::unique_ptr<ByteSource> src) {
  SSCREG_ASSIGN_OR_RETURN(LasHeader h, read_header(*src));
  auto reader = std::make_unique<LasReader>(std::move(src), std::move(h));
  SSCREG_TRY(reader->init());
  return std::unique_ptr<PointReader>(std::move(reader));
}

namespace {
Status check_writable(const std::string& path, const LasHeader& layout) {
  const unsigned f = layout.point_format;
  const bool ok14 = layout.version_minor == 4 && (f <= 3 || (f >= 6 && f <= 8));
  const bool ok12 = layout.version_minor == 2 && f <= 3;
  if (!ok12 && !ok14) {
    return invalid_argument("{}: cannot write LAS {}.{} point format {}: writable are 1.2 with formats 0-3 and 1.4 "
                            "with formats 0-3 and 6-8",
                            path, layout.version_major, layout.version_minor, f);
  }
  for (int a = 0; a < 3; ++a)
    if (!(layout.scale[a] > 0.0)) return invalid_argument("{}: LAS scale must be positive", path);
  return {};
}
}  // namespace

Result<CopyStats> copy_records(const std::string& in, const std::string& out, bool compressed,
                               const std::function<void(std::uint64_t, std::uint64_t)>& progress) {
  SSCREG_ASSIGN_OR_RETURN(auto src, open_file_source(in));
  SSCREG_ASSIGN_OR_RETURN(LasHeader h, read_header(*src));
  LasHeader layout = writable_layout(h);
  if (layout.point_format != h.point_format || layout.record_length != h.record_length) {
    return unimplemented("{}: point format {} cannot be copied record by record (written as format {})", in,
                         h.point_format, layout.point_format);
  }
  layout.compressed = compressed;
  SSCREG_TRY(check_writable(out, layout));
  std::unique_ptr<RecordFeed> feed;
  if (h.compressed) {
    SSCREG_ASSIGN_OR_RETURN(auto laz, LazFeed::open(*src, h));
    feed = std::move(laz);
  } else {
    feed = std::make_unique<LasFeed>(*src, h);
  }
  SSCREG_ASSIGN_OR_RETURN(AtomicFile file, AtomicFile::create(out));
  LasWriter writer(std::move(file), std::move(layout));
  SSCREG_TRY(writer.start());
  const std::size_t batch = 1u << 20;
  std::vector<std::byte> records;
  for (std::uint64_t at = 0; at < h.point_count;) {
    const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(batch, h.point_count - at));
    records.resize(n * h.record_length);
    SSCREG_TRY(feed->read(at, n, records.data()));
    SSCREG_TRY(writer.write_records(records));
    at += n;
    if (progress) progress(at, h.point_count);
  }
  SSCREG_TRY(writer.close());
  SSCREG_ASSIGN_OR_RETURN(auto written, open_file_source(out));
  return CopyStats{h.point_count, src->size(), written->size()};
}

Result<std::unique_ptr<PointWriter>> open_writer(const std::string& path, LasHeader layout) {
  SSCREG_TRY(check_writable(path, layout));
  if (layout.record_length < standard_record_length(layout.point_format))
    layout.record_length = standard_record_length(layout.point_format);
  SSCREG_ASSIGN_OR_RETURN(AtomicFile file, AtomicFile::create(path));
  auto writer = std::make_unique<LasWriter>(std::move(file), std::move(layout));
  SSCREG_TRY(writer->start());
  return std::unique_ptr<PointWriter>(std::move(writer));
}

}  // namespace sscreg::io::las
