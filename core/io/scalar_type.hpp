#pragma once
/// \file Binary scalar types shared by the PLY and PCD codecs.

#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string_view>

namespace sscreg::io {

enum class ScalarType : std::uint8_t { kInvalid, kI8, kU8, kI16, kU16, kI32, kU32, kI64, kU64, kF32, kF64 };

inline std::size_t scalar_size(ScalarType t) {
  switch (t) {
    case ScalarType::kI8: case ScalarType::kU8: return 1;
    case ScalarType::kI16: case ScalarType::kU16: return 2;
    case ScalarType::kI32: case ScalarType::kU32: case ScalarType::kF32: return 4;
    case ScalarType::kI64: case ScalarType::kU64: case ScalarType::kF64: return 8;
    case ScalarType::kInvalid: break;
  }
  return 0;
}

inline bool is_float(ScalarType t) { return t == ScalarType::kF32 || t == ScalarType::kF64; }

template <typename T>
inline T load_swapped(const std::byte* p, bool swap) {
  unsigned char b[sizeof(T)];
  std::memcpy(b, p, sizeof(T));
  if (swap)
    for (std::size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(b[i], b[sizeof(T) - 1 - i]);
  T v;
  std::memcpy(&v, b, sizeof(T));
  return v;
}

/// Reads one value of type t at p (byte-swapped when `swap`).
inline double load_scalar(const std::byte* p, ScalarType t, bool swap = false) {
  switch (t) {
    case ScalarType::kI8: return static_cast<std::int8_t>(p[0]);
    case ScalarType::kU8: return static_cast<std::uint8_t>(p[0]);
    case ScalarType::kI16: return load_swapped<std::int16_t>(p, swap);
    case ScalarType::kU16: return load_swapped<std::uint16_t>(p, swap);
    case ScalarType::kI32: return load_swapped<std::int32_t>(p, swap);
    case ScalarType::kU32: return load_swapped<std::uint32_t>(p, swap);
    case ScalarType::kI64: return static_cast<double>(load_swapped<std::int64_t>(p, swap));
    case ScalarType::kU64: return static_cast<double>(load_swapped<std::uint64_t>(p, swap));
    case ScalarType::kF32: return load_swapped<float>(p, swap);
    case ScalarType::kF64: return load_swapped<double>(p, swap);
    case ScalarType::kInvalid: break;
  }
  return 0.0;
}

/// Writes v as type t (little endian) at p.
inline void store_scalar(std::byte* p, ScalarType t, double v) {
  auto put = [p](auto x) { std::memcpy(p, &x, sizeof(x)); };
  switch (t) {
    case ScalarType::kI8: put(static_cast<std::int8_t>(v)); break;
    case ScalarType::kU8: put(static_cast<std::uint8_t>(v)); break;
    case ScalarType::kI16: put(static_cast<std::int16_t>(v)); break;
    case ScalarType::kU16: put(static_cast<std::uint16_t>(v)); break;
    case ScalarType::kI32: put(static_cast<std::int32_t>(v)); break;
    case ScalarType::kU32: put(static_cast<std::uint32_t>(v)); break;
    case ScalarType::kI64: put(static_cast<std::int64_t>(v)); break;
    case ScalarType::kU64: put(static_cast<std::uint64_t>(v)); break;
    case ScalarType::kF32: put(static_cast<float>(v)); break;
    case ScalarType::kF64: put(v); break;
    case ScalarType::kInvalid: break;
  }
}

}  // namespace sscreg::io
