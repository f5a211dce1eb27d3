// PLY, PCD and text: round trips bit-exact at the file's precision, and the parsing
// variants (encodings, headers, delimiters, column specs).
#include <gtest/gtest.h>

#include <filesystem>
#include <random>

#include "core/io/field_map.hpp"
#include "core/io/pcd_io.hpp"
#include "core/io/point_io.hpp"
#include "tests/support/test_support.hpp"

namespace sscreg::io {
namespace {

using namespace cloud;

Cloud float_cloud(std::size_t n) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-80.0f, 80.0f);
  Cloud c;
  c.scalar_names = {"scalar_intensity"};
  c.resize(n, kNormal | kScalars | kIntensity | kRgb | kGpsTime);
  for (std::size_t i = 0; i < n; ++i) {
    c.xyz[i] = {u(rng), u(rng), u(rng) / 10};
    c.normal[i] = Eigen::Vector3f(u(rng), u(rng), u(rng)).normalized();
    c.scalars[0][i] = static_cast<double>(u(rng));
    c.intensity[i] = static_cast<std::uint16_t>(rng());
    c.rgb[i] = {static_cast<std::uint16_t>(rng()), static_cast<std::uint16_t>(rng()), static_cast<std::uint16_t>(rng())};
    c.gps_time[i] = 302400.0 + 1e-5 * static_cast<double>(i);
  }
  return c;
}

Cloud utm_mm_cloud(std::size_t n) {
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> mm(-500000, 500000);
  Cloud c;
  c.origin = {691000.0, 5334000.0, 520.0};
  c.resize(n, kGpsTime | kIntensity | kClassification);
  for (std::size_t i = 0; i < n; ++i) {
    Eigen::Vector3d abs(691000.0 + mm(rng) * 1e-3, 5334000.0 + mm(rng) * 1e-3, 520.0 + mm(rng) * 1e-5);
    for (int a = 0; a < 3; ++a) abs[a] = std::round(abs[a] * 1000.0) / 1000.0;
    c.xyz[i] = (abs - c.origin).cast<float>();
    c.gps_time[i] = 302400.0 + 1.25e-5 * static_cast<double>(i);
    c.intensity[i] = static_cast<std::uint16_t>(rng());
    c.classification[i] = static_cast<std::uint8_t>(rng() % 20);
  }
  return c;
}

void expect_same(const Cloud& a, const Cloud& b, bool float_exact, double scale = 0.001) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (float_exact) {
      ASSERT_EQ(a.xyz[i], b.xyz[i]) << i;
    } else {
      for (int k = 0; k < 3; ++k) ASSERT_EQ(std::llround(a.absolute(i)[k] / scale), std::llround(b.absolute(i)[k] / scale)) << i;
    }
    if (a.has(kNormal)) {
      ASSERT_EQ(a.normal[i], b.normal[i]);
    }
    if (a.has(kGpsTime)) {
      ASSERT_EQ(a.gps_time[i], b.gps_time[i]);
    }
    if (a.has(kIntensity)) {
      // PCD stores intensity as float32 (PCL's convention): it comes back as a scalar.
      const int k = b.has(kIntensity) ? -1 : scalar_index(b, "intensity");
      ASSERT_EQ(static_cast<double>(a.intensity[i]), k < 0 ? b.intensity[i] : b.scalars[static_cast<std::size_t>(k)][i]);
    }
    if (a.has(kClassification)) {
      ASSERT_EQ(a.classification[i], b.classification[i]);
    }
    if (a.has(kRgb)) {
      ASSERT_EQ(a.rgb[i], b.rgb[i]);
    }
    for (std::size_t k = 0; k < a.scalars.size(); ++k) {
      const int kb = scalar_index(b, a.scalar_names[k]);
      ASSERT_GE(kb, 0) << a.scalar_names[k];
      ASSERT_EQ(a.scalars[k][i], b.scalars[static_cast<std::size_t>(kb)][i]);
    }
  }
}

struct Case {
  const char* ext;
  bool ascii;
};

void PrintTo(const Case& c, std::ostream* os) { *os << c.ext << (c.ascii ? " ascii" : " binary"); }

class FloatRoundTrip : public ::testing::TestWithParam<Case> {};

TEST_P(FloatRoundTrip, ValuesBitExact) {
  const Cloud in = float_cloud(5000);
  test::TempDir tmp;
  const std::string path = tmp.path(std::string("c.") + GetParam().ext);
  WriteOptions o;
  o.ascii = GetParam().ascii;
  ASSERT_OK(write_cloud(path, in, o));
  auto back = read_cloud(path);
  ASSERT_TRUE(back.ok()) << back.status().to_string();
  EXPECT_EQ(back->origin, Eigen::Vector3d::Zero()) << "float32 files keep a zero origin";
  EXPECT_TRUE(back->has(kNormal));
  expect_same(in, *back, /*float_exact=*/true);
}

INSTANTIATE_TEST_SUITE_P(PlyPcd, FloatRoundTrip,
                         ::testing::Values(Case{"ply", false}, Case{"ply", true}, Case{"pcd", false}, Case{"pcd", true}),
                         [](const auto& info) { return std::string(info.param.ext) + (info.param.ascii ? "_ascii" : "_binary"); });

class UtmRoundTrip : public ::testing::TestWithParam<const char*> {};

TEST_P(UtmRoundTrip, MillimetresExactAtUtmMagnitudes) {
  const Cloud in = utm_mm_cloud(5000);
  test::TempDir tmp;
  const std::string path = tmp.path(std::string("u.") + GetParam());
  ASSERT_OK(write_cloud(path, in));
  auto back = read_cloud(path);
  ASSERT_TRUE(back.ok()) << back.status().to_string();
  EXPECT_GT(back->origin.norm(), 1e6) << "UTM data gets an origin near the data";
  expect_same(in, *back, false);
}

INSTANTIATE_TEST_SUITE_P(AllFormats, UtmRoundTrip, ::testing::Values("ply", "pcd", "xyz", "csv", "txt", "las"));

TEST(TextFormat, ReadsHeaderlessBlankSeparatedAndColumnSpecs) {
  test::TempDir tmp;
  const std::string p = tmp.path("a.txt");
  test::write_file(p, "# a comment\n691000.125 5334000.250 520.5 17 302400.5\n691001.000 5334001.000 521.0 18 302401.0\n");
  auto plain = read_cloud(p);
  ASSERT_TRUE(plain.ok()) << plain.status().to_string();
  ASSERT_EQ(plain->size(), 2u);
  EXPECT_EQ(plain->scalar_names, (std::vector<std::string>{"col4", "col5"}));
  EXPECT_NEAR(plain->absolute(0).x(), 691000.125, 1e-6);
  ReadOptions o;
  o.text.columns = "x,y,z,intensity,gps_time";
  auto spec = read_cloud(p, o);
  ASSERT_TRUE(spec.ok());
  EXPECT_TRUE(spec->has(kIntensity) && spec->has(kGpsTime));
  EXPECT_EQ(spec->intensity[1], 18);
  EXPECT_EQ(spec->gps_time[0], 302400.5);
  o.text.columns = "-,y,z,x,skip";  // any order, columns skipped
  auto shuffled = read_cloud(p, o);
  ASSERT_TRUE(shuffled.ok());
  EXPECT_NEAR(shuffled->absolute(0).x(), 17.0, 1e-6);
}

TEST(TextFormat, SemicolonAndTabWithHeader) {
  test::TempDir tmp;
  const std::string p = tmp.path("b.csv"), q = tmp.path("c.txt");
  test::write_file(p, "X;Y;Z;Classification\r\n1.5;2.5;3.5;6\r\n4;5;6;2\r\n");
  auto a = read_cloud(p);
  ASSERT_TRUE(a.ok()) << a.status().to_string();
  ASSERT_EQ(a->size(), 2u);
  EXPECT_EQ(a->classification[0], 6);
  EXPECT_NEAR(a->absolute(1).z(), 6.0, 1e-6);
  test::write_file(q, "x\ty\tz\n1\t2\t3\n");
  auto b = read_cloud(q);
  ASSERT_TRUE(b.ok()) << b.status().to_string();
  EXPECT_NEAR(b->absolute(0).y(), 2.0, 1e-6);
}

TEST(PlyFormat, BigEndianAndSkippedElements) {
  test::TempDir tmp;
  const std::string p = tmp.path("be.ply");
  std::string body;
  auto put_be_float = [&](float f) {
    std::uint32_t u;
    std::memcpy(&u, &f, 4);
    for (int k = 3; k >= 0; --k) body.push_back(static_cast<char>((u >> (8 * k)) & 0xFF));
  };
  // An element before the vertices (with a list) must be skipped.
  std::string head = "ply\nformat binary_big_endian 1.0\nelement camera 1\nproperty list uchar float v\nelement vertex 2\n"
                     "property float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\n"
                     "property uchar blue\nend_header\n";
  body.push_back(2);
  put_be_float(9.0f);
  put_be_float(9.0f);
  for (float v : {1.0f, 2.0f, 3.0f}) put_be_float(v);
  body += std::string("\x10\x20\xff", 3);
  for (float v : {-1.0f, -2.0f, -3.5f}) put_be_float(v);
  body += std::string("\x00\x00\x01", 3);
  test::write_file(p, head + body);
  auto c = read_cloud(p);
  ASSERT_TRUE(c.ok()) << c.status().to_string();
  ASSERT_EQ(c->size(), 2u);
  EXPECT_EQ(c->xyz[1], Eigen::Vector3f(-1.0f, -2.0f, -3.5f));
  EXPECT_EQ(c->rgb[0][2], 65535) << "8-bit colour scaled to 16 bit";
  EXPECT_EQ(c->rgb[0][0], 0x10 * 257);
}

TEST(PcdFormat, LzfDecoderHandlesLiteralsAndBackReferences) {
  // "abcabcabcX": literal 'abc', back reference (len 6, distance 3), literal 'X'.
  const unsigned char raw[] = {0x02, 'a', 'b', 'c', (4u << 5) | 0x00, 0x02, 0x00, 'X'};
  std::vector<std::byte> in(sizeof(raw));
  std::memcpy(in.data(), raw, sizeof(raw));
  std::vector<std::byte> out(10);
  ASSERT_OK(pcd::lzf_decompress(in, out, "test"));
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(out.data()), out.size()), "abcabcabcX");
  std::vector<std::byte> small(5);
  EXPECT_FALSE(pcd::lzf_decompress(in, small, "test").ok());
  const unsigned char bad[] = {(1u << 5), 0x10};  // reference before any output
  std::vector<std::byte> bin(2);
  std::memcpy(bin.data(), bad, 2);
  EXPECT_NE(pcd::lzf_decompress(bin, out, "test").message().find("out of range"), std::string::npos);
}

TEST(PcdFormat, NanPointsOfOrganisedCloudsAreSkipped) {
  test::TempDir tmp;
  const std::string p = tmp.path("org.pcd");
  test::write_file(p, "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 2\nPOINTS 4\nDATA ascii\n"
                      "1 2 3\nnan nan nan\n4 5 6\n7 8 9\n");
  auto r = open_reader(p);
  ASSERT_TRUE(r.ok()) << r.status().to_string();
  Cloud c;
  auto n = (*r)->read(c, 100);
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(*n, 3u);
  EXPECT_EQ((*r)->info().skipped_invalid, 1u);
}

// A reader that claims whatever count it is given (a damaged or hostile header).
class ClaimingReader : public PointReader {
 public:
  explicit ClaimingReader(std::optional<std::uint64_t> count) { info_.point_count = count; }
  const CloudInfo& info() const override { return info_; }
  Result<std::size_t> read(Cloud&, std::size_t) override { return std::size_t{0}; }

 private:
  CloudInfo info_;
};

// The header's count sizes the arrays before reading only when the file could hold that many
// points (2 bytes each at least): honest LAS and LAZ counts pass, a count beyond half the
// file's size or without a file gives nothing, and reading is the same either way.
TEST(PointCount, TrustedOnlyWhenTheFileCouldHoldThatManyPoints) {
  const Cloud in = float_cloud(3000);
  test::TempDir tmp;
  for (const char* ext : {"las", "laz", "ply"}) {
    const std::string path = tmp.path(std::string("c.") + ext);
    ASSERT_OK(write_cloud(path, in));
    auto reader = open_reader(path);
    ASSERT_TRUE(reader.ok()) << reader.status().to_string();
    const auto count = trusted_point_count(path, **reader);
    ASSERT_TRUE(count.has_value()) << ext;
    EXPECT_EQ(*count, in.size()) << ext;
    auto back = read_cloud(path);
    ASSERT_TRUE(back.ok());
    EXPECT_EQ(back->size(), in.size());
  }
  const std::string path = tmp.path("c.las");
  const auto bytes = std::filesystem::file_size(path);
  EXPECT_EQ(trusted_point_count(path, ClaimingReader(bytes / 2)), bytes / 2);
  EXPECT_FALSE(trusted_point_count(path, ClaimingReader(bytes / 2 + 1)).has_value());
  EXPECT_FALSE(trusted_point_count(path, ClaimingReader(1ull << 40)).has_value());
  EXPECT_FALSE(trusted_point_count(path, ClaimingReader(std::nullopt)).has_value());
  EXPECT_FALSE(trusted_point_count(tmp.path("missing.las"), ClaimingReader(10)).has_value());
}

}  // namespace
}  // namespace sscreg::io
