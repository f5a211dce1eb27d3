#include "core/io/las_io.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>

#include "core/io/atomic_file.hpp"
#include "core/io/field_map.hpp"
#include "core/io/las_header.hpp"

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

class LasReader final : public PointReader {
 public:
  LasReader(std::unique_ptr<ByteSource> src, LasHeader header)
      : src_(std::move(src)), header_(std::move(header)), layout_(layout_of(header_.point_format)) {
    info_.path = src_->name();
    info_.format = Format::kLas;
    info_.format_detail = fmt::format("LAS {}.{} point format {}", header_.version_major, header_.version_minor,
                                      header_.point_format);
    info_.point_count = header_.point_count;
    info_.attrs = header_.attrs();
    info_.extra_bytes_per_point = header_.extra_bytes();
    info_.header_bounds = header_.bounds;
    info_.scale = header_.scale;
    info_.xyz_double = true;
    info_.las = header_;
  }

  Status init() {
    // Origin: the header's box centre when the first point lies near it (a stale header
    // box is common), else the first point itself.
    Eigen::Vector3d first = header_.offset;
    if (header_.point_count > 0) {
      std::vector<std::byte> rec(header_.record_length);
      SSCREG_TRY(src_->read_exact(header_.offset_to_points, rec, "the first point record"));
      first = position(rec.data());
    }
    const cloud::Box& hb = header_.bounds;
    const bool header_ok = !hb.empty() && hb.min.allFinite() && hb.max.allFinite() &&
                           (hb.max - hb.min).maxCoeff() < 1e7 &&
                           ((first - hb.center()).cwiseAbs().array() < 0.5 * (hb.max - hb.min).array() + 1e4).all();
    cloud::Box b;
    b.add(header_ok ? hb.center() : first);
    info_.origin = cloud::origin_for(b);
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
    const std::size_t rl = header_.record_length;
    buffer_.resize(n * rl);
    const std::uint64_t at = header_.offset_to_points + next_ * rl;
    SSCREG_TRY(src_->read_exact(at, buffer_, "point records"));
    decode(buffer_.data(), n, out);
    next_ += n;
    return n;
  }

 private:
  Eigen::Vector3d position(const std::byte* r) const {
    return {load_le<std::int32_t>(r) * header_.scale.x() + header_.offset.x(),
            load_le<std::int32_t>(r + 4) * header_.scale.y() + header_.offset.y(),
            load_le<std::int32_t>(r + 8) * header_.scale.z() + header_.offset.z()};
  }

  void decode(const std::byte* buf, std::size_t n, Cloud& out) const {
    const std::size_t rl = header_.record_length;
    const Eigen::Vector3d base = header_.offset - info_.origin;
    const Eigen::Vector3d& s = header_.scale;
    const std::uint16_t extra = info_.extra_bytes_per_point;
    for (std::size_t i = 0; i < n; ++i) {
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
  std::uint64_t next_ = 0;
  std::vector<std::byte> buffer_;
};

class LasWriter final : public PointWriter {
 public:
  LasWriter(AtomicFile file, LasHeader h) : file_(std::move(file)), h_(std::move(h)), layout_(layout_of(h_.point_format)) {
    h_.point_count = 0;
    h_.points_by_return.fill(0);
    h_.bounds = cloud::Box();
  }

  Status start() {
    LasHeader probe = h_;
    header_bytes_ = serialize_header(probe).size();
    std::vector<std::byte> zeros(header_bytes_);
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
    return file_.write(buffer_);
  }

  Status close() override {
    if (h_.version_minor < 4 && h_.point_count > 0xFFFFFFFFull)
      return invalid_argument("{}: {} points do not fit LAS 1.2 (at most 4294967295); write LAS 1.4", file_.path(),
                              h_.point_count);
    if (!h_.evlrs.empty()) {
      h_.evlr_start = header_bytes_ + h_.point_count * h_.record_length;
      SSCREG_TRY(file_.write(serialize_evlrs(h_)));
    }
    const std::vector<std::byte> header = serialize_header(h_);
    if (header.size() != header_bytes_) return internal_error("{}: LAS header size changed while writing", file_.path());
    SSCREG_TRY(file_.write_at(0, header));
    return file_.commit();
  }

 private:
  AtomicFile file_;
  LasHeader h_;
  RecordLayout layout_;
  std::size_t header_bytes_ = 0;
  std::vector<std::byte> buffer_;
};

}  // namespace

Result<std::unique_ptr<PointReader>> open_reader(std::unique_ptr<ByteSource> src) {
  SSCREG_ASSIGN_OR_RETURN(LasHeader h, read_header(*src));
  if (h.compressed) {
    return unimplemented(
        "{}: LAZ-compressed point data (point format byte {} / laszip VLR) is not supported yet; "
        "decompress it to LAS first",
        src->name(), h.point_format | 0x80);
  }
  auto reader = std::make_unique<LasReader>(std::move(src), std::move(h));
  SSCREG_TRY(reader->init());
  return std::unique_ptr<PointReader>(std::move(reader));
}

Result<std::unique_ptr<PointWriter>> open_writer(const std::string& path, LasHeader layout) {
  const unsigned f = layout.point_format;
  const bool ok14 = layout.version_minor == 4 && (f <= 3 || (f >= 6 && f <= 8));
  const bool ok12 = layout.version_minor == 2 && f <= 3;
  if (!ok12 && !ok14) {
    return invalid_argument("{}: cannot write LAS {}.{} point format {}: writable are 1.2 with formats 0-3 and 1.4 "
                            "with formats 0-3 and 6-8",
                            path, layout.version_major, layout.version_minor, f);
  }
  if (layout.record_length < standard_record_length(f)) layout.record_length = standard_record_length(f);
  for (int a = 0; a < 3; ++a)
    if (!(layout.scale[a] > 0.0)) return invalid_argument("{}: LAS scale must be positive", path);
  SSCREG_ASSIGN_OR_RETURN(AtomicFile file, AtomicFile::create(path));
  auto writer = std::make_unique<LasWriter>(std::move(file), std::move(layout));
  SSCREG_TRY(writer->start());
  return std::unique_ptr<PointWriter>(std::move(writer));
}

}  // namespace sscreg::io::las
