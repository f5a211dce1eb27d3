#pragma once
/// \file Random-access byte sources (a file through pread, or memory) for the readers, so
/// that the same parsing code serves files larger than RAM, uploads and the fuzzer.

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "core/base/status.hpp"

namespace sscreg::io {

/// Read-only random access to a sequence of bytes.
/// Threading: read_at may be called from several threads at once.
class ByteSource {
 public:
  virtual ~ByteSource() = default;
  /// Total size in bytes.
  virtual std::uint64_t size() const = 0;
  /// Copies up to dst.size() bytes from `offset`; returns how many were copied (fewer only
  /// at the end of the source) or an I/O error.
  virtual Result<std::size_t> read_at(std::uint64_t offset, std::span<std::byte> dst) const = 0;
  /// Name used in error messages (the path, or "<memory>").
  virtual const std::string& name() const = 0;

  /// Reads exactly dst.size() bytes at `offset`, or fails with a message naming `what`,
  /// the offset and the number of bytes expected and found.
  Status read_exact(std::uint64_t offset, std::span<std::byte> dst, const char* what) const;
};

/// Opens a regular file. Directories, missing files and unreadable files fail with a
/// message naming the path.
Result<std::unique_ptr<ByteSource>> open_file_source(const std::string& path);

/// A source over bytes held in memory (copied).
std::unique_ptr<ByteSource> memory_source(std::vector<std::byte> bytes, std::string name = "<memory>");
/// A source over bytes owned by the caller, who keeps them alive while it is used.
std::unique_ptr<ByteSource> borrowed_memory_source(std::span<const std::byte> bytes,
                                                   std::string name = "<memory>");

/// Little-endian field access into a byte buffer (LAS, PLY binary_little_endian, PCD).
template <typename T>
inline T load_le(const std::byte* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}
template <typename T>
inline void store_le(std::byte* p, T v) {
  std::memcpy(p, &v, sizeof(T));
}

}  // namespace sscreg::io
