// The real scans beside the repository (shared/data/real, see its README): every
// uncompressed file reads, with the counts, GPS time ranges and boxes the README lists.
#include <gtest/gtest.h>

#include <cmath>

#include "core/io/info.hpp"
#include "core/io/las_header.hpp"
#include "core/io/point_io.hpp"
#include "tests/support/test_support.hpp"

namespace sscreg::io {
namespace {

struct LasFact {
  const char* path;
  std::uint64_t points;
  double t_min, t_max;  // GPS time range from the README (3 decimals)
  bool header_bounds_match;
};

// Figures from shared/data/real/README.md, section 2.
const LasFact kLasFacts[] = {
    {"laspy_misc/file_with_both_wkt_and_geotiff_vlrs.las", 25408, 333177920.000, 333963296.000, true},
    {"mls_certainty3d/certainty3d-color-utm-feet-navd88.las", 10126, 328221.514, 328316.305, false},
    {"mls_siteco/vegetation_1_3.las", 10683, 552884.890, 552886.423, true},
    {"pdal_autzen/autzen_trim.las", 110000, 245379.398, 245385.911, true},
    {"pdal_autzen/autzen_trim_7.las", 110000, 245379.398, 245385.911, true},
    {"pdal_las/4_6_crop.las", 23875, 81616201.910, 81616203.368, true},
    {"pdal_las/autzen-bmx-2010.las", 829, 246493.478, 247190.890, true},
    {"pdal_las/autzen-bmx-2023.las", 687, 374103812.807, 374104024.411, true},
    {"pdal_las/simple.las", 1065, 245370.417, 249783.162, true},
    {"pdal_las/test1_4.las", 1000, 83177420.534, 83177420.601, true},
    {"pdal_las/warsaw_small.las", 3000, 206860645.047, 206946275.560, true},
};

void PrintTo(const LasFact& f, std::ostream* os) { *os << f.path; }

class RealLas : public ::testing::TestWithParam<LasFact> {};

TEST_P(RealLas, InfoMatchesTheReadme) {
  SSCREG_REQUIRE_REAL_DATA();
  const LasFact& f = GetParam();
  auto info = file_info(test::real_data(f.path));
  ASSERT_TRUE(info.ok()) << info.status().to_string();
  const auto& j = *info;
  EXPECT_EQ(j["points"].get<std::uint64_t>(), f.points);
  EXPECT_EQ(j["header_point_count"].get<std::uint64_t>(), f.points);
  EXPECT_NEAR(j["gps_time"]["min"].get<double>(), f.t_min, 6e-4);
  EXPECT_NEAR(j["gps_time"]["max"].get<double>(), f.t_max, 6e-4);
  EXPECT_EQ(j["header_bounds_match"].get<bool>(), f.header_bounds_match) << j["header_bounds_difference"].dump();
}

TEST_P(RealLas, RewrittenPointRecordsAreIdentical) {
  SSCREG_REQUIRE_REAL_DATA();
  const LasFact& f = GetParam();
  const std::string in = test::real_data(f.path);
  auto reader = open_reader(in);
  ASSERT_TRUE(reader.ok());
  const las::LasHeader src = *(*reader)->info().las;
  // Float32 local coordinates keep the file's integers exactly when the extent in scale
  // units fits the float mantissa (2^23); the sub-micrometre scales of two files do not.
  const auto b = src.bounds;
  const double steps = ((b.max - b.min).cwiseQuotient(src.scale)).maxCoeff();
  auto cloud = read_cloud(in);
  ASSERT_TRUE(cloud.ok());
  test::TempDir tmp;
  const std::string out = tmp.path("out.las");
  ASSERT_OK(write_cloud(out, *cloud, test::las_options(las::writable_layout(src))));
  const std::string a = test::read_file(in), c = test::read_file(out);
  auto r2 = open_reader(out);
  ASSERT_TRUE(r2.ok());
  const las::LasHeader dst = *(*r2)->info().las;
  ASSERT_EQ(dst.point_count, src.point_count);
  ASSERT_EQ(dst.record_length, src.record_length);
  const std::size_t rl = src.record_length;
  std::size_t differing = 0;
  for (std::uint64_t i = 0; i < src.point_count; ++i) {
    const std::string_view pa(a.data() + src.offset_to_points + i * rl, rl);
    const std::string_view pc(c.data() + dst.offset_to_points + i * rl, rl);
    if (pa != pc) ++differing;
  }
  if (steps < 8388608.0) {
    EXPECT_EQ(differing, 0u) << f.path;
  } else {
    // Documented limit: coordinates differ by at most the float resolution (< 0.1 mm here).
    auto back = read_cloud(out);
    ASSERT_TRUE(back.ok());
    double worst = 0;
    for (std::size_t i = 0; i < cloud->size(); ++i) worst = std::max(worst, (cloud->absolute(i) - back->absolute(i)).norm());
    EXPECT_LT(worst, 1e-3) << f.path << " (values in file units)";
  }
  ASSERT_EQ(dst.vlrs.size(), las::writable_layout(src).vlrs.size());
  EXPECT_EQ(dst.crs_wkt(), src.crs_wkt());
}

INSTANTIATE_TEST_SUITE_P(SharedData, RealLas, ::testing::ValuesIn(kLasFacts), [](const auto& info) {
  std::string n = info.param.path;
  for (char& ch : n)
    if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
  return n;
});

TEST(RealData, StaleHeaderBoundsAreReported) {
  SSCREG_REQUIRE_REAL_DATA();
  auto info = file_info(test::real_data("mls_certainty3d/certainty3d-color-utm-feet-navd88.las"));
  ASSERT_TRUE(info.ok());
  const auto& j = *info;
  EXPECT_FALSE(j["header_bounds_match"].get<bool>());
  // README: the records span (6326726.5, 2068062.4, 2700.5) - (6330163.0, 2071932.2, 2975.7).
  EXPECT_NEAR(j["bounds"]["min"][0].get<double>(), 6326726.5, 0.1);
  EXPECT_NEAR(j["bounds"]["min"][1].get<double>(), 2068062.4, 0.1);
  EXPECT_NEAR(j["bounds"]["max"][2].get<double>(), 2975.7, 0.1);
  EXPECT_NEAR(j["header_bounds"]["min"][0].get<double>(), 6326651.02, 0.01);
}

TEST(RealData, CrsIsReported) {
  SSCREG_REQUIRE_REAL_DATA();
  auto both = file_info(test::real_data("laspy_misc/file_with_both_wkt_and_geotiff_vlrs.las"));
  ASSERT_TRUE(both.ok());
  EXPECT_NE((*both)["crs_wkt"].get<std::string>().find("Nebraska"), std::string::npos);
  EXPECT_EQ((*both)["geotiff_epsg"]["projected"].get<int>(), 32104);
  auto autzen = file_info(test::real_data("pdal_autzen/autzen_trim.las"));
  ASSERT_TRUE(autzen.ok());
  EXPECT_NE((*autzen)["crs_wkt"].get<std::string>().find("Lambert"), std::string::npos);
}

TEST(RealData, PlyAndPcdCopiesOfTheSameScanAgree) {
  SSCREG_REQUIRE_REAL_DATA();
  // README: 251370668.pcd holds the same float records in the same order as target.ply.
  for (auto [ply, pcd] : {std::pair{"small_gicp/target.ply", "fast_gicp/251370668.pcd"},
                          std::pair{"small_gicp/source.ply", "fast_gicp/251371071.pcd"}}) {
    auto a = read_cloud(test::real_data(ply));
    auto b = read_cloud(test::real_data(pcd));
    ASSERT_TRUE(a.ok()) << a.status().to_string();
    ASSERT_TRUE(b.ok()) << b.status().to_string();
    ASSERT_EQ(a->size(), b->size());
    EXPECT_EQ(a->origin, Eigen::Vector3d::Zero());
    for (std::size_t i = 0; i < a->size(); ++i) ASSERT_EQ(a->xyz[i], b->xyz[i]) << i;
    ASSERT_TRUE(a->has(cloud::kScalars));
    ASSERT_EQ(a->scalar_names[0], "scalar_intensity");
  }
  auto s = read_cloud(test::real_data("small_gicp/source.ply"));
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->size(), 69792u);
  const auto box = s->bounds();
  EXPECT_NEAR(box.min.x(), -23.76, 0.01);
  EXPECT_NEAR(box.max.z(), 9.17, 0.01);
}

TEST(RealData, PcdVariants) {
  SSCREG_REQUIRE_REAL_DATA();
  auto room = read_cloud(test::real_data("pcl_room_scan/room_scan1.pcd"));  // binary_compressed
  ASSERT_TRUE(room.ok()) << room.status().to_string();
  EXPECT_EQ(room->size(), 112586u);
  const auto rb = room->bounds();
  EXPECT_NEAR(rb.min.x(), -13.80, 0.01);
  EXPECT_NEAR(rb.max.x(), 15.45, 0.01);
  EXPECT_NEAR(rb.max.z(), 1.71, 0.01);
  auto room2 = read_cloud(test::real_data("pcl_room_scan/room_scan2.pcd"));
  ASSERT_TRUE(room2.ok());
  EXPECT_EQ(room2->size(), 112624u);
  auto bun4 = read_cloud(test::real_data("pcl_bunny/bun4.pcd"));  // v0.5 header, ascii
  ASSERT_TRUE(bun4.ok()) << bun4.status().to_string();
  EXPECT_EQ(bun4->size(), 361u);
  auto bun0 = read_cloud(test::real_data("pcl_bunny/bun0.pcd"));  // normals + curvature
  ASSERT_TRUE(bun0.ok());
  EXPECT_EQ(bun0->size(), 397u);
  EXPECT_TRUE(bun0->has(cloud::kNormal));
  EXPECT_NEAR(bun0->normal[0].norm(), 1.0, 1e-3);
}

TEST(RealData, TextVariants) {
  SSCREG_REQUIRE_REAL_DATA();
  auto c400 = read_cloud(test::real_data("libpointmatcher_car/car_cloud400.csv"));  // header, comma, normals
  ASSERT_TRUE(c400.ok()) << c400.status().to_string();
  EXPECT_EQ(c400->size(), 24989u);
  EXPECT_TRUE(c400->has(cloud::kNormal));
  const auto b400 = c400->bounds();
  EXPECT_NEAR(b400.min.x(), -59.57, 0.01);
  EXPECT_NEAR(b400.max.z(), 29.30, 0.01);
  auto c401 = read_cloud(test::real_data("libpointmatcher_car/car_cloud401.csv"));  // no header, blanks, %e
  ASSERT_TRUE(c401.ok()) << c401.status().to_string();
  EXPECT_EQ(c401->size(), 25193u);
  const auto b401 = c401->bounds();
  EXPECT_NEAR(b401.min.y(), -63.52, 0.01);
  EXPECT_NEAR(b401.max.x(), 64.12, 0.01);
}

}  // namespace
}  // namespace sscreg::io
