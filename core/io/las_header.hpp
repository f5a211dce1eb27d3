#pragma once
/// \file LAS 1.0-1.4 public header block, VLRs and EVLRs (ASPRS LAS specification R15).

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/base/status.hpp"
#include "core/cloud/cloud.hpp"

namespace sscreg::io {
class ByteSource;
}

namespace sscreg::io::las {

/// A variable length record (or, when `extended`, an EVLR), kept byte for byte.
struct Vlr {
  std::uint16_t reserved = 0;
  std::string user_id;      ///< up to 16 characters
  std::uint16_t record_id = 0;
  std::string description;  ///< up to 32 characters
  std::vector<std::byte> data;
  bool extended = false;    ///< EVLR (after the points; 64-bit length)
};

/// The public header block plus its records, as read (or to be written).
struct LasHeader {
  std::uint16_t file_source_id = 0;
  std::uint16_t global_encoding = 0;
  std::array<std::uint8_t, 16> guid{};
  std::uint8_t version_major = 1;
  std::uint8_t version_minor = 2;
  std::string system_id = "sscreg";
  std::string generating_software = "sscreg";
  std::uint16_t creation_day = 0;
  std::uint16_t creation_year = 0;
  std::uint16_t header_size = 227;
  std::uint32_t offset_to_points = 227;
  std::uint8_t point_format = 0;        ///< 0..10, compression bits removed
  bool compressed = false;              ///< LAZ (format byte bit 7 or the laszip VLR)
  std::uint16_t record_length = 20;     ///< bytes per point record, extra bytes included
  std::uint64_t point_count = 0;        ///< extended count where present, else legacy
  std::uint32_t legacy_point_count = 0;
  std::array<std::uint64_t, 15> points_by_return{};
  Eigen::Vector3d scale = Eigen::Vector3d::Constant(0.001);
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  cloud::Box bounds;                     ///< as declared by the header
  std::uint64_t waveform_start = 0;      ///< 1.3+
  std::uint64_t evlr_start = 0;          ///< 1.4
  std::uint32_t evlr_count = 0;          ///< 1.4
  std::vector<Vlr> vlrs;
  std::vector<Vlr> evlrs;

  /// Bytes of the point format's standard fields (0 for an unknown format).
  std::uint16_t standard_record_length() const;
  /// Record bytes beyond the standard fields (LAS extra bytes).
  std::uint16_t extra_bytes() const { return static_cast<std::uint16_t>(record_length - standard_record_length()); }
  bool has_gps_time() const;
  bool has_rgb() const;
  bool has_nir() const;
  bool has_wave_packet() const;
  bool extended_format() const { return point_format >= 6; }  ///< formats 6-10

  /// Attributes a point of this format carries (kExtraBytes when record_length is larger).
  cloud::AttrSet attrs() const;

  /// The CRS as WKT (from the 2112 VLR/EVLR), empty if none.
  std::string crs_wkt() const;
  /// EPSG codes from the GeoTIFF key directory (projected, geographic, vertical), 0 if absent.
  std::array<int, 3> geotiff_epsg() const;
  /// A GeoTIFF key's value when the key directory holds it as a code (stored in the directory
  /// itself), e.g. 3076 ProjLinearUnitsGeoKey, 4099 VerticalUnitsGeoKey.
  std::optional<std::uint16_t> geo_key(std::uint16_t id) const;
};

/// Standard record length of a point format, 0 when the format is unknown (> 10).
std::uint16_t standard_record_length(unsigned point_format);

/// Parses and validates the header, VLRs and EVLRs of a LAS/LAZ file. Every failure names
/// the file, the byte offset and what was expected.
Result<LasHeader> read_header(const ByteSource& src);

/// Serialises the header block plus VLRs (not EVLRs) as they must precede the points,
/// updating header_size, offset_to_points and the VLR count. Only versions 1.2 and 1.4.
std::vector<std::byte> serialize_header(LasHeader& h);
/// Serialises the EVLRs (written after the points).
std::vector<std::byte> serialize_evlrs(const LasHeader& h);

/// A default layout for a cloud with attributes `attrs`: LAS 1.2 point format 0-3 unless
/// the attributes need 1.4 (classification: formats 6/7, NIR: 8), scale 1 mm, offset `offset`.
LasHeader choose_layout(cloud::AttrSet attrs, const Eigen::Vector3d& offset, bool force_14 = false);

/// Adapts a header read from a file so it can be written: version 1.0-1.3 -> 1.2,
/// waveform formats 4/5/9/10 -> 1/3/6/8 (packets dropped), compression off.
LasHeader writable_layout(const LasHeader& in);

}  // namespace sscreg::io::las
