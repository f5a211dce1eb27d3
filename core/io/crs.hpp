#pragma once
/// \file The units a file's coordinate reference system declares. Registration works in metres
/// (every default is a length in metres, and the report's transforms are metric): a drive or a
/// reference in feet, or in degrees, would be registered at the wrong scale without a word.
/// Units come from PROJ's database (the EPSG definitions), for the CRS a LAS file declares in
/// its OGC WKT record or its GeoTIFF keys.

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/base/status.hpp"
#include "core/io/las_header.hpp"
#include "core/io/point_io.hpp"

namespace sscreg::io {

/// One axis kind's unit: its name and how many metres one unit is (0 for an angular unit).
struct CrsUnit {
  std::string name;
  double metres = 0.0;
  bool angular = false;
  bool metric() const { return !angular && metres > 0.0 && std::abs(metres - 1.0) < 1e-9; }
};

/// What a file's CRS declares: its horizontal and vertical units, where each was read (e.g.
/// "OGC WKT", "GeoTIFF ProjectedCSTypeGeoKey EPSG:2229"), and the CRS's name when known.
struct CrsUnits {
  std::optional<CrsUnit> horizontal, vertical;
  std::string horizontal_from, vertical_from, crs_name;
  std::string ignored;  ///< a declaration the coordinates contradict, and why it was set aside
  bool declared() const { return horizontal || vertical; }
  nlohmann::json to_json() const;
};

/// The units a LAS header's CRS declares: the OGC WKT record (2112) first, else the GeoTIFF keys
/// (ProjLinearUnitsGeoKey, ProjectedCSTypeGeoKey, GeographicTypeGeoKey, VerticalUnitsGeoKey,
/// VerticalCSTypeGeoKey). Nothing for what the file does not declare or PROJ does not know.
CrsUnits las_crs_units(const las::LasHeader& header);

/// OK when `units` declares no unit or only metres; otherwise an error naming `file`, what it
/// declares and where, and what registration expects (metres; reproject first).
Status require_metres(const std::string& file, const CrsUnits& units);
/// The same for a file being read: its LAS header's declaration (other formats declare none).
Status require_metres(const std::string& file, const CloudInfo& info);

/// The CRS a LAS file declares, as it declares it: its LASF_Projection records (OGC WKT 2111 and
/// 2112, GeoTIFF 34735-34737; VLRs or EVLRs), with PROJ's OGC WKT and name for it where PROJ can
/// build it (from the WKT record, else from the GeoTIFF EPSG codes).
struct CrsDeclaration {
  std::vector<las::Vlr> records;
  std::string wkt;   ///< the file's WKT, else PROJ's (WKT1) for its GeoTIFF codes; empty when neither
  std::string name;  ///< PROJ's name for it, else the codes ("EPSG:25832") or ""
  bool declared() const { return !records.empty(); }
  nlohmann::json to_json() const;  ///< {"name", "records"}, or null when nothing is declared
};
CrsDeclaration las_crs_declaration(const las::LasHeader& h);

/// Whether `a` and `b` declare one CRS: PROJ's equivalence when it can build both, else their
/// records byte for byte.
bool same_crs(const CrsDeclaration& a, const CrsDeclaration& b);

/// `h`, a header about to be written, made to declare `crs` instead of its own CRS: its
/// LASF_Projection records replaced. LAS 1.4 (point formats 6-10 must declare WKT) gets
/// `crs.wkt` as an OGC WKT record and the WKT bit; LAS 1.2-1.3 `crs`'s records as they are (its
/// EVLRs as VLRs). False, `h` unchanged, when LAS 1.4 would need a WKT that is not known.
bool redeclare_crs(las::LasHeader& h, const CrsDeclaration& crs);

}  // namespace sscreg::io
