#include <sqlite3.h>

#include <chrono>
#include <filesystem>
#include <mutex>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "server/jobs/job_store.hpp"

namespace sscreg::server {

const char* job_state_name(JobState s) {
  switch (s) {
    case JobState::kQueued: return "queued";
    case JobState::kRunning: return "running";
    case JobState::kSucceeded: return "succeeded";
    case JobState::kFailed: return "failed";
    case JobState::kCancelled: return "cancelled";
  }
  return "unknown";
}

double unix_now() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

std::string sources_json(const std::vector<std::string>& paths) { return nlohmann::json(paths).dump(); }

std::vector<std::string> client_file_names(const JobRecord& j) {
  const std::filesystem::path first(j.source_path);
  if (first.parent_path().filename() != "sources") return {};
  std::vector<std::string> names = {first.filename().string()};
  for (const auto& p : j.more_sources) names.push_back(std::filesystem::path(p).filename().string());
  return names;
}

std::vector<std::string> sources_from_json(const std::string& text) {
  const auto j = nlohmann::json::parse(text, nullptr, false);
  std::vector<std::string> out;
  if (j.is_array())
    for (const auto& p : j)
      if (p.is_string()) out.push_back(p.get<std::string>());
  return out;
}

namespace {

constexpr const char* kSchema = R"sql(
CREATE TABLE IF NOT EXISTS schema_version (version INTEGER NOT NULL);
CREATE TABLE IF NOT EXISTS jobs (
  id TEXT PRIMARY KEY,
  tenant TEXT NOT NULL,
  name TEXT NOT NULL,
  state INTEGER NOT NULL,
  options_json TEXT NOT NULL,
  priority INTEGER NOT NULL,
  source_path TEXT NOT NULL,
  trajectory_path TEXT NOT NULL,
  stage TEXT NOT NULL,
  fragments_done INTEGER NOT NULL,
  fragments_total INTEGER NOT NULL,
  percent REAL NOT NULL,
  created_at REAL NOT NULL,
  started_at REAL NOT NULL,
  finished_at REAL NOT NULL,
  error TEXT NOT NULL,
  upload_bytes INTEGER NOT NULL,
  attempts INTEGER NOT NULL,
  stage_seconds_json TEXT NOT NULL,
  cancel_requested INTEGER NOT NULL,
  more_sources_json TEXT NOT NULL DEFAULT '[]',
  warning TEXT NOT NULL DEFAULT '',
  fragments_failed INTEGER NOT NULL DEFAULT 0
);
CREATE INDEX IF NOT EXISTS jobs_queue ON jobs (state, priority DESC, created_at);
CREATE INDEX IF NOT EXISTS jobs_tenant ON jobs (tenant, created_at DESC);
)sql";

constexpr const char* kColumns =
    "id, tenant, name, state, options_json, priority, source_path, trajectory_path, stage, fragments_done, "
    "fragments_total, percent, created_at, started_at, finished_at, error, upload_bytes, attempts, "
    "stage_seconds_json, cancel_requested, more_sources_json, warning, fragments_failed";

// A prepared statement, finalized on scope exit.
class Stmt {
 public:
  Stmt(sqlite3* db, const std::string& sql) { rc_ = sqlite3_prepare_v2(db, sql.c_str(), -1, &s_, nullptr); }
  ~Stmt() { sqlite3_finalize(s_); }
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;
  bool ok() const { return rc_ == SQLITE_OK; }
  sqlite3_stmt* get() { return s_; }
  void bind(int i, const std::string& v) { sqlite3_bind_text(s_, i, v.c_str(), static_cast<int>(v.size()), SQLITE_TRANSIENT); }
  void bind(int i, double v) { sqlite3_bind_double(s_, i, v); }
  void bind(int i, std::int64_t v) { sqlite3_bind_int64(s_, i, v); }
  int step() { return sqlite3_step(s_); }

 private:
  sqlite3_stmt* s_ = nullptr;
  int rc_ = SQLITE_ERROR;
};

std::string text(sqlite3_stmt* s, int i) {
  const auto* p = sqlite3_column_text(s, i);
  return p ? std::string(reinterpret_cast<const char*>(p), static_cast<std::size_t>(sqlite3_column_bytes(s, i))) : std::string();
}

JobRecord row(sqlite3_stmt* s) {
  JobRecord j;
  j.id = text(s, 0);
  j.tenant = text(s, 1);
  j.name = text(s, 2);
  j.state = static_cast<JobState>(sqlite3_column_int(s, 3));
  j.options_json = text(s, 4);
  j.priority = sqlite3_column_int(s, 5);
  j.source_path = text(s, 6);
  j.trajectory_path = text(s, 7);
  j.stage = text(s, 8);
  j.fragments_done = static_cast<std::uint32_t>(sqlite3_column_int64(s, 9));
  j.fragments_total = static_cast<std::uint32_t>(sqlite3_column_int64(s, 10));
  j.percent = sqlite3_column_double(s, 11);
  j.created_at = sqlite3_column_double(s, 12);
  j.started_at = sqlite3_column_double(s, 13);
  j.finished_at = sqlite3_column_double(s, 14);
  j.error = text(s, 15);
  j.upload_bytes = static_cast<std::uint64_t>(sqlite3_column_int64(s, 16));
  j.attempts = static_cast<std::uint32_t>(sqlite3_column_int64(s, 17));
  j.stage_seconds_json = text(s, 18);
  j.cancel_requested = sqlite3_column_int(s, 19) != 0;
  j.more_sources = sources_from_json(text(s, 20));
  j.warning = text(s, 21);
  j.fragments_failed = static_cast<std::uint32_t>(sqlite3_column_int64(s, 22));
  return j;
}

class SqliteJobStore final : public JobStore {
 public:
  explicit SqliteJobStore(sqlite3* db, std::string path) : db_(db), path_(std::move(path)) {}
  ~SqliteJobStore() override { sqlite3_close(db_); }

  Status create(const JobRecord& j) override {
    std::lock_guard lock(mu_);
    Stmt s(db_, std::string("INSERT INTO jobs (") + kColumns + ") VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)");
    if (!s.ok()) return error("prepare insert");
    s.bind(1, j.id);
    s.bind(2, j.tenant);
    s.bind(3, j.name);
    s.bind(4, static_cast<std::int64_t>(j.state));
    s.bind(5, j.options_json);
    s.bind(6, static_cast<std::int64_t>(j.priority));
    s.bind(7, j.source_path);
    s.bind(8, j.trajectory_path);
    s.bind(9, j.stage);
    s.bind(10, static_cast<std::int64_t>(j.fragments_done));
    s.bind(11, static_cast<std::int64_t>(j.fragments_total));
    s.bind(12, j.percent);
    s.bind(13, j.created_at);
    s.bind(14, j.started_at);
    s.bind(15, j.finished_at);
    s.bind(16, j.error);
    s.bind(17, static_cast<std::int64_t>(j.upload_bytes));
    s.bind(18, static_cast<std::int64_t>(j.attempts));
    s.bind(19, j.stage_seconds_json);
    s.bind(20, static_cast<std::int64_t>(j.cancel_requested));
    s.bind(21, sources_json(j.more_sources));
    s.bind(22, j.warning);
    s.bind(23, static_cast<std::int64_t>(j.fragments_failed));
    if (s.step() != SQLITE_DONE) return error("insert job " + j.id);
    return {};
  }

  Result<JobRecord> get(const std::string& id) override {
    std::lock_guard lock(mu_);
    return get_locked(id);
  }

  Result<JobPage> list(const JobFilter& f) override {
    std::lock_guard lock(mu_);
    std::string sql = std::string("SELECT ") + kColumns + " FROM jobs WHERE 1=1";
    if (f.tenant) sql += " AND tenant = ?1";
    if (f.state) sql += " AND state = ?2";
    // The page token is the id of the last job of the previous page; its row is the cursor.
    if (!f.page_token.empty()) {
      if (!get_locked(f.page_token).ok()) return invalid_argument("page_token '{}' is not one this server issued", f.page_token);
      sql += " AND (created_at, id) < (SELECT created_at, id FROM jobs WHERE id = ?4)";
    }
    sql += " ORDER BY created_at DESC, id DESC LIMIT ?5";
    Stmt s(db_, sql);
    if (!s.ok()) return error("prepare list");
    if (f.tenant) s.bind(1, *f.tenant);
    if (f.state) s.bind(2, static_cast<std::int64_t>(*f.state));
    if (!f.page_token.empty()) s.bind(4, f.page_token);
    s.bind(5, static_cast<std::int64_t>(f.limit + 1));
    JobPage page;
    int rc;
    while ((rc = s.step()) == SQLITE_ROW) page.jobs.push_back(row(s.get()));
    if (rc != SQLITE_DONE) return error("list jobs");
    if (page.jobs.size() > f.limit) {
      page.jobs.resize(f.limit);
      page.next_page_token = page.jobs.back().id;
    }
    return page;
  }

  Result<std::optional<JobRecord>> claim_next() override {
    std::lock_guard lock(mu_);
    if (!exec("BEGIN IMMEDIATE")) return error("begin");
    Stmt s(db_, "SELECT id FROM jobs WHERE state = 1 ORDER BY priority DESC, created_at, id LIMIT 1");
    std::string id;
    if (s.step() == SQLITE_ROW) id = text(s.get(), 0);
    if (id.empty()) {
      exec("COMMIT");
      return std::optional<JobRecord>();
    }
    Stmt u(db_, "UPDATE jobs SET state = 2, stage = 'starting', attempts = attempts + 1, started_at = ?1 WHERE id = ?2");
    u.bind(1, unix_now());
    u.bind(2, id);
    if (u.step() != SQLITE_DONE) {
      exec("ROLLBACK");
      return error("claim " + id);
    }
    if (!exec("COMMIT")) return error("commit claim");
    SSCREG_ASSIGN_OR_RETURN(JobRecord j, get_locked(id));
    return std::optional<JobRecord>(std::move(j));
  }

  Status update_progress(const std::string& id, const std::string& stage, std::uint32_t done, std::uint32_t total,
                         double percent) override {
    std::lock_guard lock(mu_);
    Stmt s(db_, "UPDATE jobs SET stage = ?1, fragments_done = ?2, fragments_total = ?3, percent = ?4 WHERE id = ?5 AND state = 2");
    s.bind(1, stage);
    s.bind(2, static_cast<std::int64_t>(done));
    s.bind(3, static_cast<std::int64_t>(total));
    s.bind(4, percent);
    s.bind(5, id);
    if (s.step() != SQLITE_DONE) return error("progress " + id);
    return {};
  }

  Status finish(const std::string& id, const JobOutcome& o) override {
    std::lock_guard lock(mu_);
    // A succeeded job's fragment counts are the report's (progress may not have seen the last).
    Stmt s(db_,
           "UPDATE jobs SET state = ?1, error = ?2, stage_seconds_json = ?3, finished_at = ?4, stage = ?5, "
           "percent = CASE WHEN ?1 = 3 THEN 100 ELSE percent END, warning = ?7, fragments_failed = ?8, "
           "fragments_done = CASE WHEN ?1 = 3 THEN ?9 ELSE fragments_done END, "
           "fragments_total = CASE WHEN ?1 = 3 THEN ?9 ELSE fragments_total END WHERE id = ?6 AND state IN (1, 2)");
    s.bind(1, static_cast<std::int64_t>(o.state));
    s.bind(2, o.error);
    s.bind(3, o.stage_seconds_json);
    s.bind(4, unix_now());
    s.bind(5, std::string(o.state == JobState::kSucceeded ? "done" : job_state_name(o.state)));
    s.bind(6, id);
    s.bind(7, o.warning);
    s.bind(8, static_cast<std::int64_t>(o.fragments_failed));
    s.bind(9, static_cast<std::int64_t>(o.fragments));
    if (s.step() != SQLITE_DONE) return error("finish " + id);
    if (sqlite3_changes(db_) == 0)
      return make_status(Code::kFailedPrecondition, "job {} is not queued or running: its result is already final", id);
    return {};
  }

  Status requeue(const std::string& id) override {
    std::lock_guard lock(mu_);
    Stmt s(db_, "UPDATE jobs SET state = 1, stage = 'queued', percent = 0, fragments_done = 0 WHERE id = ?1 AND state = 2");
    s.bind(1, id);
    if (s.step() != SQLITE_DONE) return error("requeue " + id);
    return {};
  }

  Result<JobRecord> request_cancel(const std::string& id) override {
    std::lock_guard lock(mu_);
    Stmt q(db_, "UPDATE jobs SET state = 5, stage = 'cancelled', error = 'cancelled by a client', finished_at = ?1 "
                "WHERE id = ?2 AND state = 1");
    q.bind(1, unix_now());
    q.bind(2, id);
    if (q.step() != SQLITE_DONE) return error("cancel " + id);
    Stmt r(db_, "UPDATE jobs SET cancel_requested = 1 WHERE id = ?1 AND state = 2");
    r.bind(1, id);
    if (r.step() != SQLITE_DONE) return error("cancel " + id);
    return get_locked(id);
  }

  Result<std::size_t> requeue_interrupted() override {
    std::lock_guard lock(mu_);
    if (!exec("UPDATE jobs SET state = 1, stage = 'queued', percent = 0, fragments_done = 0 WHERE state = 2"))
      return error("requeue interrupted jobs");
    return static_cast<std::size_t>(sqlite3_changes(db_));
  }

  Result<std::map<std::string, std::size_t>> count_by_state() override {
    std::lock_guard lock(mu_);
    std::map<std::string, std::size_t> out;
    for (int s = 1; s <= 5; ++s) out[job_state_name(static_cast<JobState>(s))] = 0;
    Stmt q(db_, "SELECT state, COUNT(*) FROM jobs GROUP BY state");
    int rc;
    while ((rc = q.step()) == SQLITE_ROW)
      out[job_state_name(static_cast<JobState>(sqlite3_column_int(q.get(), 0)))] = static_cast<std::size_t>(sqlite3_column_int64(q.get(), 1));
    if (rc != SQLITE_DONE) return error("count by state");
    return out;
  }

  Result<std::size_t> count_active(const std::string& tenant) override {
    std::lock_guard lock(mu_);
    Stmt s(db_, "SELECT COUNT(*) FROM jobs WHERE tenant = ?1 AND state IN (1, 2)");
    s.bind(1, tenant);
    if (s.step() != SQLITE_ROW) return error("count jobs");
    return static_cast<std::size_t>(sqlite3_column_int64(s.get(), 0));
  }

  Status init() {
    if (!exec("PRAGMA journal_mode=WAL") || !exec("PRAGMA synchronous=FULL") || !exec("PRAGMA busy_timeout=5000"))
      return error("configure");
    if (!exec(kSchema)) return error("create schema");
    // Version 2 added more_sources_json (a drive of several files), version 3 a succeeded job's
    // warning and failed fragments: an older store gets the columns, its jobs none.
    constexpr int kVersion = 3;
    const char* const kUpgrades[] = {
        "",
        "ALTER TABLE jobs ADD COLUMN more_sources_json TEXT NOT NULL DEFAULT '[]'",
        "ALTER TABLE jobs ADD COLUMN warning TEXT NOT NULL DEFAULT ''; "
        "ALTER TABLE jobs ADD COLUMN fragments_failed INTEGER NOT NULL DEFAULT 0"};
    int version = 0;
    {
      Stmt v(db_, "SELECT version FROM schema_version");
      if (v.step() == SQLITE_ROW) version = sqlite3_column_int(v.get(), 0);
    }
    if (version == 0) {  // a new store: kSchema made it at the current version
      if (!exec(fmt::format("INSERT INTO schema_version VALUES ({})", kVersion))) return error("schema version");
      return {};
    }
    if (version > kVersion)
      return make_status(Code::kFailedPrecondition, "{}: job store schema version {} is newer than this daemon's ({})", path_,
                         version, kVersion);
    for (int v = version; v < kVersion; ++v) {
      if (!exec(fmt::format("BEGIN IMMEDIATE; {}; UPDATE schema_version SET version = {}; COMMIT", kUpgrades[v], v + 1))) {
        const Status s = error(fmt::format("migrate schema version {} to {}", v, v + 1));
        exec("ROLLBACK");
        return s;
      }
    }
    return {};
  }

 private:
  Result<JobRecord> get_locked(const std::string& id) {
    Stmt s(db_, std::string("SELECT ") + kColumns + " FROM jobs WHERE id = ?1");
    s.bind(1, id);
    const int rc = s.step();
    if (rc == SQLITE_ROW) return row(s.get());
    if (rc == SQLITE_DONE) return not_found("no job '{}'", id);
    return error("get " + id);
  }
  bool exec(const char* sql) { return sqlite3_exec(db_, sql, nullptr, nullptr, nullptr) == SQLITE_OK; }
  bool exec(const std::string& sql) { return exec(sql.c_str()); }
  Status error(const std::string& what) {
    return make_status(Code::kInternal, "{}: job store: {}: {}", path_, what, sqlite3_errmsg(db_));
  }

  std::mutex mu_;
  sqlite3* db_;
  std::string path_;
};

}  // namespace

Result<std::unique_ptr<JobStore>> open_sqlite_job_store(const std::string& path) {
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_FULLMUTEX, nullptr) != SQLITE_OK) {
    const std::string msg = db ? sqlite3_errmsg(db) : "out of memory";
    sqlite3_close(db);
    return make_status(Code::kUnavailable, "{}: cannot open the job store: {}", path, msg);
  }
  auto store = std::make_unique<SqliteJobStore>(db, path);
  SSCREG_TRY(store->init());
  return std::unique_ptr<JobStore>(std::move(store));
}

}  // namespace sscreg::server
