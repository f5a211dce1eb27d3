#pragma once
/// \file Streaming point readers and writers for every supported format, chosen by content
/// (readers) or by file name (writers). Memory stays bounded: points come in batches.

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/base/status.hpp"
#include "core/cloud/cloud.hpp"
#include "core/io/byte_source.hpp"
#include "core/io/las_header.hpp"

namespace sscreg::io {

enum class Format { kUnknown, kLas, kLaz, kPly, kPcd, kText };
const char* format_name(Format f);

/// Column layout for text files: names such as "x,y,z,intensity,gps_time"; "-" or "skip"
/// ignores a column. Empty: taken from the header line, else x,y,z then scalars col4...
struct TextOptions {
  std::string columns;      ///< comma-separated column names (see above)
  char delimiter = 0;       ///< 0: detect (comma, semicolon, tab, or white space)
  std::optional<bool> has_header;  ///< unset: detect (a first line that is not numeric)
};

struct ReadOptions {
  TextOptions text;
  std::size_t batch_points = 1u << 20;  ///< points per read() call by default
};

/// What a reader knows about its file before (and after) reading the points.
struct CloudInfo {
  std::string path;
  Format format = Format::kUnknown;
  std::string format_detail;               ///< e.g. "binary_little_endian", "DATA binary"
  std::optional<std::uint64_t> point_count;  ///< from the header; unset for text
  cloud::AttrSet attrs = cloud::kNone;     ///< attributes each batch carries
  std::uint16_t extra_bytes_per_point = 0;
  std::vector<std::string> scalar_names;   ///< named extra scalar columns (PLY/PCD/text)
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();  ///< origin every batch uses
  std::optional<cloud::Box> header_bounds;  ///< bounds the header declares
  std::optional<Eigen::Vector3d> scale;      ///< coordinate resolution (LAS scale; text decimals)
  bool xyz_double = true;                    ///< coordinates stored as float64 or scaled ints
  std::optional<las::LasHeader> las;         ///< full LAS header, VLRs, EVLRs
  std::uint64_t skipped_invalid = 0;         ///< NaN points dropped (PCD organised clouds)
};

/// Reads a file batch by batch. Threading: one thread at a time.
class PointReader {
 public:
  virtual ~PointReader() = default;
  virtual const CloudInfo& info() const = 0;
  /// Replaces `out` with the next at most `max_points` points (all batches share
  /// info().origin and info().attrs); returns the count, 0 at the end.
  virtual Result<std::size_t> read(cloud::Cloud& out, std::size_t max_points) = 0;
};

/// Writes points batch by batch; close() finishes the file (header counts and bounds) and
/// moves it into place atomically. A writer destroyed without close() leaves nothing.
class PointWriter {
 public:
  virtual ~PointWriter() = default;
  virtual Status write(const cloud::Cloud& batch) = 0;
  virtual Status close() = 0;
};

struct WriteOptions {
  Format format = Format::kUnknown;  ///< kUnknown: by extension (.las .ply .pcd .xyz .csv .txt)
  /// LAS: the layout to write (version, point format, scale, offset, VLRs, EVLRs); unset:
  /// chosen from the attributes (see las::choose_layout).
  std::optional<las::LasHeader> las;
  bool ascii = false;                ///< PLY/PCD: ascii instead of binary
  std::optional<bool> xyz_double;    ///< PLY/PCD: float64 coordinates (default: when origin != 0)
  std::optional<Eigen::Vector3d> scale;  ///< text: resolution (decides decimals; default 1 mm)
  char delimiter = ',';              ///< text
};

/// The format an output path asks for by its extension (kUnknown if none matches).
Format format_from_extension(const std::string& path);
/// Guesses the format from the first bytes (and, for text, the extension).
Format detect_format(const ByteSource& src);

/// Opens a reader for `path` (format from content).
Result<std::unique_ptr<PointReader>> open_reader(const std::string& path, const ReadOptions& opts = {});
/// Opens a reader over any byte source (uploads, memory, the fuzzer).
Result<std::unique_ptr<PointReader>> open_reader(std::unique_ptr<ByteSource> src, const ReadOptions& opts = {});

/// The header's point count of `path` when it can be trusted with memory: no file we read
/// stores a point in less than 2 bytes (LAZ reaches ~4; 2 is 15:1 on a 30-byte record), so a
/// count beyond half the file's size (a damaged or hostile header) gives nothing, and what a
/// trusted count reserves is no more than an honest file of that size would fill. For sizing
/// arrays before reading.
std::optional<std::size_t> trusted_point_count(const std::string& path, const PointReader& reader);

/// Opens a writer for `path` (format from options or extension).
Result<std::unique_ptr<PointWriter>> open_writer(const std::string& path, const WriteOptions& opts = {});

/// Reads a whole file into one cloud (convenience for tests and small inputs).
Result<cloud::Cloud> read_cloud(const std::string& path, const ReadOptions& opts = {});
/// Writes one cloud to a file.
Status write_cloud(const std::string& path, const cloud::Cloud& cloud, const WriteOptions& opts = {});

}  // namespace sscreg::io
