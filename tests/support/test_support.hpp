#pragma once
/// \file Helpers shared by the tests: data locations and scratch directories.

#include <array>
#include <filesystem>
#include <functional>
#include <initializer_list>
#include <utility>
#include <string>

#include <gtest/gtest.h>

#include "core/base/status.hpp"
#include "core/cloud/cloud.hpp"
#include "core/io/point_io.hpp"

namespace sscreg::test {

/// Path of a file under the real data directory (../shared/data/real).
std::string real_data(const std::string& relative);
/// True when the real data directory is present.
bool have_real_data();
/// A fresh scratch directory, removed when the object goes out of scope.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  const std::filesystem::path& dir() const { return dir_; }

 private:
  std::filesystem::path dir_;
};

/// Writes bytes to a file.
void write_file(const std::string& path, const std::string& bytes);
std::string read_file(const std::string& path);

/// `whole` as a delivery in two files: two clouds of its layout, point i in part_of(i) (0 or 1),
/// in order.
std::array<cloud::Cloud, 2> split_cloud(const cloud::Cloud& whole, const std::function<int(std::size_t)>& part_of);

/// Write options for LAS output with exactly `layout`.
io::WriteOptions las_options(io::las::LasHeader layout);

/// A GeoTIFF key directory VLR (LASF_Projection 34735) holding `keys` (id, value) as codes, e.g.
/// {{3072, 32633}}: ProjectedCSTypeGeoKey WGS 84 / UTM zone 33N.
io::las::Vlr geotiff_keys(std::initializer_list<std::pair<std::uint16_t, std::uint16_t>> keys);

}  // namespace sscreg::test

/// Skips the test when the real scans are not beside the repository.
#define SSCREG_REQUIRE_REAL_DATA()                                                        \
  do {                                                                                   \
    if (!::sscreg::test::have_real_data()) GTEST_SKIP() << "real data not found at " SSCREG_REAL_DATA_DIR; \
  } while (false)

#define ASSERT_OK(expr)                                        \
  do {                                                         \
    const ::sscreg::Status s_ = (expr);                        \
    ASSERT_TRUE(s_.ok()) << s_.to_string();                    \
  } while (false)
