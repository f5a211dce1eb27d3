#include "core/io/las_header.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "core/io/byte_source.hpp"

namespace sscreg::io::las {

namespace {

constexpr std::uint16_t kStandardLength[] = {20, 28, 26, 34, 57, 63, 30, 36, 38, 59, 67};
constexpr std::size_t kVlrHeaderSize = 54;
constexpr std::size_t kEvlrHeaderSize = 60;

std::string fixed_string(const std::byte* p, std::size_t n) {
  std::string s(reinterpret_cast<const char*>(p), n);
  const auto end = s.find('\0');
  if (end != std::string::npos) s.resize(end);
  return s;
}

void put_string(std::byte* p, std::size_t n, const std::string& s) {
  std::memset(p, 0, n);
  std::memcpy(p, s.data(), std::min(n, s.size()));
}

std::string printable(const std::byte* p, std::size_t n) {
  std::string s;
  for (std::size_t i = 0; i < n; ++i) {
    const auto c = static_cast<unsigned char>(p[i]);
    s += (c >= 32 && c < 127) ? static_cast<char>(c) : '?';
  }
  return s;
}

Status read_vlr_block(const ByteSource& src, std::uint64_t at, std::uint64_t limit, bool extended,
                      std::size_t index, Vlr& out, std::uint64_t& next) {
  const std::size_t hsize = extended ? kEvlrHeaderSize : kVlrHeaderSize;
  const char* kind = extended ? "EVLR" : "VLR";
  if (at + hsize > limit) {
    return make_status(Code::kDataLoss,
                       "{}: {} #{} header at byte offset {} needs {} bytes but only {} remain before "
                       "byte {} ({})",
                       src.name(), kind, index, at, hsize, limit > at ? limit - at : 0, limit,
                       extended ? "end of file" : "the point data offset");
  }
  std::byte h[kEvlrHeaderSize];
  SSCREG_TRY(src.read_exact(at, std::span<std::byte>(h, hsize), kind));
  out.extended = extended;
  out.reserved = load_le<std::uint16_t>(h);
  out.user_id = fixed_string(h + 2, 16);
  out.record_id = load_le<std::uint16_t>(h + 18);
  std::uint64_t length = 0;
  if (extended) {
    length = load_le<std::uint64_t>(h + 20);
    out.description = fixed_string(h + 28, 32);
  } else {
    length = load_le<std::uint16_t>(h + 20);
    out.description = fixed_string(h + 22, 32);
  }
  const std::uint64_t data_at = at + hsize;
  if (length > limit - data_at) {
    return make_status(Code::kDataLoss,
                       "{}: {} #{} (user '{}', record {}) at byte offset {} declares {} bytes of data "
                       "but only {} remain before byte {}",
                       src.name(), kind, index, out.user_id, out.record_id, at, length, limit - data_at,
                       limit);
  }
  out.data.resize(static_cast<std::size_t>(length));
  SSCREG_TRY(src.read_exact(data_at, out.data, kind));
  next = data_at + length;
  return {};
}

}  // namespace

std::uint16_t standard_record_length(unsigned point_format) {
  return point_format <= 10 ? kStandardLength[point_format] : 0;
}

std::uint16_t LasHeader::standard_record_length() const { return las::standard_record_length(point_format); }
bool LasHeader::has_gps_time() const { return point_format != 0 && point_format != 2; }
bool LasHeader::has_rgb() const {
  return point_format == 2 || point_format == 3 || point_format == 5 || point_format == 7 ||
         point_format == 8 || point_format == 10;
}
bool LasHeader::has_nir() const { return point_format == 8 || point_format == 10; }
bool LasHeader::has_wave_packet() const {
  return point_format == 4 || point_format == 5 || point_format == 9 || point_format == 10;
}

cloud::AttrSet LasHeader::attrs() const {
  using namespace cloud;
  AttrSet a = kIntensity | kReturns | kClassification | kFlags | kScanAngle | kUserData | kPointSourceId;
  if (has_gps_time()) a |= kGpsTime;
  if (has_rgb()) a |= kRgb;
  if (has_nir()) a |= kNir;
  if (has_wave_packet()) a |= kWavePacket;
  if (record_length > standard_record_length()) a |= kExtraBytes;
  return a;
}

std::string LasHeader::crs_wkt() const {
  for (const auto* list : {&vlrs, &evlrs})
    for (const auto& v : *list)
      if (v.user_id == "LASF_Projection" && v.record_id == 2112)
        return fixed_string(v.data.data(), v.data.size());
  return {};
}

std::optional<std::uint16_t> LasHeader::geo_key(std::uint16_t wanted) const {
  for (const auto& v : vlrs) {
    if (v.user_id != "LASF_Projection" || v.record_id != 34735 || v.data.size() < 8) continue;
    const std::size_t keys = load_le<std::uint16_t>(v.data.data() + 6);
    for (std::size_t k = 0; k < keys && 8 + 8 * (k + 1) <= v.data.size(); ++k) {
      const std::byte* e = v.data.data() + 8 + 8 * k;
      if (load_le<std::uint16_t>(e) != wanted) continue;
      if (load_le<std::uint16_t>(e + 2) != 0) return std::nullopt;  // value stored elsewhere: not a code
      return load_le<std::uint16_t>(e + 6);
    }
  }
  return std::nullopt;
}

std::array<int, 3> LasHeader::geotiff_epsg() const {
  // ProjectedCSTypeGeoKey, GeographicTypeGeoKey, VerticalCSTypeGeoKey
  return {geo_key(3072).value_or(0), geo_key(2048).value_or(0), geo_key(4096).value_or(0)};
}

Result<LasHeader> read_header(const ByteSource& src) {
  const std::string& file = src.name();
  const std::uint64_t file_size = src.size();
  if (file_size == 0) return invalid_argument("{}: empty file (0 bytes), expected a LAS header", file);
  std::byte b[375] = {};
  SSCREG_ASSIGN_OR_RETURN(std::size_t got, src.read_at(0, std::span<std::byte>(b, sizeof(b))));
  if (got < 4 || std::memcmp(b, "LASF", 4) != 0) {
    return invalid_argument("{}: byte offset 0: expected the LAS signature 'LASF', found '{}'", file,
                            printable(b, std::min<std::size_t>(got, 4)));
  }
  if (got < 227) {
    return make_status(Code::kDataLoss,
                       "{}: truncated LAS header: the file has {} bytes, a header needs at least 227",
                       file, file_size);
  }
  LasHeader h;
  h.file_source_id = load_le<std::uint16_t>(b + 4);
  h.global_encoding = load_le<std::uint16_t>(b + 6);
  std::memcpy(h.guid.data(), b + 8, 16);
  h.version_major = static_cast<std::uint8_t>(b[24]);
  h.version_minor = static_cast<std::uint8_t>(b[25]);
  if (h.version_major != 1 || h.version_minor > 4) {
    return invalid_argument("{}: byte offset 24: unsupported LAS version {}.{}, expected 1.0 to 1.4", file,
                            h.version_major, h.version_minor);
  }
  h.system_id = fixed_string(b + 26, 32);
  h.generating_software = fixed_string(b + 58, 32);
  h.creation_day = load_le<std::uint16_t>(b + 90);
  h.creation_year = load_le<std::uint16_t>(b + 92);
  h.header_size = load_le<std::uint16_t>(b + 94);
  h.offset_to_points = load_le<std::uint32_t>(b + 96);
  const std::uint32_t vlr_count = load_le<std::uint32_t>(b + 100);
  const auto format_byte = static_cast<std::uint8_t>(b[104]);
  h.point_format = format_byte & 0x3F;
  h.compressed = (format_byte & 0xC0) != 0;
  h.record_length = load_le<std::uint16_t>(b + 105);
  h.legacy_point_count = load_le<std::uint32_t>(b + 107);
  for (int r = 0; r < 5; ++r) h.points_by_return[static_cast<std::size_t>(r)] = load_le<std::uint32_t>(b + 111 + 4 * r);
  for (int a = 0; a < 3; ++a) {
    h.scale[a] = load_le<double>(b + 131 + 8 * a);
    h.offset[a] = load_le<double>(b + 155 + 8 * a);
    h.bounds.max[a] = load_le<double>(b + 179 + 16 * a);
    h.bounds.min[a] = load_le<double>(b + 187 + 16 * a);
  }
  const std::uint16_t min_header = h.version_minor >= 4 ? 375 : (h.version_minor == 3 ? 235 : 227);
  if (h.header_size < min_header) {
    return invalid_argument("{}: byte offset 94: header size {} is smaller than the {} bytes LAS 1.{} requires",
                            file, h.header_size, min_header, h.version_minor);
  }
  if (h.header_size > file_size) {
    return make_status(Code::kDataLoss, "{}: truncated: header size {} exceeds the file size {}", file,
                       h.header_size, file_size);
  }
  if (h.offset_to_points < h.header_size) {
    return invalid_argument("{}: byte offset 96: offset to point data {} lies inside the {}-byte header", file,
                            h.offset_to_points, h.header_size);
  }
  h.point_count = h.legacy_point_count;
  if (h.version_minor >= 3) h.waveform_start = load_le<std::uint64_t>(b + 227);
  if (h.version_minor >= 4) {
    h.evlr_start = load_le<std::uint64_t>(b + 235);
    h.evlr_count = load_le<std::uint32_t>(b + 243);
    const std::uint64_t extended = load_le<std::uint64_t>(b + 247);
    if (extended != 0 || h.legacy_point_count == 0) h.point_count = extended;
    for (int r = 0; r < 15; ++r) h.points_by_return[static_cast<std::size_t>(r)] = load_le<std::uint64_t>(b + 255 + 8 * r);
  }
  for (int a = 0; a < 3; ++a) {
    if (!(h.scale[a] > 0.0) || !std::isfinite(h.scale[a])) {
      return invalid_argument("{}: byte offset {}: scale factor {} of axis {} must be finite and positive", file,
                              131 + 8 * a, h.scale[a], "xyz"[a]);
    }
    if (!std::isfinite(h.offset[a]))
      return invalid_argument("{}: byte offset {}: offset of axis {} is not finite", file, 155 + 8 * a, "xyz"[a]);
  }

  std::uint64_t at = h.header_size;
  for (std::uint32_t i = 0; i < vlr_count; ++i) {
    Vlr v;
    SSCREG_TRY(read_vlr_block(src, at, h.offset_to_points, false, i, v, at));
    if (v.user_id == "laszip encoded" && v.record_id == 22204) h.compressed = true;
    h.vlrs.push_back(std::move(v));
  }
  if (h.evlr_count > 0) {
    if (h.evlr_start < h.offset_to_points || h.evlr_start > file_size) {
      return make_status(Code::kDataLoss,
                         "{}: byte offset 235: start of the first EVLR {} lies outside the data ({}..{})", file,
                         h.evlr_start, h.offset_to_points, file_size);
    }
    std::uint64_t eat = h.evlr_start;
    for (std::uint32_t i = 0; i < h.evlr_count; ++i) {
      Vlr v;
      SSCREG_TRY(read_vlr_block(src, eat, file_size, true, i, v, eat));
      h.evlrs.push_back(std::move(v));
    }
  }

  if (h.point_format > 10) {
    return invalid_argument("{}: byte offset 104: unknown point data format {}, expected 0 to 10", file,
                            h.point_format);
  }
  if (h.record_length < h.standard_record_length()) {
    return invalid_argument(
        "{}: byte offset 105: point record length {} is smaller than the {} bytes point format {} needs", file,
        h.record_length, h.standard_record_length(), h.point_format);
  }
  if (!h.compressed) {
    const std::uint64_t end = (h.evlr_count > 0 && h.evlr_start >= h.offset_to_points) ? h.evlr_start : file_size;
    const std::uint64_t available = end - h.offset_to_points;
    const std::uint64_t fits = available / h.record_length;
    if (h.point_count > fits) {
      return make_status(Code::kDataLoss,
                         "{}: header declares {} points of {} bytes from byte offset {} ({} bytes), but only {} "
                         "bytes ({} complete points) are there: truncated file or wrong point count",
                         file, h.point_count, h.record_length, h.offset_to_points,
                         h.point_count * h.record_length, available, fits);
    }
  }
  return h;
}

std::vector<std::byte> serialize_header(LasHeader& h) {
  const bool v14 = h.version_minor >= 4;
  h.version_major = 1;
  h.header_size = v14 ? 375 : 227;
  std::size_t total = h.header_size;
  for (const auto& v : h.vlrs) total += kVlrHeaderSize + v.data.size();
  h.offset_to_points = static_cast<std::uint32_t>(total);
  std::vector<std::byte> out(total);
  std::byte* b = out.data();
  std::memcpy(b, "LASF", 4);
  store_le<std::uint16_t>(b + 4, h.file_source_id);
  store_le<std::uint16_t>(b + 6, h.global_encoding);
  std::memcpy(b + 8, h.guid.data(), 16);
  b[24] = std::byte{h.version_major};
  b[25] = std::byte{h.version_minor};
  put_string(b + 26, 32, h.system_id);
  put_string(b + 58, 32, h.generating_software);
  store_le<std::uint16_t>(b + 90, h.creation_day);
  store_le<std::uint16_t>(b + 92, h.creation_year);
  store_le<std::uint16_t>(b + 94, h.header_size);
  store_le<std::uint32_t>(b + 96, h.offset_to_points);
  store_le<std::uint32_t>(b + 100, static_cast<std::uint32_t>(h.vlrs.size()));
  b[104] = std::byte{static_cast<std::uint8_t>(h.point_format | (h.compressed ? 0x80u : 0u))};
  store_le<std::uint16_t>(b + 105, h.record_length);
  const bool legacy_ok = h.point_format < 6 && h.point_count <= 0xFFFFFFFFull;
  store_le<std::uint32_t>(b + 107, legacy_ok ? static_cast<std::uint32_t>(h.point_count) : 0u);
  for (int r = 0; r < 5; ++r)
    store_le<std::uint32_t>(b + 111 + 4 * r,
                            legacy_ok ? static_cast<std::uint32_t>(h.points_by_return[static_cast<std::size_t>(r)]) : 0u);
  for (int a = 0; a < 3; ++a) {
    store_le<double>(b + 131 + 8 * a, h.scale[a]);
    store_le<double>(b + 155 + 8 * a, h.offset[a]);
    store_le<double>(b + 179 + 16 * a, h.bounds.empty() ? 0.0 : h.bounds.max[a]);
    store_le<double>(b + 187 + 16 * a, h.bounds.empty() ? 0.0 : h.bounds.min[a]);
  }
  if (v14) {
    store_le<std::uint64_t>(b + 227, 0);  // no waveform data packets
    store_le<std::uint64_t>(b + 235, h.evlrs.empty() ? 0 : h.evlr_start);
    store_le<std::uint32_t>(b + 243, static_cast<std::uint32_t>(h.evlrs.size()));
    store_le<std::uint64_t>(b + 247, h.point_count);
    for (int r = 0; r < 15; ++r) store_le<std::uint64_t>(b + 255 + 8 * r, h.points_by_return[static_cast<std::size_t>(r)]);
  }
  std::size_t at = h.header_size;
  for (const auto& v : h.vlrs) {
    std::byte* p = b + at;
    store_le<std::uint16_t>(p, v.reserved);
    put_string(p + 2, 16, v.user_id);
    store_le<std::uint16_t>(p + 18, v.record_id);
    store_le<std::uint16_t>(p + 20, static_cast<std::uint16_t>(v.data.size()));
    put_string(p + 22, 32, v.description);
    std::memcpy(p + kVlrHeaderSize, v.data.data(), v.data.size());
    at += kVlrHeaderSize + v.data.size();
  }
  return out;
}

std::vector<std::byte> serialize_evlrs(const LasHeader& h) {
  std::vector<std::byte> out;
  for (const auto& v : h.evlrs) {
    const std::size_t at = out.size();
    out.resize(at + kEvlrHeaderSize + v.data.size());
    std::byte* p = out.data() + at;
    store_le<std::uint16_t>(p, v.reserved);
    put_string(p + 2, 16, v.user_id);
    store_le<std::uint16_t>(p + 18, v.record_id);
    store_le<std::uint64_t>(p + 20, v.data.size());
    put_string(p + 28, 32, v.description);
    std::memcpy(p + kEvlrHeaderSize, v.data.data(), v.data.size());
  }
  return out;
}

LasHeader choose_layout(cloud::AttrSet attrs, const Eigen::Vector3d& offset, bool force_14) {
  using namespace cloud;
  LasHeader h;
  const bool time = attrs & kGpsTime, rgb = attrs & kRgb, nir = attrs & kNir;
  // Classification codes above 31 (and the overlap flag) need the 1.4 formats.
  if (nir || force_14 || (attrs & kClassification)) {
    h.version_minor = 4;
    h.point_format = nir ? 8 : (rgb ? 7 : 6);
  } else {
    h.version_minor = 2;
    h.point_format = static_cast<std::uint8_t>((time ? 1 : 0) + (rgb ? 2 : 0));
  }
  h.record_length = standard_record_length(h.point_format);
  h.offset = offset;
  h.scale = Eigen::Vector3d::Constant(0.001);
  if (h.version_minor == 4) h.global_encoding |= 0x10;  // CRS (if any) is WKT
  return h;
}

LasHeader writable_layout(const LasHeader& in) {
  LasHeader h = in;
  h.compressed = false;
  if (h.version_minor != 4) h.version_minor = 2;
  switch (h.point_format) {
    case 4: h.point_format = 1; break;
    case 5: h.point_format = 3; break;
    case 9: h.point_format = 6; break;
    case 10: h.point_format = 8; break;
    default: break;
  }
  if (h.point_format >= 6) h.version_minor = 4;
  h.record_length = static_cast<std::uint16_t>(standard_record_length(h.point_format) + in.extra_bytes());
  // Drop what describes a file we are not writing: LAZ, waveform descriptors.
  std::erase_if(h.vlrs, [](const Vlr& v) {
    return (v.user_id == "laszip encoded" && v.record_id == 22204) ||
           (v.user_id == "LASF_Spec" && v.record_id >= 100 && v.record_id < 356);
  });
  std::erase_if(h.evlrs, [](const Vlr& v) { return v.user_id == "LASF_Spec" && v.record_id == 65535; });
  if (h.version_minor != 4) {
    // LAS 1.2 has no EVLRs: keep the ones that fit in a VLR.
    for (auto& e : h.evlrs)
      if (e.data.size() <= 0xFFFF) {
        e.extended = false;
        h.vlrs.push_back(std::move(e));
      }
    h.evlrs.clear();
    h.global_encoding &= 0x1;  // keep only the GPS time type bit
  }
  h.waveform_start = 0;
  return h;
}

}  // namespace sscreg::io::las
