#pragma once
/// \file Small arithmetic the LAZ items share: two's-complement wrapping (the format relies
/// on it, C++ signed overflow does not), the k-bit context, the multiplier rounding, and
/// little-endian field access in raw records. Internal to core/io/laz.

#include <cstdint>
#include <cstring>

namespace sscreg::io::laz {

inline std::int32_t wrap_add(std::int32_t a, std::int32_t b) {
  return static_cast<std::int32_t>(static_cast<std::uint32_t>(a) + static_cast<std::uint32_t>(b));
}
inline std::int32_t wrap_sub(std::int32_t a, std::int32_t b) {
  return static_cast<std::int32_t>(static_cast<std::uint32_t>(a) - static_cast<std::uint32_t>(b));
}
inline std::int32_t wrap_mul(std::int32_t a, std::int32_t b) {
  return static_cast<std::int32_t>(static_cast<std::uint32_t>(a) * static_cast<std::uint32_t>(b));
}
/// Context from the k of the previous coordinate: even values below a cap.
inline std::uint32_t k_context(std::uint32_t k, std::uint32_t cap) { return k < cap ? (k & ~1u) : cap; }
/// Rounds the multiplier of two time differences; ratios beyond the int range (a tiny
/// previous difference) saturate, which the coder then treats as an extreme multiplier.
inline std::int32_t quantize(float f) {
  if (!(f > -2147483520.0f)) return INT32_MIN;
  if (!(f < 2147483520.0f)) return INT32_MAX;
  return f >= 0 ? static_cast<std::int32_t>(f + 0.5f) : static_cast<std::int32_t>(f - 0.5f);
}
template <typename T, typename B>
T get(const B* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}
template <typename T>
void put(std::uint8_t* p, T v) {
  std::memcpy(p, &v, sizeof(T));
}

}  // namespace sscreg::io::laz
