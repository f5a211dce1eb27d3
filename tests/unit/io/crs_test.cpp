// The units a LAS file's CRS declares (core/io/crs): on the real files, whose headers declare
// feet, US survey feet, metres with heights in feet, degrees over projected coordinates, and a
// WKT that contradicts the GeoTIFF keys; and on headers built here.
#include <gtest/gtest.h>

#include <cstring>

#include "core/io/crs.hpp"
#include "core/io/las_header.hpp"
#include "core/io/point_io.hpp"
#include "tests/support/test_support.hpp"

namespace sscreg::io {
namespace {

constexpr double kUsFoot = 1200.0 / 3937.0;

CrsUnits units_of_file(const std::string& relative) {
  auto reader = open_reader(test::real_data(relative));
  EXPECT_TRUE(reader.ok()) << reader.status().to_string();
  if (!reader.ok() || !(*reader)->info().las) return {};
  return las_crs_units(*(*reader)->info().las);
}

TEST(CrsUnits, RealFilesDeclareFeetMetresAndMixedUnits) {
  SSCREG_REQUIRE_REAL_DATA();
  {
    // EPSG:2229 in the GeoTIFF keys only: PROJ's database knows it is in US survey feet.
    const auto u = units_of_file("mls_certainty3d/certainty3d-color-utm-feet-navd88.las");
    ASSERT_TRUE(u.horizontal && u.vertical);
    EXPECT_NEAR(u.horizontal->metres, kUsFoot, 1e-12);
    EXPECT_EQ(u.horizontal_from, "GeoTIFF ProjectedCSTypeGeoKey EPSG:2229");
    EXPECT_EQ(u.crs_name, "NAD83 / California zone 5 (ftUS)");
    EXPECT_NEAR(u.vertical->metres, kUsFoot, 1e-12);  // VerticalUnitsGeoKey 9003
    const Status st = require_metres("drive.las", u);
    EXPECT_EQ(st.code(), Code::kInvalidArgument);
    for (const char* needle : {"drive.las", "US survey foot", "EPSG:2229", "reproject", "--ignore-crs-units"})
      EXPECT_NE(st.message().find(needle), std::string::npos) << needle << " in " << st.message();
  }
  {
    // The README's precedence case: the keys say EPSG:32104 (metres), the WKT Nebraska in US
    // feet, and global encoding bit 4 says the WKT is the CRS (the coordinates, 2.4e6, are feet).
    const auto u = units_of_file("laspy_misc/file_with_both_wkt_and_geotiff_vlrs.las");
    ASSERT_TRUE(u.horizontal);
    EXPECT_EQ(u.horizontal_from, "OGC WKT");
    EXPECT_NEAR(u.horizontal->metres, kUsFoot, 1e-12);
  }
  {
    // Metres across, US survey feet up (a compound CRS): refused for its heights.
    const auto u = units_of_file("pdal_las/autzen-bmx-2023.las");
    ASSERT_TRUE(u.horizontal && u.vertical);
    EXPECT_TRUE(u.horizontal->metric());
    EXPECT_NEAR(u.vertical->metres, kUsFoot, 1e-12);
    const Status st = require_metres("f", u);
    EXPECT_NE(st.message().find("heights in US survey foot"), std::string::npos) << st.message();
  }
  {
    // ProjLinearUnitsGeoKey 9002, the international foot, over a user-defined projection.
    const auto u = units_of_file("pdal_autzen/autzen_trim.las");
    ASSERT_TRUE(u.horizontal);
    EXPECT_DOUBLE_EQ(u.horizontal->metres, 0.3048);
    EXPECT_FALSE(require_metres("f", u).ok());
  }
  {
    // Lambert-93 in metres: accepted.
    const auto u = units_of_file("ign_lidarhd/append-bug.laz");
    ASSERT_TRUE(u.horizontal);
    EXPECT_TRUE(u.horizontal->metric());
    EXPECT_TRUE(require_metres("f", u).ok());
  }
  {
    // WGS 84 degrees declared over coordinates of 515,000 / 4,918,000: set aside, said so.
    const auto u = units_of_file("unavco_lone_star/lone-star.laz");
    EXPECT_FALSE(u.horizontal);
    EXPECT_NE(u.ignored.find("EPSG:4326"), std::string::npos) << u.ignored;
    EXPECT_TRUE(require_metres("f", u).ok());
  }
  {
    // No CRS at all: nothing to refuse.
    const auto u = units_of_file("pdal_las/simple.las");
    EXPECT_FALSE(u.declared());
    EXPECT_TRUE(require_metres("f", u).ok());
  }
}

TEST(CrsUnits, GeoTiffKeysDecideWithoutAWkt) {
  las::LasHeader h;
  h.bounds.add(Eigen::Vector3d(500000, 5400000, 100));
  h.bounds.add(Eigen::Vector3d(501000, 5401000, 200));
  h.vlrs = {test::geotiff_keys({{3072, 32633}})};  // WGS 84 / UTM zone 33N
  auto u = las_crs_units(h);
  ASSERT_TRUE(u.horizontal);
  EXPECT_TRUE(u.horizontal->metric());
  EXPECT_EQ(u.crs_name, "WGS 84 / UTM zone 33N");
  EXPECT_TRUE(require_metres("f", u).ok());

  // A linear-units key overrides the projection's own unit; a vertical-units key the heights'.
  h.vlrs = {test::geotiff_keys({{3072, 32633}, {3076, 9002}, {4099, 9001}})};
  u = las_crs_units(h);
  ASSERT_TRUE(u.horizontal && u.vertical);
  EXPECT_DOUBLE_EQ(u.horizontal->metres, 0.3048);
  EXPECT_TRUE(u.vertical->metric());
  EXPECT_FALSE(require_metres("f", u).ok());

  // Degrees over coordinates that are degrees: refused as angular.
  las::LasHeader g;
  g.bounds.add(Eigen::Vector3d(16.3, 48.1, 150));
  g.bounds.add(Eigen::Vector3d(16.4, 48.2, 190));
  g.vlrs = {test::geotiff_keys({{2048, 4326}})};
  u = las_crs_units(g);
  ASSERT_TRUE(u.horizontal);
  EXPECT_TRUE(u.horizontal->angular);
  const Status st = require_metres("geo.las", u);
  EXPECT_NE(st.message().find("angular"), std::string::npos) << st.message();

  // A code PROJ does not know declares nothing.
  h.vlrs = {test::geotiff_keys({{3072, 1}})};
  EXPECT_FALSE(las_crs_units(h).declared());
}

}  // namespace
}  // namespace sscreg::io
