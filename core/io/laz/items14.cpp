#include "core/io/laz/items14.hpp"

#include <cstring>

#include "core/io/laz/bits.hpp"

namespace sscreg::io::laz {

namespace {

constexpr int kMulti = 500;
constexpr int kMultiMinus = -10;
constexpr int kMultiCodeFull = kMulti - kMultiMinus + 1;  // 511 (v3 has no "unchanged")
constexpr std::uint32_t kMultiTotal = kMulti - kMultiMinus + 5;

enum Layer : unsigned { kXY, kZ, kClass, kFlags, kIntensity, kAngle, kUser, kSource, kGps };

}  // namespace

Point14 Point14::unpack(const std::uint8_t* r) {
  Point14 p;
  std::memcpy(&p.x, r, 4);
  std::memcpy(&p.y, r + 4, 4);
  std::memcpy(&p.z, r + 8, 4);
  std::memcpy(&p.intensity, r + 12, 2);
  p.return_number = r[14] & 15u;
  p.number_of_returns = r[14] >> 4;
  p.class_flags = r[15] & 15u;
  p.channel = (r[15] >> 4) & 3u;
  p.scan_direction = (r[15] >> 6) & 1u;
  p.edge = r[15] >> 7;
  p.classification = r[16];
  p.user_data = r[17];
  std::memcpy(&p.scan_angle, r + 18, 2);
  std::memcpy(&p.source, r + 20, 2);
  std::memcpy(&p.gps, r + 22, 8);
  return p;
}

void Point14::pack(std::uint8_t* r) const {
  std::memcpy(r, &x, 4);
  std::memcpy(r + 4, &y, 4);
  std::memcpy(r + 8, &z, 4);
  std::memcpy(r + 12, &intensity, 2);
  r[14] = static_cast<std::uint8_t>((return_number & 15u) | (number_of_returns << 4));
  r[15] = static_cast<std::uint8_t>((class_flags & 15u) | ((channel & 3u) << 4) | ((scan_direction & 1u) << 6) |
                                    ((edge & 1u) << 7));
  r[16] = classification;
  r[17] = user_data;
  std::memcpy(r + 18, &scan_angle, 2);
  std::memcpy(r + 20, &source, 2);
  std::memcpy(r + 22, &gps, 8);
}

// ---------------------------------------------------------------------------------------
// POINT14

struct Point14Item::Context {
  bool used = false;
  Point14 prev;  ///< the previous point of this scanner channel
  SymbolModel changed[8] = {SymbolModel(128), SymbolModel(128), SymbolModel(128), SymbolModel(128),
                            SymbolModel(128), SymbolModel(128), SymbolModel(128), SymbolModel(128)};
  SymbolModel channel{3};
  LazyModels number_of_returns{16, 16}, return_number{16, 16};
  SymbolModel return_number_gps_same{13};
  IntCodec dx{32, 2}, dy{32, 22}, z{32, 20};
  Median5 mx[12], my[12];
  std::int32_t last_z[8] = {};
  LazyModels classification{64}, flags{64, 64}, user_data{64};
  IntCodec intensity{16, 4};
  std::uint16_t last_intensity[8] = {};
  IntCodec scan_angle{16, 2};
  IntCodec source{16};
  SymbolModel gps_multi{kMultiTotal}, gps_zero_diff{5};
  IntCodec gps{32, 9};
  std::uint64_t seq_gps[4] = {};   ///< up to four interleaved GPS time sequences
  std::int32_t seq_diff[4] = {};
  std::int32_t extreme[4] = {};
  unsigned seq = 0, next = 0;
};

Point14Item::Point14Item() = default;
Point14Item::~Point14Item() = default;

Point14Item::Context& Point14Item::activate(unsigned channel, const Point14& from_ref) {
  const Point14 from = from_ref;  // may be another context's previous point
  if (!contexts_[channel]) contexts_[channel] = std::make_unique<Context>();
  Context& c = *contexts_[channel];
  for (auto& m : c.changed) m.reset();
  c.channel.reset();
  c.number_of_returns.reset();
  c.return_number.reset();
  c.return_number_gps_same.reset();
  c.dx.reset();
  c.dy.reset();
  for (auto& m : c.mx) m.reset();
  for (auto& m : c.my) m.reset();
  c.z.reset();
  for (auto& v : c.last_z) v = from.z;
  c.classification.reset();
  c.flags.reset();
  c.user_data.reset();
  c.intensity.reset();
  for (auto& v : c.last_intensity) v = from.intensity;
  c.scan_angle.reset();
  c.source.reset();
  c.gps_multi.reset();
  c.gps_zero_diff.reset();
  c.gps.reset();
  c.seq = c.next = 0;
  for (int i = 0; i < 4; ++i) {
    c.seq_diff[i] = 0;
    c.extreme[i] = 0;
    c.seq_gps[i] = 0;
  }
  c.seq_gps[0] = from.gps;
  c.prev = from;
  c.prev.gps_changed = false;
  c.used = true;
  return c;
}

void Point14Item::start_decode(const LayerBytes* layers) {
  for (unsigned i = 0; i < kLayers; ++i) {
    // The XY layer is always decoded; the others only when they carry bytes.
    has_[i] = i == kXY || layers[i].size > 0;
    if (has_[i]) dec_[i].start(layers[i].data, layers[i].size);
  }
}

bool Point14Item::failed() const {
  for (unsigned i = 0; i < kLayers; ++i)
    if (has_[i] && (dec_[i].overrun() || dec_[i].corrupt())) return true;
  return false;
}

void Point14Item::init(const std::uint8_t* raw, unsigned& context) {
  for (auto& c : contexts_)
    if (c) c->used = false;
  const Point14 p = Point14::unpack(raw);
  current_ = p.channel;
  context = current_;
  activate(current_, p);
}

void Point14Item::decode(std::uint8_t* out, unsigned& context) {
  Context* c = contexts_[current_].get();
  Point14* last = &c->prev;
  unsigned lpr = (last->return_number == 1 ? 1u : 0u) + (last->return_number >= last->number_of_returns ? 2u : 0u) +
                 (last->gps_changed ? 4u : 0u);
  const std::uint32_t changed = dec_[kXY].decode_symbol(c->changed[lpr]);
  if (changed & (1u << 6)) {
    const std::uint32_t diff = dec_[kXY].decode_symbol(c->channel);
    const unsigned channel = (current_ + diff + 1) % 4;
    if (!contexts_[channel] || !contexts_[channel]->used) activate(channel, c->prev);
    current_ = channel;
    context = current_;
    c = contexts_[current_].get();
    last = &c->prev;
    last->channel = static_cast<std::uint8_t>(channel);
  }
  const bool source_change = changed & (1u << 5);
  const bool gps_change = changed & (1u << 4);
  const bool angle_change = changed & (1u << 3);
  const unsigned last_n = last->number_of_returns, last_r = last->return_number;
  unsigned n = last_n;
  if (changed & (1u << 2)) {
    n = dec_[kXY].decode_symbol(c->number_of_returns.at(last_n));
    last->number_of_returns = static_cast<std::uint8_t>(n);
  }
  unsigned r = last_r;
  switch (changed & 3u) {
    case 0: break;
    case 1: r = (last_r + 1) % 16; break;
    case 2: r = (last_r + 15) % 16; break;
    default:
      if (gps_change) {
        r = dec_[kXY].decode_symbol(c->return_number.at(last_r));
      } else {
        const std::uint32_t sym = dec_[kXY].decode_symbol(c->return_number_gps_same);
        r = (last_r + sym + 2) % 16;
      }
      break;
  }
  last->return_number = static_cast<std::uint8_t>(r);
  const unsigned m = kReturnMap6ctx[n][r], l = return_level8(n, r);
  const unsigned cpr = (r == 1 ? 2u : 0u) + (r >= n ? 1u : 0u);
  const unsigned idx = (m << 1) | (gps_change ? 1u : 0u);

  std::int32_t diff = c->dx.decode(dec_[kXY], c->mx[idx].get(), n == 1);
  last->x = wrap_add(last->x, diff);
  c->mx[idx].add(diff);
  std::uint32_t k = c->dx.k();
  diff = c->dy.decode(dec_[kXY], c->my[idx].get(), (n == 1) + k_context(k, 20));
  last->y = wrap_add(last->y, diff);
  c->my[idx].add(diff);

  if (has_[kZ]) {
    k = (c->dx.k() + c->dy.k()) / 2;
    last->z = c->z.decode(dec_[kZ], c->last_z[l], (n == 1) + k_context(k, 18));
    c->last_z[l] = last->z;
  }
  if (has_[kClass]) {
    const unsigned ccc = ((last->classification & 0x1Fu) << 1) + (cpr == 3 ? 1u : 0u);
    last->classification = static_cast<std::uint8_t>(dec_[kClass].decode_symbol(c->classification.at(ccc)));
  }
  if (has_[kFlags]) {
    const std::uint32_t f = dec_[kFlags].decode_symbol(c->flags.at(last->flags6()));
    last->edge = (f >> 5) & 1u;
    last->scan_direction = (f >> 4) & 1u;
    last->class_flags = f & 15u;
  }
  if (has_[kIntensity]) {
    const unsigned ii = (cpr << 1) | (gps_change ? 1u : 0u);
    const auto v = static_cast<std::uint16_t>(c->intensity.decode(dec_[kIntensity], c->last_intensity[ii], cpr));
    c->last_intensity[ii] = v;
    last->intensity = v;
  }
  if (has_[kAngle] && angle_change)
    last->scan_angle = static_cast<std::int16_t>(c->scan_angle.decode(dec_[kAngle], last->scan_angle, gps_change));
  if (has_[kUser])
    last->user_data = static_cast<std::uint8_t>(dec_[kUser].decode_symbol(c->user_data.at(last->user_data / 4u)));
  if (has_[kSource] && source_change)
    last->source = static_cast<std::uint16_t>(c->source.decode(dec_[kSource], last->source));
  if (has_[kGps] && gps_change) {
    read_gps(*c);
    last->gps = c->seq_gps[c->seq];
  }
  last->pack(out);
  last->gps_changed = gps_change;
}

void Point14Item::read_gps(Context& c) {
  Decoder& d = dec_[kGps];
  for (;;) {
    if (c.seq_diff[c.seq] == 0) {
      const std::uint32_t multi = d.decode_symbol(c.gps_zero_diff);
      if (multi == 0) {
        c.seq_diff[c.seq] = c.gps.decode(d, 0, 0);
        c.seq_gps[c.seq] += static_cast<std::uint64_t>(static_cast<std::int64_t>(c.seq_diff[c.seq]));
        c.extreme[c.seq] = 0;
      } else if (multi == 1) {
        c.next = (c.next + 1) & 3u;
        const auto high = static_cast<std::uint32_t>(c.gps.decode(d, static_cast<std::int32_t>(c.seq_gps[c.seq] >> 32), 8));
        c.seq_gps[c.next] = (static_cast<std::uint64_t>(high) << 32) | d.read_int();
        c.seq = c.next;
        c.seq_diff[c.seq] = 0;
        c.extreme[c.seq] = 0;
      } else {
        c.seq = (c.seq + multi - 1) & 3u;
        continue;
      }
    } else {
      const int multi = static_cast<int>(d.decode_symbol(c.gps_multi));
      if (multi == 1) {
        c.seq_gps[c.seq] += static_cast<std::uint64_t>(static_cast<std::int64_t>(c.gps.decode(d, c.seq_diff[c.seq], 1)));
        c.extreme[c.seq] = 0;
      } else if (multi < kMultiCodeFull) {
        std::int32_t diff;
        if (multi == 0) {
          diff = c.gps.decode(d, 0, 7);
          if (++c.extreme[c.seq] > 3) {
            c.seq_diff[c.seq] = diff;
            c.extreme[c.seq] = 0;
          }
        } else if (multi < kMulti) {
          diff = c.gps.decode(d, wrap_mul(multi, c.seq_diff[c.seq]), multi < 10 ? 2 : 3);
        } else if (multi == kMulti) {
          diff = c.gps.decode(d, wrap_mul(kMulti, c.seq_diff[c.seq]), 4);
          if (++c.extreme[c.seq] > 3) {
            c.seq_diff[c.seq] = diff;
            c.extreme[c.seq] = 0;
          }
        } else {
          const int neg = kMulti - multi;
          if (neg > kMultiMinus) {
            diff = c.gps.decode(d, wrap_mul(neg, c.seq_diff[c.seq]), 5);
          } else {
            diff = c.gps.decode(d, wrap_mul(kMultiMinus, c.seq_diff[c.seq]), 6);
            if (++c.extreme[c.seq] > 3) {
              c.seq_diff[c.seq] = diff;
              c.extreme[c.seq] = 0;
            }
          }
        }
        c.seq_gps[c.seq] += static_cast<std::uint64_t>(static_cast<std::int64_t>(diff));
      } else if (multi == kMultiCodeFull) {
        c.next = (c.next + 1) & 3u;
        const auto high = static_cast<std::uint32_t>(c.gps.decode(d, static_cast<std::int32_t>(c.seq_gps[c.seq] >> 32), 8));
        c.seq_gps[c.next] = (static_cast<std::uint64_t>(high) << 32) | d.read_int();
        c.seq = c.next;
        c.seq_diff[c.seq] = 0;
        c.extreme[c.seq] = 0;
      } else {
        c.seq = (c.seq + static_cast<unsigned>(multi - kMultiCodeFull)) & 3u;
        continue;
      }
    }
    return;
  }
}

void Point14Item::start_encode() {
  for (unsigned i = 0; i < kLayers; ++i) {
    out_[i].clear();
    enc_[i].start(&out_[i]);
    changed_[i] = false;
  }
}

void Point14Item::encode(const std::uint8_t* in, unsigned& context) {
  const Point14 p = Point14::unpack(in);
  Context* c = contexts_[current_].get();
  Point14* last = &c->prev;
  const unsigned lpr = (last->return_number == 1 ? 1u : 0u) +
                       (last->return_number >= last->number_of_returns ? 2u : 0u) + (last->gps_changed ? 4u : 0u);
  const unsigned channel = p.channel;
  if (channel != current_ && contexts_[channel] && contexts_[channel]->used) last = &contexts_[channel]->prev;
  const bool source_change = p.source != last->source;
  const bool gps_change = p.gps != last->gps;
  const bool angle_change = p.scan_angle != last->scan_angle;
  const unsigned last_n = last->number_of_returns, last_r = last->return_number;
  const unsigned n = p.number_of_returns, r = p.return_number;
  std::uint32_t changed = ((channel != current_ ? 1u : 0u) << 6) | ((source_change ? 1u : 0u) << 5) |
                          ((gps_change ? 1u : 0u) << 4) | ((angle_change ? 1u : 0u) << 3) |
                          ((n != last_n ? 1u : 0u) << 2);
  if (r != last_r) {
    if (r == (last_r + 1) % 16) changed |= 1;
    else if (r == (last_r + 15) % 16) changed |= 2;
    else changed |= 3;
  }
  enc_[kXY].encode_symbol(c->changed[lpr], changed);
  if (changed & (1u << 6)) {
    const int diff = static_cast<int>(channel) - static_cast<int>(current_);
    enc_[kXY].encode_symbol(c->channel, static_cast<std::uint32_t>(diff > 0 ? diff - 1 : diff + 4 - 1));
    if (!contexts_[channel] || !contexts_[channel]->used) {
      activate(channel, c->prev);
      last = &contexts_[channel]->prev;
    }
    current_ = channel;
    context = current_;
    c = contexts_[current_].get();
  }
  if (changed & (1u << 2)) enc_[kXY].encode_symbol(c->number_of_returns.at(last_n), n);
  if ((changed & 3u) == 3u) {
    if (gps_change) {
      enc_[kXY].encode_symbol(c->return_number.at(last_r), r);
    } else {
      const int diff = static_cast<int>(r) - static_cast<int>(last_r);
      enc_[kXY].encode_symbol(c->return_number_gps_same, static_cast<std::uint32_t>(diff > 1 ? diff - 2 : diff + 16 - 2));
    }
  }
  const unsigned m = kReturnMap6ctx[n][r], l = return_level8(n, r);
  const unsigned cpr = (r == 1 ? 2u : 0u) + (r >= n ? 1u : 0u);
  const unsigned idx = (m << 1) | (gps_change ? 1u : 0u);

  std::int32_t diff = wrap_sub(p.x, last->x);
  c->dx.encode(enc_[kXY], c->mx[idx].get(), diff, n == 1);
  c->mx[idx].add(diff);
  std::uint32_t k = c->dx.k();
  diff = wrap_sub(p.y, last->y);
  c->dy.encode(enc_[kXY], c->my[idx].get(), diff, (n == 1) + k_context(k, 20));
  c->my[idx].add(diff);

  k = (c->dx.k() + c->dy.k()) / 2;
  c->z.encode(enc_[kZ], c->last_z[l], p.z, (n == 1) + k_context(k, 18));
  c->last_z[l] = p.z;

  if (p.classification != last->classification) changed_[kClass] = true;
  const unsigned ccc = ((last->classification & 0x1Fu) << 1) + (cpr == 3 ? 1u : 0u);
  enc_[kClass].encode_symbol(c->classification.at(ccc), p.classification);

  const std::uint32_t last_flags = last->flags6(), flags = p.flags6();
  if (flags != last_flags) changed_[kFlags] = true;
  enc_[kFlags].encode_symbol(c->flags.at(last_flags), flags);

  if (p.intensity != last->intensity) changed_[kIntensity] = true;
  const unsigned ii = (cpr << 1) | (gps_change ? 1u : 0u);
  c->intensity.encode(enc_[kIntensity], c->last_intensity[ii], p.intensity, cpr);
  c->last_intensity[ii] = p.intensity;

  if (angle_change) {
    changed_[kAngle] = true;
    c->scan_angle.encode(enc_[kAngle], last->scan_angle, p.scan_angle, gps_change);
  }
  if (p.user_data != last->user_data) changed_[kUser] = true;
  enc_[kUser].encode_symbol(c->user_data.at(last->user_data / 4u), p.user_data);
  if (source_change) {
    changed_[kSource] = true;
    c->source.encode(enc_[kSource], last->source, p.source);
  }
  if (gps_change) {
    changed_[kGps] = true;
    write_gps(*c, p.gps);
  }
  *last = p;
  last->gps_changed = gps_change;
}

void Point14Item::write_gps(Context& c, std::uint64_t t) {
  Encoder& e = enc_[kGps];
  for (;;) {
    const std::int64_t diff64 = static_cast<std::int64_t>(t - c.seq_gps[c.seq]);
    const auto diff = static_cast<std::int32_t>(diff64);
    const bool fits = diff64 == static_cast<std::int64_t>(diff);
    auto other_sequence = [&]() -> int {
      for (unsigned i = 1; i < 4; ++i) {
        const std::int64_t o = static_cast<std::int64_t>(t - c.seq_gps[(c.seq + i) & 3u]);
        if (o == static_cast<std::int64_t>(static_cast<std::int32_t>(o))) return static_cast<int>(i);
      }
      return 0;
    };
    if (c.seq_diff[c.seq] == 0) {
      if (fits) {
        e.encode_symbol(c.gps_zero_diff, 0);
        c.gps.encode(e, 0, diff, 0);
        c.seq_diff[c.seq] = diff;
        c.extreme[c.seq] = 0;
      } else if (const int i = other_sequence(); i != 0) {
        e.encode_symbol(c.gps_zero_diff, static_cast<std::uint32_t>(i + 1));
        c.seq = (c.seq + static_cast<unsigned>(i)) & 3u;
        continue;
      } else {
        e.encode_symbol(c.gps_zero_diff, 1);
        c.gps.encode(e, static_cast<std::int32_t>(c.seq_gps[c.seq] >> 32), static_cast<std::int32_t>(t >> 32), 8);
        e.write_int(static_cast<std::uint32_t>(t));
        c.next = (c.next + 1) & 3u;
        c.seq = c.next;
        c.seq_diff[c.seq] = 0;
        c.extreme[c.seq] = 0;
      }
      c.seq_gps[c.seq] = t;
      return;
    }
    if (fits) {
      const std::int32_t multi = quantize(static_cast<float>(diff) / static_cast<float>(c.seq_diff[c.seq]));
      if (multi == 1) {
        e.encode_symbol(c.gps_multi, 1);
        c.gps.encode(e, c.seq_diff[c.seq], diff, 1);
        c.extreme[c.seq] = 0;
      } else if (multi > 0) {
        if (multi < kMulti) {
          e.encode_symbol(c.gps_multi, static_cast<std::uint32_t>(multi));
          c.gps.encode(e, wrap_mul(multi, c.seq_diff[c.seq]), diff, multi < 10 ? 2 : 3);
        } else {
          e.encode_symbol(c.gps_multi, kMulti);
          c.gps.encode(e, wrap_mul(kMulti, c.seq_diff[c.seq]), diff, 4);
          if (++c.extreme[c.seq] > 3) {
            c.seq_diff[c.seq] = diff;
            c.extreme[c.seq] = 0;
          }
        }
      } else if (multi < 0) {
        if (multi > kMultiMinus) {
          e.encode_symbol(c.gps_multi, static_cast<std::uint32_t>(kMulti - multi));
          c.gps.encode(e, wrap_mul(multi, c.seq_diff[c.seq]), diff, 5);
        } else {
          e.encode_symbol(c.gps_multi, kMulti - kMultiMinus);
          c.gps.encode(e, wrap_mul(kMultiMinus, c.seq_diff[c.seq]), diff, 6);
          if (++c.extreme[c.seq] > 3) {
            c.seq_diff[c.seq] = diff;
            c.extreme[c.seq] = 0;
          }
        }
      } else {
        e.encode_symbol(c.gps_multi, 0);
        c.gps.encode(e, 0, diff, 7);
        if (++c.extreme[c.seq] > 3) {
          c.seq_diff[c.seq] = diff;
          c.extreme[c.seq] = 0;
        }
      }
    } else if (const int i = other_sequence(); i != 0) {
      e.encode_symbol(c.gps_multi, static_cast<std::uint32_t>(kMultiCodeFull + i));
      c.seq = (c.seq + static_cast<unsigned>(i)) & 3u;
      continue;
    } else {
      e.encode_symbol(c.gps_multi, kMultiCodeFull);
      c.gps.encode(e, static_cast<std::int32_t>(c.seq_gps[c.seq] >> 32), static_cast<std::int32_t>(t >> 32), 8);
      e.write_int(static_cast<std::uint32_t>(t));
      c.next = (c.next + 1) & 3u;
      c.seq = c.next;
      c.seq_diff[c.seq] = 0;
      c.extreme[c.seq] = 0;
    }
    c.seq_gps[c.seq] = t;
    return;
  }
}

void Point14Item::finish(std::array<std::vector<std::uint8_t>, kLayers>& layers) {
  for (unsigned i = 0; i < kLayers; ++i) {
    // XY and Z are always stored; the other layers only if their value changed.
    if (i == kXY || i == kZ || changed_[i]) {
      enc_[i].done();
      layers[i].swap(out_[i]);
    } else {
      layers[i].clear();
    }
  }
}

// ---------------------------------------------------------------------------------------
// RGB14 / RGBNIR14

void Rgb14Item::activate(unsigned context, const std::uint16_t* from) {
  std::uint16_t copy[4] = {};
  std::memcpy(copy, from, nir_ ? 8 : 6);
  if (!contexts_[context]) contexts_[context] = std::make_unique<Context>();
  Context& c = *contexts_[context];
  c.rgb.reset();
  c.nir_used.reset();
  c.nir_diff[0].reset();
  c.nir_diff[1].reset();
  std::memcpy(c.last, copy, sizeof copy);
  c.used = true;
}

std::uint16_t* Rgb14Item::switch_to(unsigned context) {
  // As the format defines it: on a switch to a channel seen before in this chunk, this one
  // point is still predicted from the previous channel's last colour.
  std::uint16_t* last = contexts_[current_]->last;
  if (current_ != context) {
    current_ = context;
    if (!contexts_[current_] || !contexts_[current_]->used) {
      activate(current_, last);
      last = contexts_[current_]->last;
    }
  }
  return last;
}

void Rgb14Item::start_decode(const LayerBytes* bytes) {
  for (unsigned i = 0; i < layers(); ++i) {
    has_[i] = bytes[i].size > 0;
    if (has_[i]) dec_[i].start(bytes[i].data, bytes[i].size);
  }
}

void Rgb14Item::init(const std::uint8_t* raw, unsigned context) {
  for (auto& c : contexts_)
    if (c) c->used = false;
  std::uint16_t v[4] = {};
  std::memcpy(v, raw, nir_ ? 8 : 6);
  current_ = context;
  activate(current_, v);
}

void Rgb14Item::decode(std::uint8_t* out, unsigned context) {
  std::uint16_t* last = switch_to(context);
  Context& c = *contexts_[current_];
  std::uint16_t v[4];
  if (has_[0]) {
    c.rgb.decode(dec_[0], last, v);
    std::memcpy(last, v, 6);
  } else {
    std::memcpy(v, last, 6);
  }
  std::memcpy(out, v, 6);
  if (!nir_) return;
  if (has_[1]) {
    const std::uint32_t sym = dec_[1].decode_symbol(c.nir_used);
    std::uint16_t nir;
    if (sym & 1u) nir = fold8(static_cast<int>(dec_[1].decode_symbol(c.nir_diff[0])) + (last[3] & 255));
    else nir = last[3] & 0xFFu;
    if (sym & 2u) nir = static_cast<std::uint16_t>(nir | (fold8(static_cast<int>(dec_[1].decode_symbol(c.nir_diff[1])) + (last[3] >> 8)) << 8));
    else nir = static_cast<std::uint16_t>(nir | (last[3] & 0xFF00u));
    last[3] = nir;
  }
  std::memcpy(out + 6, &last[3], 2);
}

void Rgb14Item::start_encode() {
  for (unsigned i = 0; i < 2; ++i) {
    out_[i].clear();
    enc_[i].start(&out_[i]);
    changed_[i] = false;
  }
}

void Rgb14Item::encode(const std::uint8_t* in, unsigned context) {
  std::uint16_t* last = switch_to(context);
  Context& c = *contexts_[current_];
  std::uint16_t v[4] = {};
  std::memcpy(v, in, nir_ ? 8 : 6);
  if (c.rgb.encode(enc_[0], last, v) != 0) changed_[0] = true;
  if (nir_) {
    const std::uint32_t sym = ((last[3] & 0x00FFu) != (v[3] & 0x00FFu) ? 1u : 0u) |
                              ((last[3] & 0xFF00u) != (v[3] & 0xFF00u) ? 2u : 0u);
    enc_[1].encode_symbol(c.nir_used, sym);
    if (sym & 1u) enc_[1].encode_symbol(c.nir_diff[0], fold8((v[3] & 255) - (last[3] & 255)));
    if (sym & 2u) enc_[1].encode_symbol(c.nir_diff[1], fold8((v[3] >> 8) - (last[3] >> 8)));
    if (sym) changed_[1] = true;
  }
  std::memcpy(last, v, nir_ ? 8 : 6);
}

void Rgb14Item::finish(std::vector<std::uint8_t>* layers) {
  for (unsigned i = 0; i < this->layers(); ++i) {
    if (changed_[i]) {
      enc_[i].done();
      layers[i].swap(out_[i]);
    } else {
      layers[i].clear();
    }
  }
}

// ---------------------------------------------------------------------------------------
// BYTE14

void Byte14Item::activate(unsigned context, const std::uint8_t* from) {
  std::vector<std::uint8_t> copy(from, from + n_);
  if (!contexts_[context]) {
    contexts_[context] = std::make_unique<Context>();
    contexts_[context]->models.assign(n_, SymbolModel(256));
  }
  Context& c = *contexts_[context];
  for (auto& m : c.models) m.reset();
  c.last = std::move(copy);
  c.used = true;
}

std::uint8_t* Byte14Item::switch_to(unsigned context) {
  std::uint8_t* last = contexts_[current_]->last.data();
  if (current_ != context) {
    current_ = context;
    if (!contexts_[current_] || !contexts_[current_]->used) {
      activate(current_, last);
      last = contexts_[current_]->last.data();
    }
  }
  return last;
}

void Byte14Item::start_decode(const LayerBytes* layers) {
  for (unsigned i = 0; i < n_; ++i) {
    has_[i] = layers[i].size > 0;
    if (has_[i]) dec_[i].start(layers[i].data, layers[i].size);
  }
}

bool Byte14Item::failed() const {
  for (unsigned i = 0; i < n_; ++i)
    if (has_[i] && (dec_[i].overrun() || dec_[i].corrupt())) return true;
  return false;
}

void Byte14Item::init(const std::uint8_t* raw, unsigned context) {
  for (auto& c : contexts_)
    if (c) c->used = false;
  current_ = context;
  activate(current_, raw);
}

void Byte14Item::decode(std::uint8_t* out, unsigned context) {
  std::uint8_t* last = switch_to(context);
  Context& c = *contexts_[current_];
  for (unsigned i = 0; i < n_; ++i) {
    if (has_[i]) {
      out[i] = fold8(last[i] + static_cast<int>(dec_[i].decode_symbol(c.models[i])));
      last[i] = out[i];
    } else {
      out[i] = last[i];
    }
  }
}

void Byte14Item::start_encode() {
  for (unsigned i = 0; i < n_; ++i) {
    out_[i].clear();
    enc_[i].start(&out_[i]);
    changed_[i] = false;
  }
}

void Byte14Item::encode(const std::uint8_t* in, unsigned context) {
  std::uint8_t* last = switch_to(context);
  Context& c = *contexts_[current_];
  for (unsigned i = 0; i < n_; ++i) {
    const int diff = in[i] - last[i];
    enc_[i].encode_symbol(c.models[i], fold8(diff));
    if (diff != 0) {
      changed_[i] = true;
      last[i] = in[i];
    }
  }
}

void Byte14Item::finish(std::vector<std::uint8_t>* layers) {
  for (unsigned i = 0; i < n_; ++i) {
    if (changed_[i]) {
      enc_[i].done();
      layers[i].swap(out_[i]);
    } else {
      layers[i].clear();
    }
  }
}

}  // namespace sscreg::io::laz
