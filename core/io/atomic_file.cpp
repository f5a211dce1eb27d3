#include "core/io/atomic_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>

namespace sscreg::io {

namespace {
constexpr std::size_t kBufferSize = 4u << 20;
std::atomic<unsigned> g_counter{0};

Status write_all(int fd, const std::byte* p, std::size_t n, const std::string& path) {
  while (n > 0) {
    const ssize_t w = ::write(fd, p, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      return make_status(Code::kDataLoss, "{}: write failed: {}", path, std::strerror(errno));
    }
    p += w;
    n -= static_cast<std::size_t>(w);
  }
  return {};
}
}  // namespace

Result<AtomicFile> AtomicFile::create(const std::string& path) {
  const std::string tmp = fmt::format("{}.tmp-{}-{}", path, ::getpid(), g_counter++);
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return make_status(Code::kPermissionDenied, "{}: cannot create: {}", path, std::strerror(errno));
  return AtomicFile(fd, path, tmp);
}

AtomicFile::AtomicFile(AtomicFile&& o) noexcept
    : fd_(o.fd_), path_(std::move(o.path_)), tmp_(std::move(o.tmp_)), buffer_(std::move(o.buffer_)), written_(o.written_) {
  o.fd_ = -1;
}

AtomicFile& AtomicFile::operator=(AtomicFile&& o) noexcept {
  if (this != &o) {
    this->~AtomicFile();
    new (this) AtomicFile(std::move(o));
  }
  return *this;
}

AtomicFile::~AtomicFile() {
  if (fd_ >= 0) {
    ::close(fd_);
    ::unlink(tmp_.c_str());
  }
}

Status AtomicFile::flush() {
  if (buffer_.empty()) return {};
  Status s = write_all(fd_, buffer_.data(), buffer_.size(), path_);
  buffer_.clear();
  return s;
}

Status AtomicFile::write(std::span<const std::byte> bytes) {
  if (fd_ < 0) return internal_error("{}: write after commit", path_);
  written_ += bytes.size();
  if (buffer_.size() + bytes.size() > kBufferSize) {
    SSCREG_TRY(flush());
    if (bytes.size() >= kBufferSize) return write_all(fd_, bytes.data(), bytes.size(), path_);
  }
  buffer_.insert(buffer_.end(), bytes.begin(), bytes.end());
  return {};
}

Status AtomicFile::write_at(std::uint64_t offset, std::span<const std::byte> bytes) {
  SSCREG_TRY(flush());
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t w = ::pwrite(fd_, bytes.data() + done, bytes.size() - done, static_cast<off_t>(offset + done));
    if (w < 0) {
      if (errno == EINTR) continue;
      return make_status(Code::kDataLoss, "{}: write failed: {}", path_, std::strerror(errno));
    }
    done += static_cast<std::size_t>(w);
  }
  return {};
}

Status AtomicFile::commit() {
  SSCREG_TRY(flush());
  if (::fsync(fd_) != 0) return make_status(Code::kDataLoss, "{}: fsync failed: {}", path_, std::strerror(errno));
  ::close(fd_);
  fd_ = -1;
  if (std::rename(tmp_.c_str(), path_.c_str()) != 0) {
    const int err = errno;
    ::unlink(tmp_.c_str());
    return make_status(Code::kDataLoss, "{}: cannot move into place: {}", path_, std::strerror(err));
  }
  return {};
}

}  // namespace sscreg::io
