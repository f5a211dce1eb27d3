// libFuzzer's entry point for the LAS target (built with -DSSCREG_BUILD_FUZZ=ON and clang).
#include <cstddef>
#include <cstdint>

extern "C" int sscreg_fuzz_las(const std::uint8_t* data, std::size_t size);

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) { return sscreg_fuzz_las(data, size); }
