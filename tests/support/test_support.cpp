#include "tests/support/test_support.hpp"

#include <unistd.h>

#include <atomic>
#include <fstream>
#include <sstream>

namespace sscreg::test {

std::string real_data(const std::string& relative) { return std::string(SSCREG_REAL_DATA_DIR) + "/" + relative; }

bool have_real_data() { return std::filesystem::is_directory(SSCREG_REAL_DATA_DIR); }

TempDir::TempDir() {
  static std::atomic<int> counter{0};
  dir_ = std::filesystem::temp_directory_path() /
         ("sscreg-test-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
  std::filesystem::remove_all(dir_);
  std::filesystem::create_directories(dir_);
}

TempDir::~TempDir() {
  std::error_code ec;
  std::filesystem::remove_all(dir_, ec);
}

void write_file(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

std::string read_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

io::WriteOptions las_options(io::las::LasHeader layout) {
  io::WriteOptions o;
  o.format = io::Format::kLas;
  o.las = std::move(layout);
  return o;
}

std::array<cloud::Cloud, 2> split_cloud(const cloud::Cloud& whole, const std::function<int(std::size_t)>& part_of) {
  std::array<cloud::Cloud, 2> part;
  for (auto& p : part) {
    p.origin = whole.origin;
    p.extra_bytes_per_point = whole.extra_bytes_per_point;
    p.scalar_names = whole.scalar_names;
    p.resize(0, whole.attrs);
  }
  for (std::size_t i = 0; i < whole.size(); ++i) part[static_cast<std::size_t>(part_of(i))].push_back_from(whole, i);
  return part;
}

io::las::Vlr geotiff_keys(std::initializer_list<std::pair<std::uint16_t, std::uint16_t>> keys) {
  std::vector<std::uint16_t> v = {1, 1, 0, static_cast<std::uint16_t>(keys.size())};
  for (const auto& [id, value] : keys) v.insert(v.end(), {id, 0, 1, value});
  io::las::Vlr vlr;
  vlr.user_id = "LASF_Projection";
  vlr.record_id = 34735;
  vlr.data.resize(v.size() * 2);
  for (std::size_t i = 0; i < v.size(); ++i) {  // little-endian
    vlr.data[2 * i] = static_cast<std::byte>(v[i] & 0xff);
    vlr.data[2 * i + 1] = static_cast<std::byte>(v[i] >> 8);
  }
  return vlr;
}

}  // namespace sscreg::test
