#include "server/blob/dir_blob_store.hpp"

#include <algorithm>

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

#include "core/io/atomic_file.hpp"

namespace sscreg::server {

namespace fs = std::filesystem;

Sha256::Sha256() : ctx_(EVP_MD_CTX_new()) { EVP_DigestInit_ex(ctx_, EVP_sha256(), nullptr); }
Sha256::~Sha256() { EVP_MD_CTX_free(ctx_); }
void Sha256::update(const void* data, std::size_t n) { EVP_DigestUpdate(ctx_, data, n); }
std::string Sha256::hex() {
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  EVP_DigestFinal_ex(ctx_, md, &len);
  static const char* digits = "0123456789abcdef";
  std::string out;
  for (unsigned int i = 0; i < len; ++i) {
    out.push_back(digits[md[i] >> 4]);
    out.push_back(digits[md[i] & 15]);
  }
  return out;
}
std::string Sha256::of(const std::string& data) {
  Sha256 h;
  h.update(data.data(), data.size());
  return h.hex();
}

namespace {
Status sync_dir(const std::string& dir) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY);
  if (fd < 0) return make_status(Code::kInternal, "{}: cannot open directory: {}", dir, std::strerror(errno));
  const int rc = ::fsync(fd);
  ::close(fd);
  if (rc != 0) return make_status(Code::kInternal, "{}: fsync: {}", dir, std::strerror(errno));
  return {};
}
}  // namespace

UploadWriter::UploadWriter(std::string part_path, std::string final_path, int fd)
    : part_(std::move(part_path)), final_(std::move(final_path)), fd_(fd) {}

UploadWriter::~UploadWriter() {
  if (fd_ >= 0) ::close(fd_);
  if (!committed_) ::unlink(part_.c_str());
}

Status UploadWriter::append(const void* data, std::size_t n) {
  const char* p = static_cast<const char*>(data);
  std::size_t left = n;
  while (left > 0) {
    const ssize_t w = ::write(fd_, p, left);
    if (w < 0) {
      if (errno == EINTR) continue;
      return make_status(Code::kResourceExhausted, "{}: cannot store the upload: {}", part_, std::strerror(errno));
    }
    p += w;
    left -= static_cast<std::size_t>(w);
  }
  hash_.update(data, n);
  bytes_ += n;
  return {};
}

Status UploadWriter::commit() {
  if (::fsync(fd_) != 0) return make_status(Code::kInternal, "{}: fsync: {}", part_, std::strerror(errno));
  ::close(fd_);
  fd_ = -1;
  std::error_code ec;
  fs::create_directories(fs::path(final_).parent_path(), ec);
  if (::rename(part_.c_str(), final_.c_str()) != 0)
    return make_status(Code::kInternal, "{} -> {}: rename: {}", part_, final_, std::strerror(errno));
  committed_ = true;
  SSCREG_TRY(sync_dir(fs::path(final_).parent_path().string()));
  return sync_dir(fs::path(part_).parent_path().string());
}

Result<std::unique_ptr<DirBlobStore>> DirBlobStore::open(const std::string& root) {
  std::error_code ec;
  for (const char* sub : {"/uploads", "/jobs"}) {
    fs::create_directories(root + sub, ec);
    if (ec) return make_status(Code::kPermissionDenied, "{}{}: cannot create: {}", root, sub, ec.message());
  }
  auto store = std::unique_ptr<DirBlobStore>(new DirBlobStore(root));
  for (const auto& e : fs::directory_iterator(root + "/uploads", ec))
    if (e.path().extension() == ".part" && fs::remove(e.path(), ec)) ++store->removed_partials_;
  return store;
}

Result<std::unique_ptr<UploadWriter>> DirBlobStore::begin_upload(const std::string& id, const std::string& name) {
  std::string flat = name;  // a name under a subdirectory of the job's (sources/NAME) as one file name
  std::replace(flat.begin(), flat.end(), '/', '_');
  const std::string part = root_ + "/uploads/" + id + "." + flat + ".part";
  const int fd = ::open(part.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0640);
  if (fd < 0) return make_status(Code::kInternal, "{}: cannot create: {}", part, std::strerror(errno));
  return std::make_unique<UploadWriter>(part, job_dir(id) + "/" + name, fd);
}

Status DirBlobStore::put(const std::string& id, const std::string& name, const std::string& data) {
  std::error_code ec;
  fs::create_directories(job_dir(id), ec);
  SSCREG_ASSIGN_OR_RETURN(io::AtomicFile f, io::AtomicFile::create(job_dir(id) + "/" + name));
  SSCREG_TRY(f.write(data));
  return f.commit();
}

std::vector<std::string> DirBlobStore::job_ids() const {
  std::vector<std::string> ids;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(root_ + "/jobs", ec))
    if (e.is_directory()) ids.push_back(e.path().filename().string());
  return ids;
}

void DirBlobStore::remove(const std::string& id) {
  std::error_code ec;
  fs::remove_all(job_dir(id), ec);
}

}  // namespace sscreg::server
