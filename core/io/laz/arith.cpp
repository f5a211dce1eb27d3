#include "core/io/laz/arith.hpp"

#include <algorithm>

namespace sscreg::io::laz {

namespace {
constexpr std::uint32_t kMinLength = 0x01000000u;  // renormalise below 2^24
constexpr std::uint32_t kMaxLength = 0xFFFFFFFFu;
constexpr std::uint32_t kBitShift = 13;             // bit probabilities in 13 bits
constexpr std::uint32_t kBitMaxCount = 1u << kBitShift;
constexpr std::uint32_t kSymShift = 15;             // symbol distributions in 15 bits
constexpr std::uint32_t kSymMaxCount = 1u << kSymShift;
}  // namespace

// ---------------------------------------------------------------------------------------
// Models

SymbolModel::SymbolModel(std::uint32_t n) : n_(std::clamp<std::uint32_t>(n, 2, 2048)), last_(n_ - 1) {
  if (n_ > 16) {
    // Decoding speeds up with a table from the top bits of the scaled value to the first
    // candidate symbol; the distribution (what the format fixes) is the same without it.
    std::uint32_t table_bits = 3;
    while (n_ > (1u << (table_bits + 2))) ++table_bits;
    table_size_ = 1u << table_bits;
    table_shift_ = kSymShift - table_bits;
    table_.assign(table_size_ + 2, 0);
  }
  dist_.assign(n_, 0);
  count_.assign(n_, 1);
  reset();
}

void SymbolModel::reset() {
  total_ = 0;
  update_cycle_ = n_;
  std::fill(count_.begin(), count_.end(), 1u);
  update();
  until_update_ = update_cycle_ = (n_ + 6) >> 1;
}

void SymbolModel::update() {
  if ((total_ += update_cycle_) > kSymMaxCount) {
    total_ = 0;
    for (auto& c : count_) total_ += (c = (c + 1) >> 1);
  }
  const std::uint32_t scale = 0x80000000u / total_;
  std::uint32_t sum = 0;
  if (table_size_ == 0) {
    for (std::uint32_t k = 0; k < n_; ++k) {
      dist_[k] = (scale * sum) >> (31 - kSymShift);
      sum += count_[k];
    }
  } else {
    std::uint32_t s = 0;
    for (std::uint32_t k = 0; k < n_; ++k) {
      dist_[k] = (scale * sum) >> (31 - kSymShift);
      sum += count_[k];
      const std::uint32_t w = dist_[k] >> table_shift_;
      while (s < w) table_[++s] = k - 1;
    }
    table_[0] = 0;
    while (s <= table_size_) table_[++s] = n_ - 1;
  }
  update_cycle_ = (5 * update_cycle_) >> 2;
  const std::uint32_t max_cycle = (n_ + 6) << 3;
  if (update_cycle_ > max_cycle) update_cycle_ = max_cycle;
  until_update_ = update_cycle_;
}

void BitModel::reset() {
  bit0_count_ = 1;
  bit_count_ = 2;
  bit0_prob_ = 1u << (kBitShift - 1);
  update_cycle_ = until_update_ = 4;
}

void BitModel::update() {
  if ((bit_count_ += update_cycle_) > kBitMaxCount) {
    bit_count_ = (bit_count_ + 1) >> 1;
    bit0_count_ = (bit0_count_ + 1) >> 1;
    if (bit0_count_ == bit_count_) ++bit_count_;
  }
  const std::uint32_t scale = 0x80000000u / bit_count_;
  bit0_prob_ = (bit0_count_ * scale) >> (31 - kBitShift);
  update_cycle_ = (5 * update_cycle_) >> 2;
  if (update_cycle_ > 64) update_cycle_ = 64;
  until_update_ = update_cycle_;
}

// ---------------------------------------------------------------------------------------
// Decoder

void Decoder::start(const std::uint8_t* data, std::size_t size) {
  data_ = data;
  size_ = size;
  pos_ = 0;
  corrupt_ = false;
  length_ = kMaxLength;
  value_ = 0;
  for (int i = 0; i < 4; ++i) value_ = (value_ << 8) | next_byte();
}

void Decoder::renorm() {
  do {
    value_ = (value_ << 8) | next_byte();
  } while ((length_ <<= 8) < kMinLength);
}

std::uint32_t Decoder::decode_bit(BitModel& m) {
  if (value_ >= length_) {  // impossible in a valid stream
    corrupt_ = true;
    value_ = 0;
  }
  const std::uint32_t x = m.bit0_prob_ * (length_ >> kBitShift);
  const std::uint32_t sym = value_ >= x ? 1u : 0u;
  if (sym == 0) {
    length_ = x;
    ++m.bit0_count_;
  } else {
    value_ -= x;
    length_ -= x;
  }
  if (length_ < kMinLength) renorm();
  if (--m.until_update_ == 0) m.update();
  return sym;
}

std::uint32_t Decoder::decode_symbol(SymbolModel& m) {
  if (value_ >= length_) {
    corrupt_ = true;
    value_ = 0;
  }
  std::uint32_t sym, x, y = length_;
  if (m.table_size_ > 0) {
    const std::uint32_t dv = value_ / (length_ >>= kSymShift);
    const std::uint32_t t = dv >> m.table_shift_;
    sym = m.table_[t];
    std::uint32_t n = m.table_[t + 1] + 1;
    while (n > sym + 1) {
      const std::uint32_t k = (sym + n) >> 1;
      if (m.dist_[k] > dv) n = k; else sym = k;
    }
    x = m.dist_[sym] * length_;
    if (sym != m.last_) y = m.dist_[sym + 1] * length_;
  } else {
    x = sym = 0;
    length_ >>= kSymShift;
    std::uint32_t n = m.n_, k = n >> 1;
    do {
      const std::uint32_t z = length_ * m.dist_[k];
      if (z > value_) {
        n = k;
        y = z;
      } else {
        sym = k;
        x = z;
      }
    } while ((k = (sym + n) >> 1) != sym);
  }
  value_ -= x;
  length_ = y - x;
  if (length_ < kMinLength) renorm();
  ++m.count_[sym];
  if (--m.until_update_ == 0) m.update();
  return sym;
}

std::uint32_t Decoder::read_bits(std::uint32_t bits) {
  if (bits > 19) {
    const std::uint32_t low = read_short();
    const std::uint32_t high = read_bits(bits - 16) << 16;
    return high | low;
  }
  const std::uint32_t sym = value_ / (length_ >>= bits);
  value_ -= length_ * sym;
  if (length_ < kMinLength) renorm();
  if (sym >= (1u << bits)) corrupt_ = true;
  return sym;
}

std::uint32_t Decoder::read_int() {
  const std::uint32_t low = read_short();
  const std::uint32_t high = read_short();
  return (high << 16) | low;
}

// ---------------------------------------------------------------------------------------
// Encoder

void Encoder::start(std::vector<std::uint8_t>* out) {
  out_ = out;
  base_ = 0;
  length_ = kMaxLength;
}

void Encoder::carry() {
  // The interval base overflowed: add one to the bytes already written (0xFF becomes 0).
  for (auto it = out_->rbegin(); it != out_->rend(); ++it) {
    if (*it != 0xFFu) {
      ++*it;
      return;
    }
    *it = 0;
  }
}

void Encoder::renorm() {
  do {
    out_->push_back(static_cast<std::uint8_t>(base_ >> 24));
    base_ <<= 8;
  } while ((length_ <<= 8) < kMinLength);
}

void Encoder::done() {
  const std::uint32_t init_base = base_;
  bool another_byte = true;
  if (length_ > 2 * kMinLength) {
    base_ += kMinLength;
    length_ = kMinLength >> 1;
  } else {
    base_ += kMinLength >> 1;
    length_ = kMinLength >> 9;
    another_byte = false;
  }
  if (init_base > base_) carry();
  renorm();
  // The decoder reads four bytes ahead: pad so it never reads past this stream.
  out_->push_back(0);
  out_->push_back(0);
  if (another_byte) out_->push_back(0);
}

void Encoder::encode_bit(BitModel& m, std::uint32_t bit) {
  const std::uint32_t x = m.bit0_prob_ * (length_ >> kBitShift);
  if (bit == 0) {
    length_ = x;
    ++m.bit0_count_;
  } else {
    const std::uint32_t init_base = base_;
    base_ += x;
    length_ -= x;
    if (init_base > base_) carry();
  }
  if (length_ < kMinLength) renorm();
  if (--m.until_update_ == 0) m.update();
}

void Encoder::encode_symbol(SymbolModel& m, std::uint32_t sym) {
  const std::uint32_t init_base = base_;
  if (sym == m.last_) {
    const std::uint32_t x = m.dist_[sym] * (length_ >> kSymShift);
    base_ += x;
    length_ -= x;
  } else {
    const std::uint32_t x = m.dist_[sym] * (length_ >>= kSymShift);
    base_ += x;
    length_ = m.dist_[sym + 1] * length_ - x;
  }
  if (init_base > base_) carry();
  if (length_ < kMinLength) renorm();
  ++m.count_[sym];
  if (--m.until_update_ == 0) m.update();
}

void Encoder::write_bits(std::uint32_t bits, std::uint32_t value) {
  if (bits > 19) {
    write_short(value & 0xFFFFu);
    value >>= 16;
    bits -= 16;
  }
  const std::uint32_t init_base = base_;
  base_ += value * (length_ >>= bits);
  if (init_base > base_) carry();
  if (length_ < kMinLength) renorm();
}

void Encoder::write_int(std::uint32_t v) {
  write_short(v & 0xFFFFu);
  write_short(v >> 16);
}

// ---------------------------------------------------------------------------------------
// Integer codec

IntCodec::IntCodec(std::uint32_t bits, std::uint32_t contexts, std::uint32_t bits_high, std::uint32_t range)
    : bits_(bits), contexts_(contexts), bits_high_(bits_high), range_(range) {
  if (range_ != 0) {
    corr_bits_ = 0;
    corr_range_ = range_;
    for (std::uint32_t r = range_; r != 0; r >>= 1) ++corr_bits_;
    if (corr_range_ == (1u << (corr_bits_ - 1))) --corr_bits_;
    corr_min_ = -static_cast<std::int32_t>(corr_range_ / 2);
    corr_max_ = static_cast<std::int32_t>(static_cast<std::uint32_t>(corr_min_) + corr_range_ - 1);
  } else if (bits_ != 0 && bits_ < 32) {
    corr_bits_ = bits_;
    corr_range_ = 1u << bits_;
    corr_min_ = -static_cast<std::int32_t>(corr_range_ / 2);
    corr_max_ = static_cast<std::int32_t>(static_cast<std::uint32_t>(corr_min_) + corr_range_ - 1);
  } else {
    corr_bits_ = 32;
    corr_range_ = 0;
    corr_min_ = INT32_MIN;
    corr_max_ = INT32_MAX;
  }
  m_bits_.assign(contexts_, SymbolModel(corr_bits_ + 1));
  m_corr_.reserve(corr_bits_ + 1);
  m_corr_.emplace_back(2);  // placeholder for k = 0 (a bit model codes it)
  for (std::uint32_t i = 1; i <= corr_bits_; ++i) m_corr_.emplace_back(i <= bits_high_ ? (1u << i) : (1u << bits_high_));
}

void IntCodec::reset() {
  for (auto& m : m_bits_) m.reset();
  m_corr0_.reset();
  for (std::size_t i = 1; i < m_corr_.size(); ++i) m_corr_[i].reset();
}

std::int32_t IntCodec::decode(Decoder& d, std::int32_t pred, std::uint32_t context) {
  const std::int32_t c = read_corrector(d, m_bits_[context]);
  std::int32_t real = static_cast<std::int32_t>(static_cast<std::uint32_t>(pred) + static_cast<std::uint32_t>(c));
  if (real < 0) {
    real = static_cast<std::int32_t>(static_cast<std::uint32_t>(real) + corr_range_);
  } else if (static_cast<std::uint32_t>(real) >= corr_range_) {
    real = static_cast<std::int32_t>(static_cast<std::uint32_t>(real) - corr_range_);
  }
  return real;
}

void IntCodec::encode(Encoder& e, std::int32_t pred, std::int32_t real, std::uint32_t context) {
  std::int32_t corr = static_cast<std::int32_t>(static_cast<std::uint32_t>(real) - static_cast<std::uint32_t>(pred));
  if (corr < corr_min_) {
    corr = static_cast<std::int32_t>(static_cast<std::uint32_t>(corr) + corr_range_);
  } else if (corr > corr_max_) {
    corr = static_cast<std::int32_t>(static_cast<std::uint32_t>(corr) - corr_range_);
  }
  write_corrector(e, corr, m_bits_[context]);
}

std::int32_t IntCodec::read_corrector(Decoder& d, SymbolModel& mbits) {
  k_ = d.decode_symbol(mbits);
  if (k_ == 0) return static_cast<std::int32_t>(d.decode_bit(m_corr0_));
  if (k_ >= 32) return corr_min_;
  std::uint32_t c;
  if (k_ <= bits_high_) {
    c = d.decode_symbol(m_corr_[k_]);
  } else {
    const std::uint32_t k1 = k_ - bits_high_;
    c = d.decode_symbol(m_corr_[k_]);
    c = (c << k1) | d.read_bits(k1);
  }
  // Back from [0, 2^k) to [-(2^k - 1), -2^(k-1)] or [2^(k-1) + 1, 2^k].
  if (c >= (1u << (k_ - 1))) return static_cast<std::int32_t>(c + 1);
  return static_cast<std::int32_t>(c - ((1u << k_) - 1));
}

void IntCodec::write_corrector(Encoder& e, std::int32_t c, SymbolModel& mbits) {
  // The tightest interval [-(2^k - 1), 2^k] holding c.
  std::uint32_t c1 = c <= 0 ? 0u - static_cast<std::uint32_t>(c) : static_cast<std::uint32_t>(c) - 1;
  k_ = 0;
  while (c1 != 0) {
    c1 >>= 1;
    ++k_;
  }
  e.encode_symbol(mbits, k_);
  if (k_ == 0) {
    e.encode_bit(m_corr0_, static_cast<std::uint32_t>(c));
    return;
  }
  if (k_ >= 32) return;
  std::uint32_t v = c < 0 ? static_cast<std::uint32_t>(c) + ((1u << k_) - 1) : static_cast<std::uint32_t>(c) - 1;
  if (k_ <= bits_high_) {
    e.encode_symbol(m_corr_[k_], v);
  } else {
    const std::uint32_t k1 = k_ - bits_high_;
    const std::uint32_t low = v & ((1u << k1) - 1);
    v >>= k1;
    e.encode_symbol(m_corr_[k_], v);
    e.write_bits(k1, low);
  }
}

}  // namespace sscreg::io::laz
