// sscregd as a process: SIGKILL mid-job loses nothing accepted and the job runs again after
// a restart; SIGTERM drains (the running job finishes); unsafe settings are refused.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>

#include <tuple>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "client/grpc_client.hpp"
#include "core/io/point_io.hpp"
#include "core/sim/urban_drive.hpp"
#include "tests/support/test_support.hpp"

namespace sscreg {
namespace {

// A daemon child process, killed when the guard goes (tests stop their servers themselves).
class DaemonProcess {
 public:
  DaemonProcess(const std::string& data_dir, const std::string& reference, const std::string& port_file,
                const char* log_format = "text") {
    std::filesystem::remove(port_file);
    pid_ = ::fork();
    if (pid_ == 0) {
      const std::string log = data_dir + ".log";
      std::FILE* f = std::freopen(log.c_str(), "a", stderr);
      (void)f;
      ::execl(SSCREGD, SSCREGD, "--listen", "127.0.0.1:0", "--data-dir", data_dir.c_str(), "--reference", reference.c_str(),
              "--port-file", port_file.c_str(), "--threads", "2", "--log-format", log_format, static_cast<char*>(nullptr));
      ::_exit(127);
    }
    for (int i = 0; i < 500 && !std::filesystem::exists(port_file); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    std::ifstream(port_file) >> port_;
  }
  ~DaemonProcess() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
  }
  int port() const { return port_; }
  /// Sends `sig` and waits for the exit; returns the exit status (or -signal).
  int stop(int sig) {
    ::kill(pid_, sig);
    int st = 0;
    ::waitpid(pid_, &st, 0);
    pid_ = -1;
    return WIFEXITED(st) ? WEXITSTATUS(st) : -WTERMSIG(st);
  }

 private:
  pid_t pid_ = -1;
  int port_ = 0;
};

std::unique_ptr<client::RemoteClient> connect(int port) {
  client::Connection c;
  c.address = "127.0.0.1:" + std::to_string(port);
  c.deadline_s = 30;
  return std::move(client::RemoteClient::connect(c)).value();
}

v1::Job wait_for_stage(client::RemoteClient& c, const std::string& id, const std::string& stage) {
  v1::Job j;
  for (int i = 0; i < 2000; ++i) {
    auto r = c.get(id);
    if (r.ok()) j = *r;
    if (j.stage() == stage || (j.state() != v1::JOB_STATE_QUEUED && j.state() != v1::JOB_STATE_RUNNING)) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return j;
}

class Daemon : public ::testing::Test {
 protected:
  void SetUp() override { ASSERT_TRUE(sim::write_drive(*sim::preset("tiny", 4), tmp_.path("sim")).ok()); }
  client::SubmitArgs drive() {
    client::SubmitArgs a;
    a.file = tmp_.path("sim") + "/source.las";
    a.trajectory = tmp_.path("sim") + "/trajectory.csv";
    return a;
  }
  test::TempDir tmp_;
};

TEST_F(Daemon, SigkillMidJobLosesNothingAndTheJobRunsAgain) {
  const std::string data = tmp_.path("data"), ref = tmp_.path("sim") + "/reference.las", pf = tmp_.path("port");
  std::string done_id, killed_id;
  {
    DaemonProcess d(data, ref, pf);
    ASSERT_GT(d.port(), 0);
    auto c = connect(d.port());
    auto first = c->submit(drive());
    ASSERT_TRUE(first.ok()) << first.status().to_string();
    ASSERT_EQ(c->watch(first->id(), {})->state(), v1::JOB_STATE_SUCCEEDED);
    done_id = first->id();
    auto second = c->submit(drive());
    ASSERT_TRUE(second.ok());
    killed_id = second->id();
    const v1::Job mid = wait_for_stage(*c, killed_id, "fine");
    ASSERT_EQ(mid.state(), v1::JOB_STATE_RUNNING);
    EXPECT_EQ(d.stop(SIGKILL), -SIGKILL);
  }
  DaemonProcess d(data, ref, pf);
  auto c = connect(d.port());
  auto done = c->get(done_id);
  ASSERT_TRUE(done.ok()) << done.status().to_string();
  EXPECT_EQ(done->state(), v1::JOB_STATE_SUCCEEDED);
  EXPECT_TRUE(c->download(done_id, "registered.las", tmp_.path("first.las")).ok());
  auto again = c->watch(killed_id, {});
  ASSERT_TRUE(again.ok()) << again.status().to_string();
  EXPECT_EQ(again->state(), v1::JOB_STATE_SUCCEEDED) << again->error();
  EXPECT_EQ(again->attempts(), 2u);
  EXPECT_TRUE(c->report(killed_id).ok());
}

TEST_F(Daemon, TheHealthVerbExitsZeroOnlyWhenServing) {
  const std::string ref = tmp_.path("sim") + "/reference.las";
  auto health = [&](int port) {
    const std::string out = tmp_.path("health.out");
    const std::string cmd = std::string(SSCREG_CLI) + " health --server 127.0.0.1:" + std::to_string(port) + " >" + out + " 2>&1";
    const int rc = std::system(cmd.c_str());
    return std::pair{WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, test::read_file(out)};
  };
  DaemonProcess d(tmp_.path("data"), ref, tmp_.path("port"));
  ASSERT_GT(d.port(), 0);
  // The reference loads in the background: NOT_SERVING (exit 1) until then, then SERVING.
  auto [rc, out] = health(d.port());
  for (int i = 0; i < 600 && rc != 0; ++i) {
    EXPECT_EQ(rc, 1) << out;
    EXPECT_NE(out.find("NOT_SERVING"), std::string::npos) << out;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    std::tie(rc, out) = health(d.port());
  }
  EXPECT_EQ(rc, 0) << out;
  EXPECT_EQ(out, "SERVING\n");
  // Nobody listening: a failure naming the address, not SERVING.
  const int port = d.port();
  d.stop(SIGTERM);
  std::tie(rc, out) = health(port);
  EXPECT_NE(rc, 0);
  EXPECT_EQ(out.find("SERVING\n"), std::string::npos) << out;
}

TEST_F(Daemon, SigkillDuringAnUploadLeavesNoJobAndNoBlobs) {
  const std::string data = tmp_.path("data"), ref = tmp_.path("sim") + "/reference.las", pf = tmp_.path("port");
  {
    DaemonProcess d(data, ref, pf);
    auto c = connect(d.port());
    // Half an upload (with a trajectory, stored as it arrives), then the daemon dies.
    const std::string bytes = test::read_file(tmp_.path("sim") + "/source.las");
    v1::SubmitRequest spec;
    spec.mutable_spec()->set_expected_size(bytes.size());
    spec.mutable_spec()->set_sha256(std::move(client::sha256_file(tmp_.path("sim") + "/source.las")).value());
    spec.mutable_spec()->set_trajectory_csv(test::read_file(tmp_.path("sim") + "/trajectory.csv"));
    grpc::ClientContext ctx;
    v1::Job j;
    auto w = c->stub().Submit(&ctx, &j);
    ASSERT_TRUE(w->Write(spec));
    for (std::size_t off = 0; off < bytes.size() / 2; off += 1 << 20) {
      v1::SubmitRequest chunk;
      chunk.set_chunk(bytes.substr(off, 1 << 20));
      ASSERT_TRUE(w->Write(chunk));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(200));  // the chunks reach the disk
    EXPECT_FALSE(std::filesystem::is_empty(data + "/blobs/uploads"));
    EXPECT_EQ(d.stop(SIGKILL), -SIGKILL);
    ctx.TryCancel();
  }
  DaemonProcess d(data, ref, pf);
  auto c = connect(d.port());
  EXPECT_EQ(c->list(v1::JOB_STATE_UNSPECIFIED, 10, "")->jobs_size(), 0);
  EXPECT_TRUE(std::filesystem::is_empty(data + "/blobs/uploads")) << "the partial upload is removed";
  EXPECT_TRUE(std::filesystem::is_empty(data + "/blobs/jobs")) << "no orphaned blobs";
  // And the daemon works.
  auto job = c->submit(drive());
  ASSERT_TRUE(job.ok());
  EXPECT_EQ(c->watch(job->id(), {})->state(), v1::JOB_STATE_SUCCEEDED);
}

TEST_F(Daemon, SigkillWhileWritingResultsRerunsTheJobOnce) {
  const std::string data = tmp_.path("data"), ref = tmp_.path("sim") + "/reference.las", pf = tmp_.path("port");
  std::string id;
  {
    DaemonProcess d(data, ref, pf);
    auto c = connect(d.port());
    auto job = c->submit(drive());
    ASSERT_TRUE(job.ok());
    id = job->id();
    const v1::Job at = wait_for_stage(*c, id, "write");
    ASSERT_EQ(at.state(), v1::JOB_STATE_RUNNING) << "the write stage was not seen";
    EXPECT_EQ(d.stop(SIGKILL), -SIGKILL);
  }
  DaemonProcess d(data, ref, pf);
  auto c = connect(d.port());
  auto end = c->watch(id, {});
  ASSERT_TRUE(end.ok());
  EXPECT_EQ(end->state(), v1::JOB_STATE_SUCCEEDED);
  EXPECT_EQ(end->attempts(), 2u);
  auto page = c->list(v1::JOB_STATE_UNSPECIFIED, 10, "");
  EXPECT_EQ(page->jobs_size(), 1) << "exactly one job";
  ASSERT_TRUE(c->download(id, "registered.las", tmp_.path("r.las")).ok());
  auto reg = io::read_cloud(tmp_.path("r.las"));
  auto src = io::read_cloud(tmp_.path("sim") + "/source.las");
  ASSERT_TRUE(reg.ok() && src.ok());
  EXPECT_EQ(reg->size(), src->size());
  auto rep = c->report(id);
  ASSERT_TRUE(rep.ok());
  EXPECT_EQ(rep->source_points(), src->size());
  // No temporaries left next to the results.
  for (const auto& e : std::filesystem::directory_iterator(data + "/blobs/jobs/" + id + "/out"))
    EXPECT_TRUE(e.path().filename() == "registered.las" || e.path().filename() == "report.json" ||
                e.path().filename() == "report.html")
        << e.path();
}

TEST_F(Daemon, SigtermDrainsTheRunningJob) {
  DaemonProcess d(tmp_.path("data"), tmp_.path("sim") + "/reference.las", tmp_.path("port"));
  auto c = connect(d.port());
  auto job = c->submit(drive());
  ASSERT_TRUE(job.ok());
  ASSERT_EQ(wait_for_stage(*c, job->id(), "fine").state(), v1::JOB_STATE_RUNNING);
  EXPECT_EQ(d.stop(SIGTERM), 0);
  // Finished within the drain period: the next daemon has it as succeeded.
  DaemonProcess d2(tmp_.path("data"), tmp_.path("sim") + "/reference.las", tmp_.path("port"));
  auto c2 = connect(d2.port());
  auto j = c2->get(job->id());
  ASSERT_TRUE(j.ok());
  EXPECT_EQ(j->state(), v1::JOB_STATE_SUCCEEDED);
  EXPECT_EQ(j->attempts(), 1u);
}

TEST_F(Daemon, JsonLogsCarryTheJobIdOnEveryLineOfItsWorker) {
  const std::string data = tmp_.path("data");
  std::string id;
  {
    DaemonProcess d(data, tmp_.path("sim") + "/reference.las", tmp_.path("port"), "json");
    auto c = connect(d.port());
    auto job = c->submit(drive());
    ASSERT_TRUE(job.ok());
    id = job->id();
    ASSERT_EQ(c->watch(id, {})->state(), v1::JOB_STATE_SUCCEEDED);
    EXPECT_EQ(d.stop(SIGTERM), 0);
  }
  std::istringstream log(test::read_file(data + ".log"));
  std::string line;
  int lines = 0, job_lines = 0;
  while (std::getline(log, line)) {
    const auto j = nlohmann::json::parse(line, nullptr, false);
    ASSERT_FALSE(j.is_discarded()) << "not JSON: " << line;
    for (const char* k : {"time", "level", "thread", "job", "msg"}) EXPECT_TRUE(j.contains(k)) << line;
    ++lines;
    const std::string msg = j["msg"];
    if (msg.find("started") != std::string::npos || msg.find("succeeded") != std::string::npos ||
        msg.find("upload of") != std::string::npos) {
      EXPECT_EQ(j["job"], id) << line;
      ++job_lines;
    }
  }
  EXPECT_GE(lines, 5);
  EXPECT_EQ(job_lines, 3);
}

TEST(DaemonConfig, RefusesANonLoopbackAddressWithoutTokens) {
  test::TempDir tmp;
  const std::string cmd = std::string(SSCREGD) + " --listen 0.0.0.0:0 --reference x.las --data-dir " + tmp.path("d") + " 2> " +
                          tmp.path("err");
  const int st = std::system(cmd.c_str());
  EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 2);
  EXPECT_NE(test::read_file(tmp.path("err")).find("no tokens file"), std::string::npos) << test::read_file(tmp.path("err"));
}

TEST(DaemonConfig, UnknownConfigKeysAreErrors) {
  test::TempDir tmp;
  test::write_file(tmp.path("c.yaml"), "listen: 127.0.0.1:0\nworkerz: 3\n");
  const std::string cmd = std::string(SSCREGD) + " --config " + tmp.path("c.yaml") + " 2> " + tmp.path("err");
  const int st = std::system(cmd.c_str());
  EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 2);
  EXPECT_NE(test::read_file(tmp.path("err")).find("unknown key 'workerz' (line 2)"), std::string::npos) << test::read_file(tmp.path("err"));
}

}  // namespace
}  // namespace sscreg
