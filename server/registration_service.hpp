#pragma once
/// \file sscreg.v1.Registration on the callback API. Each RPC authenticates, validates,
/// delegates to the stores or the scheduler and maps the Status; reactions never run the
/// pipeline (the scheduler's workers do).

#include <atomic>
#include <functional>
#include <map>
#include <thread>
#include <vector>
#include <mutex>
#include <string>

#include <grpcpp/grpcpp.h>

#include "server/auth/token_auth.hpp"
#include "server/blob/dir_blob_store.hpp"
#include "server/jobs/job_hub.hpp"
#include "server/jobs/job_scheduler.hpp"
#include "server/jobs/job_store.hpp"
#include "server/jobs/reference_holder.hpp"
#include "server/metrics/metrics.hpp"
#include "server/options.hpp"
#include "sscreg/v1/registration.grpc.pb.h"

namespace sscreg::server {

/// What the RPCs share. Threading: every member is safe from any thread.
struct ServiceCore {
  JobStore& store;
  DirBlobStore& blobs;
  const TokenAuth& auth;
  JobScheduler& scheduler;
  JobHub& hub;
  ReferenceHolder& reference;
  Metrics& metrics;
  LimitOptions limits;
  /// Builds (or reads from the cache) and swaps in a reference; blocking (called off the
  /// gRPC threads).
  std::function<Status(const std::vector<std::string>&)> load_reference;

  /// The caller from the `authorization` metadata.
  Result<Caller> caller(const grpc::CallbackServerContext* ctx) const;
  /// The job if the caller may see it (another tenant's job is NOT_FOUND, as if absent).
  Result<JobRecord> visible_job(const Caller& c, const std::string& id);
  /// Upload slots per tenant (limits.max_concurrent_uploads).
  Status acquire_upload(const std::string& tenant);
  void release_upload(const std::string& tenant);

  std::mutex mu;
  std::map<std::string, std::size_t> uploads;
};

class RegistrationService final : public v1::Registration::CallbackService {
 public:
  explicit RegistrationService(ServiceCore& core) : core_(core) {}

  grpc::ServerReadReactor<v1::SubmitRequest>* Submit(grpc::CallbackServerContext* ctx, v1::Job* response) override;
  grpc::ServerUnaryReactor* GetJob(grpc::CallbackServerContext* ctx, const v1::GetJobRequest* req, v1::Job* resp) override;
  grpc::ServerUnaryReactor* ListJobs(grpc::CallbackServerContext* ctx, const v1::ListJobsRequest* req,
                                     v1::ListJobsResponse* resp) override;
  grpc::ServerWriteReactor<v1::JobEvent>* WatchJob(grpc::CallbackServerContext* ctx, const v1::WatchJobRequest* req) override;
  grpc::ServerUnaryReactor* GetReport(grpc::CallbackServerContext* ctx, const v1::GetReportRequest* req, v1::Report* resp) override;
  grpc::ServerWriteReactor<v1::DownloadChunk>* Download(grpc::CallbackServerContext* ctx, const v1::DownloadRequest* req) override;
  grpc::ServerUnaryReactor* CancelJob(grpc::CallbackServerContext* ctx, const v1::CancelJobRequest* req, v1::Job* resp) override;
  grpc::ServerUnaryReactor* GetReference(grpc::CallbackServerContext* ctx, const v1::GetReferenceRequest* req,
                                         v1::ReferenceInfo* resp) override;
  grpc::ServerUnaryReactor* LoadReference(grpc::CallbackServerContext* ctx, const v1::LoadReferenceRequest* req,
                                          v1::ReferenceInfo* resp) override;
  ~RegistrationService() override;

 private:
  void fill_reference(v1::ReferenceInfo& out) const;
  ServiceCore& core_;
  std::atomic<bool> loading_{false};
  std::mutex loaders_mu_;
  std::vector<std::jthread> loaders_;
};

/// The reactors (upload_reactor.cpp, stream_reactors.cpp).
grpc::ServerReadReactor<v1::SubmitRequest>* make_upload_reactor(ServiceCore& core, grpc::CallbackServerContext* ctx,
                                                                Caller caller, v1::Job* response);
grpc::ServerWriteReactor<v1::JobEvent>* make_watch_reactor(ServiceCore& core, const JobRecord& job);
grpc::ServerWriteReactor<v1::DownloadChunk>* make_download_reactor(const std::string& path);
/// A reactor that finishes at once with `status`.
template <typename R>
R* finished_reactor(const grpc::Status& status);

}  // namespace sscreg::server
