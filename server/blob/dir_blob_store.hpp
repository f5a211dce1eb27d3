#pragma once
/// \file Blobs on a directory: uploads stream into uploads/<id>.part (hashed as they come),
/// and become jobs/<id>/<name> by fsync + rename only once verified; job outputs live in
/// jobs/<id>/out/. A daemon killed mid-upload leaves only a .part, removed at the next start.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <openssl/evp.h>

#include "core/base/status.hpp"

namespace sscreg::server {

/// Incremental SHA-256 (OpenSSL EVP), lower-case hex.
class Sha256 {
 public:
  Sha256();
  ~Sha256();
  Sha256(const Sha256&) = delete;
  Sha256& operator=(const Sha256&) = delete;
  void update(const void* data, std::size_t n);
  std::string hex();  ///< finishes; call once
  static std::string of(const std::string& data);

 private:
  EVP_MD_CTX* ctx_;
};

/// One upload in progress. Threading: one thread at a time.
class UploadWriter {
 public:
  UploadWriter(std::string part_path, std::string final_path, int fd);
  ~UploadWriter();  ///< not committed: the .part is removed
  UploadWriter(const UploadWriter&) = delete;
  UploadWriter& operator=(const UploadWriter&) = delete;

  Status append(const void* data, std::size_t n);
  std::uint64_t bytes() const { return bytes_; }
  /// Finishes the hash (call once, before commit).
  std::string sha256() { return hash_.hex(); }
  /// fsync, rename into place, fsync the directory.
  Status commit();
  const std::string& final_path() const { return final_; }

 private:
  std::string part_, final_;
  int fd_;
  std::uint64_t bytes_ = 0;
  Sha256 hash_;
  bool committed_ = false;
};

/// Threading: safe from any thread (distinct job ids).
class DirBlobStore {
 public:
  /// Creates root/uploads and root/jobs; removes partial uploads left by a killed daemon.
  static Result<std::unique_ptr<DirBlobStore>> open(const std::string& root);

  /// Starts the upload of jobs/<id>/<name> (`name` may hold a subdirectory: sources/A.las).
  Result<std::unique_ptr<UploadWriter>> begin_upload(const std::string& id, const std::string& name);
  /// Writes a small file atomically into jobs/<id>/.
  Status put(const std::string& id, const std::string& name, const std::string& data);
  std::string job_dir(const std::string& id) const { return root_ + "/jobs/" + id; }
  std::string output_dir(const std::string& id) const { return job_dir(id) + "/out"; }
  /// Removes a job's blobs (rejected uploads).
  void remove(const std::string& id);
  std::size_t removed_partials() const { return removed_partials_; }
  /// Ids of every job directory present.
  std::vector<std::string> job_ids() const;

 private:
  explicit DirBlobStore(std::string root) : root_(std::move(root)) {}
  std::string root_;
  std::size_t removed_partials_ = 0;
};

}  // namespace sscreg::server
