// LAZ: our codec against files written by LASzip/PDAL/TerraScan (shared/data/real), round
// trips of every layout we write, and damaged files.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <random>
#include <tuple>

#include "core/io/byte_source.hpp"
#include "core/io/las_header.hpp"
#include "core/io/las_io.hpp"
#include "core/io/laz/arith.hpp"
#include "core/io/laz/laz.hpp"
#include "core/io/point_io.hpp"
#include "tests/support/test_support.hpp"

extern "C" int sscreg_fuzz_laz(const std::uint8_t* data, std::size_t size);

namespace sscreg::io {
namespace {

namespace fs = std::filesystem;

std::string temp_path(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("sscreg_laz_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return (dir / name).string();
}

struct Records {
  std::string bytes;  // the point records only
  std::uint16_t record_length = 0;
  std::uint64_t count = 0;
  las::LasHeader header;
};

// The point records of an uncompressed LAS file, as stored.
Records las_records(const std::string& path) {
  Records r;
  const std::string file = test::read_file(path);
  auto src = open_file_source(path);
  EXPECT_TRUE(src.ok());
  auto h = las::read_header(**src);
  EXPECT_TRUE(h.ok()) << h.status().to_string();
  EXPECT_FALSE(h->compressed);
  r.header = *h;
  r.record_length = h->record_length;
  r.count = h->point_count;
  r.bytes = file.substr(h->offset_to_points, static_cast<std::size_t>(r.count * r.record_length));
  return r;
}

// A LAZ file's records, decoded by copying it to LAS.
Records laz_records(const std::string& laz, const std::string& scratch) {
  auto copied = las::copy_records(laz, scratch, false);
  EXPECT_TRUE(copied.ok()) << copied.status().to_string();
  return las_records(scratch);
}

// The compressed part of a LAZ file: its chunks and chunk table (after the 8-byte offset).
std::string compressed_part(const std::string& path) {
  const std::string file = test::read_file(path);
  std::uint32_t off;
  std::memcpy(&off, file.data() + 96, 4);
  return file.substr(off + 8);
}

TEST(Laz, TwinsDecodeToTheirLasRecordsByteForByte) {
  SSCREG_REQUIRE_REAL_DATA();
  for (auto [laz, las] : {std::pair{"pdal_las/simple.laz", "pdal_las/simple.las"},
                          std::pair{"pdal_autzen/autzen_trim.laz", "pdal_autzen/autzen_trim.las"}}) {
    const Records a = laz_records(test::real_data(laz), temp_path("twin.las"));
    const Records b = las_records(test::real_data(las));
    ASSERT_EQ(a.count, b.count) << laz;
    ASSERT_EQ(a.record_length, b.record_length) << laz;
    ASSERT_EQ(a.bytes.size(), b.bytes.size());
    std::size_t first_diff = a.bytes.size();
    for (std::size_t i = 0; i < a.bytes.size(); ++i)
      if (a.bytes[i] != b.bytes[i]) {
        first_diff = i;
        break;
      }
    EXPECT_EQ(first_diff, a.bytes.size()) << laz << ": first different byte in point " << first_diff / a.record_length;
  }
}

struct LazFact {
  const char* path;
  std::uint64_t points;
  unsigned format;
};

TEST(Laz, EveryRealLazDecodesWithTheHeadersCountAndBounds) {
  SSCREG_REQUIRE_REAL_DATA();
  const LazFact facts[] = {{"pdal_las/simple.laz", 1065, 3},
                           {"pdal_autzen/autzen_trim.laz", 110000, 3},
                           {"unavco_lone_star/lone-star.laz", 518862, 1},
                           {"unavco_lone_star/lone-star.copc.laz", 518862, 6},
                           {"ign_lidarhd/las_with_several_extra_byte_bloc.laz", 697721, 8},
                           {"ign_lidarhd/append-bug.laz", 37805, 8}};
  for (const auto& f : facts) {
    auto reader = open_reader(test::real_data(f.path));
    ASSERT_TRUE(reader.ok()) << f.path << ": " << reader.status().to_string();
    const CloudInfo& info = (*reader)->info();
    EXPECT_EQ(info.format, Format::kLaz);
    ASSERT_TRUE(info.las.has_value());
    EXPECT_EQ(info.las->point_format, f.format) << f.path;
    cloud::Cloud batch;
    cloud::Box box;
    std::uint64_t n = 0;
    while (true) {
      auto got = (*reader)->read(batch, 100000);
      ASSERT_TRUE(got.ok()) << f.path << ": " << got.status().to_string();
      if (*got == 0) break;
      for (std::size_t i = 0; i < batch.size(); ++i) box.add(batch.origin + batch.xyz[i].cast<double>());
      n += *got;
    }
    EXPECT_EQ(n, f.points) << f.path;
    const cloud::Box& hb = info.las->bounds;
    for (int a = 0; a < 3; ++a) {
      // Inside the header's box and within a centimetre of each face (lone-star.laz's
      // header is 2 mm loose in z; its COPC copy's header is 1 cm different again).
      EXPECT_GE(box.min[a], hb.min[a] - 1e-3) << f.path << " axis " << a;
      EXPECT_LE(box.max[a], hb.max[a] + 1e-3) << f.path << " axis " << a;
      EXPECT_NEAR(box.min[a], hb.min[a], 1e-2) << f.path << " axis " << a;
      EXPECT_NEAR(box.max[a], hb.max[a], 1e-2) << f.path << " axis " << a;
    }
  }
}

// lone-star.laz (format 1, point-wise) and lone-star.copc.laz (format 6, layered, variable
// chunks in octree order) hold the same scan: the same points, in another order.
TEST(Laz, LayeredCopcAndPointWiseCopiesOfOneScanHoldTheSamePoints) {
  SSCREG_REQUIRE_REAL_DATA();
  using Key = std::tuple<std::int64_t, std::int64_t, std::int64_t, unsigned, unsigned, unsigned, unsigned>;
  auto keys = [](const Records& r) {
    std::vector<Key> k;
    const bool ext = r.header.point_format >= 6;
    for (std::uint64_t i = 0; i < r.count; ++i) {
      const char* p = r.bytes.data() + i * r.record_length;
      std::int32_t q[3];
      std::uint16_t intensity;
      std::memcpy(q, p, 12);
      std::memcpy(&intensity, p + 12, 2);
      const auto b14 = static_cast<unsigned char>(p[14]);
      const unsigned rn = ext ? (b14 & 15u) : (b14 & 7u), nr = ext ? (b14 >> 4) : ((b14 >> 3) & 7u);
      const unsigned cls = ext ? static_cast<unsigned char>(p[16]) : (static_cast<unsigned char>(p[15]) & 31u);
      std::int64_t w[3];
      for (int a = 0; a < 3; ++a)  // both files use a 0.25 mm scale: compare in scale steps
        w[a] = std::llround((q[a] * r.header.scale[a] + r.header.offset[a]) / 0.00025);
      k.emplace_back(w[0], w[1], w[2], intensity, rn, nr, cls);
    }
    std::sort(k.begin(), k.end());
    return k;
  };
  const Records a = laz_records(test::real_data("unavco_lone_star/lone-star.laz"), temp_path("ls1.las"));
  const Records b = laz_records(test::real_data("unavco_lone_star/lone-star.copc.laz"), temp_path("ls2.las"));
  ASSERT_EQ(a.count, 518862u);
  ASSERT_EQ(b.count, 518862u);
  EXPECT_EQ(a.header.point_format, 1u);
  EXPECT_EQ(b.header.point_format, 6u);
  EXPECT_TRUE(keys(a) == keys(b));
}

// Our writer produces exactly the compressed stream LASzip wrote for the same records
// (chunks and chunk table), for point-wise format 3 and layered format 8 with NIR and
// extra bytes.
TEST(Laz, OurWriterReproducesTheLaszipStreams) {
  SSCREG_REQUIRE_REAL_DATA();
  for (auto [las, laz] : {std::pair{"pdal_las/simple.las", "pdal_las/simple.laz"},
                          std::pair{"pdal_autzen/autzen_trim.las", "pdal_autzen/autzen_trim.laz"}}) {
    const std::string ours = temp_path("ours.laz");
    ASSERT_TRUE(las::copy_records(test::real_data(las), ours, true).ok());
    EXPECT_TRUE(compressed_part(ours) == compressed_part(test::real_data(laz))) << las;
  }
  const std::string ign = test::real_data("ign_lidarhd/las_with_several_extra_byte_bloc.laz");
  const std::string plain = temp_path("ign.las"), again = temp_path("ign.laz");
  ASSERT_TRUE(las::copy_records(ign, plain, false).ok());
  ASSERT_TRUE(las::copy_records(plain, again, true).ok());
  EXPECT_TRUE(compressed_part(again) == compressed_part(ign));
}

TEST(Laz, EveryRealLasRoundTripsBitIdentically) {
  SSCREG_REQUIRE_REAL_DATA();
  for (const char* f : {"laspy_misc/file_with_both_wkt_and_geotiff_vlrs.las",
                        "mls_certainty3d/certainty3d-color-utm-feet-navd88.las", "mls_siteco/vegetation_1_3.las",
                        "pdal_autzen/autzen_trim.las", "pdal_autzen/autzen_trim_7.las", "pdal_las/4_6_crop.las",
                        "pdal_las/autzen-bmx-2010.las", "pdal_las/autzen-bmx-2023.las", "pdal_las/simple.las",
                        "pdal_las/test1_4.las", "pdal_las/warsaw_small.las"}) {
    const std::string laz = temp_path("rt.laz"), las = temp_path("rt.las");
    auto c = las::copy_records(test::real_data(f), laz, true);
    ASSERT_TRUE(c.ok()) << f << ": " << c.status().to_string();
    EXPECT_GT(c->bytes_in, 2 * c->bytes_out) << f << ": less than 2:1";
    const Records a = laz_records(laz, las);
    const Records b = las_records(test::real_data(f));
    EXPECT_EQ(a.count, b.count) << f;
    EXPECT_TRUE(a.bytes == b.bytes) << f;
    EXPECT_EQ(a.header.point_format, b.header.point_format) << f;
    EXPECT_EQ(a.header.scale, b.header.scale) << f;
    EXPECT_EQ(a.header.offset, b.header.offset) << f;
  }
}

// Synthetic records exercise what the real files do not: four scanner channels switching
// back and forth, return patterns, GPS time jumps and repeats, several chunks.
std::vector<std::uint8_t> synthetic(unsigned format, unsigned extra, std::size_t n, std::uint32_t seed) {
  const las::LasHeader probe = [&] {
    las::LasHeader h;
    h.point_format = static_cast<std::uint8_t>(format);
    return h;
  }();
  const std::size_t rl = probe.standard_record_length() + extra;
  std::vector<std::uint8_t> out(n * rl);
  std::mt19937 rng(seed);
  std::int32_t x = 500000000, y = -20000000, z = 1000;
  double t = 302400.0;
  for (std::size_t i = 0; i < n; ++i) {
    std::uint8_t* r = out.data() + i * rl;
    x += static_cast<std::int32_t>(rng() % 200) - 50;
    y += static_cast<std::int32_t>(rng() % 100) - 50;
    z += static_cast<std::int32_t>(rng() % 21) - 10;
    if (rng() % 500 == 0) x += 40000000;  // a jump
    std::memcpy(r, &x, 4);
    std::memcpy(r + 4, &y, 4);
    std::memcpy(r + 8, &z, 4);
    const auto intensity = static_cast<std::uint16_t>(rng() % 3 == 0 ? 700 : rng() % 65536);
    std::memcpy(r + 12, &intensity, 2);
    const unsigned returns = 1 + rng() % 4, ret = 1 + rng() % returns;
    if (rng() % 3 != 0) t += (rng() % 10 == 0) ? 1e5 : 1e-5 * (1 + rng() % 3);  // steps, jumps, repeats
    if (rng() % 97 == 0) t = 302400.0 + (rng() % 1000);                            // back to an old sequence
    if (format >= 6) {
      const unsigned channel = (i / 37 + (rng() % 5 == 0 ? 1 : 0)) % 4;
      r[14] = static_cast<std::uint8_t>(ret | (returns << 4));
      r[15] = static_cast<std::uint8_t>((rng() % 16) * (rng() % 8 == 0) | (channel << 4) | ((i / 100 % 2) << 6));
      r[16] = static_cast<std::uint8_t>(rng() % 4 == 0 ? rng() % 256 : 2);
      r[17] = static_cast<std::uint8_t>(rng() % 10 == 0 ? rng() : 0);
      const auto angle = static_cast<std::int16_t>(static_cast<int>(rng() % 30000) - 15000);
      std::memcpy(r + 18, &angle, 2);
      const auto source = static_cast<std::uint16_t>(i / 500);
      std::memcpy(r + 20, &source, 2);
      std::memcpy(r + 22, &t, 8);
    } else {
      r[14] = static_cast<std::uint8_t>(ret | (returns << 3) | ((i / 100 % 2) << 6));
      r[15] = static_cast<std::uint8_t>(rng() % 4 == 0 ? rng() % 32 : 2);
      r[16] = static_cast<std::uint8_t>(static_cast<int>(rng() % 60) - 30);
      r[17] = static_cast<std::uint8_t>(rng() % 10 == 0 ? rng() : 0);
      const auto source = static_cast<std::uint16_t>(i / 500);
      std::memcpy(r + 18, &source, 2);
      if (format == 1 || format == 3) std::memcpy(r + 20, &t, 8);
    }
    const int rgb_at = format == 2 ? 20 : format == 3 ? 28 : format >= 7 ? 30 : -1;
    if (rgb_at >= 0) {
      const bool grey = rng() % 3 == 0;
      const auto v = static_cast<std::uint16_t>(rng() % 65536);
      for (int k = 0; k < 3; ++k) {
        const auto c = grey ? v : static_cast<std::uint16_t>(rng() % 65536);
        std::memcpy(r + rgb_at + 2 * k, &c, 2);
      }
      if (format == 8) {
        const auto nir = static_cast<std::uint16_t>(rng() % 4096);
        std::memcpy(r + 36, &nir, 2);
      }
    }
    for (unsigned e = 0; e < extra; ++e) r[rl - extra + e] = static_cast<std::uint8_t>(e == 0 ? i : rng() % 3);
  }
  return out;
}

TEST(Laz, EveryWritableLayoutRoundTripsThroughTheChunkCodec) {
  for (unsigned format : {0u, 1u, 2u, 3u, 6u, 7u, 8u}) {
    for (unsigned extra : {0u, 3u}) {
      const laz::LazVlr vlr = laz::vlr_for(format, extra);
      laz::ChunkCodec codec(vlr);
      for (std::size_t n : {std::size_t{1}, std::size_t{2}, std::size_t{5000}}) {
        const auto in = synthetic(format, extra, n, static_cast<std::uint32_t>(format * 100 + extra + n));
        ASSERT_EQ(in.size(), n * codec.record_length());
        std::vector<std::uint8_t> chunk;
        codec.encode(in.data(), n, chunk);
        if (n == 5000) {
          EXPECT_LT(chunk.size(), in.size()) << "format " << format;
        }
        std::vector<std::uint8_t> out(in.size());
        laz::ChunkCodec decoder(vlr);  // a fresh codec: nothing carried over from encoding
        const Status s = decoder.decode(chunk, n, out.data());
        ASSERT_TRUE(s.ok()) << "format " << format << " extra " << extra << " n " << n << ": " << s.to_string();
        std::size_t bad = n;
        for (std::size_t i = 0; i < n && bad == n; ++i)
          if (std::memcmp(in.data() + i * codec.record_length(), out.data() + i * codec.record_length(),
                          codec.record_length()) != 0)
            bad = i;
        EXPECT_EQ(bad, n) << "format " << format << " extra " << extra << ": first different point";
        // The same codec decodes a second chunk after the first (models reset per chunk).
        std::vector<std::uint8_t> again(in.size());
        ASSERT_TRUE(decoder.decode(chunk, n, again.data()).ok());
        EXPECT_TRUE(again == out);
      }
    }
  }
}

TEST(Laz, ManyChunksThroughTheFileWriterAndReader) {
  // 130,000 points = 3 chunks of 50,000 (the last partial), format 7 and format 1.
  for (unsigned format : {1u, 7u}) {
    const auto recs = synthetic(format, 0, 130000, 7 + format);
    las::LasHeader h;
    h.version_minor = format >= 6 ? 4 : 2;
    h.point_format = static_cast<std::uint8_t>(format);
    h.record_length = h.standard_record_length();
    h.scale = Eigen::Vector3d::Constant(0.001);
    h.point_count = recs.size() / h.record_length;
    h.legacy_point_count = static_cast<std::uint32_t>(h.point_count);
    const std::string las = temp_path("many.las"), laz = temp_path("many.laz"), back = temp_path("back.las");
    {
      std::vector<std::byte> file = las::serialize_header(h);
      const auto* p = reinterpret_cast<const std::byte*>(recs.data());
      file.insert(file.end(), p, p + recs.size());
      test::write_file(las, std::string(reinterpret_cast<const char*>(file.data()), file.size()));
    }
    auto c = las::copy_records(las, laz, true);
    ASSERT_TRUE(c.ok()) << c.status().to_string();
    auto reader = open_reader(laz);
    ASSERT_TRUE(reader.ok()) << reader.status().to_string();
    EXPECT_NE((*reader)->info().format_detail.find("3 chunks"), std::string::npos) << (*reader)->info().format_detail;
    const Records a = laz_records(laz, back);
    EXPECT_EQ(a.count, 130000u);
    EXPECT_TRUE(a.bytes == std::string(reinterpret_cast<const char*>(recs.data()), recs.size())) << format;
  }
}

TEST(Laz, WriteCloudToLazReadsBackTheSamePoints) {
  SSCREG_REQUIRE_REAL_DATA();
  auto a = read_cloud(test::real_data("pdal_autzen/autzen_trim_7.las"));
  ASSERT_TRUE(a.ok());
  const std::string laz = temp_path("cloud.laz");
  ASSERT_TRUE(write_cloud(laz, *a).ok());
  auto b = read_cloud(laz);
  ASSERT_TRUE(b.ok()) << b.status().to_string();
  ASSERT_EQ(a->size(), b->size());
  for (std::size_t i = 0; i < a->size(); i += 997) {
    EXPECT_LT(((a->origin + a->xyz[i].cast<double>()) - (b->origin + b->xyz[i].cast<double>())).norm(), 1e-3);
    EXPECT_EQ(a->rgb[i], b->rgb[i]);
    EXPECT_EQ(a->gps_time[i], b->gps_time[i]);
  }
}

// Damaged files: a clear error naming the file, the chunk and where it lies; never a crash.
class DamagedLaz : public ::testing::Test {
 protected:
  static std::string read_all(std::unique_ptr<ByteSource> src, std::uint64_t* points = nullptr) {
    auto r = open_reader(std::move(src));
    if (!r.ok()) return r.status().to_string();
    cloud::Cloud batch;
    std::uint64_t n = 0;
    while (true) {
      auto got = (*r)->read(batch, 65536);
      if (!got.ok()) return got.status().to_string();
      if (*got == 0) break;
      n += *got;
    }
    if (points) *points = n;
    return "";
  }
  static std::unique_ptr<ByteSource> bytes(const std::string& s, const char* name) {
    return memory_source(std::vector<std::byte>(reinterpret_cast<const std::byte*>(s.data()),
                                                reinterpret_cast<const std::byte*>(s.data()) + s.size()),
                         name);
  }
};

TEST_F(DamagedLaz, TruncatedFileNamesTheMissingChunkTable) {
  SSCREG_REQUIRE_REAL_DATA();
  const std::string file = test::read_file(test::real_data("pdal_autzen/autzen_trim.laz"));
  const std::string err = read_all(bytes(file.substr(0, file.size() / 2), "half.laz"));
  EXPECT_NE(err.find("half.laz"), std::string::npos) << err;
  EXPECT_NE(err.find("chunk table"), std::string::npos) << err;
  EXPECT_NE(err.find("truncated"), std::string::npos) << err;
}

TEST_F(DamagedLaz, InflatedLayerSizeNamesTheChunkAndItsOffset) {
  SSCREG_REQUIRE_REAL_DATA();
  std::string file = test::read_file(test::real_data("ign_lidarhd/append-bug.laz"));
  std::uint32_t off;
  std::memcpy(&off, file.data() + 96, 4);
  // Chunk 0 starts after the 8-byte table offset: raw point (41 bytes), count, then sizes.
  const std::size_t xy_size_at = off + 8 + 41 + 4;
  const std::uint32_t huge = 0x7FFFFFF0u;
  std::memcpy(file.data() + xy_size_at, &huge, 4);
  const std::string err = read_all(bytes(file, "inflated.laz"));
  EXPECT_NE(err.find("inflated.laz: LAZ chunk 0 of 1"), std::string::npos) << err;
  EXPECT_NE(err.find(fmt::format("byte offset {}", off + 8)), std::string::npos) << err;
  EXPECT_NE(err.find("layers declare"), std::string::npos) << err;
}

TEST_F(DamagedLaz, CorruptChunkTableAndUnsupportedItemsAreRefused) {
  SSCREG_REQUIRE_REAL_DATA();
  const std::string good = test::read_file(test::real_data("pdal_las/simple.laz"));
  std::uint32_t off;
  std::memcpy(&off, good.data() + 96, 4);
  {
    std::string f = good;
    const std::int64_t bad = static_cast<std::int64_t>(f.size()) + 100;
    std::memcpy(f.data() + off, &bad, 8);
    const std::string err = read_all(bytes(f, "far.laz"));
    EXPECT_NE(err.find("outside the file"), std::string::npos) << err;
  }
  {
    std::string f = good;
    const std::uint32_t version = 7;
    std::int64_t table;
    std::memcpy(&table, f.data() + off, 8);
    std::memcpy(f.data() + table, &version, 4);
    const std::string err = read_all(bytes(f, "version.laz"));
    EXPECT_NE(err.find("chunk table version 7"), std::string::npos) << err;
  }
  {
    // Item version 1 (LASzip 1.x): find the laszip VLR's first item and change its version.
    std::string f = good;
    const std::size_t at = f.find("laszip encoded");
    ASSERT_NE(at, std::string::npos);
    const std::size_t payload = at - 2 + 54;  // VLR header: reserved(2) user(16) id(2) len(2) desc(32)
    const std::uint16_t v1 = 1;
    std::memcpy(f.data() + payload + 34 + 4, &v1, 2);
    const std::string err = read_all(bytes(f, "v1.laz"));
    EXPECT_NE(err.find("POINT10"), std::string::npos) << err;
    EXPECT_NE(err.find("version 1"), std::string::npos) << err;
  }
}

TEST_F(DamagedLaz, AChunkClaimingAbsurdlyManyPointsIsRefusedBeforeAnyAllocation) {
  // Found by the fuzzer (an out-of-memory): 75 bytes of chunk claiming 1.4 billion points.
  const std::string f = test::read_file(std::string(SSCREG_FUZZ_CORPUS_DIR) + "/regressions/laz-huge-chunk-claim");
  const std::string err = read_all(bytes(f, "claim.laz"));
  EXPECT_NE(err.find("claim.laz: chunk 0 of 1 declares 1426063620 points in 75 bytes"), std::string::npos) << err;
}

TEST_F(DamagedLaz, FlippedBytesNeverCrashAndMostlyError) {
  SSCREG_REQUIRE_REAL_DATA();
  const std::string good = test::read_file(test::real_data("pdal_las/simple.laz"));
  std::uint32_t off;
  std::memcpy(&off, good.data() + 96, 4);
  std::mt19937 rng(3);
  int errors = 0;
  for (int trial = 0; trial < 200; ++trial) {
    std::string f = good;
    for (int k = 0; k < 4; ++k) f[off + 8 + rng() % (f.size() - off - 8)] ^= static_cast<char>(1 + rng() % 255);
    std::uint64_t n = 0;
    const std::string err = read_all(bytes(f, "flipped.laz"), &n);
    if (!err.empty()) ++errors;
    else EXPECT_EQ(n, 1065u);  // decoded (to other values): all points still there
  }
  RecordProperty("errors", errors);
  SUCCEED() << errors << " of 200 damaged files were refused";
}

TEST(Laz, CodecFuzzSeedsReplayClean) {
  std::size_t n = 0;
  const fs::path dir = fs::path(SSCREG_FUZZ_CORPUS_DIR) / "laz";
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string b = test::read_file(e.path().string());
    sscreg_fuzz_laz(reinterpret_cast<const std::uint8_t*>(b.data()), b.size());
    ++n;
  }
  EXPECT_GT(n, 10u);
}

TEST(Laz, RangeCoderRoundTripsRawBitsSymbolsAndIntegers) {
  std::vector<std::uint8_t> bytes;
  laz::Encoder e(&bytes);
  laz::SymbolModel m(300);
  laz::BitModel bit;
  laz::IntCodec ic(16, 3);
  std::mt19937 rng(11);
  std::vector<std::uint32_t> values;
  for (int i = 0; i < 20000; ++i) {
    const std::uint32_t s = rng() % 300, b = rng() % 7 == 0, raw = rng(), v = rng() % 65536;
    values.insert(values.end(), {s, b, raw, v});
    e.encode_symbol(m, s);
    e.encode_bit(bit, b);
    e.write_bits(32, raw);
    ic.encode(e, 1000, static_cast<std::int32_t>(v), i % 3);
  }
  e.done();
  laz::Decoder d(bytes.data(), bytes.size());
  laz::SymbolModel m2(300);
  laz::BitModel bit2;
  laz::IntCodec ic2(16, 3);
  for (int i = 0; i < 20000; ++i) {
    ASSERT_EQ(d.decode_symbol(m2), values[4 * i]);
    ASSERT_EQ(d.decode_bit(bit2), values[4 * i + 1]);
    ASSERT_EQ(d.read_bits(32), values[4 * i + 2]);
    ASSERT_EQ(static_cast<std::uint32_t>(ic2.decode(d, 1000, i % 3)), values[4 * i + 3]);
  }
  EXPECT_FALSE(d.overrun());
  EXPECT_FALSE(d.corrupt());
}

}  // namespace
}  // namespace sscreg::io
