// Replays the fuzz corpus (seed inputs and every crash the fuzzer found, kept as
// regression inputs) through the same entry the libFuzzer build uses.
#include <gtest/gtest.h>

#include <filesystem>

#include "core/io/point_io.hpp"
#include "tests/support/test_support.hpp"

extern "C" int sscreg_fuzz_las(const std::uint8_t* data, std::size_t size);

namespace {

TEST(FuzzReplay, CorpusAndRegressionsRunClean) {
  std::size_t files = 0;
  for (const char* sub : {"las", "regressions"}) {
    const std::filesystem::path dir = std::filesystem::path(SSCREG_FUZZ_CORPUS_DIR) / sub;
    if (!std::filesystem::is_directory(dir)) continue;
    for (const auto& e : std::filesystem::directory_iterator(dir)) {
      const std::string bytes = sscreg::test::read_file(e.path().string());
      sscreg_fuzz_las(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
      ++files;
    }
  }
  EXPECT_GT(files, 5u) << "the corpus is missing";
}

TEST(FuzzReplay, EveryTruncationOfARealFileIsRejected) {
  SSCREG_REQUIRE_REAL_DATA();
  const std::string bytes = sscreg::test::read_file(sscreg::test::real_data("pdal_las/simple.las"));
  std::size_t rejected = 0, tried = 0;
  for (std::size_t cut = 0; cut < bytes.size(); cut += 97, ++tried) {
    sscreg_fuzz_las(reinterpret_cast<const std::uint8_t*>(bytes.data()), cut);
    std::vector<std::byte> part(reinterpret_cast<const std::byte*>(bytes.data()),
                                reinterpret_cast<const std::byte*>(bytes.data()) + cut);
    auto r = sscreg::io::open_reader(sscreg::io::memory_source(std::move(part), "cut.las"));
    if (!r.ok()) ++rejected;
  }
  EXPECT_EQ(rejected, tried) << "a truncated file was accepted";
  auto whole = sscreg::io::open_reader(sscreg::test::real_data("pdal_las/simple.las"));
  EXPECT_TRUE(whole.ok());
}

}  // namespace
