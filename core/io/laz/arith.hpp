#pragma once
/// \file The entropy coder of LAZ: a 32-bit range coder with adaptive symbol and bit models
/// (A. Said, "Introduction to Arithmetic Coding", HPL-2004-76, as the LASzip format fixes
/// its constants: 2^24 minimum interval, 15-bit symbol and 13-bit bit probabilities, model
/// updates every (n+6)/2 symbols growing by 5/4 up to 8(n+6)), and the integer codec that
/// codes a prediction error as its bit length k plus k correction bits.
///
/// Everything here must be bit-exact with other LAZ implementations: a file is only
/// readable if every model adapts exactly as the writer's did.

#include <cstddef>
#include <cstdint>
#include <vector>

namespace sscreg::io::laz {

/// Adaptive model over `n` symbols (2..2048).
class SymbolModel {
 public:
  explicit SymbolModel(std::uint32_t n = 2);
  void reset();  ///< back to uniform counts (start of a chunk)
  std::uint32_t symbols() const { return n_; }

 private:
  friend class Decoder;
  friend class Encoder;
  void update();

  std::uint32_t n_, last_;
  std::uint32_t total_ = 0, update_cycle_ = 0, until_update_ = 0;
  std::uint32_t table_shift_ = 0, table_size_ = 0;
  std::vector<std::uint32_t> dist_, count_, table_;
};

/// Adaptive binary model.
class BitModel {
 public:
  BitModel() { reset(); }
  void reset();

 private:
  friend class Decoder;
  friend class Encoder;
  void update();
  std::uint32_t bit0_count_, bit_count_, bit0_prob_, update_cycle_, until_update_;
};

/// Decodes from a byte range. Reading past the end yields zero bytes and sets overrun();
/// impossible raw values set corrupt(): the caller turns either into an error naming the
/// chunk, since a valid stream never does either.
class Decoder {
 public:
  Decoder() = default;
  Decoder(const std::uint8_t* data, std::size_t size) { start(data, size); }
  void start(const std::uint8_t* data, std::size_t size);

  std::uint32_t decode_bit(BitModel& m);
  std::uint32_t decode_symbol(SymbolModel& m);
  std::uint32_t read_bits(std::uint32_t bits);  ///< 1..32 raw bits
  std::uint32_t read_short() { return read_bits(16); }
  std::uint32_t read_int();

  bool overrun() const { return pos_ > size_; }  ///< needed bytes beyond the data
  bool corrupt() const { return corrupt_; }
  std::size_t consumed() const { return pos_; }

 private:
  std::uint8_t next_byte() { return pos_ < size_ ? data_[pos_++] : (++pos_, std::uint8_t{0}); }
  void renorm();

  const std::uint8_t* data_ = nullptr;
  std::size_t size_ = 0, pos_ = 0;
  std::uint32_t value_ = 0, length_ = 0;
  bool corrupt_ = false;
};

/// Encodes into a growing byte vector.
class Encoder {
 public:
  explicit Encoder(std::vector<std::uint8_t>* out = nullptr) { start(out); }
  void start(std::vector<std::uint8_t>* out);
  /// Flushes the interval (and the trailing bytes the decoder's look-ahead reads).
  void done();

  void encode_bit(BitModel& m, std::uint32_t bit);
  void encode_symbol(SymbolModel& m, std::uint32_t sym);
  void write_bits(std::uint32_t bits, std::uint32_t value);
  void write_short(std::uint32_t v) { write_bits(16, v & 0xFFFFu); }
  void write_int(std::uint32_t v);

 private:
  void carry();
  void renorm();

  std::vector<std::uint8_t>* out_ = nullptr;
  std::uint32_t base_ = 0, length_ = 0;
};

/// Codes integers of `bits` bits (or a `range`) as corrections to a prediction, with
/// `contexts` independent models for the bit length k; for k above `bits_high` the low
/// k - bits_high bits are raw.
class IntCodec {
 public:
  explicit IntCodec(std::uint32_t bits = 16, std::uint32_t contexts = 1, std::uint32_t bits_high = 8,
                    std::uint32_t range = 0);
  void reset();

  std::int32_t decode(Decoder& d, std::int32_t pred, std::uint32_t context = 0);
  void encode(Encoder& e, std::int32_t pred, std::int32_t real, std::uint32_t context = 0);
  /// Bit length k of the last corrector (used as context by the next field).
  std::uint32_t k() const { return k_; }

 private:
  std::int32_t read_corrector(Decoder& d, SymbolModel& mbits);
  void write_corrector(Encoder& e, std::int32_t c, SymbolModel& mbits);

  std::uint32_t bits_, contexts_, bits_high_, range_;
  std::uint32_t corr_bits_, corr_range_;
  std::int32_t corr_min_, corr_max_;
  std::uint32_t k_ = 0;
  std::vector<SymbolModel> m_bits_;
  BitModel m_corr0_;
  std::vector<SymbolModel> m_corr_;  ///< index k = 1..corr_bits (0 unused)
};

/// Byte folding helpers of the format.
inline std::uint8_t fold8(int v) { return static_cast<std::uint8_t>(v < 0 ? v + 256 : (v > 255 ? v - 256 : v)); }
inline int clamp8(int v) { return v <= 0 ? 0 : (v >= 255 ? 255 : v); }

}  // namespace sscreg::io::laz
