#pragma once
/// \file Buffered line-by-line reading from a ByteSource, with line numbers and byte
/// offsets for error messages (text formats, ASCII PLY and PCD bodies).

#include <cstdint>
#include <string_view>
#include <vector>

#include "core/io/byte_source.hpp"

namespace sscreg::io {

class LineReader {
 public:
  LineReader(const ByteSource& src, std::uint64_t start, std::uint64_t first_line_number = 1)
      : src_(src), buffer_start_(start), file_pos_(start), line_number_(first_line_number - 1) {}

  /// Next line without its end-of-line characters; false at the end of the source.
  Result<bool> next(std::string_view& line);
  /// 1-based number of the line last returned.
  std::uint64_t line_number() const { return line_number_; }
  /// Byte offset where the line last returned starts.
  std::uint64_t line_offset() const { return line_offset_; }
  /// Byte offset just after the line last returned (where the next one starts).
  std::uint64_t position() const { return buffer_start_ + pos_; }

 private:
  const ByteSource& src_;
  std::uint64_t buffer_start_ = 0;  // file offset of buffer_[0]
  std::vector<char> buffer_;
  std::size_t pos_ = 0;             // next unread byte in buffer_
  std::uint64_t file_pos_;          // next file byte to load
  std::uint64_t line_number_;
  std::uint64_t line_offset_ = 0;
  bool eof_ = false;
};

}  // namespace sscreg::io
