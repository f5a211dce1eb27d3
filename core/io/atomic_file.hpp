#pragma once
/// \file A file written under a temporary name and renamed into place on commit, so a
/// reader (or a crash) never sees half a file.

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "core/base/status.hpp"

namespace sscreg::io {

/// Threading: one thread at a time.
class AtomicFile {
 public:
  /// Opens `path`.tmp-<pid>-<n> for writing; the directory must exist.
  static Result<AtomicFile> create(const std::string& path);

  AtomicFile(AtomicFile&& other) noexcept;
  AtomicFile& operator=(AtomicFile&& other) noexcept;
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  /// Removes the temporary file unless commit() succeeded.
  ~AtomicFile();

  /// Appends bytes (buffered).
  Status write(std::span<const std::byte> bytes);
  Status write(const std::string& text) {
    return write(std::span<const std::byte>(reinterpret_cast<const std::byte*>(text.data()), text.size()));
  }
  /// Overwrites bytes already written at `offset` (e.g. a header with final counts).
  Status write_at(std::uint64_t offset, std::span<const std::byte> bytes);
  /// Flushes, syncs and renames the file into place.
  Status commit();

  const std::string& path() const { return path_; }
  std::uint64_t bytes_written() const { return written_; }

 private:
  AtomicFile(int fd, std::string path, std::string tmp) : fd_(fd), path_(std::move(path)), tmp_(std::move(tmp)) {}
  Status flush();

  int fd_ = -1;
  std::string path_;
  std::string tmp_;
  std::vector<std::byte> buffer_;
  std::uint64_t written_ = 0;
};

}  // namespace sscreg::io
