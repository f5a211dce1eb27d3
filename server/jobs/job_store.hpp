#pragma once
/// \file The persisted job queue: what every daemon's scheduler claims from and every RPC
/// reads. SQLite is the embedded default; PostgreSQL (several daemons) implements the same
/// interface. States only move forward (QUEUED -> RUNNING -> SUCCEEDED | FAILED |
/// CANCELLED); an interrupted RUNNING job goes back to QUEUED as a new attempt.

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/base/status.hpp"

namespace sscreg::server {

/// Same numbering as sscreg.v1.JobState.
enum class JobState : int { kQueued = 1, kRunning = 2, kSucceeded = 3, kFailed = 4, kCancelled = 5 };
const char* job_state_name(JobState s);
inline bool is_terminal(JobState s) { return s == JobState::kSucceeded || s == JobState::kFailed || s == JobState::kCancelled; }

struct JobRecord {
  std::string id;
  std::string tenant;
  std::string name;
  JobState state = JobState::kQueued;
  std::string options_json = "{}";   ///< JobOptions as JSON (fragmentation, coarse, plain_gicp)
  int priority = 0;
  std::string source_path;           ///< the stored upload (a drive of several files: the first)
  std::vector<std::string> more_sources;  ///< the stored drive's other files, in order
  std::string trajectory_path;       ///< optional
  std::string stage = "queued";
  std::uint32_t fragments_done = 0, fragments_total = 0;
  double percent = 0.0;
  double created_at = 0.0, started_at = 0.0, finished_at = 0.0;  ///< unix seconds
  std::string error;
  /// A succeeded job's caveats (pipeline::outcome_warnings, one per line): "" when none.
  std::string warning;
  /// A succeeded job's fragments that did not register (of fragments_total).
  std::uint32_t fragments_failed = 0;
  std::uint64_t upload_bytes = 0;
  std::uint32_t attempts = 0;
  std::string stage_seconds_json = "{}";
  bool cancel_requested = false;
};

/// How a job ended, as finish() records it.
struct JobOutcome {
  JobState state = JobState::kSucceeded;
  std::string error;                    ///< FAILED / CANCELLED: why
  std::string stage_seconds_json = "{}";
  std::string warning;                  ///< SUCCEEDED: caveats, one per line ("" none)
  /// SUCCEEDED: the report's fragments and how many of them did not register.
  std::uint32_t fragments = 0, fragments_failed = 0;

  static JobOutcome succeeded(std::string stage_seconds_json, std::string warning = "", std::uint32_t fragments = 0,
                              std::uint32_t fragments_failed = 0) {
    JobOutcome o;
    o.stage_seconds_json = std::move(stage_seconds_json);
    o.warning = std::move(warning);
    o.fragments = fragments;
    o.fragments_failed = fragments_failed;
    return o;
  }
  /// FAILED or CANCELLED, and why.
  static JobOutcome ended(JobState state, std::string error) {
    JobOutcome o;
    o.state = state;
    o.error = std::move(error);
    return o;
  }
};

struct JobFilter {
  std::optional<std::string> tenant;   ///< unset: every tenant
  std::optional<JobState> state;
  std::size_t limit = 50;
  /// Page token: the last id of the previous page ("" for the first); the next page holds
  /// the jobs after it in (created_at, id) descending order.
  std::string page_token;
};

struct JobPage {
  std::vector<JobRecord> jobs;
  std::string next_page_token;
};

/// Threading: every method is safe to call from any thread.
class JobStore {
 public:
  virtual ~JobStore() = default;
  /// Inserts a new QUEUED job (durable when this returns).
  virtual Status create(const JobRecord& job) = 0;
  virtual Result<JobRecord> get(const std::string& id) = 0;
  /// Newest first.
  virtual Result<JobPage> list(const JobFilter& filter) = 0;
  /// Moves the best QUEUED job (priority, then age) to RUNNING, attempts + 1; none: nullopt.
  virtual Result<std::optional<JobRecord>> claim_next() = 0;
  virtual Status update_progress(const std::string& id, const std::string& stage, std::uint32_t done, std::uint32_t total,
                                 double percent) = 0;
  /// RUNNING (or QUEUED, for cancellation) -> a terminal state. A job already terminal is
  /// left as it is (FAILED_PRECONDITION): results are written once.
  virtual Status finish(const std::string& id, const JobOutcome& outcome) = 0;
  /// RUNNING -> QUEUED (drain on shutdown, or recovery).
  virtual Status requeue(const std::string& id) = 0;
  /// QUEUED -> CANCELLED at once; RUNNING: sets cancel_requested. Returns the job after.
  virtual Result<JobRecord> request_cancel(const std::string& id) = 0;
  /// At start: every RUNNING job (its daemon died) back to QUEUED; returns how many.
  virtual Result<std::size_t> requeue_interrupted() = 0;
  /// Jobs per state name ("queued", ...), every state present.
  virtual Result<std::map<std::string, std::size_t>> count_by_state() = 0;
  /// QUEUED + RUNNING jobs of a tenant (limits).
  virtual Result<std::size_t> count_active(const std::string& tenant) = 0;
};

/// SQLite in WAL mode at `path` (created with its schema when missing).
Result<std::unique_ptr<JobStore>> open_sqlite_job_store(const std::string& path);

/// PostgreSQL at `url` (libpq URL), shared by several daemons: `owner` names this daemon
/// (stable across its restarts), `lease_s` how long a claimed job stays its own without a
/// heartbeat. Schema migrations are applied at open.
Result<std::unique_ptr<JobStore>> open_pg_job_store(const std::string& url, const std::string& owner, double lease_s);

/// Unix time now, seconds.
double unix_now();

/// JobRecord::more_sources as the stores keep it (a JSON array of paths), and back; a value
/// that is not such an array reads as none.
std::string sources_json(const std::vector<std::string>& paths);
std::vector<std::string> sources_from_json(const std::string& text);

/// The drive's files as the client named them (JobSpec.files: stored as sources/NAME); empty
/// for a single-file or point-batch upload.
std::vector<std::string> client_file_names(const JobRecord& j);

}  // namespace sscreg::server
