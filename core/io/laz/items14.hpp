#pragma once
/// \file Layered LAZ items, version 3 (point formats 6-10): POINT14 in nine layers (returns
/// and XY, Z, classification, flags, intensity, scan angle, user data, point source, GPS
/// time), RGB14, RGBNIR14 and BYTE14 in one layer per attribute. Every layer has its own
/// coder so a reader may skip layers; a layer whose value never changes in a chunk is
/// stored empty. Predictions use up to four contexts, one per scanner channel.
/// Internal to core/io/laz.

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "core/io/laz/arith.hpp"
#include "core/io/laz/items10.hpp"

namespace sscreg::io::laz {

/// A layer's compressed bytes inside a chunk.
struct LayerBytes {
  const std::uint8_t* data = nullptr;
  std::uint32_t size = 0;
};

/// The fields of a LAS 1.4 point record that POINT14 codes.
struct Point14 {
  std::int32_t x = 0, y = 0, z = 0;
  std::uint16_t intensity = 0;
  std::uint8_t return_number = 0, number_of_returns = 0;
  std::uint8_t class_flags = 0, channel = 0, scan_direction = 0, edge = 0;
  std::uint8_t classification = 0, user_data = 0;
  std::int16_t scan_angle = 0;
  std::uint16_t source = 0;
  std::uint64_t gps = 0;        ///< the double's bits
  bool gps_changed = false;     ///< coder state: did the GPS time change at this point?

  static Point14 unpack(const std::uint8_t* raw);  ///< from the 30-byte record
  void pack(std::uint8_t* raw) const;
  std::uint32_t flags6() const { return (edge << 5) | (scan_direction << 4) | class_flags; }
};

class Point14Item {
 public:
  static constexpr unsigned kLayers = 9;
  Point14Item();
  ~Point14Item();

  // Decoding a chunk: layers (kLayers), then init with the raw first point, then decode.
  void start_decode(const LayerBytes* layers);
  void init(const std::uint8_t* raw, unsigned& context);
  void decode(std::uint8_t* out, unsigned& context);
  /// Any layer decoder ran past its bytes or met an impossible value.
  bool failed() const;

  // Encoding: start_encode, init, encode..., then finish (one byte vector per layer; an
  // unchanged layer comes back empty).
  void start_encode();
  void encode(const std::uint8_t* in, unsigned& context);
  void finish(std::array<std::vector<std::uint8_t>, kLayers>& layers);

 private:
  struct Context;
  Context& activate(unsigned channel, const Point14& from);
  void read_gps(Context& c);
  void write_gps(Context& c, std::uint64_t t);

  std::array<std::unique_ptr<Context>, 4> contexts_;
  unsigned current_ = 0;
  std::array<Decoder, kLayers> dec_;
  std::array<bool, kLayers> has_{};  ///< decoding: the layer is present in this chunk
  std::array<Encoder, kLayers> enc_;
  std::array<std::vector<std::uint8_t>, kLayers> out_;
  std::array<bool, kLayers> changed_{};  ///< encoding: the layer's value changed
};

/// RGB14 (nir = false) or RGBNIR14 (nir = true).
class Rgb14Item {
 public:
  explicit Rgb14Item(bool nir) : nir_(nir) {}
  unsigned layers() const { return nir_ ? 2 : 1; }
  void start_decode(const LayerBytes* layers);
  void init(const std::uint8_t* raw, unsigned context);
  void decode(std::uint8_t* out, unsigned context);
  bool failed() const {
    for (unsigned i = 0; i < 2; ++i)
      if (has_[i] && (dec_[i].overrun() || dec_[i].corrupt())) return true;
    return false;
  }
  void start_encode();
  void encode(const std::uint8_t* in, unsigned context);
  void finish(std::vector<std::uint8_t>* layers);

 private:
  struct Context {
    bool used = false;
    RgbModels rgb;
    SymbolModel nir_used{4};
    SymbolModel nir_diff[2] = {SymbolModel(256), SymbolModel(256)};
    std::uint16_t last[4] = {};
  };
  std::uint16_t* switch_to(unsigned context);
  void activate(unsigned context, const std::uint16_t* from);

  bool nir_;
  std::array<std::unique_ptr<Context>, 4> contexts_;
  unsigned current_ = 0;
  std::uint16_t* last_ = nullptr;
  Decoder dec_[2];
  bool has_[2] = {false, false};
  Encoder enc_[2];
  std::vector<std::uint8_t> out_[2];
  bool changed_[2] = {false, false};
};

class Byte14Item {
 public:
  explicit Byte14Item(unsigned n) : n_(n), dec_(n), has_(n), enc_(n), out_(n), changed_(n) {}
  unsigned layers() const { return n_; }
  void start_decode(const LayerBytes* layers);
  void init(const std::uint8_t* raw, unsigned context);
  void decode(std::uint8_t* out, unsigned context);
  bool failed() const;
  void start_encode();
  void encode(const std::uint8_t* in, unsigned context);
  void finish(std::vector<std::uint8_t>* layers);

 private:
  struct Context {
    bool used = false;
    std::vector<SymbolModel> models;
    std::vector<std::uint8_t> last;
  };
  std::uint8_t* switch_to(unsigned context);
  void activate(unsigned context, const std::uint8_t* from);

  unsigned n_;
  std::array<std::unique_ptr<Context>, 4> contexts_;
  unsigned current_ = 0;
  std::uint8_t* last_ = nullptr;
  std::vector<Decoder> dec_;
  std::vector<char> has_;
  std::vector<Encoder> enc_;
  std::vector<std::vector<std::uint8_t>> out_;
  std::vector<char> changed_;
};

}  // namespace sscreg::io::laz
