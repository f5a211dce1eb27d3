// The job queue on PostgreSQL: several daemons share it. A daemon claims the best queued job
// with SELECT ... FOR UPDATE SKIP LOCKED and holds a lease on it, renewed by a heartbeat;
// a job whose lease ran out (its daemon died) goes back to the queue at the next claim by
// anyone. Progress, results and requeues are accepted only from the job's owner, so a job
// reclaimed from a daemon that was merely slow never gets two results.
#include <atomic>
#include <condition_variable>
#include <mutex>
#include <thread>

#include <pqxx/pqxx>
#include <spdlog/spdlog.h>

#include "server/jobs/job_store.hpp"

namespace sscreg::server {

namespace {

// Versioned migrations, applied in order at start (each once).
const char* const kMigrations[] = {
    R"sql(
CREATE TABLE jobs (
  id TEXT PRIMARY KEY,
  tenant TEXT NOT NULL,
  name TEXT NOT NULL,
  state INTEGER NOT NULL,
  options_json TEXT NOT NULL,
  priority INTEGER NOT NULL,
  source_path TEXT NOT NULL,
  trajectory_path TEXT NOT NULL,
  stage TEXT NOT NULL,
  fragments_done BIGINT NOT NULL,
  fragments_total BIGINT NOT NULL,
  percent DOUBLE PRECISION NOT NULL,
  created_at DOUBLE PRECISION NOT NULL,
  started_at DOUBLE PRECISION NOT NULL,
  finished_at DOUBLE PRECISION NOT NULL,
  error TEXT NOT NULL,
  upload_bytes BIGINT NOT NULL,
  attempts BIGINT NOT NULL,
  stage_seconds_json TEXT NOT NULL,
  cancel_requested BOOLEAN NOT NULL,
  owner TEXT NOT NULL DEFAULT '',
  lease_until DOUBLE PRECISION NOT NULL DEFAULT 0
);
CREATE INDEX jobs_queue ON jobs (state, priority DESC, created_at);
CREATE INDEX jobs_tenant ON jobs (tenant, created_at DESC);
)sql",
    // 2: a drive of several files.
    R"sql(
ALTER TABLE jobs ADD COLUMN more_sources_json TEXT NOT NULL DEFAULT '[]';
)sql",
    // 3: a succeeded job's caveats and failed fragments.
    R"sql(
ALTER TABLE jobs ADD COLUMN warning TEXT NOT NULL DEFAULT '';
ALTER TABLE jobs ADD COLUMN fragments_failed BIGINT NOT NULL DEFAULT 0;
)sql"};

constexpr const char* kColumns =
    "id, tenant, name, state, options_json, priority, source_path, trajectory_path, stage, fragments_done, "
    "fragments_total, percent, created_at, started_at, finished_at, error, upload_bytes, attempts, "
    "stage_seconds_json, cancel_requested, more_sources_json, warning, fragments_failed";

JobRecord row(const pqxx::row& r) {
  JobRecord j;
  j.id = r[0].as<std::string>();
  j.tenant = r[1].as<std::string>();
  j.name = r[2].as<std::string>();
  j.state = static_cast<JobState>(r[3].as<int>());
  j.options_json = r[4].as<std::string>();
  j.priority = r[5].as<int>();
  j.source_path = r[6].as<std::string>();
  j.trajectory_path = r[7].as<std::string>();
  j.stage = r[8].as<std::string>();
  j.fragments_done = static_cast<std::uint32_t>(r[9].as<std::int64_t>());
  j.fragments_total = static_cast<std::uint32_t>(r[10].as<std::int64_t>());
  j.percent = r[11].as<double>();
  j.created_at = r[12].as<double>();
  j.started_at = r[13].as<double>();
  j.finished_at = r[14].as<double>();
  j.error = r[15].as<std::string>();
  j.upload_bytes = static_cast<std::uint64_t>(r[16].as<std::int64_t>());
  j.attempts = static_cast<std::uint32_t>(r[17].as<std::int64_t>());
  j.stage_seconds_json = r[18].as<std::string>();
  j.cancel_requested = r[19].as<bool>();
  j.more_sources = sources_from_json(r[20].as<std::string>());
  j.warning = r[21].as<std::string>();
  j.fragments_failed = static_cast<std::uint32_t>(r[22].as<std::int64_t>());
  return j;
}

class PgJobStore final : public JobStore {
 public:
  PgJobStore(std::string url, std::string owner, double lease_s)
      : url_(std::move(url)), owner_(std::move(owner)), lease_s_(lease_s) {}
  ~PgJobStore() override {
    {
      std::lock_guard lock(beat_mu_);
      stopping_ = true;
    }
    beat_cv_.notify_all();
    if (beat_.joinable()) beat_.join();
  }

  Status init() {
    SSCREG_TRY(run("migrate", [&](pqxx::work& w) {
      w.exec("CREATE TABLE IF NOT EXISTS schema_version (version INTEGER NOT NULL)");
      w.exec("LOCK TABLE schema_version IN EXCLUSIVE MODE");  // one daemon migrates at a time
      const pqxx::result v = w.exec("SELECT COALESCE(MAX(version), 0) FROM schema_version");
      const int have = v[0][0].as<int>();
      const int known = static_cast<int>(std::size(kMigrations));
      if (have > known)
        throw std::runtime_error("job store schema version " + std::to_string(have) + " is newer than this daemon's (" +
                                 std::to_string(known) + ")");
      for (int m = have; m < known; ++m) {
        w.exec(kMigrations[m]);
        w.exec_params("INSERT INTO schema_version VALUES ($1)", m + 1);
        spdlog::info("job store: schema migration {} applied", m + 1);
      }
    }));
    beat_ = std::thread([this] { heartbeat(); });
    return {};
  }

  Status create(const JobRecord& j) override {
    return run("create " + j.id, [&](pqxx::work& w) {
      w.exec_params(std::string("INSERT INTO jobs (") + kColumns +
                        ") VALUES ($1,$2,$3,$4,$5,$6,$7,$8,$9,$10,$11,$12,$13,$14,$15,$16,$17,$18,$19,$20,$21,$22,$23)",
                    j.id, j.tenant, j.name, static_cast<int>(j.state), j.options_json, j.priority, j.source_path,
                    j.trajectory_path, j.stage, static_cast<std::int64_t>(j.fragments_done),
                    static_cast<std::int64_t>(j.fragments_total), j.percent, j.created_at, j.started_at, j.finished_at,
                    j.error, static_cast<std::int64_t>(j.upload_bytes), static_cast<std::int64_t>(j.attempts),
                    j.stage_seconds_json, j.cancel_requested, sources_json(j.more_sources), j.warning,
                    static_cast<std::int64_t>(j.fragments_failed));
    });
  }

  Result<JobRecord> get(const std::string& id) override {
    std::optional<JobRecord> out;
    SSCREG_TRY(run("get " + id, [&](pqxx::work& w) {
      const pqxx::result r = w.exec_params(std::string("SELECT ") + kColumns + " FROM jobs WHERE id = $1", id);
      if (!r.empty()) out = row(r[0]);
    }));
    if (!out) return not_found("no job '{}'", id);
    return *out;
  }

  Result<JobPage> list(const JobFilter& f) override {
    JobPage page;
    bool bad_token = false;
    SSCREG_TRY(run("list", [&](pqxx::work& w) {
      page.jobs.clear();
      std::string sql = std::string("SELECT ") + kColumns + " FROM jobs WHERE ($1 = '' OR tenant = $1) AND ($2 = 0 OR state = $2)";
      if (!f.page_token.empty()) {
        if (w.exec_params("SELECT 1 FROM jobs WHERE id = $1", f.page_token).empty()) {
          bad_token = true;
          return;
        }
        sql += " AND (created_at, id) < (SELECT created_at, id FROM jobs WHERE id = $4)";
      }
      sql += " ORDER BY created_at DESC, id DESC LIMIT $3";
      const pqxx::result r =
          f.page_token.empty()
              ? w.exec_params(sql, f.tenant.value_or(""), f.state ? static_cast<int>(*f.state) : 0,
                              static_cast<std::int64_t>(f.limit + 1))
              : w.exec_params(sql, f.tenant.value_or(""), f.state ? static_cast<int>(*f.state) : 0,
                              static_cast<std::int64_t>(f.limit + 1), f.page_token);
      for (const auto& x : r) page.jobs.push_back(row(x));
    }));
    if (bad_token) return invalid_argument("page_token '{}' is not one this server issued", f.page_token);
    if (page.jobs.size() > f.limit) {
      page.jobs.resize(f.limit);
      page.next_page_token = page.jobs.back().id;
    }
    return page;
  }

  Result<std::optional<JobRecord>> claim_next() override {
    std::optional<JobRecord> out;
    SSCREG_TRY(run("claim", [&](pqxx::work& w) {
      out.reset();
      const double now = unix_now();
      // Jobs whose daemon stopped renewing its lease go back to the queue first.
      const pqxx::result back = w.exec_params(
          "UPDATE jobs SET state = 1, stage = 'queued', percent = 0, fragments_done = 0, owner = '' "
          "WHERE state = 2 AND lease_until < $1 RETURNING id, owner",
          now);
      for (const auto& b : back) spdlog::warn("job {}: its lease expired, back in the queue", b[0].as<std::string>());
      const pqxx::result r = w.exec_params(
          std::string("UPDATE jobs SET state = 2, stage = 'starting', attempts = attempts + 1, started_at = $1, owner = $2, "
                      "lease_until = $3 WHERE id = (SELECT id FROM jobs WHERE state = 1 ORDER BY priority DESC, created_at, id "
                      "LIMIT 1 FOR UPDATE SKIP LOCKED) RETURNING ") +
              kColumns,
          now, owner_, now + lease_s_);
      if (!r.empty()) out = row(r[0]);
    }));
    return out;
  }

  Status update_progress(const std::string& id, const std::string& stage, std::uint32_t done, std::uint32_t total,
                         double percent) override {
    return run("progress " + id, [&](pqxx::work& w) {
      w.exec_params("UPDATE jobs SET stage = $1, fragments_done = $2, fragments_total = $3, percent = $4 "
                    "WHERE id = $5 AND state = 2 AND owner = $6",
                    stage, static_cast<std::int64_t>(done), static_cast<std::int64_t>(total), percent, id, owner_);
    });
  }

  Status finish(const std::string& id, const JobOutcome& o) override {
    std::size_t changed = 0;
    SSCREG_TRY(run("finish " + id, [&](pqxx::work& w) {
      // A succeeded job's fragment counts are the report's (progress may not have seen the last).
      const pqxx::result r = w.exec_params(
          "UPDATE jobs SET state = $1, error = $2, stage_seconds_json = $3, finished_at = $4, stage = $5, "
          "percent = CASE WHEN $1 = 3 THEN 100 ELSE percent END, warning = $8, fragments_failed = $9, "
          "fragments_done = CASE WHEN $1 = 3 THEN $10 ELSE fragments_done END, "
          "fragments_total = CASE WHEN $1 = 3 THEN $10 ELSE fragments_total END "
          "WHERE id = $6 AND (state = 1 OR (state = 2 AND owner = $7))",
          static_cast<int>(o.state), o.error, o.stage_seconds_json, unix_now(),
          std::string(o.state == JobState::kSucceeded ? "done" : job_state_name(o.state)), id, owner_, o.warning,
          static_cast<std::int64_t>(o.fragments_failed), static_cast<std::int64_t>(o.fragments));
      changed = r.affected_rows();
    }));
    if (changed == 0)
      return make_status(Code::kFailedPrecondition,
                         "job {} is not queued or running here: its result is already final, or another daemon owns it", id);
    return {};
  }

  Status requeue(const std::string& id) override {
    return run("requeue " + id, [&](pqxx::work& w) {
      w.exec_params("UPDATE jobs SET state = 1, stage = 'queued', percent = 0, fragments_done = 0, owner = '' "
                    "WHERE id = $1 AND state = 2 AND owner = $2",
                    id, owner_);
    });
  }

  Result<JobRecord> request_cancel(const std::string& id) override {
    SSCREG_TRY(run("cancel " + id, [&](pqxx::work& w) {
      w.exec_params("UPDATE jobs SET state = 5, stage = 'cancelled', error = 'cancelled by a client', finished_at = $1 "
                    "WHERE id = $2 AND state = 1",
                    unix_now(), id);
      w.exec_params("UPDATE jobs SET cancel_requested = TRUE WHERE id = $1 AND state = 2", id);
    }));
    return get(id);
  }

  Result<std::size_t> requeue_interrupted() override {
    // At start: this daemon's own running jobs (it died and came back under the same name),
    // and any whose lease expired. Other daemons' live jobs are left alone.
    std::size_t n = 0;
    SSCREG_TRY(run("requeue interrupted", [&](pqxx::work& w) {
      const pqxx::result r = w.exec_params(
          "UPDATE jobs SET state = 1, stage = 'queued', percent = 0, fragments_done = 0, owner = '' "
          "WHERE state = 2 AND (owner = $1 OR lease_until < $2)",
          owner_, unix_now());
      n = r.affected_rows();
    }));
    return n;
  }

  Result<std::map<std::string, std::size_t>> count_by_state() override {
    std::map<std::string, std::size_t> out;
    SSCREG_TRY(run("count by state", [&](pqxx::work& w) {
      for (int s = 1; s <= 5; ++s) out[job_state_name(static_cast<JobState>(s))] = 0;
      for (const auto& r : w.exec("SELECT state, COUNT(*) FROM jobs GROUP BY state"))
        out[job_state_name(static_cast<JobState>(r[0].as<int>()))] = r[1].as<std::size_t>();
    }));
    return out;
  }

  Result<std::size_t> count_active(const std::string& tenant) override {
    std::size_t n = 0;
    SSCREG_TRY(run("count active", [&](pqxx::work& w) {
      n = w.exec_params("SELECT COUNT(*) FROM jobs WHERE tenant = $1 AND state IN (1, 2)", tenant)[0][0].as<std::size_t>();
    }));
    return n;
  }

 private:
  // One transaction on the (re)connected session; a lost connection (the database restarted)
  // is re-established and the transaction retried a few times before giving up.
  template <typename F>
  Status run(const std::string& what, F&& body) {
    std::lock_guard lock(mu_);
    for (int attempt = 0;; ++attempt) {
      try {
        if (!conn_ || !conn_->is_open()) conn_ = std::make_unique<pqxx::connection>(url_);
        pqxx::work w(*conn_);
        body(w);
        w.commit();
        return {};
      } catch (const pqxx::broken_connection& e) {
        conn_.reset();
        if (attempt >= 20) return make_status(Code::kUnavailable, "job store (PostgreSQL): {}: {}", what, e.what());
        std::this_thread::sleep_for(std::chrono::milliseconds(250));
      } catch (const pqxx::in_doubt_error& e) {
        conn_.reset();
        return make_status(Code::kUnavailable, "job store (PostgreSQL): {}: the commit's outcome is unknown: {}", what, e.what());
      } catch (const std::exception& e) {
        if (conn_ && !conn_->is_open()) conn_.reset();
        return make_status(Code::kInternal, "job store (PostgreSQL): {}: {}", what, e.what());
      }
    }
  }

  void heartbeat() {
    std::unique_lock lock(beat_mu_);
    while (!stopping_) {
      beat_cv_.wait_for(lock, std::chrono::duration<double>(lease_s_ / 3));
      if (stopping_) break;
      lock.unlock();
      const Status s = run("heartbeat", [&](pqxx::work& w) {
        w.exec_params("UPDATE jobs SET lease_until = $1 WHERE state = 2 AND owner = $2", unix_now() + lease_s_, owner_);
      });
      if (!s.ok()) spdlog::warn("{}", s.message());
      lock.lock();
    }
  }

  std::string url_, owner_;
  double lease_s_;
  std::mutex mu_;
  std::unique_ptr<pqxx::connection> conn_;
  std::thread beat_;
  std::mutex beat_mu_;
  std::condition_variable beat_cv_;
  bool stopping_ = false;
};

}  // namespace

Result<std::unique_ptr<JobStore>> open_pg_job_store(const std::string& url, const std::string& owner, double lease_s) {
  auto store = std::make_unique<PgJobStore>(url, owner, lease_s);
  SSCREG_TRY(store->init());
  return std::unique_ptr<JobStore>(std::move(store));
}

}  // namespace sscreg::server
