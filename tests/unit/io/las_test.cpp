#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/io/las_header.hpp"
#include "core/io/las_io.hpp"
#include "core/io/point_io.hpp"
#include "tests/support/test_support.hpp"

namespace sscreg::io {
namespace {

using namespace cloud;

// A cloud on a 1 mm grid at UTM magnitudes with every LAS attribute filled.
Cloud random_cloud(std::size_t n, AttrSet attrs, unsigned seed, bool extended_ranges) {
  std::mt19937 rng(seed);
  Cloud c;
  c.origin = Eigen::Vector3d(691000.0, 5334000.0, 520.0);
  c.extra_bytes_per_point = (attrs & kExtraBytes) ? 5 : 0;
  c.resize(n, attrs);
  std::uniform_int_distribution<int> mm(-900000, 900000), small(0, 255);
  for (std::size_t i = 0; i < n; ++i) {
    c.xyz[i] = Eigen::Vector3f(mm(rng) * 1e-3f, mm(rng) * 1e-3f, (mm(rng) / 30) * 1e-3f);
    // Snap to whole millimetres in absolute terms.
    for (int a = 0; a < 3; ++a)
      c.xyz[i][a] = static_cast<float>(std::round((c.origin[a] + c.xyz[i][a]) * 1000.0) / 1000.0 - c.origin[a]);
    if (c.has(kGpsTime)) c.gps_time[i] = 302400.0 + static_cast<double>(i) * 1.25e-5;
    c.intensity[i] = static_cast<std::uint16_t>(rng());
    const unsigned nr = 1 + rng() % (extended_ranges ? 15 : 5);
    c.returns[i] = pack_returns(1 + rng() % nr, nr);
    c.classification[i] = static_cast<std::uint8_t>(extended_ranges ? small(rng) : small(rng) % 32);
    c.flags[i] = static_cast<std::uint8_t>(extended_ranges ? small(rng) : (small(rng) & 0xC7));
    c.scan_angle_deg[i] = extended_ranges ? static_cast<float>(static_cast<int>(rng() % 60001) - 30000) * 0.006f
                                          : static_cast<float>(static_cast<int>(rng() % 181) - 90);
    c.user_data[i] = static_cast<std::uint8_t>(small(rng));
    c.point_source_id[i] = static_cast<std::uint16_t>(rng());
    if (c.has(kRgb)) c.rgb[i] = {static_cast<std::uint16_t>(rng()), static_cast<std::uint16_t>(rng()), static_cast<std::uint16_t>(rng())};
    if (c.has(kNir)) c.nir[i] = static_cast<std::uint16_t>(rng());
    for (std::size_t k = 0; k < c.extra_bytes_per_point; ++k) c.extra_bytes[i * c.extra_bytes_per_point + k] = static_cast<std::uint8_t>(rng());
  }
  return c;
}

void expect_same_points(const Cloud& a, const Cloud& b, double scale) {
  ASSERT_EQ(a.size(), b.size());
  ASSERT_EQ(a.attrs, b.attrs);
  for (std::size_t i = 0; i < a.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      // Bit-exact at the file's scale: the same integer.
      ASSERT_EQ(std::llround(a.absolute(i)[k] / scale), std::llround(b.absolute(i)[k] / scale)) << "point " << i << " axis " << k;
    }
    if (a.has(kGpsTime)) {
      ASSERT_EQ(a.gps_time[i], b.gps_time[i]);
    }
    ASSERT_EQ(a.intensity[i], b.intensity[i]);
    ASSERT_EQ(a.returns[i], b.returns[i]) << i;
    ASSERT_EQ(a.classification[i], b.classification[i]) << i;
    ASSERT_EQ(a.flags[i], b.flags[i]) << i;
    ASSERT_EQ(a.scan_angle_deg[i], b.scan_angle_deg[i]) << i;
    ASSERT_EQ(a.user_data[i], b.user_data[i]);
    ASSERT_EQ(a.point_source_id[i], b.point_source_id[i]);
    if (a.has(kRgb)) {
      ASSERT_EQ(a.rgb[i], b.rgb[i]);
    }
    if (a.has(kNir)) {
      ASSERT_EQ(a.nir[i], b.nir[i]);
    }
  }
  ASSERT_EQ(a.extra_bytes, b.extra_bytes);
}

struct FormatCase {
  int minor;
  int format;
};

void PrintTo(const FormatCase& c, std::ostream* os) { *os << "LAS 1." << c.minor << " format " << c.format; }

class LasRoundTrip : public ::testing::TestWithParam<FormatCase> {};

TEST_P(LasRoundTrip, BitExactAtFileScale) {
  const auto [minor, format] = GetParam();
  las::LasHeader layout;
  layout.version_minor = static_cast<std::uint8_t>(minor);
  layout.point_format = static_cast<std::uint8_t>(format);
  layout.offset = Eigen::Vector3d(691000.0, 5334000.0, 0.0);
  layout.scale = Eigen::Vector3d::Constant(0.001);
  las::LasHeader probe = layout;
  probe.record_length = las::standard_record_length(static_cast<unsigned>(format));
  AttrSet attrs = probe.attrs() | kExtraBytes;
  layout.record_length = static_cast<std::uint16_t>(probe.record_length + 5);
  layout.vlrs.push_back({0, "sscreg_test", 42, "a VLR kept byte for byte", {std::byte{1}, std::byte{2}, std::byte{3}}, false});
  if (minor == 4) layout.evlrs.push_back({0, "sscreg_test", 43, "an EVLR", std::vector<std::byte>(70000, std::byte{7}), true});

  const Cloud in = random_cloud(20000, attrs, static_cast<unsigned>(format * 10 + minor), format >= 6);
  test::TempDir tmp;
  const std::string path = tmp.path("a.las"), again = tmp.path("b.las");
  {
    auto w = las::open_writer(path, layout);
    ASSERT_TRUE(w.ok()) << w.status().to_string();
    // In two batches: counts and bounds accumulate.
    Cloud first, second;
    first.origin = second.origin = in.origin;
    first.extra_bytes_per_point = second.extra_bytes_per_point = 5;
    first.resize(0, attrs);
    second.resize(0, attrs);
    for (std::size_t i = 0; i < in.size(); ++i) (i < 7000 ? first : second).push_back_from(in, i);
    ASSERT_OK((*w)->write(first));
    ASSERT_OK((*w)->write(second));
    ASSERT_OK((*w)->close());
  }
  auto back = read_cloud(path);
  ASSERT_TRUE(back.ok()) << back.status().to_string();
  expect_same_points(in, *back, 0.001);

  auto reader = open_reader(path);
  ASSERT_TRUE(reader.ok());
  const las::LasHeader& h = *(*reader)->info().las;
  EXPECT_EQ(h.version_minor, minor);
  EXPECT_EQ(h.point_format, format);
  EXPECT_EQ(h.point_count, in.size());
  EXPECT_EQ(h.extra_bytes(), 5);
  ASSERT_EQ(h.vlrs.size(), 1u);
  EXPECT_EQ(h.vlrs[0].record_id, 42);
  EXPECT_EQ(h.vlrs[0].data.size(), 3u);
  EXPECT_EQ(h.evlrs.size(), minor == 4 ? 1u : 0u);
  // Header bounds recomputed from the points, counts by return summed.
  const Box b = in.bounds();
  for (int a = 0; a < 3; ++a) {
    // The header holds grid values; the float cloud carries ~1e-5 m of representation noise.
    EXPECT_NEAR(h.bounds.min[a], b.min[a], 5e-5);
    EXPECT_NEAR(h.bounds.max[a], b.max[a], 5e-5);
  }
  std::uint64_t by_return = 0;
  for (auto v : h.points_by_return) by_return += v;
  EXPECT_EQ(by_return, in.size());

  // Read -> write with the file's own layout gives the same bytes.
  ASSERT_OK(write_cloud(again, *back, test::las_options(las::writable_layout(h))));
  EXPECT_EQ(test::read_file(path), test::read_file(again));
}

INSTANTIATE_TEST_SUITE_P(WrittenFormats, LasRoundTrip,
                         ::testing::Values(FormatCase{2, 0}, FormatCase{2, 1}, FormatCase{2, 2}, FormatCase{2, 3},
                                           FormatCase{4, 0}, FormatCase{4, 1}, FormatCase{4, 3}, FormatCase{4, 6},
                                           FormatCase{4, 7}, FormatCase{4, 8}),
                         [](const auto& info) {
                           return "las1" + std::to_string(info.param.minor) + "_pf" + std::to_string(info.param.format);
                         });

TEST(LasWriter, RefusesWhatItCannotWrite) {
  test::TempDir tmp;
  las::LasHeader h;
  h.version_minor = 2;
  h.point_format = 6;
  auto w = las::open_writer(tmp.path("x.las"), h);
  ASSERT_FALSE(w.ok());
  EXPECT_NE(w.status().message().find("1.2 with formats 0-3"), std::string::npos);
  // Coordinates that do not fit the 32-bit grid are an error, not a wrap-around.
  h.point_format = 0;
  h.scale = Eigen::Vector3d::Constant(1e-6);
  auto w2 = las::open_writer(tmp.path("y.las"), h);
  ASSERT_TRUE(w2.ok());
  Cloud c;
  c.origin = Eigen::Vector3d(691000.0, 5334000.0, 0.0);
  c.resize(1, kNone);
  const Status s = (*w2)->write(c);
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("outside the 32-bit range"), std::string::npos);
}

TEST(LasWriter, AbandonedWriterLeavesNoFile) {
  test::TempDir tmp;
  {
    auto w = las::open_writer(tmp.path("gone.las"), las::choose_layout(kGpsTime, Eigen::Vector3d::Zero()));
    ASSERT_TRUE(w.ok());
    Cloud c;
    c.resize(10, kGpsTime);
    ASSERT_OK((*w)->write(c));
  }  // no close(): nothing may appear
  EXPECT_TRUE(std::filesystem::is_empty(tmp.dir()));
}

TEST(LasLayout, WritableLayoutMapsLegacyAndWaveformFormats) {
  las::LasHeader h;
  h.version_minor = 3;
  h.point_format = 5;
  h.record_length = static_cast<std::uint16_t>(las::standard_record_length(5) + 4);
  h.vlrs.push_back({0, "LASF_Spec", 100, "wave packet descriptor", {}, false});
  const las::LasHeader w = las::writable_layout(h);
  EXPECT_EQ(w.version_minor, 2);
  EXPECT_EQ(w.point_format, 3);
  EXPECT_EQ(w.record_length, las::standard_record_length(3) + 4);
  EXPECT_TRUE(w.vlrs.empty());
  h.point_format = 10;
  h.version_minor = 4;
  EXPECT_EQ(las::writable_layout(h).point_format, 8);
}

}  // namespace
}  // namespace sscreg::io

namespace sscreg::io {
namespace {

// tests/fuzz/make_seeds.py writes LAS 1.0-1.4 with every point format 0-10: four points at
// (691000 + i, 5334000 - 0.5 i, 0.007 i), intensity 100 + i, GPS time 302400 + i.
TEST(LasReader, ReadsEveryVersionAndPointFormat) {
  int files = 0;
  for (int minor = 0; minor <= 4; ++minor)
    for (int format = 0; format <= 10; ++format) {
      if (format >= 6 && minor < 4) continue;
      const std::string path = std::string(SSCREG_FUZZ_CORPUS_DIR) + "/las/v1" + std::to_string(minor) + "_pf" +
                               std::to_string(format) + ".las";
      auto c = read_cloud(path);
      ASSERT_TRUE(c.ok()) << c.status().to_string();
      ASSERT_EQ(c->size(), 4u) << path;
      ++files;
      const bool gps = format != 0 && format != 2;
      EXPECT_EQ(c->has(kGpsTime), gps) << path;
      EXPECT_EQ(c->has(kWavePacket), format == 4 || format == 5 || format == 9 || format == 10) << path;
      EXPECT_EQ(c->has(kNir), format == 8 || format == 10) << path;
      for (std::size_t i = 0; i < 4; ++i) {
        const Eigen::Vector3d p = c->absolute(i);
        EXPECT_NEAR(p.x(), 691000.0 + static_cast<double>(i), 1e-4);
        EXPECT_NEAR(p.y(), 5334000.0 - 0.5 * static_cast<double>(i), 1e-4);
        EXPECT_NEAR(p.z(), 0.007 * static_cast<double>(i), 1e-6);
        EXPECT_EQ(c->intensity[i], 100 + i);
        if (gps) {
          EXPECT_EQ(c->gps_time[i], 302400.0 + static_cast<double>(i));
        }
        EXPECT_EQ(return_number(c->returns[i]), 1u);
        EXPECT_EQ(c->classification[i], 2);
      }
    }
  EXPECT_EQ(files, 5 * 6 + 5);
}

TEST(LasPrecision, OneMillimetreSurvivesReadTransformWrite) {
  // Two points 1 mm apart at UTM magnitude, through LAS, a transform and LAS again.
  test::TempDir tmp;
  Cloud c;
  c.origin = {691234.0, 5334567.0, 520.0};
  c.resize(2, kNone);
  c.xyz[0] = Eigen::Vector3f(0.123f, 0.456f, 0.789f);
  c.xyz[1] = c.xyz[0] + Eigen::Vector3f(0.001f, 0.0f, 0.0f);
  ASSERT_OK(write_cloud(tmp.path("a.las"), c));
  auto a = read_cloud(tmp.path("a.las"));
  ASSERT_TRUE(a.ok());
  Transform T = Transform::Identity();
  T.topLeftCorner<3, 3>() = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.topRightCorner<3, 1>() = Eigen::Vector3d(-1500.25, 2500.5, 1.0);
  transform_cloud(*a, T);
  ASSERT_OK(write_cloud(tmp.path("b.las"), *a));
  auto b = read_cloud(tmp.path("b.las"));
  ASSERT_TRUE(b.ok());
  // Each point within half a grid step of its exact image: nothing lost beyond the 1 mm grid.
  for (std::size_t i = 0; i < 2; ++i) {
    const Eigen::Vector3d expect = T.topLeftCorner<3, 3>() * (c.origin + c.xyz[i].cast<double>()) + T.topRightCorner<3, 1>();
    EXPECT_LE((b->absolute(i) - expect).cwiseAbs().maxCoeff(), 0.0005 + 2e-5) << i;
  }
  // A pure shift keeps the 1 mm separation exactly.
  Transform S = Transform::Identity();
  S.topRightCorner<3, 1>() = Eigen::Vector3d(-1500.0, 2500.0, 1.0);
  auto a2 = read_cloud(tmp.path("a.las"));
  ASSERT_TRUE(a2.ok());
  transform_cloud(*a2, S);
  ASSERT_OK(write_cloud(tmp.path("c.las"), *a2));
  auto c2 = read_cloud(tmp.path("c.las"));
  ASSERT_TRUE(c2.ok());
  EXPECT_NEAR(c2->absolute(1).x() - c2->absolute(0).x(), 0.001, 1e-5);
}

}  // namespace
}  // namespace sscreg::io
