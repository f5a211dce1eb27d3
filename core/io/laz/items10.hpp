#pragma once
/// \file Point-wise LAZ items, version 2 (point formats 0-5): POINT10, GPSTIME11, RGB12
/// and BYTE. Each item predicts its fields from the previous point of the chunk and codes
/// only what changed; all items of a point share one arithmetic coder.
/// Internal to core/io/laz.

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "core/io/laz/arith.hpp"

namespace sscreg::io::laz {

/// The median of a short stream of differences as LAZ keeps it: five sorted values and a
/// flag saying which end the next value replaces (not a sliding window).
struct Median5 {
  std::int32_t v[5] = {0, 0, 0, 0, 0};
  bool high = true;
  void reset() { *this = Median5(); }
  std::int32_t get() const { return v[2]; }
  void add(std::int32_t x);
};

/// Lazily created 256-symbol models indexed by a previous byte value (created on first
/// use; reset, not freed, at the start of a chunk).
class LazyModels {
 public:
  explicit LazyModels(std::size_t n, std::uint32_t symbols = 256) : models_(n), symbols_(symbols) {}
  SymbolModel& at(std::size_t i) {
    if (!models_[i]) models_[i] = std::make_unique<SymbolModel>(symbols_);
    return *models_[i];
  }
  void reset() {
    for (auto& m : models_)
      if (m) m->reset();
  }

 private:
  std::vector<std::unique_ptr<SymbolModel>> models_;
  std::uint32_t symbols_;
};

class Point10Item {
 public:
  void init(const std::uint8_t* raw);
  void decode(Decoder& d, std::uint8_t* out);
  void encode(Encoder& e, const std::uint8_t* in);

 private:
  SymbolModel changed_{64};
  IntCodec intensity_{16, 4};
  SymbolModel scan_angle_[2] = {SymbolModel(256), SymbolModel(256)};
  IntCodec source_{16};
  LazyModels bit_byte_{256}, classification_{256}, user_data_{256};
  IntCodec dx_{32, 2}, dy_{32, 22}, z_{32, 20};
  std::uint8_t last_[20] = {};
  std::uint16_t last_intensity_[16] = {};
  std::int32_t last_height_[8] = {};
  Median5 mx_[16], my_[16];
};

/// GPS time as a double's bit pattern: integer differences to the previous time with a
/// multiplier, up to four interleaved sequences.
class GpsTime11Item {
 public:
  void init(const std::uint8_t* raw);
  void decode(Decoder& d, std::uint8_t* out);
  void encode(Encoder& e, const std::uint8_t* in);

 private:
  SymbolModel multi_{516};
  SymbolModel zero_diff_{6};
  IntCodec gps_{32, 9};
  std::uint64_t last_gps_[4] = {};
  std::int32_t last_diff_[4] = {};
  std::int32_t extreme_[4] = {};
  unsigned last_ = 0, next_ = 0;
};

/// The RGB predictor shared by RGB12 (v2) and RGB14/RGBNIR14 (v3).
struct RgbModels {
  SymbolModel used{128};
  SymbolModel diff[6] = {SymbolModel(256), SymbolModel(256), SymbolModel(256),
                         SymbolModel(256), SymbolModel(256), SymbolModel(256)};
  void reset();
  void decode(Decoder& d, const std::uint16_t last[3], std::uint16_t out[3]);
  /// Returns the coded "which bytes differ" symbol (non-zero: the layer carries data).
  std::uint32_t encode(Encoder& e, const std::uint16_t last[3], const std::uint16_t in[3]);
};

class Rgb12Item {
 public:
  void init(const std::uint8_t* raw);
  void decode(Decoder& d, std::uint8_t* out);
  void encode(Encoder& e, const std::uint8_t* in);

 private:
  RgbModels models_;
  std::uint16_t last_[3] = {};
};

class Byte10Item {
 public:
  explicit Byte10Item(unsigned n) : models_(n, SymbolModel(256)), last_(n) {}
  void init(const std::uint8_t* raw);
  void decode(Decoder& d, std::uint8_t* out);
  void encode(Encoder& e, const std::uint8_t* in);

 private:
  std::vector<SymbolModel> models_;
  std::vector<std::uint8_t> last_;
};

/// Context tables of the format: return map (which of 16 return patterns) and return
/// level, indexed [number of returns][return number].
extern const std::uint8_t kReturnMap8[8][8];
extern const std::uint8_t kReturnMap6ctx[16][16];
inline unsigned return_level(unsigned n, unsigned r) { return n > r ? n - r : r - n; }
inline unsigned return_level8(unsigned n, unsigned r) {
  const unsigned l = return_level(n, r);
  return l > 7 ? 7 : l;
}

}  // namespace sscreg::io::laz
