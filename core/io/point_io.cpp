#include "core/io/point_io.hpp"

#include <algorithm>
#include <cctype>
#include <cstring>
#include <filesystem>

#include "core/io/las_io.hpp"
#include "core/io/pcd_io.hpp"
#include "core/io/ply_io.hpp"
#include "core/io/text_io.hpp"

namespace sscreg::io {

const char* format_name(Format f) {
  switch (f) {
    case Format::kLas: return "las";
    case Format::kLaz: return "laz";
    case Format::kPly: return "ply";
    case Format::kPcd: return "pcd";
    case Format::kText: return "text";
    case Format::kUnknown: break;
  }
  return "unknown";
}

namespace {

std::string lower_extension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext;
}

}  // namespace

Format format_from_extension(const std::string& path) {
  const std::string ext = lower_extension(path);
  if (ext == ".las") return Format::kLas;
  if (ext == ".laz") return Format::kLaz;
  if (ext == ".ply") return Format::kPly;
  if (ext == ".pcd") return Format::kPcd;
  if (ext == ".xyz" || ext == ".csv" || ext == ".txt" || ext == ".pts" || ext == ".asc") return Format::kText;
  return Format::kUnknown;
}


Format detect_format(const ByteSource& src) {
  std::byte head[512] = {};
  auto got = src.read_at(0, std::span<std::byte>(head, sizeof(head)));
  const std::size_t n = got.ok() ? *got : 0;
  const char* h = reinterpret_cast<const char*>(head);
  if (n >= 4 && std::memcmp(h, "LASF", 4) == 0) {
    if (n > 104 && (static_cast<unsigned>(head[104]) & 0xC0u)) return Format::kLaz;
    return Format::kLas;
  }
  if (n >= 4 && std::memcmp(h, "ply", 3) == 0 && (h[3] == '\n' || h[3] == '\r')) return Format::kPly;
  const std::string text(h, n);
  // PCD: a header of "#" comments and keywords; VERSION or FIELDS comes first.
  std::size_t pos = 0;
  while (pos < text.size() && text[pos] == '#') {
    const auto nl = text.find('\n', pos);
    if (nl == std::string::npos) break;
    pos = nl + 1;
  }
  if (text.compare(pos, 7, "VERSION") == 0 || text.compare(pos, 6, "FIELDS") == 0) return Format::kPcd;
  const Format by_ext = format_from_extension(src.name());
  if (by_ext != Format::kUnknown && by_ext != Format::kText) return Format::kUnknown;  // signature missing
  // Text: printable characters only.
  for (std::size_t i = 0; i < n; ++i) {
    const auto c = static_cast<unsigned char>(h[i]);
    if (c == 0 || (c < 32 && c != '\n' && c != '\r' && c != '\t')) return Format::kUnknown;
  }
  return n > 0 ? Format::kText : Format::kUnknown;
}

Result<std::unique_ptr<PointReader>> open_reader(std::unique_ptr<ByteSource> src, const ReadOptions& opts) {
  if (src->size() == 0) return invalid_argument("{}: empty file (0 bytes), expected a point cloud", src->name());
  const Format f = detect_format(*src);
  switch (f) {
    case Format::kLas:
    case Format::kLaz: return las::open_reader(std::move(src));
    case Format::kPly: return ply::open_reader(std::move(src));
    case Format::kPcd: return pcd::open_reader(std::move(src));
    case Format::kText: return text::open_reader(std::move(src), opts.text);
    case Format::kUnknown: break;
  }
  const Format by_ext = format_from_extension(src->name());
  if (by_ext == Format::kLas || by_ext == Format::kLaz) return las::open_reader(std::move(src));  // names the signature
  if (by_ext == Format::kPly)
    return invalid_argument("{}: byte offset 0: expected the PLY magic line 'ply', found something else", src->name());
  if (by_ext == Format::kPcd)
    return invalid_argument("{}: byte offset 0: expected a PCD header (VERSION or FIELDS line)", src->name());
  return invalid_argument("{}: unrecognised point cloud format: expected LAS ('LASF'), PLY ('ply'), PCD (VERSION/FIELDS) "
                          "or a text file of numbers",
                          src->name());
}

Result<std::unique_ptr<PointReader>> open_reader(const std::string& path, const ReadOptions& opts) {
  SSCREG_ASSIGN_OR_RETURN(auto src, open_file_source(path));
  return open_reader(std::move(src), opts);
}

Result<std::unique_ptr<PointWriter>> open_writer(const std::string& path, const WriteOptions& opts) {
  Format f = opts.format != Format::kUnknown ? opts.format : format_from_extension(path);
  switch (f) {
    case Format::kLas:
    case Format::kLaz: {
      las::LasHeader layout = opts.las ? *opts.las : las::choose_layout(cloud::kNone, Eigen::Vector3d::Zero());
      layout.compressed = f == Format::kLaz;
      return las::open_writer(path, std::move(layout));
    }
    case Format::kPly: return ply::open_writer(path, opts);
    case Format::kPcd: return pcd::open_writer(path, opts);
    case Format::kText: return text::open_writer(path, opts);
    case Format::kUnknown: break;
  }
  return invalid_argument("{}: cannot tell the output format from the extension; use .las, .laz, .ply, .pcd, .xyz, .csv or .txt",
                          path);
}

std::optional<std::size_t> trusted_point_count(const std::string& path, const PointReader& reader) {
  std::error_code ec;
  const std::uintmax_t bytes = std::filesystem::file_size(path, ec);
  const auto count = reader.info().point_count;
  if (!count || ec || *count > bytes / 2) return std::nullopt;
  return static_cast<std::size_t>(*count);
}

Result<cloud::Cloud> read_cloud(const std::string& path, const ReadOptions& opts) {
  SSCREG_ASSIGN_OR_RETURN(auto reader, open_reader(path, opts));
  cloud::Cloud all, batch;
  all.origin = reader->info().origin;
  bool first = true;
  while (true) {
    SSCREG_ASSIGN_OR_RETURN(std::size_t n, reader->read(batch, opts.batch_points));
    if (first) {
      all.extra_bytes_per_point = batch.extra_bytes_per_point;
      all.scalar_names = batch.scalar_names;
      all.resize(0, batch.attrs);
      all.origin = batch.origin;
      if (const auto count = trusted_point_count(path, *reader)) all.reserve(*count);  // once, not by doubling
      first = false;
    }
    if (n == 0) break;
    all.append(batch);
  }
  return all;
}

Status write_cloud(const std::string& path, const cloud::Cloud& c, const WriteOptions& opts) {
  WriteOptions o = opts;
  const Format f = o.format != Format::kUnknown ? o.format : format_from_extension(path);
  if ((f == Format::kLas || f == Format::kLaz) && !o.las) {
    Eigen::Vector3d offset = cloud::origin_for(c.bounds());
    offset = (offset / 1000.0).array().round() * 1000.0;
    o.las = las::choose_layout(c.attrs, offset);
    if (c.has(cloud::kExtraBytes)) o.las->record_length += c.extra_bytes_per_point;
  }
  SSCREG_ASSIGN_OR_RETURN(auto writer, open_writer(path, o));
  SSCREG_TRY(writer->write(c));
  return writer->close();
}

}  // namespace sscreg::io
