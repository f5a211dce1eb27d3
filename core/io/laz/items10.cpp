#include "core/io/laz/items10.hpp"

#include <cstring>

#include "core/io/laz/bits.hpp"

namespace sscreg::io::laz {

namespace {

constexpr int kMulti = 500;
constexpr int kMultiMinus = -10;
constexpr int kMultiUnchanged = kMulti - kMultiMinus + 1;  // 511
constexpr int kMultiCodeFull = kMulti - kMultiMinus + 2;   // 512

}  // namespace

const std::uint8_t kReturnMap8[8][8] = {
    {15, 14, 13, 12, 11, 10, 9, 8}, {14, 0, 1, 3, 6, 10, 10, 9},   {13, 1, 2, 4, 7, 11, 11, 10},
    {12, 3, 4, 5, 8, 12, 12, 11},   {11, 6, 7, 8, 9, 13, 13, 12},  {10, 10, 11, 12, 13, 14, 14, 13},
    {9, 10, 11, 12, 13, 14, 15, 14}, {8, 9, 10, 11, 12, 13, 14, 15}};

const std::uint8_t kReturnMap6ctx[16][16] = {
    {0, 1, 2, 3, 4, 5, 3, 4, 4, 5, 5, 5, 5, 5, 5, 5}, {1, 0, 1, 3, 3, 3, 3, 3, 3, 3, 3, 3, 3, 3, 3, 3},
    {2, 1, 2, 4, 4, 4, 4, 4, 4, 4, 4, 3, 3, 3, 3, 3}, {3, 3, 4, 5, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4},
    {4, 3, 4, 4, 5, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4}, {5, 3, 4, 4, 4, 5, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4},
    {3, 3, 4, 4, 4, 4, 5, 4, 4, 4, 4, 4, 4, 4, 4, 4}, {4, 3, 4, 4, 4, 4, 4, 5, 4, 4, 4, 4, 4, 4, 4, 4},
    {4, 3, 4, 4, 4, 4, 4, 4, 5, 4, 4, 4, 4, 4, 4, 4}, {5, 3, 4, 4, 4, 4, 4, 4, 4, 5, 4, 4, 4, 4, 4, 4},
    {5, 3, 4, 4, 4, 4, 4, 4, 4, 4, 5, 4, 4, 4, 4, 4}, {5, 3, 3, 4, 4, 4, 4, 4, 4, 4, 4, 5, 5, 4, 4, 4},
    {5, 3, 3, 4, 4, 4, 4, 4, 4, 4, 4, 5, 5, 5, 4, 4}, {5, 3, 3, 4, 4, 4, 4, 4, 4, 4, 4, 4, 5, 5, 5, 4},
    {5, 3, 3, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 5, 5, 5}, {5, 3, 3, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 5, 5}};

void Median5::add(std::int32_t x) {
  if (high) {
    if (x < v[2]) {
      v[4] = v[3];
      v[3] = v[2];
      if (x < v[0]) {
        v[2] = v[1];
        v[1] = v[0];
        v[0] = x;
      } else if (x < v[1]) {
        v[2] = v[1];
        v[1] = x;
      } else {
        v[2] = x;
      }
    } else {
      if (x < v[3]) {
        v[4] = v[3];
        v[3] = x;
      } else {
        v[4] = x;
      }
      high = false;
    }
  } else {
    if (v[2] < x) {
      v[0] = v[1];
      v[1] = v[2];
      if (v[4] < x) {
        v[2] = v[3];
        v[3] = v[4];
        v[4] = x;
      } else if (v[3] < x) {
        v[2] = v[3];
        v[3] = x;
      } else {
        v[2] = x;
      }
    } else {
      if (v[1] < x) {
        v[0] = v[1];
        v[1] = x;
      } else {
        v[0] = x;
      }
      high = true;
    }
  }
}

// ---------------------------------------------------------------------------------------
// POINT10

void Point10Item::init(const std::uint8_t* raw) {
  changed_.reset();
  intensity_.reset();
  scan_angle_[0].reset();
  scan_angle_[1].reset();
  source_.reset();
  bit_byte_.reset();
  classification_.reset();
  user_data_.reset();
  dx_.reset();
  dy_.reset();
  z_.reset();
  for (auto& m : mx_) m.reset();
  for (auto& m : my_) m.reset();
  std::memset(last_intensity_, 0, sizeof last_intensity_);
  std::memset(last_height_, 0, sizeof last_height_);
  std::memcpy(last_, raw, 20);
  last_[12] = last_[13] = 0;  // the format predicts intensity from zero
}

void Point10Item::decode(Decoder& d, std::uint8_t* out) {
  const std::uint32_t changed = d.decode_symbol(changed_);
  unsigned r, n, m, l;
  if (changed != 0) {
    if (changed & 32) last_[14] = static_cast<std::uint8_t>(d.decode_symbol(bit_byte_.at(last_[14])));
    r = last_[14] & 7u;
    n = (last_[14] >> 3) & 7u;
    m = kReturnMap8[n][r];
    l = return_level(n, r);
    if (changed & 16) {
      const auto v = static_cast<std::uint16_t>(intensity_.decode(d, last_intensity_[m], m < 3 ? m : 3));
      put<std::uint16_t>(last_ + 12, v);
      last_intensity_[m] = v;
    } else {
      put<std::uint16_t>(last_ + 12, last_intensity_[m]);
    }
    if (changed & 8) last_[15] = static_cast<std::uint8_t>(d.decode_symbol(classification_.at(last_[15])));
    if (changed & 4) {
      const int v = static_cast<int>(d.decode_symbol(scan_angle_[(last_[14] >> 6) & 1u]));
      last_[16] = fold8(v + last_[16]);
    }
    if (changed & 2) last_[17] = static_cast<std::uint8_t>(d.decode_symbol(user_data_.at(last_[17])));
    if (changed & 1) put<std::uint16_t>(last_ + 18, static_cast<std::uint16_t>(source_.decode(d, get<std::uint16_t>(last_ + 18))));
  } else {
    r = last_[14] & 7u;
    n = (last_[14] >> 3) & 7u;
    m = kReturnMap8[n][r];
    l = return_level(n, r);
  }
  std::int32_t diff = dx_.decode(d, mx_[m].get(), n == 1);
  put<std::int32_t>(last_, wrap_add(get<std::int32_t>(last_), diff));
  mx_[m].add(diff);
  std::uint32_t k = dx_.k();
  diff = dy_.decode(d, my_[m].get(), (n == 1) + k_context(k, 20));
  put<std::int32_t>(last_ + 4, wrap_add(get<std::int32_t>(last_ + 4), diff));
  my_[m].add(diff);
  k = (dx_.k() + dy_.k()) / 2;
  const std::int32_t z = z_.decode(d, last_height_[l], (n == 1) + k_context(k, 18));
  put<std::int32_t>(last_ + 8, z);
  last_height_[l] = z;
  std::memcpy(out, last_, 20);
}

void Point10Item::encode(Encoder& e, const std::uint8_t* in) {
  const unsigned r = in[14] & 7u, n = (in[14] >> 3) & 7u;
  const unsigned m = kReturnMap8[n][r], l = return_level(n, r);
  const std::uint16_t intensity = get<std::uint16_t>(in + 12);
  const std::uint16_t source = get<std::uint16_t>(in + 18);
  const std::uint32_t changed = ((last_[14] != in[14]) << 5) | ((last_intensity_[m] != intensity) << 4) |
                                ((last_[15] != in[15]) << 3) | ((last_[16] != in[16]) << 2) |
                                ((last_[17] != in[17]) << 1) | (get<std::uint16_t>(last_ + 18) != source);
  e.encode_symbol(changed_, changed);
  if (changed & 32) e.encode_symbol(bit_byte_.at(last_[14]), in[14]);
  if (changed & 16) {
    intensity_.encode(e, last_intensity_[m], intensity, m < 3 ? m : 3);
    last_intensity_[m] = intensity;
  }
  if (changed & 8) e.encode_symbol(classification_.at(last_[15]), in[15]);
  if (changed & 4) e.encode_symbol(scan_angle_[(in[14] >> 6) & 1u], fold8(in[16] - last_[16]));
  if (changed & 2) e.encode_symbol(user_data_.at(last_[17]), in[17]);
  if (changed & 1) source_.encode(e, get<std::uint16_t>(last_ + 18), source);
  std::int32_t diff = wrap_sub(get<std::int32_t>(in), get<std::int32_t>(last_));
  dx_.encode(e, mx_[m].get(), diff, n == 1);
  mx_[m].add(diff);
  std::uint32_t k = dx_.k();
  diff = wrap_sub(get<std::int32_t>(in + 4), get<std::int32_t>(last_ + 4));
  dy_.encode(e, my_[m].get(), diff, (n == 1) + k_context(k, 20));
  my_[m].add(diff);
  k = (dx_.k() + dy_.k()) / 2;
  const std::int32_t z = get<std::int32_t>(in + 8);
  z_.encode(e, last_height_[l], z, (n == 1) + k_context(k, 18));
  last_height_[l] = z;
  std::memcpy(last_, in, 20);
}

// ---------------------------------------------------------------------------------------
// GPSTIME11

void GpsTime11Item::init(const std::uint8_t* raw) {
  multi_.reset();
  zero_diff_.reset();
  gps_.reset();
  last_ = next_ = 0;
  for (int i = 0; i < 4; ++i) {
    last_diff_[i] = 0;
    extreme_[i] = 0;
    last_gps_[i] = 0;
  }
  last_gps_[0] = get<std::uint64_t>(raw);
}

void GpsTime11Item::decode(Decoder& d, std::uint8_t* out) {
  for (;;) {
    if (last_diff_[last_] == 0) {
      const std::uint32_t multi = d.decode_symbol(zero_diff_);
      if (multi == 1) {  // a 32-bit difference
        last_diff_[last_] = gps_.decode(d, 0, 0);
        last_gps_[last_] += static_cast<std::uint64_t>(static_cast<std::int64_t>(last_diff_[last_]));
        extreme_[last_] = 0;
      } else if (multi == 2) {  // a new sequence, coded in full
        next_ = (next_ + 1) & 3u;
        const auto high = static_cast<std::uint32_t>(gps_.decode(d, static_cast<std::int32_t>(last_gps_[last_] >> 32), 8));
        last_gps_[next_] = (static_cast<std::uint64_t>(high) << 32) | d.read_int();
        last_ = next_;
        last_diff_[last_] = 0;
        extreme_[last_] = 0;
      } else if (multi > 2) {  // continue another sequence
        last_ = (last_ + multi - 2) & 3u;
        continue;
      }
    } else {
      const int multi = static_cast<int>(d.decode_symbol(multi_));
      if (multi == 1) {
        last_gps_[last_] += static_cast<std::uint64_t>(static_cast<std::int64_t>(gps_.decode(d, last_diff_[last_], 1)));
        extreme_[last_] = 0;
      } else if (multi < kMultiUnchanged) {
        std::int32_t diff;
        if (multi == 0) {
          diff = gps_.decode(d, 0, 7);
          if (++extreme_[last_] > 3) {
            last_diff_[last_] = diff;
            extreme_[last_] = 0;
          }
        } else if (multi < kMulti) {
          diff = gps_.decode(d, wrap_mul(multi, last_diff_[last_]), multi < 10 ? 2 : 3);
        } else if (multi == kMulti) {
          diff = gps_.decode(d, wrap_mul(kMulti, last_diff_[last_]), 4);
          if (++extreme_[last_] > 3) {
            last_diff_[last_] = diff;
            extreme_[last_] = 0;
          }
        } else {
          const int neg = kMulti - multi;
          if (neg > kMultiMinus) {
            diff = gps_.decode(d, wrap_mul(neg, last_diff_[last_]), 5);
          } else {
            diff = gps_.decode(d, wrap_mul(kMultiMinus, last_diff_[last_]), 6);
            if (++extreme_[last_] > 3) {
              last_diff_[last_] = diff;
              extreme_[last_] = 0;
            }
          }
        }
        last_gps_[last_] += static_cast<std::uint64_t>(static_cast<std::int64_t>(diff));
      } else if (multi == kMultiCodeFull) {
        next_ = (next_ + 1) & 3u;
        const auto high = static_cast<std::uint32_t>(gps_.decode(d, static_cast<std::int32_t>(last_gps_[last_] >> 32), 8));
        last_gps_[next_] = (static_cast<std::uint64_t>(high) << 32) | d.read_int();
        last_ = next_;
        last_diff_[last_] = 0;
        extreme_[last_] = 0;
      } else if (multi > kMultiCodeFull) {
        last_ = (last_ + static_cast<unsigned>(multi - kMultiCodeFull)) & 3u;
        continue;
      }
      // kMultiUnchanged: the same time as before
    }
    break;
  }
  put<std::uint64_t>(out, last_gps_[last_]);
}

void GpsTime11Item::encode(Encoder& e, const std::uint8_t* in) {
  const std::uint64_t t = get<std::uint64_t>(in);
  for (;;) {
    const std::int64_t diff64 = static_cast<std::int64_t>(t - last_gps_[last_]);
    const auto diff = static_cast<std::int32_t>(diff64);
    const bool fits = diff64 == static_cast<std::int64_t>(diff);
    if (last_diff_[last_] == 0) {
      if (t == last_gps_[last_]) {
        e.encode_symbol(zero_diff_, 0);
        return;
      }
      if (fits) {
        e.encode_symbol(zero_diff_, 1);
        gps_.encode(e, 0, diff, 0);
        last_diff_[last_] = diff;
        extreme_[last_] = 0;
      } else {
        bool other = false;
        for (unsigned i = 1; i < 4; ++i) {
          const std::int64_t o64 = static_cast<std::int64_t>(t - last_gps_[(last_ + i) & 3u]);
          if (o64 == static_cast<std::int64_t>(static_cast<std::int32_t>(o64))) {
            e.encode_symbol(zero_diff_, i + 2);
            last_ = (last_ + i) & 3u;
            other = true;
            break;
          }
        }
        if (other) continue;
        e.encode_symbol(zero_diff_, 2);
        gps_.encode(e, static_cast<std::int32_t>(last_gps_[last_] >> 32), static_cast<std::int32_t>(t >> 32), 8);
        e.write_int(static_cast<std::uint32_t>(t));
        next_ = (next_ + 1) & 3u;
        last_ = next_;
        last_diff_[last_] = 0;
        extreme_[last_] = 0;
      }
      last_gps_[last_] = t;
      return;
    }
    if (t == last_gps_[last_]) {
      e.encode_symbol(multi_, kMultiUnchanged);
      return;
    }
    if (fits) {
      const std::int32_t multi =
          quantize(static_cast<float>(diff) / static_cast<float>(last_diff_[last_]));
      if (multi == 1) {
        e.encode_symbol(multi_, 1);
        gps_.encode(e, last_diff_[last_], diff, 1);
        extreme_[last_] = 0;
      } else if (multi > 0) {
        if (multi < kMulti) {
          e.encode_symbol(multi_, static_cast<std::uint32_t>(multi));
          gps_.encode(e, wrap_mul(multi, last_diff_[last_]), diff, multi < 10 ? 2 : 3);
        } else {
          e.encode_symbol(multi_, kMulti);
          gps_.encode(e, wrap_mul(kMulti, last_diff_[last_]), diff, 4);
          if (++extreme_[last_] > 3) {
            last_diff_[last_] = diff;
            extreme_[last_] = 0;
          }
        }
      } else if (multi < 0) {
        if (multi > kMultiMinus) {
          e.encode_symbol(multi_, static_cast<std::uint32_t>(kMulti - multi));
          gps_.encode(e, wrap_mul(multi, last_diff_[last_]), diff, 5);
        } else {
          e.encode_symbol(multi_, kMulti - kMultiMinus);
          gps_.encode(e, wrap_mul(kMultiMinus, last_diff_[last_]), diff, 6);
          if (++extreme_[last_] > 3) {
            last_diff_[last_] = diff;
            extreme_[last_] = 0;
          }
        }
      } else {
        e.encode_symbol(multi_, 0);
        gps_.encode(e, 0, diff, 7);
        if (++extreme_[last_] > 3) {
          last_diff_[last_] = diff;
          extreme_[last_] = 0;
        }
      }
    } else {
      bool other = false;
      for (unsigned i = 1; i < 4; ++i) {
        const std::int64_t o64 = static_cast<std::int64_t>(t - last_gps_[(last_ + i) & 3u]);
        if (o64 == static_cast<std::int64_t>(static_cast<std::int32_t>(o64))) {
          e.encode_symbol(multi_, kMultiCodeFull + i);
          last_ = (last_ + i) & 3u;
          other = true;
          break;
        }
      }
      if (other) continue;
      e.encode_symbol(multi_, kMultiCodeFull);
      gps_.encode(e, static_cast<std::int32_t>(last_gps_[last_] >> 32), static_cast<std::int32_t>(t >> 32), 8);
      e.write_int(static_cast<std::uint32_t>(t));
      next_ = (next_ + 1) & 3u;
      last_ = next_;
      last_diff_[last_] = 0;
      extreme_[last_] = 0;
    }
    last_gps_[last_] = t;
    return;
  }
}

// ---------------------------------------------------------------------------------------
// RGB

void RgbModels::reset() {
  used.reset();
  for (auto& m : diff) m.reset();
}

void RgbModels::decode(Decoder& d, const std::uint16_t last[3], std::uint16_t out[3]) {
  const std::uint32_t sym = d.decode_symbol(used);
  if (sym & 1u) {
    const int corr = static_cast<int>(d.decode_symbol(diff[0]));
    out[0] = fold8(corr + (last[0] & 255));
  } else {
    out[0] = last[0] & 0xFFu;
  }
  if (sym & 2u) {
    const int corr = static_cast<int>(d.decode_symbol(diff[1]));
    out[0] = static_cast<std::uint16_t>(out[0] | (fold8(corr + (last[0] >> 8)) << 8));
  } else {
    out[0] = static_cast<std::uint16_t>(out[0] | (last[0] & 0xFF00u));
  }
  if (sym & (1u << 6)) {
    int dl = (out[0] & 0xFF) - (last[0] & 0xFF);
    if (sym & (1u << 2)) {
      const int corr = static_cast<int>(d.decode_symbol(diff[2]));
      out[1] = fold8(corr + clamp8(dl + (last[1] & 255)));
    } else {
      out[1] = last[1] & 0xFFu;
    }
    if (sym & (1u << 4)) {
      const int corr = static_cast<int>(d.decode_symbol(diff[4]));
      dl = (dl + ((out[1] & 0xFF) - (last[1] & 0xFF))) / 2;
      out[2] = fold8(corr + clamp8(dl + (last[2] & 255)));
    } else {
      out[2] = last[2] & 0xFFu;
    }
    int dh = (out[0] >> 8) - (last[0] >> 8);
    if (sym & (1u << 3)) {
      const int corr = static_cast<int>(d.decode_symbol(diff[3]));
      out[1] = static_cast<std::uint16_t>(out[1] | (fold8(corr + clamp8(dh + (last[1] >> 8))) << 8));
    } else {
      out[1] = static_cast<std::uint16_t>(out[1] | (last[1] & 0xFF00u));
    }
    if (sym & (1u << 5)) {
      const int corr = static_cast<int>(d.decode_symbol(diff[5]));
      dh = (dh + ((out[1] >> 8) - (last[1] >> 8))) / 2;
      out[2] = static_cast<std::uint16_t>(out[2] | (fold8(corr + clamp8(dh + (last[2] >> 8))) << 8));
    } else {
      out[2] = static_cast<std::uint16_t>(out[2] | (last[2] & 0xFF00u));
    }
  } else {
    out[1] = out[0];
    out[2] = out[0];
  }
}

std::uint32_t RgbModels::encode(Encoder& e, const std::uint16_t last[3], const std::uint16_t in[3]) {
  std::uint32_t sym = ((last[0] & 0x00FF) != (in[0] & 0x00FF)) << 0;
  sym |= ((last[0] & 0xFF00) != (in[0] & 0xFF00)) << 1;
  sym |= ((last[1] & 0x00FF) != (in[1] & 0x00FF)) << 2;
  sym |= ((last[1] & 0xFF00) != (in[1] & 0xFF00)) << 3;
  sym |= ((last[2] & 0x00FF) != (in[2] & 0x00FF)) << 4;
  sym |= ((last[2] & 0xFF00) != (in[2] & 0xFF00)) << 5;
  sym |= (((in[0] & 0x00FF) != (in[1] & 0x00FF)) || ((in[0] & 0x00FF) != (in[2] & 0x00FF)) ||
          ((in[0] & 0xFF00) != (in[1] & 0xFF00)) || ((in[0] & 0xFF00) != (in[2] & 0xFF00)))
         << 6;
  e.encode_symbol(used, sym);
  int dl = 0, dh = 0;
  if (sym & 1u) {
    dl = (in[0] & 255) - (last[0] & 255);
    e.encode_symbol(diff[0], fold8(dl));
  }
  if (sym & 2u) {
    dh = (in[0] >> 8) - (last[0] >> 8);
    e.encode_symbol(diff[1], fold8(dh));
  }
  if (sym & (1u << 6)) {
    if (sym & (1u << 2)) e.encode_symbol(diff[2], fold8((in[1] & 255) - clamp8(dl + (last[1] & 255))));
    if (sym & (1u << 4)) {
      dl = (dl + (in[1] & 255) - (last[1] & 255)) / 2;
      e.encode_symbol(diff[4], fold8((in[2] & 255) - clamp8(dl + (last[2] & 255))));
    }
    if (sym & (1u << 3)) e.encode_symbol(diff[3], fold8((in[1] >> 8) - clamp8(dh + (last[1] >> 8))));
    if (sym & (1u << 5)) {
      dh = (dh + (in[1] >> 8) - (last[1] >> 8)) / 2;
      e.encode_symbol(diff[5], fold8((in[2] >> 8) - clamp8(dh + (last[2] >> 8))));
    }
  }
  return sym;
}

void Rgb12Item::init(const std::uint8_t* raw) {
  models_.reset();
  std::memcpy(last_, raw, 6);
}

void Rgb12Item::decode(Decoder& d, std::uint8_t* out) {
  std::uint16_t rgb[3];
  models_.decode(d, last_, rgb);
  std::memcpy(last_, rgb, 6);
  std::memcpy(out, rgb, 6);
}

void Rgb12Item::encode(Encoder& e, const std::uint8_t* in) {
  std::uint16_t rgb[3];
  std::memcpy(rgb, in, 6);
  models_.encode(e, last_, rgb);
  std::memcpy(last_, rgb, 6);
}

// ---------------------------------------------------------------------------------------
// BYTE (extra bytes)

void Byte10Item::init(const std::uint8_t* raw) {
  for (auto& m : models_) m.reset();
  std::memcpy(last_.data(), raw, last_.size());
}

void Byte10Item::decode(Decoder& d, std::uint8_t* out) {
  for (std::size_t i = 0; i < last_.size(); ++i) {
    out[i] = fold8(last_[i] + static_cast<int>(d.decode_symbol(models_[i])));
    last_[i] = out[i];
  }
}

void Byte10Item::encode(Encoder& e, const std::uint8_t* in) {
  for (std::size_t i = 0; i < last_.size(); ++i) {
    e.encode_symbol(models_[i], fold8(in[i] - last_[i]));
    last_[i] = in[i];
  }
}

}  // namespace sscreg::io::laz
