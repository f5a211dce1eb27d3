#include "core/io/line_reader.hpp"

#include <algorithm>
#include <cstring>

namespace sscreg::io {

namespace {
constexpr std::size_t kChunk = 1u << 20;
constexpr std::size_t kMaxLine = 1u << 20;
}  // namespace

Result<bool> LineReader::next(std::string_view& line) {
  while (true) {
    const char* begin = buffer_.data() + pos_;
    const std::size_t avail = buffer_.size() - pos_;
    const void* nl = avail ? std::memchr(begin, '\n', avail) : nullptr;
    if (nl != nullptr || (eof_ && avail > 0)) {
      const std::size_t len = nl ? static_cast<std::size_t>(static_cast<const char*>(nl) - begin) : avail;
      line_offset_ = buffer_start_ + pos_;
      pos_ += len + (nl ? 1 : 0);
      std::size_t n = len;
      if (n > 0 && begin[n - 1] == '\r') --n;
      line = std::string_view(begin, n);
      ++line_number_;
      return true;
    }
    if (eof_) return false;
    if (avail > kMaxLine) {
      return invalid_argument("{}: line {} starting at byte offset {} is longer than {} bytes; not a text point file?",
                              src_.name(), line_number_ + 1, buffer_start_ + pos_, kMaxLine);
    }
    // Keep the unfinished tail, load the next chunk after it.
    const std::uint64_t left = src_.size() > file_pos_ ? src_.size() - file_pos_ : 0;
    const std::size_t chunk = static_cast<std::size_t>(std::min<std::uint64_t>(kChunk, left));
    std::vector<char> next_buffer(avail + chunk);
    if (avail > 0) std::memcpy(next_buffer.data(), begin, avail);
    auto got = src_.read_at(file_pos_, std::span<std::byte>(reinterpret_cast<std::byte*>(next_buffer.data() + avail), chunk));
    if (!got.ok()) return got.status();
    next_buffer.resize(avail + *got);
    buffer_start_ += pos_;
    file_pos_ += *got;
    pos_ = 0;
    buffer_.swap(next_buffer);
    if (*got == 0) eof_ = true;
  }
}

}  // namespace sscreg::io
