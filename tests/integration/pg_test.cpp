// The PostgreSQL job queue against a real, private PostgreSQL (tests/support/postgres.hpp):
// the JobStore contract, leases (ownership, expiry, heartbeat), several daemons sharing one
// queue, and a database restart in the middle of the work.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <fstream>
#include <set>
#include <thread>

#include <pqxx/pqxx>

#include "client/grpc_client.hpp"
#include "core/sim/urban_drive.hpp"
#include "server/daemon.hpp"
#include "server/jobs/job_store.hpp"
#include "tests/support/postgres.hpp"
#include "tests/support/test_support.hpp"

namespace sscreg {
namespace {

using server::JobRecord;
using server::JobState;

class Pg : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    pg_ = new test::TestPostgres();
    sim_ = new test::TempDir();
    ASSERT_TRUE(sim::write_drive(*sim::preset("tiny", 4), sim_->path("sim")).ok());
  }
  static void TearDownTestSuite() {
    delete pg_;
    delete sim_;
  }
  void SetUp() override {
    ASSERT_TRUE(pg_->ok()) << pg_->error();
    // A clean queue per test.
    auto s = server::open_pg_job_store(pg_->url(), "cleaner", 30);
    ASSERT_TRUE(s.ok()) << s.status().to_string();
    auto all = (*s)->list({});
    ASSERT_TRUE(all.ok());
    for (const auto& j : all->jobs) (void)(*s)->finish(j.id, server::JobOutcome::ended(JobState::kCancelled, "test cleanup"));
    cleanup_.clear();
  }
  static JobRecord job(const std::string& id, const std::string& tenant = "t") {
    JobRecord j;
    j.id = id;
    j.tenant = tenant;
    j.name = id;
    j.created_at = server::unix_now();
    j.source_path = "/nowhere";
    return j;
  }
  static std::string sim(const std::string& f) { return sim_->path("sim") + "/" + f; }
  std::unique_ptr<server::Daemon> daemon(const std::string& data, const std::string& name, double lease = 30) {
    server::ServerOptions o;
    o.listen = "127.0.0.1:0";
    o.data_dir = data;
    o.references = {sim("reference.las")};
    o.threads = 1;
    o.store = pg_->url();
    o.store_lease_s = lease;
    o.instance_id = name;
    auto d = server::Daemon::start(o);
    EXPECT_TRUE(d.ok()) << d.status().to_string();
    if (!d.ok()) return nullptr;
    EXPECT_TRUE((*d)->wait_reference().ok());
    return std::move(*d);
  }
  std::unique_ptr<client::RemoteClient> connect(const server::Daemon& d) {
    client::Connection c;
    c.address = "127.0.0.1:" + std::to_string(d.port());
    c.deadline_s = 30;
    return std::move(client::RemoteClient::connect(c)).value();
  }
  client::SubmitArgs drive(const std::string& name) {
    client::SubmitArgs a;
    a.file = sim("source.las");
    a.trajectory = sim("trajectory.csv");
    a.name = name;
    return a;
  }
  static test::TestPostgres* pg_;
  static test::TempDir* sim_;
  std::vector<std::string> cleanup_;
  test::TempDir tmp_;
};
test::TestPostgres* Pg::pg_ = nullptr;
test::TempDir* Pg::sim_ = nullptr;

TEST_F(Pg, TheStoreKeepsTheContractAndOnlyTheOwnerWritesResults) {
  auto a = server::open_pg_job_store(pg_->url(), "daemon-a", 30);
  auto b = server::open_pg_job_store(pg_->url(), "daemon-b", 30);  // migrations already applied: opens as is
  ASSERT_TRUE(a.ok() && b.ok()) << a.status().to_string() << b.status().to_string();
  JobRecord low = job("c-low"), high = job("c-high");
  high.priority = 5;
  high.more_sources = {"/nowhere/b.las", "/nowhere/c.las"};  // a drive of several files
  ASSERT_TRUE((*a)->create(low).ok());
  ASSERT_TRUE((*a)->create(high).ok());
  EXPECT_FALSE((*a)->create(low).ok()) << "a second job with the same id";
  // Priority first; the claimer owns it.
  auto claimed = (*b)->claim_next();
  ASSERT_TRUE(claimed.ok() && claimed->has_value()) << claimed.status().to_string();
  EXPECT_EQ((*claimed)->id, "c-high");
  EXPECT_EQ((*claimed)->more_sources, high.more_sources);
  EXPECT_TRUE((*a)->get("c-low")->more_sources.empty());
  EXPECT_EQ((*claimed)->state, JobState::kRunning);
  EXPECT_EQ((*claimed)->attempts, 1u);
  // Another daemon cannot write its progress, requeue it or finish it.
  ASSERT_TRUE((*a)->update_progress("c-high", "fine", 1, 3, 40).ok());
  EXPECT_EQ((*a)->get("c-high")->stage, "starting");
  EXPECT_EQ((*a)->finish("c-high", server::JobOutcome::succeeded("{}")).code(), Code::kFailedPrecondition);
  ASSERT_TRUE((*b)->update_progress("c-high", "fine", 2, 3, 60).ok());
  EXPECT_EQ((*a)->get("c-high")->percent, 60.0);
  // A succeeded job keeps its caveats and the report's fragment counts, read by any daemon.
  ASSERT_TRUE((*b)->finish("c-high", server::JobOutcome::succeeded("{\"total_s\": 1}", "2 of 5 fragments were not registered", 5, 2)).ok());
  EXPECT_EQ((*b)->finish("c-high", server::JobOutcome::ended(JobState::kFailed, "again")).code(), Code::kFailedPrecondition)
      << "a result is written once";
  const auto done = (*a)->get("c-high");
  ASSERT_TRUE(done.ok());
  EXPECT_EQ(done->state, JobState::kSucceeded);
  EXPECT_EQ(done->warning, "2 of 5 fragments were not registered");
  EXPECT_EQ(done->fragments_failed, 2u);
  EXPECT_EQ(done->fragments_total, 5u);
  EXPECT_EQ(done->fragments_done, 5u);
  EXPECT_TRUE((*a)->get("c-low")->warning.empty());
  // Cancel a queued job at once; counts; pages.
  auto cancelled = (*a)->request_cancel("c-low");
  ASSERT_TRUE(cancelled.ok());
  EXPECT_EQ(cancelled->state, JobState::kCancelled);
  for (int i = 0; i < 5; ++i) ASSERT_TRUE((*a)->create(job("c-page-" + std::to_string(i), "paged")).ok());
  server::JobFilter f;
  f.tenant = "paged";
  f.limit = 2;
  std::set<std::string> seen;
  for (int page = 0; page < 5; ++page) {
    auto p = (*a)->list(f);
    ASSERT_TRUE(p.ok()) << p.status().to_string();
    for (const auto& j : p->jobs) EXPECT_TRUE(seen.insert(j.id).second) << j.id;
    if (p->next_page_token.empty()) break;
    f.page_token = p->next_page_token;
  }
  EXPECT_EQ(seen.size(), 5u);
  EXPECT_EQ(*(*a)->count_active("paged"), 5u);
  auto counts = (*a)->count_by_state();
  ASSERT_TRUE(counts.ok());
  EXPECT_GE((*counts)["queued"], 5u);
  f.page_token = "no-such-job";
  EXPECT_EQ((*a)->list(f).status().code(), Code::kInvalidArgument);
}

TEST_F(Pg, AStoreOfSchemaTwoIsMigratedAndKeepsItsJobs) {
  // A queue written by daemons of schema version 2 (before a succeeded job's warnings), in a
  // database of its own: a new daemon applies migration 3 and its jobs read back with none.
  {
    pqxx::connection admin(pg_->url());
    pqxx::nontransaction n(admin);
    n.exec("DROP DATABASE IF EXISTS v2store");
    n.exec("CREATE DATABASE v2store");
  }
  const std::string url = pg_->url().substr(0, pg_->url().rfind('/')) + "/v2store";
  {
    pqxx::connection c(url);
    pqxx::work w(c);
    w.exec(R"sql(
CREATE TABLE schema_version (version INTEGER NOT NULL);
INSERT INTO schema_version VALUES (1), (2);
CREATE TABLE jobs (id TEXT PRIMARY KEY, tenant TEXT NOT NULL, name TEXT NOT NULL, state INTEGER NOT NULL,
  options_json TEXT NOT NULL, priority INTEGER NOT NULL, source_path TEXT NOT NULL, trajectory_path TEXT NOT NULL,
  stage TEXT NOT NULL, fragments_done BIGINT NOT NULL, fragments_total BIGINT NOT NULL, percent DOUBLE PRECISION NOT NULL,
  created_at DOUBLE PRECISION NOT NULL, started_at DOUBLE PRECISION NOT NULL, finished_at DOUBLE PRECISION NOT NULL,
  error TEXT NOT NULL, upload_bytes BIGINT NOT NULL, attempts BIGINT NOT NULL, stage_seconds_json TEXT NOT NULL,
  cancel_requested BOOLEAN NOT NULL, owner TEXT NOT NULL DEFAULT '', lease_until DOUBLE PRECISION NOT NULL DEFAULT 0,
  more_sources_json TEXT NOT NULL DEFAULT '[]');
INSERT INTO jobs VALUES ('old', 't', 'old drive', 3, '{}', 0, '/data/jobs/old/source.las', '', 'done', 5, 5, 100.0,
  1.0, 2.0, 3.0, '', 1234, 1, '{}', false, '', 0, '[]');
)sql");
    w.commit();
  }
  auto store = server::open_pg_job_store(url, "upgrader", 30);
  ASSERT_TRUE(store.ok()) << store.status().to_string();
  auto old = (*store)->get("old");
  ASSERT_TRUE(old.ok()) << old.status().to_string();
  EXPECT_EQ(old->state, JobState::kSucceeded);
  EXPECT_EQ(old->fragments_total, 5u);
  EXPECT_TRUE(old->warning.empty());
  EXPECT_EQ(old->fragments_failed, 0u);
  ASSERT_TRUE((*store)->create(job("new")).ok());
  auto claimed = (*store)->claim_next();
  ASSERT_TRUE(claimed.ok() && claimed->has_value());
  ASSERT_TRUE((*store)->finish("new", server::JobOutcome::succeeded("{}", "1 of 4 fragments were not registered", 4, 1)).ok());
  auto again = server::open_pg_job_store(url, "reader", 30);  // at version 3 now: opens as is
  ASSERT_TRUE(again.ok()) << again.status().to_string();
  auto got = (*again)->get("new");
  ASSERT_TRUE(got.ok());
  EXPECT_EQ(got->warning, "1 of 4 fragments were not registered");
  EXPECT_EQ(got->fragments_failed, 1u);
  pqxx::connection c(url);
  pqxx::nontransaction n(c);
  EXPECT_EQ(n.exec("SELECT MAX(version) FROM schema_version")[0][0].as<int>(), 3);
}

TEST_F(Pg, AJobWhoseDaemonStopsRenewingItsLeaseIsClaimedAgain) {
  {
    auto ghost = server::open_pg_job_store(pg_->url(), "ghost", 1.0);
    ASSERT_TRUE(ghost.ok());
    ASSERT_TRUE((*ghost)->create(job("lease-1")).ok());
    auto c = (*ghost)->claim_next();
    ASSERT_TRUE(c.ok() && c->has_value());
    // While the ghost's heartbeat runs, nobody else gets the job.
    auto other = server::open_pg_job_store(pg_->url(), "other", 1.0);
    ASSERT_TRUE(other.ok());
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));
    auto none = (*other)->claim_next();
    ASSERT_TRUE(none.ok());
    EXPECT_FALSE(none->has_value()) << "a job with a live lease was taken";
  }  // the ghost dies: no more heartbeats
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  auto heir = server::open_pg_job_store(pg_->url(), "heir", 30);
  ASSERT_TRUE(heir.ok());
  auto again = (*heir)->claim_next();
  ASSERT_TRUE(again.ok() && again->has_value()) << "the expired job was not claimed again";
  EXPECT_EQ((*again)->id, "lease-1");
  EXPECT_EQ((*again)->attempts, 2u);
  ASSERT_TRUE((*heir)->finish("lease-1", server::JobOutcome::succeeded("{}")).ok());
}

TEST_F(Pg, TenJobsSubmittedToThreeDaemonsEachFinishExactlyOnce) {
  const std::string data = tmp_.path("shared");  // one blob directory for all (an NFS/RWX volume in production)
  auto d1 = daemon(data, "d1");
  auto d2 = daemon(data, "d2");
  auto d3 = daemon(data, "d3");
  ASSERT_TRUE(d1 && d2 && d3);
  auto c1 = connect(*d1), c2 = connect(*d2), c3 = connect(*d3);
  client::RemoteClient* clients[] = {c1.get(), c2.get(), c3.get()};
  std::vector<std::string> ids;
  for (int i = 0; i < 10; ++i) {
    auto j = clients[i % 3]->submit(drive("job " + std::to_string(i)));
    ASSERT_TRUE(j.ok()) << j.status().to_string();
    ids.push_back(j->id());
  }
  for (const auto& id : ids) {
    auto last = c1->watch(id, {});
    ASSERT_TRUE(last.ok()) << last.status().to_string();
    EXPECT_EQ(last->state(), v1::JOB_STATE_SUCCEEDED) << id << ": " << last->error();
    EXPECT_EQ(last->attempts(), 1u) << id << " ran more than once";
    // Either daemon serves any job's report.
    EXPECT_TRUE(c2->report(id).ok()) << id;
  }
  auto listed = c2->list(v1::JOB_STATE_SUCCEEDED, 100, "");
  ASSERT_TRUE(listed.ok());
  std::size_t ours = 0;
  for (const auto& j : listed->jobs()) ours += std::count(ids.begin(), ids.end(), j.id());
  EXPECT_EQ(ours, 10u);
}

TEST_F(Pg, ADaemonKilledMidJobLeavesItToAnotherAfterItsLease) {
  const std::string data = tmp_.path("shared"), port_file = tmp_.path("port");
  // Daemon A as a process with a 3 s lease: it takes the job, then dies with SIGKILL.
  const pid_t a = fork();
  if (a == 0) {
    execl(SSCREGD, SSCREGD, "--listen", "127.0.0.1:0", "--port-file", port_file.c_str(), "--data-dir", data.c_str(),
          "--reference", sim("reference.las").c_str(), "--store", pg_->url().c_str(), "--store-lease", "3",
          "--instance-id", "killed", "--threads", "1", static_cast<char*>(nullptr));
    _exit(127);
  }
  int port = 0;
  for (int i = 0; i < 1000 && port == 0; ++i) {
    std::ifstream(port_file) >> port;
    if (port == 0) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_GT(port, 0);
  client::Connection conn;
  conn.address = "127.0.0.1:" + std::to_string(port);
  conn.deadline_s = 30;
  auto ca = std::move(client::RemoteClient::connect(conn)).value();
  std::string id;
  for (int i = 0; i < 300 && id.empty(); ++i) {  // the reference loads first
    auto j = ca->submit(drive("orphaned"));
    if (j.ok()) id = j->id();
    else std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ASSERT_FALSE(id.empty());
  v1::Job seen;
  for (int i = 0; i < 1000; ++i) {
    auto j = ca->get(id);
    if (j.ok()) seen = *j;
    if (seen.state() == v1::JOB_STATE_RUNNING && seen.stage() != "starting") break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_EQ(seen.state(), v1::JOB_STATE_RUNNING);
  ::kill(a, SIGKILL);
  int status = 0;
  ::waitpid(a, &status, 0);
  // Daemon B (another name) takes it over once the lease has run out.
  auto b = daemon(data, "heir");
  ASSERT_TRUE(b);
  auto cb = connect(*b);
  auto last = cb->watch(id, {});
  ASSERT_TRUE(last.ok()) << last.status().to_string();
  EXPECT_EQ(last->state(), v1::JOB_STATE_SUCCEEDED) << last->error();
  EXPECT_EQ(last->attempts(), 2u);
  EXPECT_TRUE(cb->report(id).ok());
}

TEST_F(Pg, ADatabaseRestartMidRunLosesNothing) {
  auto d = daemon(tmp_.path("data"), "restarted");
  ASSERT_TRUE(d);
  auto c = connect(*d);
  auto first = c->submit(drive("before the restart"));
  auto second = c->submit(drive("queued across it"));
  ASSERT_TRUE(first.ok() && second.ok());
  // Wait for the first to run, then stop and start the database under it.
  for (int i = 0; i < 400; ++i) {
    auto j = c->get(first->id());
    if (j.ok() && j->state() == v1::JOB_STATE_RUNNING) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_TRUE(pg_->stop());
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  ASSERT_TRUE(pg_->start()) << pg_->error();
  for (const auto& id : {first->id(), second->id()}) {
    v1::Job last;
    for (int i = 0; i < 600; ++i) {
      auto j = c->get(id);
      if (j.ok()) last = *j;
      if (j.ok() && (j->state() == v1::JOB_STATE_SUCCEEDED || j->state() == v1::JOB_STATE_FAILED)) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    EXPECT_EQ(last.state(), v1::JOB_STATE_SUCCEEDED) << id << ": " << last.error();
  }
}

}  // namespace
}  // namespace sscreg
