#pragma once
/// \file K job slots popping the persisted queue; every job runs its fragments in one shared
/// compute pool (a tbb::task_arena). Cancellation is a stop_token checked by the pipeline
/// between stages and fragments. On drain, running jobs get a grace period, then are stopped
/// and re-queued (not cancelled: nobody asked for that).

#include <atomic>
#include <condition_variable>
#include <map>
#include <memory>
#include <mutex>
#include <stop_token>
#include <thread>
#include <vector>

#include <tbb/task_arena.h>

#include "server/blob/dir_blob_store.hpp"
#include "server/jobs/job_hub.hpp"
#include "core/pipeline/config.hpp"
#include "server/jobs/job_store.hpp"
#include "server/jobs/reference_holder.hpp"
#include "server/metrics/metrics.hpp"

namespace sscreg::server {

/// Threading: start/stop from the owner; notify/cancel from any thread.
class JobScheduler {
 public:
  /// Every job starts from `defaults` (parameters) and `default_flags` (where the job's
  /// options leave a flag unset).
  JobScheduler(JobStore& store, DirBlobStore& blobs, ReferenceHolder& reference, JobHub& hub, Metrics& metrics, int workers,
               int threads, pipeline::RegisterOptions defaults = {}, pipeline::RegisterConfig default_flags = {});
  ~JobScheduler();

  /// The parameters every job starts from (a job's settings are read over them).
  const pipeline::RegisterOptions& defaults() const { return defaults_; }

  void start();
  /// Wakes an idle worker (a job was queued).
  void notify();
  /// Stops a running job (its worker marks it cancelled); false when it is not running here.
  bool cancel_running(const std::string& id);
  /// Stops claiming; waits up to `grace_s` for running jobs, then stops them and re-queues.
  void stop(double grace_s);

 private:
  void worker_loop(std::stop_token st);
  void run(JobRecord job, std::stop_token worker_stop);

  JobStore& store_;
  DirBlobStore& blobs_;
  ReferenceHolder& reference_;
  JobHub& hub_;
  Metrics& metrics_;
  int workers_;
  pipeline::RegisterOptions defaults_;
  pipeline::RegisterConfig default_flags_;
  tbb::task_arena arena_;
  std::mutex mu_;
  std::condition_variable_any cv_;
  std::uint64_t wakeups_ = 0;
  std::map<std::string, std::stop_source> running_;  ///< job id -> its stop
  std::atomic<bool> draining_{false};
  std::vector<std::jthread> threads_;
};

}  // namespace sscreg::server
