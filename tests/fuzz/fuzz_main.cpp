// libFuzzer's entry point (built with -DSSCREG_BUILD_FUZZ=ON and clang): the LAS/LAZ file
// target, or the LAZ chunk codec target when built with SSCREG_FUZZ_LAZ_CODEC.
#include <cstddef>
#include <cstdint>

extern "C" int sscreg_fuzz_las(const std::uint8_t* data, std::size_t size);
extern "C" int sscreg_fuzz_laz(const std::uint8_t* data, std::size_t size);

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
#ifdef SSCREG_FUZZ_LAZ_CODEC
  return sscreg_fuzz_laz(data, size);
#else
  return sscreg_fuzz_las(data, size);
#endif
}
