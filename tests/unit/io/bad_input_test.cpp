// Bad input: every case gets a specific error naming the file, the byte offset or line, and
// what was expected; nothing crashes.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstring>

#include "core/io/info.hpp"
#include "core/io/las_header.hpp"
#include "core/io/point_io.hpp"
#include "core/io/trajectory.hpp"
#include "tests/support/test_support.hpp"

namespace sscreg::io {
namespace {

using ::testing::HasSubstr;

// A valid small LAS 1.2 format 1 file, as bytes.
std::string valid_las(std::size_t points = 10) {
  test::TempDir tmp;
  cloud::Cloud c;
  c.origin = {691000.0, 5334000.0, 500.0};
  c.resize(points, cloud::kGpsTime);
  for (std::size_t i = 0; i < points; ++i) {
    c.xyz[i] = Eigen::Vector3f(static_cast<float>(i), 1.0f, 2.0f);
    c.gps_time[i] = static_cast<double>(i);
  }
  EXPECT_TRUE(write_cloud(tmp.path("v.las"), c).ok());
  return test::read_file(tmp.path("v.las"));
}

Status open_status(const std::string& path) {
  auto r = open_reader(path);
  if (!r.ok()) return r.status();
  cloud::Cloud c;
  while (true) {
    auto n = (*r)->read(c, 1000);
    if (!n.ok()) return n.status();
    if (*n == 0) return {};
  }
}

void expect_error(const std::string& path, const std::string& bytes, std::initializer_list<const char*> fragments) {
  test::write_file(path, bytes);
  const Status s = open_status(path);
  ASSERT_FALSE(s.ok()) << "accepted " << path;
  EXPECT_THAT(s.message(), HasSubstr(path));
  for (const char* f : fragments) EXPECT_THAT(s.message(), HasSubstr(f));
}

template <typename T>
void poke(std::string& b, std::size_t offset, T v) {
  std::memcpy(b.data() + offset, &v, sizeof(T));
}

TEST(BadLas, EmptyFile) {
  test::TempDir tmp;
  expect_error(tmp.path("empty.las"), "", {"empty file"});
}

TEST(BadLas, WrongSignature) {
  test::TempDir tmp;
  std::string b = valid_las();
  b[0] = 'X';
  expect_error(tmp.path("sig.las"), b, {"byte offset 0", "LASF", "XASF"});
}

TEST(BadLas, TruncatedHeader) {
  test::TempDir tmp;
  expect_error(tmp.path("short.las"), valid_las().substr(0, 100), {"truncated LAS header", "100 bytes", "227"});
}

TEST(BadLas, TruncatedPointData) {
  test::TempDir tmp;
  const std::string b = valid_las(10);
  expect_error(tmp.path("cut.las"), b.substr(0, b.size() - 5), {"declares 10 points", "9 complete points", "truncated"});
}

TEST(BadLas, PointCountLargerThanFile) {
  test::TempDir tmp;
  std::string b = valid_las(10);
  poke<std::uint32_t>(b, 107, 1000000);
  expect_error(tmp.path("count.las"), b, {"declares 1000000 points", "byte offset 227", "wrong point count"});
}

TEST(BadLas, WrongPointRecordLength) {
  test::TempDir tmp;
  std::string b = valid_las();
  poke<std::uint16_t>(b, 105, 20);  // format 1 needs 28
  expect_error(tmp.path("rl.las"), b, {"byte offset 105", "record length 20", "28 bytes point format 1"});
}

TEST(BadLas, UnknownPointFormat) {
  test::TempDir tmp;
  std::string b = valid_las();
  b[104] = static_cast<char>(13);
  expect_error(tmp.path("pf.las"), b, {"byte offset 104", "unknown point data format 13", "0 to 10"});
}

TEST(BadLas, UnsupportedVersionAndBadOffsets) {
  test::TempDir tmp;
  std::string v = valid_las();
  v[25] = 7;
  expect_error(tmp.path("ver.las"), v, {"byte offset 24", "1.7", "1.0 to 1.4"});
  std::string o = valid_las();
  poke<std::uint32_t>(o, 96, 100);
  expect_error(tmp.path("off.las"), o, {"byte offset 96", "inside the 227-byte header"});
  std::string s = valid_las();
  poke<double>(s, 131, 0.0);
  expect_error(tmp.path("scale.las"), s, {"byte offset 131", "scale factor"});
}

TEST(BadLas, VlrRunningPastThePointData) {
  test::TempDir tmp;
  std::string b = valid_las();
  poke<std::uint32_t>(b, 100, 1);  // claims a VLR that is not there
  expect_error(tmp.path("vlr.las"), b, {"VLR #0", "byte offset 227", "point data offset"});
}

TEST(BadInput, DirectoryAndMissingFile) {
  test::TempDir tmp;
  const Status dir = open_status(tmp.dir().string());
  EXPECT_EQ(dir.code(), Code::kInvalidArgument);
  EXPECT_THAT(dir.message(), HasSubstr("is a directory"));
  const Status missing = open_status(tmp.path("nope.las"));
  EXPECT_EQ(missing.code(), Code::kNotFound);
  EXPECT_THAT(missing.message(), HasSubstr("nope.las"));
  auto info = file_info(tmp.dir().string());
  EXPECT_FALSE(info.ok());
}

TEST(BadText, NanInfAndGarbage) {
  test::TempDir tmp;
  expect_error(tmp.path("nan.xyz"), "1 2 3\n4 nan 6\n", {"line 2", "column 2", "not finite"});
  expect_error(tmp.path("inf.csv"), "x,y,z\n1,2,3\n1,2,inf\n", {"line 3", "column 3 ('z')", "not finite"});
  expect_error(tmp.path("word.txt"), "1 2 3\n1 two 3\n", {"line 2", "expected a number", "'two'"});
  expect_error(tmp.path("short.xyz"), "1 2 3\n1 2\n", {"line 2", "expected 3 columns, found 2"});
  expect_error(tmp.path("empty.xyz"), "", {"empty file"});
  expect_error(tmp.path("comments.xyz"), "# nothing\n\n", {"no data lines"});
  expect_error(tmp.path("noxyz.csv"), "a,b,c\n1,2,3\n", {"line 1", "do not include x, y and z", "--columns"});
}

TEST(BadPly, HeaderAndBodyErrors) {
  test::TempDir tmp;
  const std::string head = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
  expect_error(tmp.path("trunc.ply"), head + std::string(20, '\0'), {"3 vertices of 12 bytes", "truncated"});
  expect_error(tmp.path("noend.ply"), "ply\nformat ascii 1.0\nelement vertex 1\n", {"no 'end_header'"});
  expect_error(tmp.path("fmt.ply"), "ply\nformat binary_middle_endian 1.0\nend_header\n", {"line 2", "unknown PLY format"});
  expect_error(tmp.path("type.ply"), "ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n",
               {"line 4", "unknown property type"});
  expect_error(tmp.path("nan.ply"),
               "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n1 nan 3\n",
               {"line 9", "'y'", "not a finite number"});
  expect_error(tmp.path("noxyz.ply"), "ply\nformat ascii 1.0\nelement vertex 1\nproperty float a\nend_header\n1\n",
               {"lacks x, y and z"});
  // Counts beyond any integer type (the fuzzer found these as float-to-integer overflows).
  expect_error(tmp.path("huge.ply"), "ply\nformat ascii 1.0\nelement vertex 1.7e20\nproperty float x\nend_header\n",
               {"line 3", "non-negative integer count"});
  expect_error(tmp.path("huge2.ply"), "ply\nformat ascii 1.0\nelement vertex 99999999999999999999999\nend_header\n",
               {"line 3"});
  // Wrong magic with a .ply name.
  expect_error(tmp.path("magic.ply"), "plx\nformat ascii 1.0\n", {"byte offset 0", "'ply'"});
}

TEST(BadPcd, HeaderAndBodyErrors) {
  test::TempDir tmp;
  const std::string head = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 4\nHEIGHT 1\nPOINTS 4\n";
  expect_error(tmp.path("trunc.pcd"), head + "DATA binary\n" + std::string(30, '\0'), {"4 points of 12 bytes", "truncated"});
  expect_error(tmp.path("ascii.pcd"), head + "DATA ascii\n1 2 3\n1 2 x\n", {"line 11", "field 'z'", "'x'"});
  expect_error(tmp.path("short.pcd"), head + "DATA ascii\n1 2 3\n", {"declares 4 points, found 1"});
  expect_error(tmp.path("size.pcd"), "VERSION 0.7\nFIELDS x y z\nSIZE 4 4\nTYPE F F F\nWIDTH 1\nDATA ascii\n1 2 3\n",
               {"FIELDS has 3 entries but SIZE has 2"});
  expect_error(tmp.path("lzf.pcd"), head + "DATA binary_compressed\n" + std::string("\x05\x00\x00\x00\x30\x00\x00\x00\xff\xff\xff\xff\xff", 13),
               {"LZF", "byte offset"});
  expect_error(tmp.path("nodata.pcd"), "VERSION 0.7\nFIELDS x y z\n", {"no DATA line"});
  expect_error(tmp.path("hugesize.pcd"), "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4.2e95\n", {"line 3", "SIZE value '4.2e95'"});
  expect_error(tmp.path("hugecount.pcd"), "VERSION 0.7\nFIELDS x\nSIZE 4\nTYPE F\nCOUNT 1099511627777\n", {"below 2^40"});
}

TEST(BadTrajectory, CsvAndSbet) {
  test::TempDir tmp;
  test::write_file(tmp.path("t.csv"), "time,x,y,z\n1,2,3,4\n0.5,2,3,4\n");
  auto back = read_trajectory_csv(tmp.path("t.csv"));
  ASSERT_FALSE(back.ok());
  EXPECT_THAT(back.status().message(), HasSubstr("line 3"));
  EXPECT_THAT(back.status().message(), HasSubstr("does not increase"));
  test::write_file(tmp.path("n.csv"), "1,2,3,nan\n");
  EXPECT_THAT(read_trajectory_csv(tmp.path("n.csv")).status().message(), HasSubstr("not a finite number"));
  test::write_file(tmp.path("cols.csv"), "1,2,3\n");
  EXPECT_THAT(read_trajectory_csv(tmp.path("cols.csv")).status().message(), HasSubstr("expected 4"));
  test::write_file(tmp.path("s.sbet"), std::string(17 * 8 + 5, '\0'));
  auto sb = read_sbet(tmp.path("s.sbet"));
  ASSERT_FALSE(sb.ok());
  EXPECT_THAT(sb.status().message(), HasSubstr("not a multiple of the 136-byte record"));
}

}  // namespace
}  // namespace sscreg::io
