#include "core/io/pcd_io.hpp"

#include <algorithm>
#include <cmath>
#include <optional>

#include "core/io/atomic_file.hpp"
#include "core/io/field_map.hpp"
#include "core/io/line_reader.hpp"
#include "core/io/numbers.hpp"
#include "core/io/scalar_type.hpp"

namespace sscreg::io::pcd {

namespace {

using cloud::Cloud;

enum class Data { kAscii, kBinary, kCompressed };

struct Field {
  std::string name;
  std::size_t size = 4;
  char type = 'F';
  std::size_t count = 1;
  ScalarType st = ScalarType::kF32;
  std::size_t offset = 0;     // within a binary record
  bool packed_rgb = false;    // PCL's rgb/rgba packed into 4 bytes
};

ScalarType pcd_type(char type, std::size_t size) {
  if (type == 'F') return size == 4 ? ScalarType::kF32 : size == 8 ? ScalarType::kF64 : ScalarType::kInvalid;
  if (type == 'I')
    return size == 1 ? ScalarType::kI8 : size == 2 ? ScalarType::kI16 : size == 4 ? ScalarType::kI32
         : size == 8 ? ScalarType::kI64 : ScalarType::kInvalid;
  if (type == 'U')
    return size == 1 ? ScalarType::kU8 : size == 2 ? ScalarType::kU16 : size == 4 ? ScalarType::kU32
         : size == 8 ? ScalarType::kU64 : ScalarType::kInvalid;
  return ScalarType::kInvalid;
}

class PcdReader final : public PointReader {
 public:
  explicit PcdReader(std::unique_ptr<ByteSource> src) : src_(std::move(src)) {}

  Status init() {
    const std::string& file = src_->name();
    LineReader lines(*src_, 0);
    std::string_view line;
    std::optional<std::uint64_t> width, height, points;
    std::vector<std::size_t> sizes, counts;
    std::vector<char> types;
    bool have_data = false;
    while (true) {
      SSCREG_ASSIGN_OR_RETURN(bool more, lines.next(line));
      if (!more) break;
      if (line.empty() || line[0] == '#') continue;
      std::vector<std::string_view> tok;
      split_fields(line, ' ', [&](std::string_view t) { tok.push_back(t); });
      if (tok.empty()) continue;
      const auto key = tok[0];
      const std::uint64_t ln = lines.line_number();
      auto numbers = [&](std::vector<std::size_t>& out) -> Status {
        for (std::size_t k = 1; k < tok.size(); ++k) {
          std::uint64_t v = 0;
          if (!parse_count(tok[k], v) || v > (1ull << 40))
            return invalid_argument("{}: line {}: {} value '{}' is not a non-negative integer below 2^40", file, ln, key,
                                    tok[k]);
          out.push_back(static_cast<std::size_t>(v));
        }
        return {};
      };
      auto one = [&](std::optional<std::uint64_t>& out) -> Status {
        std::vector<std::size_t> v;
        SSCREG_TRY(numbers(v));
        if (v.size() != 1) return invalid_argument("{}: line {}: {} takes one integer", file, ln, key);
        out = v[0];
        return {};
      };
      if (key == "VERSION" || key == "VIEWPOINT") continue;
      if (key == "FIELDS" || key == "COLUMNS") {
        for (std::size_t k = 1; k < tok.size(); ++k) fields_.push_back({std::string(tok[k])});
      } else if (key == "SIZE") {
        SSCREG_TRY(numbers(sizes));
      } else if (key == "TYPE") {
        for (std::size_t k = 1; k < tok.size(); ++k) types.push_back(tok[k].empty() ? '?' : tok[k][0]);
      } else if (key == "COUNT") {
        SSCREG_TRY(numbers(counts));
      } else if (key == "WIDTH") {
        SSCREG_TRY(one(width));
      } else if (key == "HEIGHT") {
        SSCREG_TRY(one(height));
      } else if (key == "POINTS") {
        SSCREG_TRY(one(points));
      } else if (key == "DATA") {
        if (tok.size() != 2) return invalid_argument("{}: line {}: expected 'DATA ascii|binary|binary_compressed'", file, ln);
        if (tok[1] == "ascii") data_ = Data::kAscii;
        else if (tok[1] == "binary") data_ = Data::kBinary;
        else if (tok[1] == "binary_compressed") data_ = Data::kCompressed;
        else return invalid_argument("{}: line {}: unknown DATA '{}', expected ascii, binary or binary_compressed", file, ln, tok[1]);
        info_.format_detail = "DATA " + std::string(tok[1]);
        have_data = true;
        break;
      } else {
        return invalid_argument("{}: line {}: unknown PCD header keyword '{}'", file, ln, key);
      }
    }
    if (!have_data) return make_status(Code::kDataLoss, "{}: truncated PCD header: no DATA line", file);
    data_offset_ = lines.position();
    data_line_ = lines.line_number() + 1;
    if (fields_.empty()) return invalid_argument("{}: PCD header has no FIELDS line", file);
    if (sizes.size() != fields_.size() || types.size() != fields_.size())
      return invalid_argument("{}: PCD header: FIELDS has {} entries but SIZE has {} and TYPE {}", file, fields_.size(),
                              sizes.size(), types.size());
    if (!counts.empty() && counts.size() != fields_.size())
      return invalid_argument("{}: PCD header: COUNT has {} entries, FIELDS {}", file, counts.size(), fields_.size());
    std::vector<std::string> names;
    std::vector<bool> floats;
    for (std::size_t k = 0; k < fields_.size(); ++k) {
      Field& f = fields_[k];
      f.size = sizes[k];
      f.type = types[k];
      f.count = counts.empty() ? 1 : counts[k];
      f.st = pcd_type(f.type, f.size);
      if (f.st == ScalarType::kInvalid)
        return invalid_argument("{}: PCD field '{}': unsupported TYPE {} with SIZE {}", file, f.name, f.type, f.size);
      f.offset = stride_;
      stride_ += f.size * f.count;
      f.packed_rgb = (f.name == "rgb" || f.name == "rgba") && f.size == 4 && f.count == 1;
      if (f.packed_rgb) continue;
      for (std::size_t c = 0; c < f.count; ++c) {
        names.push_back(f.name == "_" ? "_" : f.count == 1 ? f.name : fmt::format("{}_{}", f.name, c));
        floats.push_back(is_float(f.st));
      }
    }
    map_ = build_field_map(names, floats);
    // Column index of each field's first component in map_ (packed rgb has none).
    std::size_t col = 0;
    for (auto& f : fields_) {
      if (f.packed_rgb) {
        column_.push_back(SIZE_MAX);
        has_packed_rgb_ = true;
        continue;
      }
      column_.push_back(col);
      col += f.count;
    }
    if (!map_.has_xyz) return invalid_argument("{}: PCD fields lack x, y and z", file);
    if (!points) points = width.value_or(0) * height.value_or(1);
    count_ = *points;
    if (width && height && *width * *height != count_)
      return invalid_argument("{}: PCD header: WIDTH {} x HEIGHT {} differs from POINTS {}", file, *width, *height, count_);

    if (stride_values() > 100000)
      return invalid_argument("{}: PCD header declares {} values per point; more than 100000 is not a point cloud", file,
                              stride_values());
    const std::uint64_t available = src_->size() - std::min(src_->size(), data_offset_);
    if (data_ == Data::kBinary) {
      if (stride_ > 0 && count_ > available / stride_)
        return make_status(Code::kDataLoss,
                           "{}: header declares {} points of {} bytes from byte offset {} but the file has only {} "
                           "bytes after it: truncated",
                           file, count_, stride_, data_offset_, src_->size() - std::min(src_->size(), data_offset_));
    } else if (data_ == Data::kCompressed) {
      SSCREG_TRY(decompress());
    } else {
      ascii_.emplace(*src_, data_offset_, data_line_);
    }
    info_.path = file;
    info_.format = Format::kPcd;
    info_.point_count = count_;
    info_.attrs = map_.attrs | (has_packed_rgb_ ? cloud::kRgb : 0u);
    info_.scalar_names = map_.scalar_names;
    for (const auto& f : fields_)
      if (f.name == "x") info_.xyz_double = f.st == ScalarType::kF64;
    if (info_.xyz_double && count_ > 0) {
      Cloud first;
      SSCREG_TRY(read_points(first, 1, true));
      if (!first.empty()) info_.origin = cloud::origin_for(first.absolute(0));
    }
    return {};
  }

  const CloudInfo& info() const override { return info_; }

  Result<std::size_t> read(Cloud& out, std::size_t max_points) override {
    SSCREG_TRY(read_points(out, max_points, false));
    return out.size();
  }

 private:
  Status decompress() {
    std::byte sizes[8];
    SSCREG_TRY(src_->read_exact(data_offset_, sizes, "the binary_compressed size words"));
    const auto csize = load_le<std::uint32_t>(sizes), usize = load_le<std::uint32_t>(sizes + 4);
    if (csize > src_->size() - data_offset_ - 8)
      return make_status(Code::kDataLoss, "{}: byte offset {}: binary_compressed size {} exceeds the {} bytes left: truncated",
                         src_->name(), data_offset_, csize, src_->size() - data_offset_ - 8);
    // LZF expands at most ~100x: a larger claim is corrupt (and would allocate gigabytes).
    if (static_cast<std::uint64_t>(usize) > 300ull * csize + 1024)
      return invalid_argument("{}: byte offset {}: binary_compressed claims {} bytes from {} compressed bytes", src_->name(),
                              data_offset_ + 4, usize, csize);
    if (stride_ == 0 || usize / stride_ != count_ || usize % stride_ != 0)
      return invalid_argument("{}: byte offset {}: binary_compressed uncompressed size {} != {} points x {} bytes",
                              src_->name(), data_offset_ + 4, usize, count_, stride_);
    std::vector<std::byte> packed(csize);
    SSCREG_TRY(src_->read_exact(data_offset_ + 8, packed, "binary_compressed data"));
    std::vector<std::byte> soa(usize);
    SSCREG_TRY(lzf_decompress(packed, soa, src_->name() + ": binary_compressed data at byte offset " +
                                                std::to_string(data_offset_ + 8)));
    // Fields are stored one after another (all x, then all y, ...): interleave them.
    unpacked_.resize(usize);
    std::size_t at = 0;
    for (const auto& f : fields_) {
      const std::size_t fs = f.size * f.count;
      for (std::uint64_t i = 0; i < count_; ++i) std::memcpy(unpacked_.data() + i * stride_ + f.offset, soa.data() + at + i * fs, fs);
      at += fs * count_;
    }
    return {};
  }

  Status read_points(Cloud& out, std::size_t max_points, bool peek) {
    out.origin = info_.origin;
    out.scalar_names = map_.scalar_names;
    out.resize(0, info_.attrs);
    out.reserve(std::min<std::uint64_t>(max_points, count_ - next_));
    std::uint64_t consumed = 0;
    std::optional<LineReader> peek_copy;
    LineReader* lines = ascii_ ? &*ascii_ : nullptr;
    if (peek && lines) lines = &peek_copy.emplace(*ascii_);
    std::vector<double> values(map_.targets.size());
    std::uint32_t packed = 0;
    while (out.size() < max_points && next_ + consumed < count_) {
      const std::uint64_t index = next_ + consumed;
      if (data_ == Data::kAscii) {
        std::string_view line;
        SSCREG_ASSIGN_OR_RETURN(bool more, lines->next(line));
        if (!more)
          return make_status(Code::kDataLoss, "{}: truncated: header declares {} points, found {}", src_->name(), count_, index);
        std::size_t k = 0, field = 0, comp = 0;
        Status bad;
        split_fields(line, ' ', [&](std::string_view t) {
          if (field >= fields_.size() || !bad.ok()) { ++k; return; }
          const Field& f = fields_[field];
          double v = 0;
          if (!parse_double(t, v)) {
            bad = invalid_argument("{}: line {}: field '{}' = '{}' is not a number", src_->name(), lines->line_number(), f.name, t);
          } else if (f.packed_rgb) {
            if (f.type == 'F') { const float fv = static_cast<float>(v); std::memcpy(&packed, &fv, 4); }
            else packed = std::isfinite(v) ? static_cast<std::uint32_t>(std::clamp(v, 0.0, 4294967295.0)) : 0u;
          } else {
            values[column_[field] + comp] = v;
          }
          ++k;
          if (++comp >= f.count) { comp = 0; ++field; }
        });
        SSCREG_TRY(bad);
        if (field < fields_.size())
          return invalid_argument("{}: line {}: expected {} values, found {}", src_->name(), lines->line_number(), stride_values(), k);
      } else {
        const std::byte* r = nullptr;
        if (data_ == Data::kCompressed) {
          r = unpacked_.data() + index * stride_;
        } else {
          // Binary records are read a block at a time.
          if (index < block_first_ || index >= block_first_ + block_count_) {
            block_first_ = index;
            block_count_ = std::min<std::uint64_t>(std::max<std::size_t>(max_points, 1) + 1024, count_ - index);
            block_.resize(static_cast<std::size_t>(block_count_ * stride_));
            SSCREG_TRY(src_->read_exact(data_offset_ + index * stride_, block_, "PCD point records"));
          }
          r = block_.data() + (index - block_first_) * stride_;
        }
        for (std::size_t fi = 0; fi < fields_.size(); ++fi) {
          const Field& f = fields_[fi];
          if (f.packed_rgb) { packed = load_le<std::uint32_t>(r + f.offset); continue; }
          for (std::size_t c = 0; c < f.count; ++c) values[column_[fi] + c] = load_scalar(r + f.offset + c * f.size, f.st);
        }
      }
      ++consumed;
      // PCL marks missing returns of organised clouds with NaN coordinates: skip them.
      Eigen::Vector3d abs;
      const std::size_t i = out.size();
      out.resize(i + 1);
      for (std::size_t k = 0; k < values.size(); ++k) set_value(out, i, map_, k, values[k], abs);
      if (!abs.allFinite()) {
        out.resize(i);
        if (!peek) ++info_.skipped_invalid;
        continue;
      }
      if (has_packed_rgb_) {
        out.rgb[i] = {static_cast<std::uint16_t>(((packed >> 16) & 0xFF) * 257),
                      static_cast<std::uint16_t>(((packed >> 8) & 0xFF) * 257), static_cast<std::uint16_t>((packed & 0xFF) * 257)};
      }
      out.xyz[i] = (abs - out.origin).cast<float>();
    }
    if (!peek) next_ += consumed;
    return {};
  }

  std::size_t stride_values() const {
    std::size_t n = 0;
    for (const auto& f : fields_) n += f.count;
    return n;
  }

  std::unique_ptr<ByteSource> src_;
  CloudInfo info_;
  std::vector<Field> fields_;
  std::vector<std::size_t> column_;
  FieldMap map_;
  bool has_packed_rgb_ = false;
  Data data_ = Data::kAscii;
  std::size_t stride_ = 0;
  std::uint64_t count_ = 0, data_offset_ = 0, data_line_ = 0, next_ = 0;
  std::optional<LineReader> ascii_;
  std::vector<std::byte> unpacked_;
  std::vector<std::byte> block_;
  std::uint64_t block_first_ = 0, block_count_ = 0;
};

constexpr int kCountWidth = 15;

class PcdWriter final : public PointWriter {
 public:
  PcdWriter(AtomicFile f, const WriteOptions& o) : file_(std::move(f)), opts_(o) {}

  Status write(const Cloud& c) override {
    if (!started_) {
      cols_ = columns_for(c);
      for (const auto& n : c.scalar_names) { cols_.push_back(Target::kScalar); names_.push_back(n); }
      xyz_double_ = opts_.xyz_double.value_or(!c.origin.isZero());
      attrs_ = c.attrs;
      SSCREG_TRY(file_.write(header(0)));
      started_ = true;
    }
    if (c.attrs != attrs_ || c.scalar_names.size() != names_.size())
      return invalid_argument("{}: point batches with different attributes", file_.path());
    std::string text;
    std::vector<std::byte> buf;
    std::size_t stride = 0;
    for (auto t : cols_) stride += scalar_size(type_of(t));
    if (!opts_.ascii) buf.resize(c.size() * stride);
    for (std::size_t i = 0; i < c.size(); ++i) {
      std::size_t s = 0;
      std::byte* p = opts_.ascii ? nullptr : buf.data() + i * stride;
      for (std::size_t k = 0; k < cols_.size(); ++k) {
        const ScalarType st = type_of(cols_[k]);
        const double v = get_value(c, i, cols_[k], cols_[k] == Target::kScalar ? s++ : 0);
        if (opts_.ascii) {
          if (k) text += ' ';
          if (st == ScalarType::kF32) fmt::format_to(std::back_inserter(text), "{}", static_cast<float>(v));
          else fmt::format_to(std::back_inserter(text), "{}", v);
        } else {
          store_scalar(p, st, v);
          p += scalar_size(st);
        }
      }
      if (opts_.ascii) text += '\n';
    }
    SSCREG_TRY(opts_.ascii ? file_.write(text) : file_.write(buf));
    count_ += c.size();
    return {};
  }

  Status close() override {
    if (!started_) SSCREG_TRY(write(Cloud()));
    const std::string h = header(count_);
    SSCREG_TRY(file_.write_at(0, std::span<const std::byte>(reinterpret_cast<const std::byte*>(h.data()), h.size())));
    return file_.commit();
  }

 private:
  ScalarType type_of(Target t) const {
    switch (t) {
      case Target::kX: case Target::kY: case Target::kZ: return xyz_double_ ? ScalarType::kF64 : ScalarType::kF32;
      case Target::kGpsTime: case Target::kScalar: return ScalarType::kF64;
      // PCL reads intensity as float32 (exact for 16-bit values).
      case Target::kNx: case Target::kNy: case Target::kNz: case Target::kScanAngle: case Target::kIntensity:
        return ScalarType::kF32;
      case Target::kRed: case Target::kGreen: case Target::kBlue: case Target::kNir:
      case Target::kPointSourceId: return ScalarType::kU16;
      default: return ScalarType::kU8;
    }
  }
  static char type_char(ScalarType t) { return is_float(t) ? 'F' : 'U'; }

  std::string header(std::uint64_t count) const {
    std::string fields = "FIELDS", size = "SIZE", type = "TYPE", cnt = "COUNT";
    std::size_t s = 0;
    for (auto t : cols_) {
      const ScalarType st = type_of(t);
      std::string name = t == Target::kScalar ? names_[s++] : column_name(t);
      if (t == Target::kNx) name = "normal_x";
      if (t == Target::kNy) name = "normal_y";
      if (t == Target::kNz) name = "normal_z";
      fields += " " + name;
      size += fmt::format(" {}", scalar_size(st));
      type += fmt::format(" {}", type_char(st));
      cnt += " 1";
    }
    return fmt::format(
        "# .PCD v0.7 - Point Cloud Data file format (written by sscreg)\nVERSION 0.7\n{}\n{}\n{}\n{}\nWIDTH {:0{}}\n"
        "HEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {:0{}}\nDATA {}\n",
        fields, size, type, cnt, count, kCountWidth, count, kCountWidth, opts_.ascii ? "ascii" : "binary");
  }

  AtomicFile file_;
  WriteOptions opts_;
  bool started_ = false, xyz_double_ = false;
  cloud::AttrSet attrs_ = 0;
  std::vector<Target> cols_;
  std::vector<std::string> names_;
  std::uint64_t count_ = 0;
};

}  // namespace

Status lzf_decompress(std::span<const std::byte> in, std::span<std::byte> out, const std::string& what) {
  std::size_t ip = 0, op = 0;
  while (ip < in.size()) {
    const unsigned ctrl = static_cast<unsigned>(in[ip++]);
    if (ctrl < 32) {  // literal run of ctrl + 1 bytes
      const std::size_t len = ctrl + 1;
      if (ip + len > in.size() || op + len > out.size())
        return invalid_argument("{}: corrupt LZF stream (literal run at input byte {} overruns)", what, ip - 1);
      std::memcpy(out.data() + op, in.data() + ip, len);
      ip += len;
      op += len;
      continue;
    }
    std::size_t len = ctrl >> 5;
    if (len == 7) {
      if (ip >= in.size()) return invalid_argument("{}: corrupt LZF stream (truncated length at input byte {})", what, ip);
      len += static_cast<unsigned>(in[ip++]);
    }
    if (ip >= in.size()) return invalid_argument("{}: corrupt LZF stream (truncated reference at input byte {})", what, ip);
    const std::size_t back = ((ctrl & 0x1Fu) << 8) + static_cast<unsigned>(in[ip++]) + 1;
    len += 2;
    if (back > op || op + len > out.size())
      return invalid_argument("{}: corrupt LZF stream (back reference at input byte {} out of range)", what, ip - 2);
    for (std::size_t k = 0; k < len; ++k, ++op) out[op] = out[op - back];  // may overlap
  }
  if (op != out.size())
    return invalid_argument("{}: LZF stream decodes to {} bytes, expected {}", what, op, out.size());
  return {};
}

Result<std::unique_ptr<PointReader>> open_reader(std::unique_ptr<ByteSource> src) {
  auto r = std::make_unique<PcdReader>(std::move(src));
  SSCREG_TRY(r->init());
  return std::unique_ptr<PointReader>(std::move(r));
}

Result<std::unique_ptr<PointWriter>> open_writer(const std::string& path, const WriteOptions& opts) {
  SSCREG_ASSIGN_OR_RETURN(AtomicFile f, AtomicFile::create(path));
  return std::unique_ptr<PointWriter>(std::make_unique<PcdWriter>(std::move(f), opts));
}

}  // namespace sscreg::io::pcd
