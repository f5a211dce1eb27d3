#pragma once
/// \file The client side of sscreg.v1.Registration, used by the CLI's remote verbs and the
/// integration tests: uploads stream a file in 1 MiB chunks after a JobSpec with its size
/// and SHA-256; errors come back as core Status values with the server's message.

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/base/status.hpp"
#include "core/cloud/cloud.hpp"
#include "sscreg/v1/registration.grpc.pb.h"

namespace sscreg::client {

struct Connection {
  std::string address = "127.0.0.1:50051";
  std::string token;    ///< bearer token ("" without auth)
  std::string tls_ca;   ///< PEM file of the CA: TLS on when set
  double deadline_s = 0;  ///< per unary call (0: none)
};

struct SubmitArgs {
  std::string file;
  /// Further files of the same drive (tiles, or a long drive split): sent as JobSpec.files
  /// with `file`, in this order, and registered as one drive.
  std::vector<std::string> more_files;
  std::string name;
  std::string trajectory;  ///< optional trajectory CSV
  v1::JobOptions options;
  /// Upload progress: (bytes sent, total).
  std::function<void(std::uint64_t, std::uint64_t)> progress;
};

/// Threading: one call at a time per instance.
class RemoteClient {
 public:
  static Result<std::unique_ptr<RemoteClient>> connect(const Connection& c);

  Result<v1::Job> submit(const SubmitArgs& a);
  /// Uploads a drive as point batches (a scanner's live feed) instead of a file: `a.file` and
  /// `a.more_files` unused; JobSpec.sha256 is that of the batches' payloads.
  /// `checksum_last`: the payloads' SHA-256 goes after the last batch (points_sha256), as a
  /// live feed sends it, instead of in the JobSpec.
  Result<v1::Job> submit_points(const SubmitArgs& a, const std::vector<v1::PointBatch>& batches, bool checksum_last = false);
  Result<v1::Job> get(const std::string& id);
  Result<v1::ListJobsResponse> list(v1::JobState state, std::uint32_t page_size, const std::string& page_token);
  /// Calls `on_event` for every event until the job ends; returns the last job.
  Result<v1::Job> watch(const std::string& id, const std::function<void(const v1::Job&)>& on_event);
  Result<v1::Report> report(const std::string& id);
  /// Streams an artefact to `out_path` (written to a temporary, renamed when complete).
  Status download(const std::string& id, const std::string& artifact, const std::string& out_path);
  Result<v1::Job> cancel(const std::string& id);
  Result<v1::ReferenceInfo> reference();
  /// grpc.health.v1 status of the daemon ("SERVING", "NOT_SERVING", ...).
  Result<std::string> health();
  /// Admin: loads and swaps in another reference; returns when it serves.
  Result<v1::ReferenceInfo> load_reference(const std::vector<std::string>& files);

  v1::Registration::Stub& stub() { return *stub_; }

 private:
  void prepare(grpc::ClientContext& ctx, bool unary) const;
  /// Submit: sends `first` (the JobSpec) and what `send` writes after it (each Write false once
  /// the server ended the call: its status says why); the accepted job.
  Result<v1::Job> upload(const v1::SubmitRequest& first, const std::function<void(grpc::ClientWriter<v1::SubmitRequest>&)>& send);
  Connection conn_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Registration::Stub> stub_;
};

/// A cloud with GPS times as PointBatch messages of at most `per_batch` points each: its origin,
/// its float local coordinates and its times.
std::vector<v1::PointBatch> point_batches(const cloud::Cloud& c, std::size_t per_batch = 65536);

/// The SHA-256 of a file, lower-case hex.
Result<std::string> sha256_file(const std::string& path);

}  // namespace sscreg::client
