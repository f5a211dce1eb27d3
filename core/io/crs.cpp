#include "core/io/crs.hpp"

#include <cmath>
#include <algorithm>
#include <memory>

#include <fmt/format.h>
#include <proj.h>

namespace sscreg::io {

namespace {

// PROJ objects released on every path.
struct Ctx {
  PJ_CONTEXT* c = proj_context_create();
  Ctx() { proj_log_level(c, PJ_LOG_NONE); }  // a CRS PROJ does not know is an answer, not noise
  ~Ctx() { proj_context_destroy(c); }
};
struct PjDeleter {
  void operator()(PJ* p) const { proj_destroy(p); }
};
using Pj = std::unique_ptr<PJ, PjDeleter>;

// The unit of axis `i` of a CRS's coordinate system.
std::optional<CrsUnit> axis_unit(PJ_CONTEXT* c, const PJ* crs, int i) {
  Pj cs(proj_crs_get_coordinate_system(c, crs));
  if (!cs || i >= proj_cs_get_axis_count(c, cs.get())) return std::nullopt;
  const char* unit = nullptr;
  double factor = 0.0;
  if (!proj_cs_get_axis_info(c, cs.get(), i, nullptr, nullptr, nullptr, &factor, &unit, nullptr, nullptr)) return std::nullopt;
  CrsUnit u;
  u.name = unit ? unit : "";
  if (proj_cs_get_type(c, cs.get()) == PJ_CS_TYPE_ELLIPSOIDAL && i < 2) {
    u.angular = true;  // latitude, longitude: `factor` is radians per unit
  } else {
    u.metres = factor;
  }
  return u;
}

// Horizontal and vertical units of a CRS PROJ has built (a compound one by its parts; a bound
// one, WKT1 with TOWGS84, by the CRS it bounds).
void units_of(PJ_CONTEXT* c, const PJ* crs, CrsUnits& out, const std::string& from) {
  switch (proj_get_type(crs)) {
    case PJ_TYPE_BOUND_CRS: {
      Pj base(proj_get_source_crs(c, crs));
      if (base) units_of(c, base.get(), out, from);
      return;
    }
    case PJ_TYPE_COMPOUND_CRS:
      for (int k = 0; k < 2; ++k) {
        Pj sub(proj_crs_get_sub_crs(c, crs, k));
        if (sub) units_of(c, sub.get(), out, from);
      }
      return;
    case PJ_TYPE_VERTICAL_CRS:
      if (auto u = axis_unit(c, crs, 0)) {
        out.vertical = u;
        out.vertical_from = from;
      }
      return;
    case PJ_TYPE_GEOGRAPHIC_3D_CRS:
    case PJ_TYPE_GEOCENTRIC_CRS:
      if (auto u = axis_unit(c, crs, 2)) {
        out.vertical = u;
        out.vertical_from = from;
      }
      [[fallthrough]];
    default:
      if (auto u = axis_unit(c, crs, 0)) {
        out.horizontal = u;
        out.horizontal_from = from;
        if (const char* name = proj_get_name(crs); name && out.crs_name.empty()) out.crs_name = name;
      }
  }
}

// A unit of measure by its EPSG code (GeoTIFF's ProjLinearUnitsGeoKey, VerticalUnitsGeoKey).
std::optional<CrsUnit> epsg_unit(PJ_CONTEXT* c, int code) {
  const std::string s = std::to_string(code);
  const char *name = nullptr, *category = nullptr;
  double factor = 0.0;
  if (!proj_uom_get_info_from_database(c, "EPSG", s.c_str(), &name, &factor, &category)) return std::nullopt;
  CrsUnit u;
  u.name = name ? name : "";
  if (category && std::string(category) == "angular")
    u.angular = true;
  else
    u.metres = factor;
  return u;
}

std::string describe(const CrsUnit& u) {
  if (u.angular) return fmt::format("{} (angular)", u.name);
  return fmt::format("{} ({:.10g} m)", u.name, u.metres);
}

// Headers do lie: a scanner's export may declare a geographic CRS over projected coordinates.
// Degrees lie within [-360, 360] x [-90, 90]; where the header's bounds do not, the angular
// declaration is set aside (and said so) rather than refuse metres.
CrsUnits set_aside_contradicted(CrsUnits u, const las::LasHeader& h) {
  if (!u.horizontal || !u.horizontal->angular || h.bounds.empty()) return u;
  const double x = std::max(std::abs(h.bounds.min.x()), std::abs(h.bounds.max.x()));
  const double y = std::max(std::abs(h.bounds.min.y()), std::abs(h.bounds.max.y()));
  if (x <= 360.0 && y <= 90.0) return u;
  u.ignored = fmt::format("{} declares {} but the header's bounds reach |x| {:.0f}, |y| {:.0f}: not degrees",
                          u.horizontal_from, u.horizontal->name, x, y);
  u.horizontal.reset();
  u.horizontal_from.clear();
  return u;
}

}  // namespace

nlohmann::json CrsUnits::to_json() const {
  auto unit = [](const std::optional<CrsUnit>& u, const std::string& from) -> nlohmann::json {
    if (!u) return nullptr;
    nlohmann::json j = {{"unit", u->name}, {"from", from}};
    if (u->angular)
      j["angular"] = true;
    else
      j["metres_per_unit"] = u->metres;
    return j;
  };
  nlohmann::json j = {{"horizontal", unit(horizontal, horizontal_from)}, {"vertical", unit(vertical, vertical_from)}};
  if (!crs_name.empty()) j["crs"] = crs_name;
  if (!ignored.empty()) j["ignored"] = ignored;
  return j;
}

CrsUnits las_crs_units(const las::LasHeader& h) {
  Ctx ctx;
  CrsUnits out;
  auto done = [&](CrsUnits u) { return set_aside_contradicted(std::move(u), h); };
  // The WKT record decides when the header says it does (global encoding bit 4, LAS 1.4), or
  // when there are no GeoTIFF keys; else the keys.
  const std::string wkt = h.crs_wkt();
  const bool wkt_bit = (h.global_encoding & 0x10) != 0;
  const auto epsg = h.geotiff_epsg();
  const bool keys = epsg[0] || epsg[1] || epsg[2] || h.geo_key(3076) || h.geo_key(4099);
  if (!wkt.empty() && (wkt_bit || !keys)) {
    if (Pj crs{proj_create(ctx.c, wkt.c_str())}) units_of(ctx.c, crs.get(), out, "OGC WKT");
    if (out.declared()) return done(std::move(out));
  }
  auto from_code = [&](int code, const char* key, CrsUnits& into) {
    if (code <= 0 || code == 32767) return;  // none, or user-defined (its parameters in other keys)
    const std::string def = fmt::format("EPSG:{}", code);
    if (Pj crs{proj_create(ctx.c, def.c_str())}) units_of(ctx.c, crs.get(), into, fmt::format("GeoTIFF {} {}", key, def));
  };
  from_code(epsg[0], "ProjectedCSTypeGeoKey", out);
  if (!out.horizontal) from_code(epsg[1], "GeographicTypeGeoKey", out);
  if (auto code = h.geo_key(3076))  // ProjLinearUnitsGeoKey: the projected axes' unit
    if (auto u = epsg_unit(ctx.c, *code)) {
      out.horizontal = u;
      out.horizontal_from = fmt::format("GeoTIFF ProjLinearUnitsGeoKey {}", *code);
    }
  if (!out.vertical) {  // a vertical code speaks for the heights only
    CrsUnits heights;
    from_code(epsg[2], "VerticalCSTypeGeoKey", heights);
    out.vertical = heights.vertical;
    out.vertical_from = heights.vertical_from;
  }
  if (auto code = h.geo_key(4099))  // VerticalUnitsGeoKey
    if (auto u = epsg_unit(ctx.c, *code)) {
      out.vertical = u;
      out.vertical_from = fmt::format("GeoTIFF VerticalUnitsGeoKey {}", *code);
    }
  return done(std::move(out));
}

Status require_metres(const std::string& file, const CrsUnits& units) {
  const char* hint =
      "sscreg registers metric coordinates (UTM or another projection in metres): reproject it first "
      "(e.g. pdal translate IN OUT reprojection --filters.reprojection.out_srs=EPSG:CODE), or pass "
      "--ignore-crs-units (the setting input.check_crs_units: false) when the declaration is wrong and the "
      "coordinates are metres";
  if (units.horizontal && !units.horizontal->metric())
    return invalid_argument("{}: its CRS{} declares horizontal coordinates in {} (from {}); {}", file,
                            units.crs_name.empty() ? "" : " '" + units.crs_name + "'", describe(*units.horizontal),
                            units.horizontal_from, hint);
  if (units.vertical && !units.vertical->metric())
    return invalid_argument("{}: its CRS declares heights in {} (from {}); {}", file, describe(*units.vertical), units.vertical_from,
                            hint);
  return Status::ok_status();
}

Status require_metres(const std::string& file, const CloudInfo& info) {
  if (!info.las) return Status::ok_status();
  return require_metres(file, las_crs_units(*info.las));
}

namespace {
bool projection_record(const las::Vlr& v) {
  return v.user_id == "LASF_Projection" && (v.record_id == 2111 || v.record_id == 2112 || (v.record_id >= 34735 && v.record_id <= 34737));
}
// A PROJ object for a declaration: its WKT, else nothing (the codes were turned into WKT).
Pj build(PJ_CONTEXT* c, const std::string& wkt) { return wkt.empty() ? Pj{} : Pj{proj_create(c, wkt.c_str())}; }
}  // namespace

nlohmann::json CrsDeclaration::to_json() const {
  if (!declared()) return nullptr;
  return {{"name", name}, {"records", records.size()}};
}

CrsDeclaration las_crs_declaration(const las::LasHeader& h) {
  CrsDeclaration d;
  for (const auto* list : {&h.vlrs, &h.evlrs})
    for (const auto& v : *list)
      if (projection_record(v)) d.records.push_back(v);
  if (!d.declared()) return d;
  Ctx ctx;
  d.wkt = h.crs_wkt();
  if (d.wkt.empty()) {
    const auto epsg = h.geotiff_epsg();
    const int horizontal = epsg[0] > 0 && epsg[0] != 32767 ? epsg[0] : (epsg[1] > 0 && epsg[1] != 32767 ? epsg[1] : 0);
    const int vertical = epsg[2] > 0 && epsg[2] != 32767 ? epsg[2] : 0;
    if (horizontal) {
      d.name = vertical ? fmt::format("EPSG:{}+{}", horizontal, vertical) : fmt::format("EPSG:{}", horizontal);
      if (Pj crs{proj_create(ctx.c, d.name.c_str())}) {
        if (const char* w = proj_as_wkt(ctx.c, crs.get(), PJ_WKT1_GDAL, nullptr)) d.wkt = w;
      }
    }
  }
  if (Pj crs = build(ctx.c, d.wkt))
    if (const char* n = proj_get_name(crs.get())) d.name = n;
  return d;
}

bool same_crs(const CrsDeclaration& a, const CrsDeclaration& b) {
  Ctx ctx;
  Pj pa = build(ctx.c, a.wkt), pb = build(ctx.c, b.wkt);
  if (pa && pb) return proj_is_equivalent_to(pa.get(), pb.get(), PJ_COMP_EQUIVALENT_EXCEPT_AXIS_ORDER_GEOGCRS) != 0;
  if (a.records.size() != b.records.size()) return false;
  for (std::size_t i = 0; i < a.records.size(); ++i)
    if (a.records[i].record_id != b.records[i].record_id || a.records[i].data != b.records[i].data) return false;
  return true;
}

bool redeclare_crs(las::LasHeader& h, const CrsDeclaration& crs) {
  const bool wkt_only = h.version_minor >= 4;
  if (wkt_only && crs.wkt.empty()) return false;
  std::erase_if(h.vlrs, projection_record);
  std::erase_if(h.evlrs, projection_record);
  if (wkt_only) {
    las::Vlr v;
    v.user_id = "LASF_Projection";
    v.record_id = 2112;
    v.description = "OGC COORDINATE SYSTEM WKT";
    for (const char ch : crs.wkt) v.data.push_back(static_cast<std::byte>(ch));
    v.data.push_back(std::byte{0});
    v.extended = v.data.size() > 0xFFFF;
    (v.extended ? h.evlrs : h.vlrs).push_back(std::move(v));
    h.global_encoding |= 0x10;
  } else {
    for (las::Vlr v : crs.records) {
      if (v.data.size() > 0xFFFF) continue;  // an EVLR too long for a VLR of LAS 1.2
      v.extended = false;
      h.vlrs.push_back(std::move(v));
    }
    h.global_encoding &= static_cast<std::uint16_t>(~0x10);
  }
  return true;
}

}  // namespace sscreg::io
