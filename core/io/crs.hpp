#pragma once
/// \file The units a file's coordinate reference system declares. Registration works in metres
/// (every default is a length in metres, and the report's transforms are metric): a drive or a
/// reference in feet, or in degrees, would be registered at the wrong scale without a word.
/// Units come from PROJ's database (the EPSG definitions), for the CRS a LAS file declares in
/// its OGC WKT record or its GeoTIFF keys.

#include <optional>
#include <string>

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

}  // namespace sscreg::io
