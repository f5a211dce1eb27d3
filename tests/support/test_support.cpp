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

}  // namespace sscreg::test
