#include "core/io/text_io.hpp"

#include <cmath>
#include <optional>

#include "core/io/atomic_file.hpp"
#include "core/io/field_map.hpp"
#include "core/io/line_reader.hpp"
#include "core/io/numbers.hpp"

namespace sscreg::io::text {

namespace {

using cloud::Cloud;

bool is_comment(std::string_view l) {
  while (!l.empty() && (l.front() == ' ' || l.front() == '\t')) l.remove_prefix(1);
  return l.empty() || l.front() == '#' || l.starts_with("//");
}

char detect_delimiter(std::string_view line) {
  if (line.find(',') != std::string_view::npos) return ',';
  if (line.find(';') != std::string_view::npos) return ';';
  if (line.find('\t') != std::string_view::npos) return '\t';
  return ' ';
}

std::vector<std::string> split(std::string_view line, char d) {
  std::vector<std::string> out;
  split_fields(line, d == '\t' ? ' ' : d, [&](std::string_view t) { out.emplace_back(t); });
  return out;
}

class TextReader final : public PointReader {
 public:
  TextReader(std::unique_ptr<ByteSource> src, TextOptions o) : src_(std::move(src)), opts_(std::move(o)) {}

  Status init() {
    const std::string& file = src_->name();
    LineReader lines(*src_, 0);
    std::string_view line;
    // The first line that is not a comment decides delimiter and header.
    std::uint64_t data_start = 0, data_line = 1;
    bool found = false;
    while (true) {
      SSCREG_ASSIGN_OR_RETURN(bool more, lines.next(line));
      if (!more) break;
      if (is_comment(line)) continue;
      found = true;
      delim_ = opts_.delimiter ? opts_.delimiter : detect_delimiter(line);
      const auto tokens = split(line, delim_);
      bool numeric = true;
      for (const auto& t : tokens) {
        double v;
        numeric = numeric && parse_double(t, v);
      }
      const bool header = opts_.has_header.value_or(!numeric);
      std::vector<std::string> names;
      if (!opts_.columns.empty()) {
        names = split(opts_.columns, ',');
      } else if (header) {
        names = tokens;
      } else {
        for (std::size_t k = 0; k < tokens.size(); ++k) {
          static const char* kDefault[] = {"x", "y", "z"};
          names.push_back(k < 3 ? kDefault[k] : fmt::format("col{}", k + 1));
        }
      }
      map_ = build_field_map(names);
      if (!map_.has_xyz) {
        return invalid_argument("{}: line {}: columns [{}] do not include x, y and z; name them with a header line or "
                                "a column spec (e.g. --columns x,y,z,intensity)",
                                file, lines.line_number(), fmt::join(names, ","));
      }
      data_start = header ? lines.position() : lines.line_offset();
      data_line = header ? lines.line_number() + 1 : lines.line_number();
      // Peek at the first data line for the origin.
      break;
    }
    if (!found) return invalid_argument("{}: no data lines (only comments or blank lines), expected x y z values", file);
    lines_.emplace(*src_, data_start, data_line);
    info_.path = file;
    info_.format = Format::kText;
    info_.format_detail = delim_ == ',' ? "comma separated" : delim_ == ';' ? "semicolon separated"
                        : delim_ == '\t' ? "tab separated" : "blank separated";
    info_.attrs = map_.attrs;
    info_.scalar_names = map_.scalar_names;
    info_.xyz_double = true;
    Cloud first;
    {
      LineReader peek = *lines_;
      SSCREG_TRY(read_points(first, 1, peek));
    }
    if (!first.empty()) info_.origin = cloud::origin_for(first.absolute(0));
    return {};
  }

  const CloudInfo& info() const override { return info_; }

  Result<std::size_t> read(Cloud& out, std::size_t max_points) override {
    SSCREG_TRY(read_points(out, max_points, *lines_));
    if (!out.empty() || done_) {
      int d = std::max(decimals_, 0);
      info_.scale = Eigen::Vector3d::Constant(std::pow(10.0, -d));
    }
    return out.size();
  }

 private:
  Status read_points(Cloud& out, std::size_t max_points, LineReader& lines) {
    out.origin = info_.origin;
    out.scalar_names = map_.scalar_names;
    out.resize(0, map_.attrs);
    std::string_view line;
    const std::size_t ncols = map_.targets.size();
    while (out.size() < max_points) {
      SSCREG_ASSIGN_OR_RETURN(bool more, lines.next(line));
      if (!more) {
        done_ = true;
        break;
      }
      if (is_comment(line)) continue;
      const std::size_t i = out.size();
      out.resize(i + 1);
      Eigen::Vector3d abs = Eigen::Vector3d::Zero();
      std::size_t k = 0;
      Status bad;
      split_fields(line, delim_ == '\t' ? ' ' : delim_, [&](std::string_view t) {
        if (!bad.ok()) return;
        if (k < ncols && map_.targets[k] != Target::kSkip) {
          double v = 0;
          if (!parse_double(t, v)) {
            bad = invalid_argument("{}: line {}, column {} ('{}'): expected a number, found '{}'", src_->name(),
                                   lines.line_number(), k + 1, column_label(k), t);
          } else if (!std::isfinite(v)) {
            bad = invalid_argument("{}: line {}, column {} ('{}'): value '{}' is not finite (NaN/Inf not allowed)",
                                   src_->name(), lines.line_number(), k + 1, column_label(k), t);
          } else {
            set_value(out, i, map_, k, v, abs);
            const auto tg = map_.targets[k];
            if (tg == Target::kX || tg == Target::kY || tg == Target::kZ) decimals_ = std::max(decimals_, decimals_of(t));
          }
        }
        ++k;
      });
      SSCREG_TRY(bad);
      if (k < ncols) {
        return invalid_argument("{}: line {}: expected {} columns, found {}", src_->name(), lines.line_number(), ncols, k);
      }
      out.xyz[i] = (abs - out.origin).cast<float>();
    }
    return {};
  }

  std::string column_label(std::size_t k) const {
    const auto t = map_.targets[k];
    return t == Target::kScalar ? map_.scalar_names[static_cast<std::size_t>(map_.scalar_slot[k])] : column_name(t);
  }

  std::unique_ptr<ByteSource> src_;
  TextOptions opts_;
  CloudInfo info_;
  FieldMap map_;
  char delim_ = ' ';
  int decimals_ = 0;
  bool done_ = false;
  std::optional<LineReader> lines_;
};

class TextWriter final : public PointWriter {
 public:
  TextWriter(AtomicFile f, const WriteOptions& o) : file_(std::move(f)), opts_(o) {
    double s = opts_.scale ? opts_.scale->minCoeff() : 0.001;
    if (!(s > 0.0) || !std::isfinite(s)) s = 0.001;
    decimals_ = std::clamp(static_cast<int>(std::ceil(-std::log10(s) - 1e-9)), 0, 12);
  }

  Status write(const Cloud& c) override {
    if (!started_) {
      cols_ = columns_for(c);
      for (const auto& n : c.scalar_names) { cols_.push_back(Target::kScalar); names_.push_back(n); }
      std::string h;
      std::size_t s = 0;
      for (std::size_t k = 0; k < cols_.size(); ++k) {
        if (k) h += opts_.delimiter;
        h += cols_[k] == Target::kScalar ? names_[s++] : column_name(cols_[k]);
      }
      h += '\n';
      SSCREG_TRY(file_.write(h));
      started_ = true;
    }
    std::string text;
    for (std::size_t i = 0; i < c.size(); ++i) {
      std::size_t s = 0;
      for (std::size_t k = 0; k < cols_.size(); ++k) {
        const auto t = cols_[k];
        if (k) text += opts_.delimiter;
        const double v = get_value(c, i, t, t == Target::kScalar ? s++ : 0);
        if (t == Target::kX || t == Target::kY || t == Target::kZ) fmt::format_to(std::back_inserter(text), "{:.{}f}", v, decimals_);
        else if (t == Target::kNx || t == Target::kNy || t == Target::kNz || t == Target::kScanAngle)
          fmt::format_to(std::back_inserter(text), "{}", static_cast<float>(v));
        else fmt::format_to(std::back_inserter(text), "{}", v);
      }
      text += '\n';
    }
    return file_.write(text);
  }

  Status close() override {
    if (!started_) SSCREG_TRY(write(Cloud()));
    return file_.commit();
  }

 private:
  AtomicFile file_;
  WriteOptions opts_;
  int decimals_ = 3;
  bool started_ = false;
  std::vector<Target> cols_;
  std::vector<std::string> names_;
};

}  // namespace

Result<std::unique_ptr<PointReader>> open_reader(std::unique_ptr<ByteSource> src, const TextOptions& opts) {
  auto r = std::make_unique<TextReader>(std::move(src), opts);
  SSCREG_TRY(r->init());
  return std::unique_ptr<PointReader>(std::move(r));
}

Result<std::unique_ptr<PointWriter>> open_writer(const std::string& path, const WriteOptions& opts) {
  SSCREG_ASSIGN_OR_RETURN(AtomicFile f, AtomicFile::create(path));
  return std::unique_ptr<PointWriter>(std::make_unique<TextWriter>(std::move(f), opts));
}

}  // namespace sscreg::io::text
