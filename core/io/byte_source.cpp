#include "core/io/byte_source.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

namespace sscreg::io {

Status ByteSource::read_exact(std::uint64_t offset, std::span<std::byte> dst, const char* what) const {
  SSCREG_ASSIGN_OR_RETURN(std::size_t got, read_at(offset, dst));
  if (got != dst.size()) {
    return make_status(Code::kDataLoss,
                       "{}: truncated while reading {} at byte offset {}: expected {} bytes, "
                       "found {} (file size {})",
                       name(), what, offset, dst.size(), got, size());
  }
  return {};
}

namespace {

class FileSource final : public ByteSource {
 public:
  FileSource(int fd, std::uint64_t size, std::string path) : fd_(fd), size_(size), path_(std::move(path)) {}
  ~FileSource() override { ::close(fd_); }
  FileSource(const FileSource&) = delete;
  FileSource& operator=(const FileSource&) = delete;

  std::uint64_t size() const override { return size_; }
  const std::string& name() const override { return path_; }

  Result<std::size_t> read_at(std::uint64_t offset, std::span<std::byte> dst) const override {
    std::size_t done = 0;
    while (done < dst.size()) {
      const ssize_t n = ::pread(fd_, dst.data() + done, dst.size() - done,
                                static_cast<off_t>(offset + done));
      if (n < 0) {
        if (errno == EINTR) continue;
        return make_status(Code::kDataLoss, "{}: read error at byte offset {}: {}", path_,
                           offset + done, std::strerror(errno));
      }
      if (n == 0) break;
      done += static_cast<std::size_t>(n);
    }
    return done;
  }

 private:
  int fd_;
  std::uint64_t size_;
  std::string path_;
};

class MemorySource final : public ByteSource {
 public:
  MemorySource(std::vector<std::byte> owned, std::span<const std::byte> view, std::string name)
      : owned_(std::move(owned)), view_(owned_.empty() ? view : std::span<const std::byte>(owned_)),
        name_(std::move(name)) {}
  std::uint64_t size() const override { return view_.size(); }
  const std::string& name() const override { return name_; }
  Result<std::size_t> read_at(std::uint64_t offset, std::span<std::byte> dst) const override {
    if (offset >= view_.size()) return std::size_t{0};
    const std::size_t n = std::min<std::uint64_t>(dst.size(), view_.size() - offset);
    if (n > 0) std::memcpy(dst.data(), view_.data() + offset, n);
    return n;
  }

 private:
  std::vector<std::byte> owned_;
  std::span<const std::byte> view_;
  std::string name_;
};

}  // namespace

Result<std::unique_ptr<ByteSource>> open_file_source(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0)
    return not_found("{}: cannot open: {}", path, std::strerror(errno));
  if (S_ISDIR(st.st_mode)) return invalid_argument("{}: is a directory, expected a point cloud file", path);
  if (!S_ISREG(st.st_mode)) return invalid_argument("{}: not a regular file", path);
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return make_status(Code::kPermissionDenied, "{}: cannot open: {}", path, std::strerror(errno));
  return std::unique_ptr<ByteSource>(
      std::make_unique<FileSource>(fd, static_cast<std::uint64_t>(st.st_size), path));
}

std::unique_ptr<ByteSource> memory_source(std::vector<std::byte> bytes, std::string name) {
  return std::make_unique<MemorySource>(std::move(bytes), std::span<const std::byte>(), std::move(name));
}

std::unique_ptr<ByteSource> borrowed_memory_source(std::span<const std::byte> bytes, std::string name) {
  return std::make_unique<MemorySource>(std::vector<std::byte>(), bytes, std::move(name));
}

}  // namespace sscreg::io
