#include "core/io/ply_io.hpp"

#include <cmath>
#include <optional>

#include "core/io/atomic_file.hpp"
#include "core/io/field_map.hpp"
#include "core/io/line_reader.hpp"
#include "core/io/numbers.hpp"
#include "core/io/scalar_type.hpp"

namespace sscreg::io::ply {

namespace {

using cloud::Cloud;

ScalarType ply_type(std::string_view s) {
  if (s == "char" || s == "int8") return ScalarType::kI8;
  if (s == "uchar" || s == "uint8") return ScalarType::kU8;
  if (s == "short" || s == "int16") return ScalarType::kI16;
  if (s == "ushort" || s == "uint16") return ScalarType::kU16;
  if (s == "int" || s == "int32") return ScalarType::kI32;
  if (s == "uint" || s == "uint32") return ScalarType::kU32;
  if (s == "float" || s == "float32") return ScalarType::kF32;
  if (s == "double" || s == "float64") return ScalarType::kF64;
  return ScalarType::kInvalid;
}

const char* ply_type_name(ScalarType t) {
  switch (t) {
    case ScalarType::kI8: return "char";
    case ScalarType::kU8: return "uchar";
    case ScalarType::kI16: return "short";
    case ScalarType::kU16: return "ushort";
    case ScalarType::kI32: return "int";
    case ScalarType::kU32: return "uint";
    case ScalarType::kF32: return "float";
    case ScalarType::kF64: return "double";
    default: return "?";
  }
}

struct Property {
  std::string name;
  ScalarType type = ScalarType::kInvalid;
  bool is_list = false;
  ScalarType count_type = ScalarType::kInvalid;
};

struct Element {
  std::string name;
  std::uint64_t count = 0;
  std::vector<Property> props;
  std::uint64_t line = 0;
};

enum class Encoding { kAscii, kBinaryLE, kBinaryBE };

class PlyReader final : public PointReader {
 public:
  explicit PlyReader(std::unique_ptr<ByteSource> src) : src_(std::move(src)) {}

  Status init() {
    const std::string& file = src_->name();
    LineReader lines(*src_, 0);
    std::string_view line;
    bool have_format = false, ended = false;
    while (true) {
      SSCREG_ASSIGN_OR_RETURN(bool more, lines.next(line));
      if (!more) break;
      std::vector<std::string_view> tok;
      split_fields(line, ' ', [&](std::string_view t) { tok.push_back(t); });
      if (lines.line_number() == 1) {
        if (tok.size() != 1 || tok[0] != "ply")
          return invalid_argument("{}: line 1: expected the PLY magic 'ply'", file);
        continue;
      }
      if (tok.empty() || tok[0] == "comment" || tok[0] == "obj_info") continue;
      if (tok[0] == "format") {
        if (tok.size() < 2) return invalid_argument("{}: line {}: 'format' needs a value", file, lines.line_number());
        if (tok[1] == "ascii") encoding_ = Encoding::kAscii;
        else if (tok[1] == "binary_little_endian") encoding_ = Encoding::kBinaryLE;
        else if (tok[1] == "binary_big_endian") encoding_ = Encoding::kBinaryBE;
        else
          return invalid_argument("{}: line {}: unknown PLY format '{}', expected ascii, binary_little_endian or "
                                  "binary_big_endian", file, lines.line_number(), tok[1]);
        have_format = true;
        info_.format_detail = std::string(tok[1]);
      } else if (tok[0] == "element") {
        std::uint64_t count = 0;
        if (tok.size() != 3 || !parse_count(tok[2], count))
          return invalid_argument("{}: line {}: expected 'element NAME COUNT' with a non-negative integer count", file,
                                  lines.line_number());
        elements_.push_back({std::string(tok[1]), count, {}, lines.line_number()});
      } else if (tok[0] == "property") {
        if (elements_.empty())
          return invalid_argument("{}: line {}: 'property' before any 'element'", file, lines.line_number());
        Property p;
        if (tok.size() == 5 && tok[1] == "list") {
          p.is_list = true;
          p.count_type = ply_type(tok[2]);
          p.type = ply_type(tok[3]);
          p.name = std::string(tok[4]);
        } else if (tok.size() == 3) {
          p.type = ply_type(tok[1]);
          p.name = std::string(tok[2]);
        } else {
          return invalid_argument("{}: line {}: expected 'property TYPE NAME' or 'property list T T NAME'", file,
                                  lines.line_number());
        }
        if (p.type == ScalarType::kInvalid || (p.is_list && p.count_type == ScalarType::kInvalid))
          return invalid_argument("{}: line {}: unknown property type in '{}'", file, lines.line_number(), line);
        elements_.back().props.push_back(p);
      } else if (tok[0] == "end_header") {
        ended = true;
        break;
      } else {
        return invalid_argument("{}: line {}: unexpected header keyword '{}'", file, lines.line_number(), tok[0]);
      }
    }
    if (!ended) return make_status(Code::kDataLoss, "{}: truncated PLY header: no 'end_header' line", file);
    if (!have_format) return invalid_argument("{}: PLY header has no 'format' line", file);
    data_offset_ = lines.position();
    data_line_ = lines.line_number() + 1;

    std::size_t vi = elements_.size();
    for (std::size_t e = 0; e < elements_.size(); ++e)
      if (elements_[e].name == "vertex") vi = e;
    if (vi == elements_.size()) return invalid_argument("{}: PLY header declares no 'vertex' element", file);
    vertex_ = elements_[vi];
    std::vector<std::string> names;
    std::vector<bool> floats;
    for (const auto& p : vertex_.props) {
      floats.push_back(is_float(p.type));
      if (p.is_list)
        return unimplemented("{}: line {}: list property '{}' in the vertex element is not supported", file,
                             vertex_.line, p.name);
      names.push_back(p.name);
      stride_ += scalar_size(p.type);
    }
    map_ = build_field_map(names, floats);
    if (!map_.has_xyz) return invalid_argument("{}: the PLY vertex element lacks x, y and z properties", file);
    for (std::size_t k = 0; k < vertex_.props.size(); ++k) {
      const auto t = map_.targets[k];
      if ((t == Target::kRed || t == Target::kGreen || t == Target::kBlue) && vertex_.props[k].type == ScalarType::kU8)
        colour8_.push_back(k);
      if (t == Target::kX) coord_type_ = vertex_.props[k].type;
    }

    // Skip the elements before the vertices.
    pos_ = data_offset_;
    for (std::size_t e = 0; e < vi; ++e) SSCREG_TRY(skip_element(elements_[e]));
    if (encoding_ != Encoding::kAscii) {
      const std::uint64_t left = src_->size() - std::min(src_->size(), pos_);
      if (pos_ > src_->size() || (stride_ > 0 && vertex_.count > left / stride_)) {
        return make_status(Code::kDataLoss,
                           "{}: header declares {} vertices of {} bytes from byte offset {} but the file has only {} "
                           "bytes after it: truncated",
                           file, vertex_.count, stride_, pos_, left);
      }
    } else {
      ascii_ = std::make_unique<LineReader>(*src_, pos_, data_line_);
    }

    info_.path = file;
    info_.format = Format::kPly;
    info_.point_count = vertex_.count;
    info_.attrs = map_.attrs;
    info_.scalar_names = map_.scalar_names;
    info_.xyz_double = coord_type_ == ScalarType::kF64;
    // Float32 coordinates are kept exactly with a zero origin; others get one near the data.
    if (info_.xyz_double && vertex_.count > 0) {
      Cloud first;
      SSCREG_TRY(read_points(first, 1, /*peek=*/true));
      info_.origin = cloud::origin_for(first.absolute(0));
    }
    return {};
  }

  const CloudInfo& info() const override { return info_; }

  Result<std::size_t> read(Cloud& out, std::size_t max_points) override {
    SSCREG_TRY(read_points(out, max_points, false));
    return out.size();
  }

 private:
  Status skip_element(const Element& e) {
    if (encoding_ == Encoding::kAscii) {
      LineReader lr(*src_, pos_);
      std::string_view l;
      for (std::uint64_t i = 0; i < e.count; ++i) {
        SSCREG_ASSIGN_OR_RETURN(bool more, lr.next(l));
        if (!more) return make_status(Code::kDataLoss, "{}: truncated in element '{}'", src_->name(), e.name);
      }
      pos_ = lr.position();
      return {};
    }
    const bool swap = encoding_ == Encoding::kBinaryBE;
    bool has_list = false;
    std::uint64_t fixed = 0;
    for (const auto& p : e.props) {
      has_list = has_list || p.is_list;
      fixed += scalar_size(p.type);
    }
    if (!has_list) {  // fixed-size records: skip them at once
      const std::uint64_t left = src_->size() - std::min(src_->size(), pos_);
      if (fixed > 0 && e.count > left / fixed)
        return make_status(Code::kDataLoss, "{}: truncated in element '{}' ({} records of {} bytes)", src_->name(), e.name,
                           e.count, fixed);
      pos_ += e.count * fixed;
      return {};
    }
    for (std::uint64_t i = 0; i < e.count; ++i) {
      for (const auto& p : e.props) {
        if (!p.is_list) {
          pos_ += scalar_size(p.type);
          continue;
        }
        std::byte c[8];
        SSCREG_TRY(src_->read_exact(pos_, std::span<std::byte>(c, scalar_size(p.count_type)), "a PLY list count"));
        const double n = load_scalar(c, p.count_type, swap);
        pos_ += scalar_size(p.count_type) + static_cast<std::uint64_t>(n) * scalar_size(p.type);
      }
    }
    return {};
  }

  Status read_points(Cloud& out, std::size_t max_points, bool peek) {
    const std::uint64_t remaining = vertex_.count - next_;
    const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(remaining, max_points));
    out.origin = info_.origin;
    out.scalar_names = map_.scalar_names;
    out.resize(n, map_.attrs);
    if (n == 0) return {};
    const std::size_t nprops = vertex_.props.size();
    Eigen::Vector3d abs;
    auto finish_point = [&](std::size_t i) -> Status {
      if (!abs.allFinite()) {
        return invalid_argument("{}: vertex {}: coordinates ({}, {}, {}) are not finite", src_->name(), next_ + i,
                                abs.x(), abs.y(), abs.z());
      }
      for (std::size_t k : colour8_) {
        const auto t = map_.targets[k];
        auto& ch = out.rgb[i][t == Target::kRed ? 0 : (t == Target::kGreen ? 1 : 2)];
        ch = static_cast<std::uint16_t>(ch * 257);
      }
      out.xyz[i] = (abs - out.origin).cast<float>();
      return {};
    };
    if (encoding_ == Encoding::kAscii) {
      std::optional<LineReader> peek_copy;
      LineReader* lines = ascii_.get();
      if (peek) lines = &peek_copy.emplace(*ascii_);
      std::string_view line;
      for (std::size_t i = 0; i < n; ++i) {
        SSCREG_ASSIGN_OR_RETURN(bool more, lines->next(line));
        if (!more)
          return make_status(Code::kDataLoss, "{}: truncated: expected {} vertices, found {}", src_->name(),
                             vertex_.count, next_ + i);
        std::size_t k = 0;
        Status bad;
        split_fields(line, ' ', [&](std::string_view t) {
          if (k < nprops && bad.ok()) {
            double v = 0;
            if (!parse_double(t, v) || !std::isfinite(v)) {
              bad = invalid_argument("{}: line {}: property '{}' = '{}' is not a finite number", src_->name(),
                                     lines->line_number(), vertex_.props[k].name, t);
            } else {
              set_value(out, i, map_, k, v, abs);
            }
          }
          ++k;
        });
        SSCREG_TRY(bad);
        if (k < nprops)
          return invalid_argument("{}: line {}: expected {} values for a vertex, found {}", src_->name(),
                                  lines->line_number(), nprops, k);
        SSCREG_TRY(finish_point(i));
      }
    } else {
      const bool swap = encoding_ == Encoding::kBinaryBE;
      buffer_.resize(n * stride_);
      SSCREG_TRY(src_->read_exact(pos_, buffer_, "PLY vertices"));
      for (std::size_t i = 0; i < n; ++i) {
        const std::byte* r = buffer_.data() + i * stride_;
        for (std::size_t k = 0; k < nprops; ++k) {
          set_value(out, i, map_, k, load_scalar(r, vertex_.props[k].type, swap), abs);
          r += scalar_size(vertex_.props[k].type);
        }
        SSCREG_TRY(finish_point(i));
      }
      if (!peek) pos_ += n * stride_;
    }
    if (!peek) next_ += n;
    return {};
  }

  std::unique_ptr<ByteSource> src_;
  CloudInfo info_;
  Encoding encoding_ = Encoding::kAscii;
  std::vector<Element> elements_;
  Element vertex_;
  FieldMap map_;
  std::vector<std::size_t> colour8_;
  ScalarType coord_type_ = ScalarType::kF32;
  std::size_t stride_ = 0;
  std::uint64_t data_offset_ = 0, data_line_ = 0, pos_ = 0, next_ = 0;
  std::unique_ptr<LineReader> ascii_;
  std::vector<std::byte> buffer_;
};

ScalarType write_type(Target t, bool xyz_double) {
  switch (t) {
    case Target::kX: case Target::kY: case Target::kZ: return xyz_double ? ScalarType::kF64 : ScalarType::kF32;
    case Target::kGpsTime: case Target::kScalar: return ScalarType::kF64;
    case Target::kNx: case Target::kNy: case Target::kNz: case Target::kScanAngle: return ScalarType::kF32;
    case Target::kIntensity: case Target::kRed: case Target::kGreen: case Target::kBlue: case Target::kNir:
    case Target::kPointSourceId: return ScalarType::kU16;
    default: return ScalarType::kU8;
  }
}

constexpr int kCountWidth = 15;

class PlyWriter final : public PointWriter {
 public:
  PlyWriter(AtomicFile f, const WriteOptions& o) : file_(std::move(f)), opts_(o) {}

  Status write(const Cloud& c) override {
    if (!started_) {
      cols_ = columns_for(c);
      for (std::size_t k = 0; k < c.scalar_names.size(); ++k) {
        cols_.push_back(Target::kScalar);
        names_.push_back(c.scalar_names[k]);
      }
      xyz_double_ = opts_.xyz_double.value_or(!c.origin.isZero());
      attrs_ = c.attrs;
      SSCREG_TRY(file_.write(header(0)));
      started_ = true;
    }
    if (c.attrs != attrs_ || c.scalar_names.size() != names_.size())
      return invalid_argument("{}: point batches with different attributes", file_.path());
    if (opts_.ascii) {
      std::string text;
      for (std::size_t i = 0; i < c.size(); ++i) {
        std::size_t s = 0;
        for (std::size_t k = 0; k < cols_.size(); ++k) {
          const double v = get_value(c, i, cols_[k], cols_[k] == Target::kScalar ? s++ : 0);
          if (k) text += ' ';
          if (write_type(cols_[k], xyz_double_) == ScalarType::kF32) fmt::format_to(std::back_inserter(text), "{}", static_cast<float>(v));
          else fmt::format_to(std::back_inserter(text), "{}", v);
        }
        text += '\n';
      }
      SSCREG_TRY(file_.write(text));
    } else {
      std::size_t stride = 0;
      for (auto t : cols_) stride += scalar_size(write_type(t, xyz_double_));
      std::vector<std::byte> buf(c.size() * stride);
      for (std::size_t i = 0; i < c.size(); ++i) {
        std::byte* p = buf.data() + i * stride;
        std::size_t s = 0;
        for (auto t : cols_) {
          const ScalarType st = write_type(t, xyz_double_);
          store_scalar(p, st, get_value(c, i, t, t == Target::kScalar ? s++ : 0));
          p += scalar_size(st);
        }
      }
      SSCREG_TRY(file_.write(buf));
    }
    count_ += c.size();
    return {};
  }

  Status close() override {
    if (!started_) SSCREG_TRY(write(Cloud()));
    SSCREG_TRY(file_.write_at(0, std::span<const std::byte>(reinterpret_cast<const std::byte*>(header(count_).data()),
                                                             header(count_).size())));
    return file_.commit();
  }

 private:
  std::string header(std::uint64_t count) const {
    std::string h = "ply\n";
    h += opts_.ascii ? "format ascii 1.0\n" : "format binary_little_endian 1.0\n";
    h += "comment written by sscreg\n";
    h += fmt::format("element vertex {:0{}}\n", count, kCountWidth);
    std::size_t s = 0;
    for (auto t : cols_) {
      const std::string name = t == Target::kScalar ? names_[s++] : column_name(t);
      h += fmt::format("property {} {}\n", ply_type_name(write_type(t, xyz_double_)), name);
    }
    h += "end_header\n";
    return h;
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

Result<std::unique_ptr<PointReader>> open_reader(std::unique_ptr<ByteSource> src) {
  auto r = std::make_unique<PlyReader>(std::move(src));
  SSCREG_TRY(r->init());
  return std::unique_ptr<PointReader>(std::move(r));
}

Result<std::unique_ptr<PointWriter>> open_writer(const std::string& path, const WriteOptions& opts) {
  SSCREG_ASSIGN_OR_RETURN(AtomicFile f, AtomicFile::create(path));
  return std::unique_ptr<PointWriter>(std::make_unique<PlyWriter>(std::move(f), opts));
}

}  // namespace sscreg::io::ply
