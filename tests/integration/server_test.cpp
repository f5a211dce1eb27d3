// sscregd in-process on 127.0.0.1:0, driven through the real client code: the whole job
// flow, bad uploads, tenants and roles, limits, cancellation, paging, persistence across
// restarts and re-runs of interrupted jobs.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <thread>
#include <tuple>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <sqlite3.h>

#include <nlohmann/json.hpp>

#include "client/grpc_client.hpp"
#include "grpc/health/v1/health.grpc.pb.h"
#include "core/io/las_io.hpp"
#include "core/io/point_io.hpp"
#include "core/io/trajectory.hpp"
#include "core/sim/urban_drive.hpp"
#include "server/blob/dir_blob_store.hpp"
#include "server/daemon.hpp"
#include "server/jobs/job_store.hpp"
#include "tests/support/test_support.hpp"

namespace sscreg {
namespace {

using server::Daemon;
using server::ServerOptions;

// One tiny simulated drive for the whole suite.
class Server : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    sim_ = new test::TempDir();
    auto cfg = *sim::preset("tiny", 4);
    ASSERT_TRUE(sim::write_drive(cfg, sim_->path("sim")).ok());
  }
  static void TearDownTestSuite() {
    delete sim_;
    sim_ = nullptr;
  }
  static std::string sim(const std::string& f) { return sim_->path("sim") + "/" + f; }

  // Tokens: tenant a (submitter), tenant b (submitter), dash (viewer).
  std::string write_tokens() {
    const std::string path = tmp_.path("tokens");
    std::ofstream(path) << "# tenant role sha256\n"
                        << "a submitter " << server::Sha256::of("token-a") << "\n"
                        << "b submitter " << server::Sha256::of("token-b") << "\n"
                        << "dash viewer " << server::Sha256::of("token-view") << "\n";
    return path;
  }

  std::unique_ptr<Daemon> start(ServerOptions o = {}) {
    o.listen = "127.0.0.1:0";
    if (o.data_dir == ServerOptions{}.data_dir) o.data_dir = tmp_.path("data");
    o.references = {sim("reference.las")};
    if (o.threads == 0) o.threads = 2;
    auto d = Daemon::start(o);
    EXPECT_TRUE(d.ok()) << d.status().to_string();
    if (!d.ok()) return nullptr;
    EXPECT_TRUE((*d)->wait_reference().ok());
    return std::move(*d);
  }

  std::unique_ptr<client::RemoteClient> connect(const Daemon& d, const std::string& token = "") {
    client::Connection c;
    c.address = "127.0.0.1:" + std::to_string(d.port());
    c.token = token;
    c.deadline_s = 30;
    auto r = client::RemoteClient::connect(c);
    EXPECT_TRUE(r.ok());
    return r.ok() ? std::move(r).value() : nullptr;
  }

  client::SubmitArgs drive(const std::string& name = "tiny") {
    client::SubmitArgs a;
    a.file = sim("source.las");
    a.trajectory = sim("trajectory.csv");
    a.name = name;
    return a;
  }

  v1::Job wait_end(client::RemoteClient& c, const std::string& id) {
    auto last = c.watch(id, {});
    EXPECT_TRUE(last.ok()) << last.status().to_string();
    return last.ok() ? *last : v1::Job{};
  }

  // After rejected uploads only: no job exists, no blob is left, and a good drive still runs.
  void expect_nothing_kept_and_still_serving(client::RemoteClient& c) {
    auto list = c.list(v1::JOB_STATE_UNSPECIFIED, 50, "");
    ASSERT_TRUE(list.ok());
    EXPECT_EQ(list->jobs_size(), 0);
    EXPECT_TRUE(std::filesystem::is_empty(tmp_.path("data") + "/blobs/jobs"));
    EXPECT_TRUE(std::filesystem::is_empty(tmp_.path("data") + "/blobs/uploads"));
    auto good = c.submit(drive());
    ASSERT_TRUE(good.ok()) << good.status().to_string();
    EXPECT_EQ(wait_end(c, good->id()).state(), v1::JOB_STATE_SUCCEEDED);
  }

  static test::TempDir* sim_;
  test::TempDir tmp_;
};
test::TempDir* Server::sim_ = nullptr;

TEST_F(Server, SubmitWatchReportDownload) {
  auto d = start();
  auto c = connect(*d);
  auto job = c->submit(drive());
  ASSERT_TRUE(job.ok()) << job.status().to_string();
  EXPECT_EQ(job->state(), v1::JOB_STATE_QUEUED);
  EXPECT_EQ(job->tenant(), "local");
  std::vector<v1::Job> events;
  auto last = c->watch(job->id(), [&](const v1::Job& j) { events.push_back(j); });
  ASSERT_TRUE(last.ok()) << last.status().to_string();
  EXPECT_EQ(last->state(), v1::JOB_STATE_SUCCEEDED) << last->error();
  EXPECT_EQ(last->percent(), 100.0);
  EXPECT_EQ(last->attempts(), 1u);
  EXPECT_GT(last->stage_seconds().at("total_s"), 0.0);
  ASSERT_GE(events.size(), 3u) << "progress events, not just the end";
  for (std::size_t i = 1; i < events.size(); ++i) {
    EXPECT_GE(events[i].state(), events[i - 1].state()) << "states only move forward";
    EXPECT_GE(events[i].percent(), events[i - 1].percent()) << "progress only moves forward (stage " << events[i].stage() << ")";
  }

  auto rep = c->report(job->id());
  ASSERT_TRUE(rep.ok()) << rep.status().to_string();
  EXPECT_GE(rep->fragments(), 1u);
  EXPECT_EQ(rep->fragment_size(), static_cast<int>(rep->fragments()));
  EXPECT_EQ(rep->fragment(0).transform_size(), 16);
  EXPECT_NE(rep->json().find("sscreg.report/1"), std::string::npos);

  ASSERT_TRUE(c->download(job->id(), "registered.las", tmp_.path("registered.las")).ok());
  auto src = io::read_cloud(sim("source.las"));
  auto reg = io::read_cloud(tmp_.path("registered.las"));
  ASSERT_TRUE(src.ok() && reg.ok());
  EXPECT_EQ(reg->size(), src->size());
  EXPECT_EQ(rep->source_points(), src->size());

  auto ref = c->reference();
  ASSERT_TRUE(ref.ok());
  EXPECT_GT(ref->working_points(), 1000u);
  EXPECT_EQ(ref->bounds_size(), 6);
}

TEST_F(Server, ALazUploadComesBackAsRegisteredLaz) {
  auto d = start();
  auto c = connect(*d);
  const std::string laz = tmp_.path("source.laz");
  ASSERT_TRUE(io::las::copy_records(sim("source.las"), laz, true).ok());
  client::SubmitArgs a = drive("laz");
  a.file = laz;
  a.options.set_compress_output(true);
  auto job = c->submit(a);
  ASSERT_TRUE(job.ok()) << job.status().to_string();
  EXPECT_TRUE(job->options().compress_output());
  const v1::Job last = wait_end(*c, job->id());
  ASSERT_EQ(last.state(), v1::JOB_STATE_SUCCEEDED) << last.error();
  ASSERT_TRUE(c->download(job->id(), "registered.laz", tmp_.path("registered.laz")).ok());
  EXPECT_EQ(c->download(job->id(), "registered.las", tmp_.path("no.las")).code(), Code::kNotFound);
  EXPECT_EQ(c->download(job->id(), "registered.zip", tmp_.path("no.zip")).code(), Code::kInvalidArgument);
  auto src = io::read_cloud(sim("source.las"));
  auto reg = io::read_cloud(tmp_.path("registered.laz"));
  ASSERT_TRUE(src.ok() && reg.ok()) << reg.status().to_string();
  EXPECT_EQ(reg->size(), src->size());
  EXPECT_EQ(reg->gps_time, src->gps_time);
}

TEST_F(Server, ATiledReferenceServesJobsWithinItsMemoryBudget) {
  ServerOptions o;
  o.reference_memory_budget = 64ull << 20;
  o.reference_tile_size_m = 40;
  auto d = start(o);
  auto c = connect(*d);
  auto before = c->reference();
  ASSERT_TRUE(before.ok()) << before.status().to_string();
  EXPECT_GT(before->tiles(), 10u);
  EXPECT_EQ(before->tiles_loaded(), 0u) << "no tile is read before a job needs it";
  EXPECT_EQ(before->memory_budget_bytes(), 64ull << 20);
  EXPECT_EQ(before->tile_size_m(), 40.0);
  EXPECT_GT(before->working_points(), 100000u);
  auto job = c->submit(drive("tiled"));
  ASSERT_TRUE(job.ok()) << job.status().to_string();
  const v1::Job last = wait_end(*c, job->id());
  ASSERT_EQ(last.state(), v1::JOB_STATE_SUCCEEDED) << last.error();
  auto after = c->reference();
  ASSERT_TRUE(after.ok());
  EXPECT_GT(after->tile_loads(), 0u);
  EXPECT_GT(after->tiles_loaded(), 0u);
  EXPECT_LE(after->memory_bytes(), after->memory_budget_bytes());
  auto rep = c->report(job->id());
  ASSERT_TRUE(rep.ok());
  EXPECT_GE(rep->fragments(), 1u);
  // A second job over the same streets finds its tiles in memory.
  auto again = c->submit(drive("tiled again"));
  ASSERT_TRUE(again.ok());
  ASSERT_EQ(wait_end(*c, again->id()).state(), v1::JOB_STATE_SUCCEEDED);
  auto third = c->reference();
  ASSERT_TRUE(third.ok());
  EXPECT_EQ(third->tile_loads(), after->tile_loads()) << "tiles read again although they fit the budget";
  EXPECT_GT(third->tile_hits(), after->tile_hits());
  // A restart opens the tile cache instead of building it.
  c.reset();
  d.reset();
  auto d2 = start(o);
  auto c2 = connect(*d2);
  auto reopened = c2->reference();
  ASSERT_TRUE(reopened.ok());
  EXPECT_TRUE(reopened->from_cache());
}

TEST_F(Server, TheMotionModelAndTheStopRuleAreJobOptions) {
  auto d = start();
  auto c = connect(*d);
  client::SubmitArgs a = drive("rigid");
  a.options.set_motion("rigid");
  a.options.set_stops("off");
  auto job = c->submit(a);
  ASSERT_TRUE(job.ok()) << job.status().to_string();
  EXPECT_EQ(job->options().motion(), "rigid");
  EXPECT_EQ(job->options().stops(), "off");
  ASSERT_EQ(wait_end(*c, job->id()).state(), v1::JOB_STATE_SUCCEEDED);
  auto rep = c->report(job->id());
  ASSERT_TRUE(rep.ok()) << rep.status().to_string();
  const auto j = nlohmann::json::parse(rep->json());
  ASSERT_FALSE(j["fragments"].empty());
  for (const auto& f : j["fragments"]) {
    EXPECT_EQ(f["fine"]["motion"]["model"], "rigid");
    for (const auto& line : f["ssc"]["log"]) EXPECT_EQ(line.get<std::string>().find("stop:"), std::string::npos) << line;
  }
  // Unknown values are refused, naming the field; no job is made.
  for (auto [motion, stops, field] : {std::tuple{"quadratic", "", "motion"}, std::tuple{"", "split", "stops"}}) {
    client::SubmitArgs bad = drive("bad");
    bad.options.set_motion(motion);
    bad.options.set_stops(stops);
    auto r = c->submit(bad);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.status().code(), Code::kInvalidArgument);
    EXPECT_NE(r.status().message().find(std::string("JobSpec.options: ") + field), std::string::npos) << r.status().message();
  }
  auto list = c->list(v1::JOB_STATE_UNSPECIFIED, 50, "");
  ASSERT_TRUE(list.ok());
  EXPECT_EQ(list->jobs_size(), 1);
}

TEST_F(Server, JobsStartFromTheDaemonsRegistrationSettingsAndTheirOwnOptionsWin) {
  {
    std::ofstream f(tmp_.path("registration.yaml"));
    f << "fragmentation: fixed:20\nmotion: rigid\ngicp: {max_iterations: 30}\nquality: {enabled: false}\n";
  }
  ServerOptions o;
  o.registration_config = tmp_.path("registration.yaml");
  auto d = start(o);
  ASSERT_TRUE(d);
  auto c = connect(*d);
  client::SubmitArgs plain = drive("settings");
  client::SubmitArgs own = drive("own");
  own.options.set_motion("linear");
  std::vector<nlohmann::json> reports;
  for (const auto* a : {&plain, &own}) {
    auto job = c->submit(*a);
    ASSERT_TRUE(job.ok()) << job.status().to_string();
    ASSERT_EQ(wait_end(*c, job->id()).state(), v1::JOB_STATE_SUCCEEDED);
    auto rep = c->report(job->id());
    ASSERT_TRUE(rep.ok()) << rep.status().to_string();
    reports.push_back(nlohmann::json::parse(rep->json()));
  }
  for (const auto& j : reports) {
    EXPECT_EQ(j["options"]["fragmentation"], "fixed:20");
    EXPECT_EQ(j["options"]["gicp"]["max_iterations"], 30);
    EXPECT_EQ(j["summary"]["quality"]["computed"], false);
    const auto& f0 = j["fragments"][0];
    EXPECT_NEAR(f0["gps_time"][1].get<double>() - f0["gps_time"][0].get<double>(), 20.0, 1e-6);
  }
  EXPECT_EQ(reports[0]["options"]["motion"], "rigid") << "the daemon's settings";
  EXPECT_EQ(reports[1]["options"]["motion"], "linear") << "the job's own option wins";
  // A job's own settings go over the daemon's; its option fields over their flags.
  {
    client::SubmitArgs mine = drive("mine");
    // The daemon's own reference resolution, said again, is no change.
    mine.options.set_settings("gicp: {max_iterations: 25}\nfragmentation: fixed:30\nstops: off\nreference: {voxel_size_m: 0.05}\n");
    mine.options.set_stops("join");
    auto job = c->submit(mine);
    ASSERT_TRUE(job.ok()) << job.status().to_string();
    EXPECT_NE(job->options().settings().find("max_iterations: 25"), std::string::npos);
    ASSERT_EQ(wait_end(*c, job->id()).state(), v1::JOB_STATE_SUCCEEDED);
    auto rep = c->report(job->id());
    ASSERT_TRUE(rep.ok()) << rep.status().to_string();
    const auto j = nlohmann::json::parse(rep->json());
    EXPECT_EQ(j["options"]["gicp"]["max_iterations"], 25);
    EXPECT_EQ(j["options"]["fragmentation"], "fixed:30");
    EXPECT_EQ(j["options"]["stops"], "join");
    EXPECT_EQ(j["options"]["motion"], "rigid") << "the daemon's, where neither the job nor its settings say";
    EXPECT_EQ(j["options"]["quality"]["enabled"], false);
  }
  {
    client::SubmitArgs bad_settings = drive("bad settings");
    bad_settings.options.set_settings("planar_voxels: {min_consistency: 2}\n");
    auto r = c->submit(bad_settings);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.status().code(), Code::kInvalidArgument);
    EXPECT_NE(r.status().message().find("JobSpec.options.settings: 'planar_voxels.min_consistency' (line 1): expected a number >= 0 and <= 1"),
              std::string::npos)
        << r.status().message();
  }
  // Settings the daemon's reference was indexed with cannot change per job: refused, not ignored.
  for (const char* text : {"reference: {voxel_size_m: 0.03}\n", "gicp: {plane_epsilon: 0.003}\n"}) {
    client::SubmitArgs other_reference = drive("other reference");
    other_reference.options.set_settings(text);
    auto r = c->submit(other_reference);
    ASSERT_FALSE(r.ok()) << text;
    EXPECT_EQ(r.status().code(), Code::kInvalidArgument);
    const std::string key = std::string(text).substr(0, 9) == "reference" ? "'reference.voxel_size_m' is 0.03" : "'gicp.plane_epsilon' is 0.003";
    EXPECT_NE(r.status().message().find("JobSpec.options.settings: " + key + " but the daemon's reference is indexed with"),
              std::string::npos)
        << r.status().message();
  }
  // A bad settings file stops the daemon at start, naming the file and the key.
  {
    std::ofstream f(tmp_.path("bad.yaml"));
    f << "gicp: {max_iteration: 30}\n";
  }
  ServerOptions bad;
  bad.listen = "127.0.0.1:0";
  bad.data_dir = tmp_.path("bad-data");
  bad.references = {sim("reference.las")};
  bad.registration_config = tmp_.path("bad.yaml");
  auto refused = Daemon::start(bad);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find(tmp_.path("bad.yaml") + ": 'gicp.max_iteration' (line 1): unknown key"), std::string::npos)
      << refused.status().message();
}

TEST_F(Server, DeadlinesEndUploadsAndWatchesAndNothingHalfDoneIsKept) {
  auto d = start();
  auto channel = grpc::CreateChannel("127.0.0.1:" + std::to_string(d->port()), grpc::InsecureChannelCredentials());
  auto stub = v1::Registration::NewStub(channel);
  {
    // An upload slower than its deadline: DEADLINE_EXCEEDED, no job, no partial blob.
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(400));
    v1::Job resp;
    auto w = stub->Submit(&ctx, &resp);
    v1::SubmitRequest spec;
    spec.mutable_spec()->set_name("slow");
    spec.mutable_spec()->set_expected_size(8u << 20);
    spec.mutable_spec()->set_sha256(std::string(64, '0'));
    ASSERT_TRUE(w->Write(spec));
    v1::SubmitRequest chunk;
    chunk.set_chunk(std::string(1u << 16, 'x'));
    ASSERT_TRUE(w->Write(chunk));
    std::this_thread::sleep_for(std::chrono::milliseconds(800));
    w->Write(chunk);  // fails: the call is over
    w->WritesDone();
    const grpc::Status s = w->Finish();
    EXPECT_EQ(s.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED) << s.error_message();
  }
  auto c = connect(*d);
  auto jobs = c->list(v1::JOB_STATE_UNSPECIFIED, 100, "");
  ASSERT_TRUE(jobs.ok());
  EXPECT_EQ(jobs->jobs_size(), 0) << "a job exists although its upload missed the deadline";
  bool clean = false;
  for (int i = 0; i < 50 && !clean; ++i) {
    clean = true;
    for (const char* sub : {"/blobs/jobs", "/blobs/uploads"}) {
      const std::string dir = tmp_.path("data") + sub;
      if (std::filesystem::exists(dir) && !std::filesystem::is_empty(dir)) clean = false;
    }
    if (!clean) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  EXPECT_TRUE(clean) << "the partial upload was left behind";
  // A watch with a deadline shorter than the job ends with DEADLINE_EXCEEDED; the job and
  // the daemon carry on.
  auto job = c->submit(drive("watched"));
  ASSERT_TRUE(job.ok()) << job.status().to_string();
  {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(300));
    v1::WatchJobRequest req;
    req.set_id(job->id());
    auto r = stub->WatchJob(&ctx, req);
    v1::JobEvent ev;
    while (r->Read(&ev)) {
    }
    EXPECT_EQ(r->Finish().error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  }
  EXPECT_EQ(wait_end(*c, job->id()).state(), v1::JOB_STATE_SUCCEEDED);
}

// The page's body as headless Chromium renders it (its scripts ran: fetches and polling),
// without the script's own text.
std::string render(const std::string& url, const test::TempDir& tmp) {
  const std::string out = tmp.path("dom.html");
  // Its own profile directory: no dependence on HOME or an earlier browser's state.
  const std::string cmd = "chromium --headless --no-sandbox --disable-gpu --disable-dev-shm-usage --virtual-time-budget=2500 "
                          "--user-data-dir=" + tmp.path("chromium-profile") + " --dump-dom '" + url + "' >" + out + " 2>/dev/null";
  EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
  const std::string dom = test::read_file(out);
  return dom.substr(0, dom.find("<script"));
}

// The percent shown in the job table's row for `id` (-1 when absent).
double shown_percent(const std::string& dom, const std::string& id) {
  const auto row = dom.find("data-job-id=\"" + id + "\"");
  if (row == std::string::npos) return -1;
  const auto pct = dom.find("class=\"pct\">", row);
  if (pct == std::string::npos) return -1;
  return std::atof(dom.c_str() + pct + 12);
}

TEST_F(Server, TheDashboardShowsProgressAndPlotsAndRefusesWithoutAToken) {
  if (std::system("command -v chromium >/dev/null 2>&1") != 0) FAIL() << "chromium is not installed (scripts/setup.sh installs it)";
  ServerOptions o;
  o.tokens_file = write_tokens();
  o.dashboard_listen = "127.0.0.1:0";
  auto d = start(o);
  ASSERT_GT(d->dashboard_port(), 0);
  const std::string base = "http://127.0.0.1:" + std::to_string(d->dashboard_port()) + "/";
  // Without a token: the API refuses, the page says what it needs.
  const std::string none = render(base, tmp_);
  EXPECT_NE(none.find("id=\"need-token\""), std::string::npos) << none.substr(0, 2000);
  EXPECT_NE(none.find("401: "), std::string::npos);
  EXPECT_EQ(none.find("data-job-id"), std::string::npos);
  const std::string wrong = render(base + "#token=not-a-token", tmp_);
  EXPECT_NE(wrong.find("401: "), std::string::npos);

  auto a = connect(*d, "token-a");
  auto job = a->submit(drive("on the dashboard"));
  ASSERT_TRUE(job.ok()) << job.status().to_string();
  // Progress advances on the page while the job runs (each render polls the API anew).
  std::vector<double> seen;
  for (int i = 0; i < 40; ++i) {
    const std::string dom = render(base + "#token=token-view", tmp_);
    const double p = shown_percent(dom, job->id());
    ASSERT_GE(p, 0.0) << "the job is not listed";
    if (seen.empty() || p != seen.back()) seen.push_back(p);
    auto j = a->get(job->id());
    ASSERT_TRUE(j.ok());
    if (j->state() == v1::JOB_STATE_SUCCEEDED && p == 100.0) break;
  }
  ASSERT_GE(seen.size(), 2u) << "the page never showed the progress change";
  for (std::size_t i = 1; i < seen.size(); ++i) EXPECT_GT(seen[i], seen[i - 1]) << "progress went backwards";
  EXPECT_EQ(seen.back(), 100.0);
  // The finished job's page: summary, one table row per fragment, six drift plots.
  auto rep = a->report(job->id());
  ASSERT_TRUE(rep.ok());
  const std::string page = render(base + "#job=" + job->id() + "&token=token-view", tmp_);
  EXPECT_NE(page.find("id=\"summary\""), std::string::npos) << page.substr(0, 3000);
  std::size_t rows = 0;
  for (std::size_t at = page.find("id=\"fragments\""); (at = page.find("<tr><td>", at)) != std::string::npos; ++at) ++rows;
  EXPECT_EQ(rows, rep->fragments());
  std::size_t plots = 0;
  for (std::size_t at = 0; (at = page.find("<svg class=\"drift\"", at)) != std::string::npos; ++at) ++plots;
  EXPECT_EQ(plots, 6u);
  EXPECT_NE(page.find("<polyline"), std::string::npos);
  // Tenant b cannot see tenant a's job through the dashboard API either.
  const std::string other = render(base + "#job=" + job->id() + "&token=token-b", tmp_);
  EXPECT_NE(other.find("404: "), std::string::npos) << other.substr(0, 2000);
}

TEST_F(Server, BadUploadsAreNamedAndTheDaemonKeepsServing) {
  auto d = start();
  auto c = connect(*d);
  // A submission refused with INVALID_ARGUMENT, its message (kept in `said`) holding each part.
  std::string said;
  auto refused = [&](const client::SubmitArgs& a, std::initializer_list<std::string> parts) {
    auto r = c->submit(a);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.status().code(), Code::kInvalidArgument);
    said = r.status().message();
    for (const auto& part : parts) EXPECT_NE(said.find(part), std::string::npos) << part << " in: " << said;
  };
  // A checksum that does not match the bytes.
  {
    v1::SubmitRequest spec;
    spec.mutable_spec()->set_expected_size(4);
    spec.mutable_spec()->set_sha256(std::string(64, 'a'));
    v1::SubmitRequest chunk;
    chunk.set_chunk("LASF");
    grpc::ClientContext ctx;
    v1::Job j;
    auto w = c->stub().Submit(&ctx, &j);
    w->Write(spec);
    w->Write(chunk);
    w->WritesDone();
    const grpc::Status s = w->Finish();
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(s.error_message().find("checksum mismatch"), std::string::npos) << s.error_message();
  }
  // Chunks before a spec.
  {
    v1::SubmitRequest chunk;
    chunk.set_chunk("LASF");
    grpc::ClientContext ctx;
    v1::Job j;
    auto w = c->stub().Submit(&ctx, &j);
    w->Write(chunk);
    w->WritesDone();
    const grpc::Status s = w->Finish();
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(s.error_message().find("first message of Submit must be a JobSpec"), std::string::npos) << s.error_message();
  }
  // A truncated LAS file (right checksum): named by the upload's name, with the offset.
  {
    const std::string bytes = test::read_file(sim("source.las")).substr(0, 100);
    test::write_file(tmp_.path("cut.las"), bytes);
    client::SubmitArgs a;
    a.file = tmp_.path("cut.las");
    a.name = "cut.las";
    refused(a, {"upload 'cut.las'", "header"});
  }
  // A cloud without GPS time.
  {
    auto full = io::read_cloud(sim("reference.las"));
    ASSERT_TRUE(full.ok());
    cloud::Cloud cloud;
    cloud.origin = full->origin;
    cloud.resize(0, cloud::kNone);
    cloud.xyz = full->xyz;
    ASSERT_TRUE(io::write_cloud(tmp_.path("nogps.ply"), cloud).ok());
    client::SubmitArgs a;
    a.file = tmp_.path("nogps.ply");
    auto r = c->submit(a);
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.status().message().find("no GPS time"), std::string::npos) << r.status().message();
  }
  // A drive of another place than the daemon's reference (3 km east): refused at upload, both
  // bounds named, instead of a job whose every fragment fails.
  {
    auto moved = io::read_cloud(sim("source.las"));
    ASSERT_TRUE(moved.ok());
    moved->origin.x() += 3000.0;
    ASSERT_TRUE(io::write_cloud(tmp_.path("elsewhere.las"), *moved).ok());
    client::SubmitArgs a;
    a.file = tmp_.path("elsewhere.las");
    a.name = "elsewhere.las";
    refused(a, {"upload 'elsewhere.las': the drive (x ", "m from the reference (x "});
  }
  // A trajectory the job could not read: refused with the upload's spec, its line named.
  {
    test::write_file(tmp_.path("bad.csv"), "time,x,y,z\n302400.0,1,2,3\n302400.1,1,2\n");
    auto a = drive("badtraj");
    a.trajectory = tmp_.path("bad.csv");
    refused(a, {"JobSpec.trajectory_csv", "line 3"});
    EXPECT_EQ(said.find("/blobs/"), std::string::npos) << said;
  }
  // A drive whose export wrote zeros for the GPS times: refused at upload, not queued to fail.
  {
    auto full = io::read_cloud(sim("source.las"));
    ASSERT_TRUE(full.ok());
    for (auto& t : full->gps_time) t = 0.0;
    ASSERT_TRUE(io::write_cloud(tmp_.path("zeros.las"), *full).ok());
    client::SubmitArgs a;
    a.file = tmp_.path("zeros.las");
    a.name = "zeros.las";
    refused(a, {"the drive of upload 'zeros.las': its first 65536 points all carry GPS time 0.000 s"});
  }
  // A real MLS delivery whose CRS is in US survey feet (EPSG:2229): refused at upload, its unit
  // named, before it becomes a job.
  if (test::have_real_data()) {
    client::SubmitArgs a;
    a.file = test::real_data("mls_certainty3d/certainty3d-color-utm-feet-navd88.las");
    a.name = "feet.las";
    refused(a, {"upload 'feet.las'", "US survey foot"});
  }
  // Bad options.
  {
    auto a = drive();
    a.options.set_fragmentation("fixed:abc");
    auto r = c->submit(a);
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.status().message().find("JobSpec.options"), std::string::npos) << r.status().message();
  }
  // Nothing rejected became a job, nothing was left on disk, and the daemon still works.
  expect_nothing_kept_and_still_serving(*c);
}

std::string http_get(int port, const std::string& path);  // below

TEST_F(Server, ADriveDeliveredInSeveralFilesIsOneJobAndEachFileComesBackCorrected) {
  // The tiny drive split point by point into two files (as tiles of a delivery interleave in
  // time), submitted as one job: it registers as the single file does, and each file comes
  // back corrected on its own.
  auto full = io::read_cloud(sim("source.las"));
  ASSERT_TRUE(full.ok());
  auto part = test::split_cloud(*full, [](std::size_t i) { return static_cast<int>(i % 2); });
  ASSERT_TRUE(io::write_cloud(tmp_.path("even.las"), part[0]).ok());
  ASSERT_TRUE(io::write_cloud(tmp_.path("odd.las"), part[1]).ok());
  ServerOptions o;
  o.dashboard_listen = "127.0.0.1:0";
  auto d = start(o);
  auto c = connect(*d);
  auto single = c->submit(drive("single"));
  client::SubmitArgs a = drive("tiles");
  a.file = tmp_.path("even.las");
  a.more_files = {tmp_.path("odd.las")};
  auto job = c->submit(a);
  ASSERT_TRUE(single.ok() && job.ok()) << single.status().to_string() << job.status().to_string();
  ASSERT_EQ(job->files_size(), 2);
  EXPECT_EQ(job->files(0), "even.las");
  EXPECT_EQ(job->files(1), "odd.las");
  EXPECT_EQ(job->upload_bytes(), std::filesystem::file_size(tmp_.path("even.las")) + std::filesystem::file_size(tmp_.path("odd.las")));
  ASSERT_EQ(wait_end(*c, single->id()).state(), v1::JOB_STATE_SUCCEEDED);
  const v1::Job last = wait_end(*c, job->id());
  ASSERT_EQ(last.state(), v1::JOB_STATE_SUCCEEDED) << last.error();
  // The dashboard's API names the files too.
  const std::string api = http_get(d->dashboard_port(), "/api/jobs/" + job->id());
  const auto shown = nlohmann::json::parse(api.substr(api.find("\r\n\r\n") + 4), nullptr, false);
  EXPECT_EQ(shown.value("files", nlohmann::json()), nlohmann::json({"even.las", "odd.las"})) << api;

  auto one = c->report(single->id()), two = c->report(job->id());
  ASSERT_TRUE(one.ok() && two.ok());
  EXPECT_EQ(two->source_points(), full->size());
  const auto rep = nlohmann::json::parse(two->json());
  EXPECT_EQ(rep["sources"].size(), 2u);
  EXPECT_EQ(rep["outputs"]["clouds"], nlohmann::json({"registered-even.las", "registered-odd.las"}));
  ASSERT_EQ(two->fragment_size(), one->fragment_size());
  for (int k = 0; k < one->fragment_size(); ++k)
    for (int e = 0; e < 16; ++e)  // the same points in another order: sums rounded otherwise
      EXPECT_NEAR(two->fragment(k).transform(e), one->fragment(k).transform(e), e % 4 == 3 ? 1e-4 : 1e-7) << k << " " << e;

  // Each file corrected on its own, its points where the single job put them.
  ASSERT_TRUE(c->download(single->id(), "registered.las", tmp_.path("whole.las")).ok());
  auto whole = io::read_cloud(tmp_.path("whole.las"));
  ASSERT_TRUE(whole.ok());
  for (int k = 0; k < 2; ++k) {
    const std::string name = k == 0 ? "registered-even.las" : "registered-odd.las";
    ASSERT_TRUE(c->download(job->id(), name, tmp_.path(name)).ok()) << name;
    auto got = io::read_cloud(tmp_.path(name));
    ASSERT_TRUE(got.ok()) << got.status().to_string();
    ASSERT_EQ(got->size(), part[k].size());
    double worst = 0;
    for (std::size_t i = 0; i < got->size(); ++i) worst = std::max(worst, (got->absolute(i) - whole->absolute(2 * i + k)).norm());
    EXPECT_LT(worst, 0.002) << name;
  }
  // sscreg fetch downloads each file's corrected cloud, as the report lists them.
  const std::string fetch = std::string(SSCREG_CLI) + " fetch --server 127.0.0.1:" + std::to_string(d->port()) + " " + job->id() +
                            " --out " + tmp_.path("fetched") + " 2> " + tmp_.path("fetch.err");
  ASSERT_EQ(std::system(fetch.c_str()), 0) << test::read_file(tmp_.path("fetch.err"));
  for (int k = 0; k < 2; ++k) {
    auto got = io::read_cloud(tmp_.path("fetched") + (k == 0 ? "/registered-even.las" : "/registered-odd.las"));
    ASSERT_TRUE(got.ok()) << got.status().to_string();
    EXPECT_EQ(got->size(), part[k].size());
  }
  // The single file's name is not one of this job's artefacts: the refusal lists them.
  const Status s = c->download(job->id(), "registered.las", tmp_.path("nope.las"));
  EXPECT_EQ(s.code(), Code::kInvalidArgument);
  EXPECT_NE(s.message().find("registered-even.las"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("registered-odd.las"), std::string::npos) << s.message();
  // Files accepted whose drive the job then refuses (each file's times pass, but the second was
  // recorded two hours after the first: two drives): the failure names them as the client does,
  // not by our blob paths.
  cloud::Cloud later = part[1];
  for (auto& t : later.gps_time) t += 7200.0;
  ASSERT_TRUE(io::write_cloud(tmp_.path("two-a.las"), part[0]).ok());
  ASSERT_TRUE(io::write_cloud(tmp_.path("two-a.las.las"), later).ok());  // a.las's path starts this one's
  client::SubmitArgs z = drive("two drives");
  z.trajectory.clear();
  z.file = tmp_.path("two-a.las");
  z.more_files = {tmp_.path("two-a.las.las")};
  auto zj = c->submit(z);
  ASSERT_TRUE(zj.ok()) << zj.status().to_string();
  const v1::Job failed = wait_end(*c, zj->id());
  EXPECT_EQ(failed.state(), v1::JOB_STATE_FAILED);
  EXPECT_NE(failed.error().find("the drive in file 'two-a.las' of upload 'two drives' and 1 more file(s)"), std::string::npos)
      << failed.error();
  EXPECT_NE(failed.error().find("2 runs more than an hour apart"), std::string::npos) << failed.error();
  EXPECT_EQ(failed.error().find("/blobs/"), std::string::npos) << failed.error();
  // A file whose GPS times are all zero (an export's doing) is refused at upload, named as the
  // client names it, before it becomes a job.
  for (auto& t : later.gps_time) t = 0.0;
  ASSERT_TRUE(io::write_cloud(tmp_.path("zero-b.las"), later).ok());
  z.name = "zeros";
  z.more_files = {tmp_.path("zero-b.las")};
  auto zeros = c->submit(z);
  ASSERT_FALSE(zeros.ok());
  EXPECT_EQ(zeros.status().code(), Code::kInvalidArgument);
  EXPECT_NE(zeros.status().message().find("file 'zero-b.las' of upload 'zeros': its first"), std::string::npos)
      << zeros.status().message();
  EXPECT_NE(zeros.status().message().find("points all carry GPS time 0.000 s"), std::string::npos) << zeros.status().message();
}

TEST_F(Server, BadDrivesOfSeveralFilesAreNamedByFileAndNothingIsKept) {
  auto d = start();
  auto c = connect(*d);
  const std::string las = test::read_file(sim("source.las"));
  const std::string sha = server::Sha256::of(las);
  // One upload by hand: the spec's files, then `bytes` in chunks of at most 1 MiB.
  auto submit = [&](const std::vector<std::tuple<std::string, std::uint64_t, std::string>>& files, const std::string& bytes) {
    v1::SubmitRequest spec;
    spec.mutable_spec()->set_name("tiles");
    for (const auto& [name, size, hash] : files) {
      auto* f = spec.mutable_spec()->add_files();
      f->set_name(name);
      f->set_size(size);
      f->set_sha256(hash);
    }
    grpc::ClientContext ctx;
    v1::Job j;
    auto w = c->stub().Submit(&ctx, &j);
    w->Write(spec);
    for (std::size_t off = 0; off < bytes.size(); off += 1u << 20) {
      v1::SubmitRequest chunk;
      chunk.set_chunk(bytes.substr(off, 1u << 20));
      if (!w->Write(chunk)) break;
    }
    w->WritesDone();
    return w->Finish();
  };
  auto expect = [](const grpc::Status& s, std::initializer_list<const char*> parts) {
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
    for (const char* p : parts) EXPECT_NE(s.error_message().find(p), std::string::npos) << p << " in: " << s.error_message();
    EXPECT_EQ(s.error_message().find("/blobs/"), std::string::npos) << s.error_message();
  };
  const std::uint64_t n = las.size();
  // A name with a directory.
  expect(submit({{"tiles/a.las", n, sha}, {"b.las", n, sha}}, las + las), {"JobSpec.files[0].name", "'tiles/a.las' holds '/'"});
  // Two files whose corrected outputs would share a name.
  expect(submit({{"a.las", n, sha}, {"a.laz", n, sha}}, las + las), {"JobSpec.files[0] 'a.las' and [1] 'a.laz'", "registered-a.las"});
  // The second file's bytes are not what its checksum says.
  std::string other = las;
  other[other.size() / 2] ^= 1;
  expect(submit({{"a.las", n, sha}, {"b.las", n, sha}}, las + other), {"JobSpec.files[1] 'b.las'", "checksum mismatch"});
  // The upload ends inside the second file.
  expect(submit({{"a.las", n, sha}, {"b.las", n, sha}}, las + las.substr(0, 1000)),
         {"upload incomplete", "JobSpec.files[1] 'b.las' received 1000 of its"});
  // Bytes beyond the last file.
  expect(submit({{"a.las", n, sha}, {"b.las", n - 10, server::Sha256::of(las.substr(0, n - 10))}}, las + las),
         {"after the end of the last of JobSpec.files ('b.las')"});
  // The second file is complete and verified but no point cloud: named as the client's file.
  const std::string junk = "not a point cloud, just words";
  expect(submit({{"a.las", n, sha}, {"notes.txt", junk.size(), server::Sha256::of(junk)}}, las + junk),
         {"file 'notes.txt' of upload 'tiles'"});
  // Nothing rejected became a job or was left on disk, and the daemon still works.
  expect_nothing_kept_and_still_serving(*c);
}

TEST_F(Server, APointBatchUploadRegistersAsTheFileDoes) {
  // The drive sent as point batches (a scanner's live feed), its second half relative to
  // another origin 1 km away: stored, checked and registered like the LAS file itself. (Batches
  // were stored without GPS time and with a zero offset, so no batch upload at UTM coordinates
  // could be accepted.)
  auto d = start({});
  auto c = connect(*d);
  auto src = io::read_cloud(sim("source.las"));
  ASSERT_TRUE(src.ok());
  const std::size_t half = src->size() / 2;
  auto parts = test::split_cloud(*src, [&](std::size_t i) { return i < half ? 0 : 1; });
  cloud::Cloud& a = parts[0];
  cloud::Cloud& b = parts[1];
  b.rebase(b.origin + Eigen::Vector3d(1000, 0, 0));
  std::vector<v1::PointBatch> batches = client::point_batches(a, 100000);
  for (auto& x : client::point_batches(b, 100000)) batches.push_back(std::move(x));
  ASSERT_GT(batches.size(), 2u);
  client::SubmitArgs args = drive("batches");
  auto file_job = c->submit(drive("file"));
  auto batch_job = c->submit_points(args, batches);
  ASSERT_TRUE(file_job.ok() && batch_job.ok()) << file_job.status().to_string() << batch_job.status().to_string();
  ASSERT_EQ(wait_end(*c, file_job->id()).state(), v1::JOB_STATE_SUCCEEDED);
  const v1::Job last = wait_end(*c, batch_job->id());
  ASSERT_EQ(last.state(), v1::JOB_STATE_SUCCEEDED) << last.error();
  auto rf = c->report(file_job->id()), rb = c->report(batch_job->id());
  ASSERT_TRUE(rf.ok() && rb.ok());
  EXPECT_EQ(rb->source_points(), src->size());
  ASSERT_EQ(rb->fragment_size(), rf->fragment_size());
  for (int f = 0; f < rf->fragment_size(); ++f) {
    EXPECT_EQ(rb->fragment(f).status(), rf->fragment(f).status()) << f;
    for (int e = 0; e < 16; ++e) EXPECT_NEAR(rb->fragment(f).transform(e), rf->fragment(f).transform(e), 1e-6) << f << " " << e;
  }
  // Bad batches are refused naming the message and the point, and nothing is kept.
  auto refused = [&](std::vector<v1::PointBatch> bad, const std::string& needle) {
    auto r = c->submit_points(args, bad);
    ASSERT_FALSE(r.ok()) << needle;
    EXPECT_EQ(r.status().code(), Code::kInvalidArgument) << r.status().to_string();
    EXPECT_NE(r.status().message().find(needle), std::string::npos) << r.status().message();
    EXPECT_EQ(r.status().message().find(tmp_.path("data")), std::string::npos) << "no blob path: " << r.status().message();
  };
  std::vector<v1::PointBatch> nan_point = batches;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(nan_point[1].mutable_xyz()->data() + 12 * 7, &nan, 4);
  refused(nan_point, "message 2: PointBatch point 7 is not finite: (nan, ");
  std::vector<v1::PointBatch> nan_origin = batches;
  nan_origin[0].set_origin_y(std::numeric_limits<double>::quiet_NaN());
  refused(nan_origin, "message 1: PointBatch origin (");
  std::vector<v1::PointBatch> far = batches;
  far[1].set_origin_x(far[1].origin_x() + 3.0e6);
  refused(far, "message 2: PointBatch point 0 at (");
  // Empty batches (a feed's keep-alives, at origin 0) place nothing: alone they are no upload,
  // before the drive's batches they do not move its origin.
  refused({v1::PointBatch()}, "the upload carried a JobSpec but no file bytes or points");
  std::vector<v1::PointBatch> keep_alive = {v1::PointBatch()};
  keep_alive.insert(keep_alive.end(), batches.begin(), batches.begin() + 2);
  auto kept = c->submit_points(args, keep_alive);
  EXPECT_TRUE(kept.ok()) << kept.status().to_string();
  // A live feed cannot know its checksum up front: it sends points_sha256 after its last batch.
  auto last_sum = c->submit_points(args, batches, true);
  ASSERT_TRUE(last_sum.ok()) << last_sum.status().to_string();
  EXPECT_EQ(wait_end(*c, last_sum->id()).state(), v1::JOB_STATE_SUCCEEDED);
  // Raw streams: neither checksum, a wrong one, batches after it, or one in a file upload: refused
  // naming what was expected.
  auto channel = grpc::CreateChannel("127.0.0.1:" + std::to_string(d->port()), grpc::InsecureChannelCredentials());
  auto stub = v1::Registration::NewStub(channel);
  auto raw = [&](std::vector<v1::SubmitRequest> msgs, const std::string& needle) {
    grpc::ClientContext ctx;
    v1::Job resp;
    auto w = stub->Submit(&ctx, &resp);
    for (const auto& m : msgs)
      if (!w->Write(m)) break;
    w->WritesDone();
    const grpc::Status st = w->Finish();
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << needle << ": " << st.error_message();
    EXPECT_NE(st.error_message().find(needle), std::string::npos) << st.error_message();
  };
  v1::SubmitRequest spec_msg, sum_msg, wrong_msg;
  spec_msg.mutable_spec()->set_name("raw feed");
  sum_msg.set_points_sha256(std::string(64, 'a'));
  wrong_msg.set_points_sha256("not hex");
  std::vector<v1::SubmitRequest> feed = {spec_msg};
  for (std::size_t k = 0; k < 2; ++k) feed.emplace_back().mutable_points()->CopyFrom(batches[k]);
  raw(feed, "the point stream ended without its checksum: expected JobSpec.sha256 up front or points_sha256 after the last batch");
  auto with = [&](std::vector<v1::SubmitRequest> m, const v1::SubmitRequest& x) {
    m.push_back(x);
    return m;
  };
  raw(with(feed, sum_msg), "checksum mismatch: the point payloads have SHA-256 ");
  raw(with(feed, wrong_msg), "message 3: points_sha256: expected 64 lower-case hex digits, got 'not hex'");
  raw(with(with(feed, sum_msg), feed[1]), "message 4: a point batch after points_sha256 (it ends the stream)");
  v1::SubmitRequest file_spec = spec_msg;
  file_spec.mutable_spec()->set_expected_size(100);
  file_spec.mutable_spec()->set_sha256(std::string(64, '0'));
  raw({file_spec, sum_msg}, "message 1: points_sha256 in a file upload (its checksum is JobSpec.sha256)");
  v1::SubmitRequest no_sum = spec_msg;
  no_sum.mutable_spec()->set_expected_size(100);
  raw({no_sum}, "JobSpec.sha256: expected 64 lower-case hex digits, got ''");
  auto list = c->list(v1::JOB_STATE_UNSPECIFIED, 50, "");
  ASSERT_TRUE(list.ok());
  EXPECT_EQ(list->jobs_size(), 4) << "only the four accepted jobs";
  EXPECT_TRUE(std::filesystem::is_empty(tmp_.path("data") + "/blobs/uploads"));
}

TEST_F(Server, AStoredReportItCannotReadIsDataLossAndTheDaemonKeepsServing) {
  // A report.json that lacks the contract's fields (another version's, or damaged on disk):
  // GetReport says so. (Its conversion threw inside the RPC handler.)
  auto d = start({});
  auto c = connect(*d);
  auto job = c->submit(drive("report"));
  ASSERT_TRUE(job.ok());
  ASSERT_EQ(wait_end(*c, job->id()).state(), v1::JOB_STATE_SUCCEEDED);
  const std::string path = tmp_.path("data") + "/blobs/jobs/" + job->id() + "/out/report.json";
  ASSERT_TRUE(std::filesystem::exists(path));
  std::ofstream(path) << R"({"schema": "sscreg.report/1", "summary": {"fragments": 1}, "fragments": [{"gps_time": "noon"}]})";
  auto rep = c->report(job->id());
  ASSERT_FALSE(rep.ok());
  EXPECT_EQ(rep.status().code(), Code::kDataLoss) << rep.status().to_string();
  EXPECT_NE(rep.status().message().find("job " + job->id() + ": report.json lacks the fields of sscreg.report/1"), std::string::npos)
      << rep.status().message();
  EXPECT_TRUE(c->get(job->id()).ok()) << "the daemon still serves";
  EXPECT_TRUE(c->reference().ok());
}

TEST(JobStore, AStoreOfTheFirstSchemaIsMigratedAndKeepsItsJobs) {
  // A job store written by a daemon of schema version 1 (before drives of several files and a
  // succeeded job's warnings): it opens, its job reads back with no further files and no
  // warning, and new jobs keep theirs.
  test::TempDir tmp;
  const std::string path = tmp.path("jobs.db");
  {
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
    const char* v1 = R"sql(
CREATE TABLE schema_version (version INTEGER NOT NULL);
INSERT INTO schema_version VALUES (1);
CREATE TABLE jobs (id TEXT PRIMARY KEY, tenant TEXT NOT NULL, name TEXT NOT NULL, state INTEGER NOT NULL,
  options_json TEXT NOT NULL, priority INTEGER NOT NULL, source_path TEXT NOT NULL, trajectory_path TEXT NOT NULL,
  stage TEXT NOT NULL, fragments_done INTEGER NOT NULL, fragments_total INTEGER NOT NULL, percent REAL NOT NULL,
  created_at REAL NOT NULL, started_at REAL NOT NULL, finished_at REAL NOT NULL, error TEXT NOT NULL,
  upload_bytes INTEGER NOT NULL, attempts INTEGER NOT NULL, stage_seconds_json TEXT NOT NULL, cancel_requested INTEGER NOT NULL);
INSERT INTO jobs VALUES ('old', 't', 'old drive', 3, '{}', 0, '/data/jobs/old/source.las', '', 'done', 5, 5, 100.0,
  1.0, 2.0, 3.0, '', 1234, 1, '{}', 0);
)sql";
    ASSERT_EQ(sqlite3_exec(db, v1, nullptr, nullptr, nullptr), SQLITE_OK) << sqlite3_errmsg(db);
    sqlite3_close(db);
  }
  auto store = server::open_sqlite_job_store(path);
  ASSERT_TRUE(store.ok()) << store.status().to_string();
  auto old = (*store)->get("old");
  ASSERT_TRUE(old.ok()) << old.status().to_string();
  EXPECT_EQ(old->name, "old drive");
  EXPECT_EQ(old->state, server::JobState::kSucceeded);
  EXPECT_EQ(old->upload_bytes, 1234u);
  EXPECT_TRUE(old->more_sources.empty());
  EXPECT_TRUE(server::client_file_names(*old).empty());
  EXPECT_TRUE(old->warning.empty());
  EXPECT_EQ(old->fragments_failed, 0u);
  EXPECT_EQ(old->fragments_total, 5u);
  server::JobRecord j;
  j.id = "new";
  j.tenant = "t";
  j.name = "tiles";
  j.source_path = "/data/jobs/new/sources/a.las";
  j.more_sources = {"/data/jobs/new/sources/b.las", "/data/jobs/new/sources/c.laz"};
  j.created_at = 4.0;
  ASSERT_TRUE((*store)->create(j).ok());
  ASSERT_TRUE((*store)->claim_next().ok());
  ASSERT_TRUE((*store)->finish("new", server::JobOutcome::succeeded("{}", "1 of 3 fragments were not registered", 3, 1)).ok());
  store->reset();
  // Opened again (now version 3): both jobs as they were.
  auto again = server::open_sqlite_job_store(path);
  ASSERT_TRUE(again.ok()) << again.status().to_string();
  auto got = (*again)->get("new");
  ASSERT_TRUE(got.ok());
  EXPECT_EQ(got->more_sources, j.more_sources);
  EXPECT_EQ(server::client_file_names(*got), (std::vector<std::string>{"a.las", "b.las", "c.laz"}));
  EXPECT_EQ(got->state, server::JobState::kSucceeded);
  EXPECT_EQ(got->warning, "1 of 3 fragments were not registered");
  EXPECT_EQ(got->fragments_failed, 1u);
  EXPECT_EQ(got->fragments_total, 3u);
  auto page = (*again)->list({});
  ASSERT_TRUE(page.ok());
  EXPECT_EQ(page->jobs.size(), 2u);
}

TEST_F(Server, AJobFailedOnItsInputsNamesThemAsTheClientKnowsThem) {
  auto d = start({});
  auto c = connect(*d);
  auto traj = io::read_trajectory(sim("trajectory.csv"));
  ASSERT_TRUE(traj.ok());
  const double span = traj->poses.back().time_s - traj->poses.front().time_s;
  // A trajectory moved into another GPS time convention is refused at upload: the drive's first
  // points lie years from its times.
  io::Trajectory moved = *traj;
  for (auto& p : moved.poses) p.time_s += 3.1e8;
  ASSERT_TRUE(io::write_trajectory_csv(tmp_.path("shifted.csv"), moved).ok());
  auto a = drive("shifted");
  a.trajectory = tmp_.path("shifted.csv");
  auto refused = c->submit(a);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), Code::kInvalidArgument);
  for (const char* needle : {"the trajectory of upload 'shifted' (JobSpec.trajectory_csv)", "more than a day", "week seconds",
                             "adjusted standard GPS time"})
    EXPECT_NE(refused.status().message().find(needle), std::string::npos) << needle << " in: " << refused.status().message();
  // One that starts when the drive is four fifths done passes the upload (only all of the
  // drive's times, read when the job runs, show how little it covers) and fails the job, named
  // by the upload, not a blob path.
  io::Trajectory late = *traj;
  for (auto& p : late.poses) p.time_s += 0.8 * span;
  ASSERT_TRUE(io::write_trajectory_csv(tmp_.path("late.csv"), late).ok());
  a = drive("late");
  a.trajectory = tmp_.path("late.csv");
  auto job = c->submit(a);
  ASSERT_TRUE(job.ok()) << job.status().to_string();
  const v1::Job last = wait_end(*c, job->id());
  EXPECT_EQ(last.state(), v1::JOB_STATE_FAILED);
  EXPECT_NE(last.error().find("the trajectory of upload 'late'"), std::string::npos) << last.error();
  EXPECT_NE(last.error().find("of the drive's"), std::string::npos) << last.error();
  EXPECT_EQ(last.error().find("/blobs/"), std::string::npos) << last.error();
  // The daemon goes on.
  auto good = c->submit(drive());
  ASSERT_TRUE(good.ok()) << good.status().to_string();
  EXPECT_EQ(wait_end(*c, good->id()).state(), v1::JOB_STATE_SUCCEEDED);
}

TEST_F(Server, TenantsSeeOnlyTheirJobsAndRolesAreEnforced) {
  ServerOptions o;
  o.tokens_file = write_tokens();
  auto d = start(o);
  auto a = connect(*d, "token-a"), b = connect(*d, "token-b"), view = connect(*d, "token-view");
  auto none = connect(*d), wrong = connect(*d, "nope");
  auto job = a->submit(drive());
  ASSERT_TRUE(job.ok()) << job.status().to_string();
  EXPECT_EQ(job->tenant(), "a");
  // Another tenant: as if the job did not exist.
  auto other = b->get(job->id());
  EXPECT_EQ(other.status().code(), Code::kNotFound);
  EXPECT_EQ(b->cancel(job->id()).status().code(), Code::kNotFound);
  EXPECT_EQ(b->list(v1::JOB_STATE_UNSPECIFIED, 50, "")->jobs_size(), 0);
  EXPECT_EQ(b->download(job->id(), "report.json", tmp_.path("stolen.json")).code(), Code::kNotFound);
  EXPECT_EQ(b->report(job->id()).status().code(), Code::kNotFound);
  // The viewer sees every tenant, read-only.
  EXPECT_TRUE(view->get(job->id()).ok());
  EXPECT_EQ(view->list(v1::JOB_STATE_UNSPECIFIED, 50, "")->jobs_size(), 1);
  EXPECT_EQ(view->submit(drive()).status().code(), Code::kPermissionDenied);
  EXPECT_EQ(view->cancel(job->id()).status().code(), Code::kPermissionDenied);
  // No token, unknown token.
  EXPECT_EQ(none->get(job->id()).status().code(), Code::kUnauthenticated);
  EXPECT_EQ(wrong->list(v1::JOB_STATE_UNSPECIFIED, 50, "").status().code(), Code::kUnauthenticated);
  EXPECT_EQ(wait_end(*a, job->id()).state(), v1::JOB_STATE_SUCCEEDED);
}

TEST_F(Server, TenantLimitsAreResourceExhausted) {
  ServerOptions o;
  o.limits.max_active_jobs = 1;
  auto d = start(o);
  auto c = connect(*d);
  auto first = c->submit(drive());
  ASSERT_TRUE(first.ok());
  auto second = c->submit(drive());  // the first is still queued or running (~2 s)
  ASSERT_FALSE(second.ok());
  EXPECT_EQ(second.status().code(), Code::kResourceExhausted);
  EXPECT_NE(second.status().message().find("limit 1"), std::string::npos) << second.status().message();
  wait_end(*c, first->id());
  ServerOptions small;
  small.data_dir = tmp_.path("data2");
  small.limits.max_upload_bytes = 1000;
  auto d2 = start(small);
  auto c2 = connect(*d2);
  auto big = c2->submit(drive());
  EXPECT_EQ(big.status().code(), Code::kResourceExhausted);
  EXPECT_NE(big.status().message().find("upload limit"), std::string::npos) << big.status().message();
}

TEST_F(Server, CancelStopsQueuedAndRunningJobs) {
  auto d = start();
  auto c = connect(*d);
  auto running = c->submit(drive("runs"));
  auto queued = c->submit(drive("waits"));  // one worker: this one waits
  ASSERT_TRUE(running.ok() && queued.ok());
  auto cq = c->cancel(queued->id());
  ASSERT_TRUE(cq.ok());
  EXPECT_EQ(cq->state(), v1::JOB_STATE_CANCELLED);
  // Cancel the first once it runs.
  for (int i = 0; i < 200; ++i) {
    if (c->get(running->id())->state() == v1::JOB_STATE_RUNNING) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_TRUE(c->cancel(running->id()).ok());
  const v1::Job end = wait_end(*c, running->id());
  EXPECT_EQ(end.state(), v1::JOB_STATE_CANCELLED) << end.error();
  EXPECT_EQ(c->get(queued->id())->state(), v1::JOB_STATE_CANCELLED);
  EXPECT_EQ(c->report(running->id()).status().code(), Code::kFailedPrecondition);
}

TEST_F(Server, ListJobsPagesNewestFirst) {
  ServerOptions o;
  auto d = start(o);
  auto c = connect(*d);
  std::vector<std::string> ids;
  for (int i = 0; i < 3; ++i) {
    auto j = c->submit(drive("job" + std::to_string(i)));
    ASSERT_TRUE(j.ok());
    ids.push_back(j->id());
    ASSERT_TRUE(c->cancel(j->id()).ok());  // keep the test short
  }
  auto p1 = c->list(v1::JOB_STATE_UNSPECIFIED, 2, "");
  ASSERT_TRUE(p1.ok());
  ASSERT_EQ(p1->jobs_size(), 2);
  EXPECT_EQ(p1->jobs(0).id(), ids[2]);
  EXPECT_EQ(p1->jobs(1).id(), ids[1]);
  ASSERT_FALSE(p1->next_page_token().empty());
  auto p2 = c->list(v1::JOB_STATE_UNSPECIFIED, 2, p1->next_page_token());
  ASSERT_TRUE(p2.ok());
  ASSERT_EQ(p2->jobs_size(), 1);
  EXPECT_EQ(p2->jobs(0).id(), ids[0]);
  EXPECT_TRUE(p2->next_page_token().empty());
  EXPECT_EQ(c->list(v1::JOB_STATE_UNSPECIFIED, 2, "garbage").status().code(), Code::kInvalidArgument);
}

TEST_F(Server, ResultsSurviveARestartAndAnInterruptedJobRunsAgain) {
  std::string done_id, interrupted_id;
  {
    auto d = start();
    auto c = connect(*d);
    auto j = c->submit(drive("first"));
    ASSERT_TRUE(j.ok());
    ASSERT_EQ(wait_end(*c, j->id()).state(), v1::JOB_STATE_SUCCEEDED);
    done_id = j->id();
    auto k = c->submit(drive("second"));
    ASSERT_TRUE(k.ok());
    interrupted_id = k->id();
    for (int i = 0; i < 500 && c->get(k->id())->stage() != "fine"; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    d->shutdown(0.0);  // no grace: the running job is stopped and re-queued
  }
  // A partial upload left behind is removed at start.
  test::write_file(tmp_.path("data") + "/blobs/uploads/dead.source.las.part", "LASF");
  auto d = start();
  auto c = connect(*d);
  EXPECT_FALSE(std::filesystem::exists(tmp_.path("data") + "/blobs/uploads/dead.source.las.part"));
  auto done = c->get(done_id);
  ASSERT_TRUE(done.ok());
  EXPECT_EQ(done->state(), v1::JOB_STATE_SUCCEEDED);
  EXPECT_TRUE(c->download(done_id, "report.json", tmp_.path("report.json")).ok());
  const v1::Job again = wait_end(*c, interrupted_id);
  EXPECT_EQ(again.state(), v1::JOB_STATE_SUCCEEDED) << again.error();
  EXPECT_EQ(again.attempts(), 2u);
}

TEST_F(Server, HealthIsNotServingUntilTheReferenceIsLoaded) {
  ServerOptions o;
  o.listen = "127.0.0.1:0";
  o.data_dir = tmp_.path("data");
  o.references = {sim("reference.las")};
  auto d = Daemon::start(o);  // returns before the reference is loaded (~0.6 s here)
  ASSERT_TRUE(d.ok()) << d.status().to_string();
  auto channel = grpc::CreateChannel("127.0.0.1:" + std::to_string((*d)->port()), grpc::InsecureChannelCredentials());
  auto health = grpc::health::v1::Health::NewStub(channel);
  auto check = [&] {
    grpc::ClientContext ctx;
    grpc::health::v1::HealthCheckRequest req;
    grpc::health::v1::HealthCheckResponse resp;
    const grpc::Status s = health->Check(&ctx, req, &resp);
    EXPECT_TRUE(s.ok()) << s.error_message();
    return resp.status();
  };
  EXPECT_EQ(check(), grpc::health::v1::HealthCheckResponse::NOT_SERVING);
  ASSERT_TRUE((*d)->wait_reference().ok());
  EXPECT_EQ(check(), grpc::health::v1::HealthCheckResponse::SERVING);
  (*d)->shutdown(0.0);
}

TEST_F(Server, ThreeConcurrentSubmissionsCompleteWithCorrectReports) {
  ServerOptions o;
  o.workers = 2;
  auto d = start(o);
  auto src = io::read_cloud(sim("source.las"));
  ASSERT_TRUE(src.ok());
  std::vector<std::string> ids(3);
  std::vector<Status> errors(3);
  {
    std::vector<std::jthread> submitters;
    for (int k = 0; k < 3; ++k)
      submitters.emplace_back([&, k] {
        auto c = connect(*d);
        auto j = c->submit(drive("concurrent" + std::to_string(k)));
        if (j.ok()) ids[static_cast<std::size_t>(k)] = j->id();
        else errors[static_cast<std::size_t>(k)] = j.status();
      });
  }
  auto c = connect(*d);
  for (int k = 0; k < 3; ++k) {
    ASSERT_TRUE(errors[static_cast<std::size_t>(k)].ok()) << errors[static_cast<std::size_t>(k)].to_string();
    const std::string& id = ids[static_cast<std::size_t>(k)];
    EXPECT_EQ(wait_end(*c, id).state(), v1::JOB_STATE_SUCCEEDED);
    auto rep = c->report(id);
    ASSERT_TRUE(rep.ok());
    EXPECT_EQ(rep->source_points(), src->size());
    EXPECT_EQ(rep->fragments_failed(), 0u);
    ASSERT_TRUE(c->download(id, "registered.las", tmp_.path(id + ".las")).ok());
    auto reg = io::read_cloud(tmp_.path(id + ".las"));
    ASSERT_TRUE(reg.ok());
    EXPECT_EQ(reg->size(), src->size());
  }
  // Same input, same options: the same transforms (jobs do not disturb each other).
  auto r0 = c->report(ids[0]), r2 = c->report(ids[2]);
  ASSERT_EQ(r0->fragment_size(), r2->fragment_size());
  for (int f = 0; f < r0->fragment_size(); ++f)
    for (int e = 0; e < 16; ++e) EXPECT_NEAR(r0->fragment(f).transform(e), r2->fragment(f).transform(e), 1e-9);
}

// GET http://127.0.0.1:port/path with a plain socket; returns the whole response.
std::string http_get(int port, const std::string& path) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return "";
  }
  const std::string req = "GET " + path + " HTTP/1.0\r\nHost: 127.0.0.1\r\n\r\n";
  (void)!::write(fd, req.data(), req.size());
  std::string out;
  char buf[4096];
  for (ssize_t n; (n = ::read(fd, buf, sizeof buf)) > 0;) out.append(buf, static_cast<std::size_t>(n));
  ::close(fd);
  return out;
}

TEST_F(Server, PrometheusMetricsCountJobsUploadsAndRpcs) {
  ServerOptions o;
  o.metrics_listen = "127.0.0.1:0";
  auto d = start(o);
  ASSERT_GT(d->metrics_port(), 0);
  auto c = connect(*d);
  auto j = c->submit(drive());
  ASSERT_TRUE(j.ok());
  EXPECT_EQ(wait_end(*c, j->id()).state(), v1::JOB_STATE_SUCCEEDED);
  ASSERT_TRUE(c->get(j->id()).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(1200));  // the job gauges refresh every second
  const std::string m = http_get(d->metrics_port(), "/metrics");
  EXPECT_NE(m.find("sscreg_jobs_finished_total{state=\"succeeded\"} 1"), std::string::npos) << m;
  EXPECT_NE(m.find("sscreg_jobs{state=\"succeeded\"} 1"), std::string::npos) << m;
  EXPECT_NE(m.find("sscreg_uploads_total{result=\"accepted\"} 1"), std::string::npos) << m;
  EXPECT_NE(m.find("sscreg_rpc_seconds_count{method=\"GetJob\"} 1"), std::string::npos) << m;
  EXPECT_NE(m.find("sscreg_stage_seconds_count{stage=\"fine\"} 1"), std::string::npos) << m;
  EXPECT_NE(m.find("sscreg_queue_depth 0"), std::string::npos) << m;
  EXPECT_EQ(m.find("sscreg_reference_points 0"), std::string::npos) << "the reference is loaded";
}

TEST_F(Server, ARestartReadsTheReferenceCacheAndAStaleCacheIsRebuilt) {
  double built_s = 0;
  {
    auto d = start();
    auto ref = connect(*d)->reference();
    ASSERT_TRUE(ref.ok());
    EXPECT_FALSE(ref->from_cache());
    built_s = ref->build_seconds();
  }
  ASSERT_TRUE(std::filesystem::exists(tmp_.path("data") + "/reference.cache"));
  {
    auto d = start();
    auto c = connect(*d);
    auto ref = c->reference();
    ASSERT_TRUE(ref.ok());
    EXPECT_TRUE(ref->from_cache());
    EXPECT_LT(ref->build_seconds(), 0.5 * built_s) << "reading the cache beats building";
    // Same index: a job gives the same transforms as from a built reference.
    auto j = c->submit(drive());
    ASSERT_TRUE(j.ok());
    EXPECT_EQ(wait_end(*c, j->id()).state(), v1::JOB_STATE_SUCCEEDED);
  }
  // A damaged cache is ignored (and rewritten): the daemon builds and serves.
  {
    std::filesystem::resize_file(tmp_.path("data") + "/reference.cache", 1000);
    auto d = start();
    auto ref = connect(*d)->reference();
    ASSERT_TRUE(ref.ok());
    EXPECT_FALSE(ref->from_cache());
  }
  auto d = start();
  EXPECT_TRUE(connect(*d)->reference()->from_cache());
}

TEST_F(Server, AdminSwapsTheReferenceWhileAJobRunsOnTheOldOne) {
  ServerOptions o;
  o.tokens_file = write_tokens();
  {
    std::ofstream(o.tokens_file, std::ios::app) << "ops admin " << server::Sha256::of("token-admin") << "\n";
  }
  auto d = start(o);
  auto a = connect(*d, "token-a"), admin = connect(*d, "token-admin");
  // Another reference: the same cloud written as PLY under another name.
  auto cloud = io::read_cloud(sim("reference.las"));
  ASSERT_TRUE(cloud.ok());
  ASSERT_TRUE(io::write_cloud(tmp_.path("other.ply"), *cloud).ok());
  auto job = a->submit(drive());
  ASSERT_TRUE(job.ok());
  for (int i = 0; i < 400 && a->get(job->id())->state() != v1::JOB_STATE_RUNNING; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  EXPECT_EQ(a->load_reference({tmp_.path("other.ply")}).status().code(), Code::kPermissionDenied);
  auto swapped = admin->load_reference({tmp_.path("other.ply")});
  ASSERT_TRUE(swapped.ok()) << swapped.status().to_string();
  ASSERT_EQ(swapped->files_size(), 1);
  EXPECT_EQ(swapped->files(0), tmp_.path("other.ply"));
  EXPECT_EQ(admin->reference()->files(0), tmp_.path("other.ply"));
  EXPECT_EQ(wait_end(*a, job->id()).state(), v1::JOB_STATE_SUCCEEDED) << "the running job kept its reference";
  auto bad = admin->load_reference({tmp_.path("missing.las")});
  EXPECT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("missing.las"), std::string::npos) << bad.status().message();
  EXPECT_EQ(admin->reference()->files(0), tmp_.path("other.ply")) << "a failed load keeps the current reference";
}

// Runs the Python client (Debian's python3 and python3-grpcio); returns its exit status and stdout.
std::pair<int, std::string> python_client(const std::string& args, const std::string& out_file) {
  const std::string cmd = std::string("SSCREG_PY_STUBS=") + SSCREG_PY_STUBS + " /usr/bin/python3 " + SSCREG_PY_CLIENT + " " + args +
                          " > " + out_file + " 2>/dev/null";
  const int st = std::system(cmd.c_str());
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, test::read_file(out_file)};
}

TEST_F(Server, ThePythonClientSubmitsWatchesAndFetches) {
  auto d = start();
  const std::string server = "--server 127.0.0.1:" + std::to_string(d->port());
  auto [hs, health] = python_client(server + " health", tmp_.path("h"));
  EXPECT_EQ(hs, 0);
  EXPECT_EQ(health, "SERVING\n");
  auto [st, out] = python_client(server + " submit " + sim("source.las") + " --trajectory " + sim("trajectory.csv") +
                                     " --motion rigid --wait",
                                 tmp_.path("o"));
  ASSERT_EQ(st, 0) << out;
  const std::string id = out.substr(0, out.find('\n'));
  auto c = connect(*d);
  auto j = c->get(id);
  ASSERT_TRUE(j.ok()) << "the Python client printed '" << id << "'";
  EXPECT_EQ(j->state(), v1::JOB_STATE_SUCCEEDED);
  EXPECT_EQ(j->options().motion(), "rigid") << "the Python client passes the job options";
  EXPECT_EQ(j->options().stops(), "") << "what it is not told it leaves to the daemon";
  auto [fs, fetched] = python_client(server + " fetch " + id + " --out " + tmp_.path("py"), tmp_.path("f"));
  ASSERT_EQ(fs, 0);
  auto reg = io::read_cloud(tmp_.path("py") + "/registered.las");
  ASSERT_TRUE(reg.ok());
  EXPECT_EQ(reg->size(), io::read_cloud(sim("source.las"))->size());
  EXPECT_TRUE(std::filesystem::exists(tmp_.path("py") + "/report.json"));
  // Settings files go with the job, from the Python client and from sscreg submit.
  test::write_file(tmp_.path("job.yaml"), "gicp: {max_iterations: 25}\n");
  auto [ps, pout] = python_client(server + " submit " + sim("source.las") + " --config " + tmp_.path("job.yaml"), tmp_.path("p"));
  ASSERT_EQ(ps, 0) << pout;
  auto pj = c->get(pout.substr(0, pout.find('\n')));
  ASSERT_TRUE(pj.ok());
  EXPECT_EQ(pj->options().settings(), "gicp: {max_iterations: 25}\n");
  const std::string cli = std::string(SSCREG_CLI) + " submit --server 127.0.0.1:" + std::to_string(d->port()) + " " + sim("source.las") +
                          " --config " + tmp_.path("job.yaml") + " --motion rigid > " + tmp_.path("cli.out") + " 2> " + tmp_.path("cli.err");
  ASSERT_EQ(std::system(cli.c_str()), 0) << test::read_file(tmp_.path("cli.err"));
  std::string cli_out = test::read_file(tmp_.path("cli.out"));
  while (!cli_out.empty() && cli_out.back() == '\n') cli_out.pop_back();
  const std::string cli_id = cli_out.substr(cli_out.rfind('\n') + 1);  // the job id: the last line of stdout
  auto cj = c->get(cli_id);
  ASSERT_TRUE(cj.ok()) << "sscreg submit printed '" << cli_out << "'";
  EXPECT_EQ(cj->options().settings(), "gicp: {max_iterations: 25}\n");
  EXPECT_EQ(cj->options().motion(), "rigid");
  EXPECT_EQ(cj->options().fragmentation(), "") << "sscreg submit leaves what it is not told to the daemon";
  // A live feed: the drive as text lines "x y z gps_time" on stdin, streamed as point batches
  // with their checksum last, registered as the file is; a line it cannot read is exit 3 naming
  // the line, and leaves no job.
  {
    auto full = io::read_cloud(sim("source.las"));
    ASSERT_TRUE(full.ok());
    {
      std::ofstream feed(tmp_.path("feed.txt"));
      for (std::size_t i = 0; i < full->size(); ++i) {
        const Eigen::Vector3d p = full->absolute(i);
        feed << fmt::format("{:.3f} {:.3f} {:.3f} {:.6f}\n", p.x(), p.y(), p.z(), full->gps_time[i]);
      }
    }
    auto [fs2, fout] = python_client(server + " stream - --name feed --batch 100000 --trajectory " + sim("trajectory.csv") +
                                         " --wait < " + tmp_.path("feed.txt"),
                                     tmp_.path("fo"));
    ASSERT_EQ(fs2, 0) << fout;
    auto fj = c->get(fout.substr(0, fout.find('\n')));
    ASSERT_TRUE(fj.ok()) << fout;
    EXPECT_EQ(fj->state(), v1::JOB_STATE_SUCCEEDED);
    auto fr = c->report(fj->id());
    ASSERT_TRUE(fr.ok());
    EXPECT_EQ(fr->source_points(), full->size());
    EXPECT_GT(fr->fragment_size(), 1);
    test::write_file(tmp_.path("bad-feed.txt"), "691000.1 5334000.2 520.3 302400.5\n691000.2 5334000.2 five 302400.6\n");
    const auto before = c->list(v1::JOB_STATE_UNSPECIFIED, 100, "");
    ASSERT_TRUE(before.ok());
    const std::string err = tmp_.path("bad-feed.err");
    const std::string cmd = std::string("SSCREG_PY_STUBS=") + SSCREG_PY_STUBS + " /usr/bin/python3 " + SSCREG_PY_CLIENT + " " + server +
                            " stream " + tmp_.path("bad-feed.txt") + " > /dev/null 2> " + err;
    const int bs2 = std::system(cmd.c_str());
    EXPECT_EQ(WIFEXITED(bs2) ? WEXITSTATUS(bs2) : -1, 3);
    EXPECT_NE(test::read_file(err).find("bad-feed.txt: line 2: expected x y z gps_time (numbers), got '691000.2 5334000.2 five 302400.6'"),
              std::string::npos)
        << test::read_file(err);
    const auto after = c->list(v1::JOB_STATE_UNSPECIFIED, 100, "");
    ASSERT_TRUE(after.ok());
    EXPECT_EQ(after->jobs_size(), before->jobs_size()) << "a refused feed leaves no job";
  }
  // A drive of several files: the same drive split in two by time, registered as one job, and
  // each file fetched corrected.
  {
    auto full = io::read_cloud(sim("source.las"));
    ASSERT_TRUE(full.ok());
    const double t_mid = 0.5 * (*std::min_element(full->gps_time.begin(), full->gps_time.end()) +
                                *std::max_element(full->gps_time.begin(), full->gps_time.end()));
    const auto half = test::split_cloud(*full, [&](std::size_t i) { return full->gps_time[i] < t_mid ? 0 : 1; });
    ASSERT_TRUE(io::write_cloud(tmp_.path("first.las"), half[0]).ok());
    ASSERT_TRUE(io::write_cloud(tmp_.path("second.las"), half[1]).ok());
    auto [ms, mout] = python_client(server + " submit " + tmp_.path("first.las") + " " + tmp_.path("second.las") + " --trajectory " +
                                        sim("trajectory.csv") + " --wait",
                                    tmp_.path("m"));
    ASSERT_EQ(ms, 0) << mout;
    const std::string mid = mout.substr(0, mout.find('\n'));
    auto mj = c->get(mid);
    ASSERT_TRUE(mj.ok());
    ASSERT_EQ(mj->files_size(), 2);
    EXPECT_EQ(mj->files(1), "second.las");
    auto [mf, mfetched] = python_client(server + " fetch " + mid + " --out " + tmp_.path("pym"), tmp_.path("mf"));
    ASSERT_EQ(mf, 0);
    for (int k = 0; k < 2; ++k) {
      auto got = io::read_cloud(tmp_.path("pym") + (k == 0 ? "/registered-first.las" : "/registered-second.las"));
      ASSERT_TRUE(got.ok()) << got.status().to_string();
      EXPECT_EQ(got->size(), half[k].size());
    }
  }
  // A refused input is exit 3, and the daemon keeps serving.
  test::write_file(tmp_.path("junk.las"), "not a point cloud at all");
  auto [bs, bad] = python_client(server + " submit " + tmp_.path("junk.las"), tmp_.path("b"));
  EXPECT_EQ(bs, 3);
  EXPECT_TRUE(c->reference().ok());
}

TEST_F(Server, AJobThatRegisteredNoFragmentSucceedsAndSaysSo) {
  // Settings under which no voxel qualifies: the job finishes with its report and the drive as
  // delivered (as `sscreg register` does, which exits 4), and the job says so wherever it is
  // shown: the API, both clients' exit codes and the dashboard.
  if (std::system("command -v chromium >/dev/null 2>&1") != 0) FAIL() << "chromium is not installed (scripts/setup.sh installs it)";
  ServerOptions o;
  o.dashboard_listen = "127.0.0.1:0";
  o.metrics_listen = "127.0.0.1:0";
  auto d = start(o);
  auto c = connect(*d);
  client::SubmitArgs none = drive("nothing fits");
  none.options.set_settings("planar_voxels: {min_points: 1000000000}\nquality: {enabled: false}\n");
  auto bad = c->submit(none);
  auto good = c->submit(drive("fits"));
  ASSERT_TRUE(bad.ok() && good.ok()) << bad.status().to_string() << good.status().to_string();
  const v1::Job b = wait_end(*c, bad->id()), g = wait_end(*c, good->id());
  ASSERT_EQ(b.state(), v1::JOB_STATE_SUCCEEDED) << b.error();
  ASSERT_EQ(g.state(), v1::JOB_STATE_SUCCEEDED) << g.error();
  auto rb = c->report(bad->id()), rg = c->report(good->id());
  ASSERT_TRUE(rb.ok() && rg.ok());
  ASSERT_GT(rb->fragments(), 0u);
  EXPECT_EQ(rb->fragments_ok(), 0u);
  // The job carries the report's counts and the caveat, in GetJob as in the watch's last event.
  for (const v1::Job& j : {b, *c->get(bad->id())}) {
    EXPECT_EQ(j.fragments_total(), rb->fragments());
    EXPECT_EQ(j.fragments_failed(), rb->fragments());
    EXPECT_NE(j.warning().find("no fragment of the drive was registered (" + std::to_string(rb->fragments()) + " failed"),
              std::string::npos)
        << j.warning();
  }
  EXPECT_EQ(g.fragments_total(), rg->fragments());
  EXPECT_EQ(g.fragments_failed(), rg->fragments_failed());
  const auto good_summary = nlohmann::json::parse(rg->json())["summary"];
  EXPECT_EQ(g.warning().empty(), rg->fragments_failed() == 0 && good_summary["quality"].value("fragments_bad", 0) == 0) << g.warning();
  // The metrics count it, and the fragments of both.
  const std::string m = http_get(d->metrics_port(), "/metrics");
  EXPECT_NE(m.find("sscreg_jobs_nothing_registered_total 1\n"), std::string::npos) << m;
  EXPECT_NE(m.find("sscreg_fragments_total{status=\"ok\"} " + std::to_string(rg->fragments_ok()) + "\n"), std::string::npos) << m;
  EXPECT_NE(m.find("sscreg_fragments_total{status=\"failed\"} " + std::to_string(rb->fragments() + rg->fragments_failed()) + "\n"),
            std::string::npos)
      << m;
  // The dashboard's API.
  const std::string api = http_get(d->dashboard_port(), "/api/jobs/" + bad->id());
  const auto shown = nlohmann::json::parse(api.substr(api.find("\r\n\r\n") + 4), nullptr, false);
  EXPECT_EQ(shown.value("fragments_failed", 0u), rb->fragments()) << api;
  EXPECT_NE(shown.value("warning", std::string()).find("no fragment of the drive was registered"), std::string::npos) << api;
  // Both clients exit 4 for it and 0 for the job that registered, the caveat on stderr.
  const std::string server = "--server 127.0.0.1:" + std::to_string(d->port());
  auto watch = [&](const std::string& id) {
    const std::string cmd = std::string(SSCREG_CLI) + " watch " + server + " " + id + " > " + tmp_.path("w.out") + " 2> " + tmp_.path("w.err");
    const int st = std::system(cmd.c_str());
    return std::pair{WIFEXITED(st) ? WEXITSTATUS(st) : -1, test::read_file(tmp_.path("w.err"))};
  };
  const auto [wb, wb_err] = watch(bad->id());
  EXPECT_EQ(wb, 4) << wb_err;
  EXPECT_NE(wb_err.find("job " + bad->id() + ": no fragment of the drive was registered"), std::string::npos) << wb_err;
  EXPECT_EQ(watch(good->id()).first, 0);
  // sscreg list marks it.
  const std::string list_cmd = std::string(SSCREG_CLI) + " list " + server + " > " + tmp_.path("l.out");
  ASSERT_EQ(std::system(list_cmd.c_str()), 0);
  const std::string table = test::read_file(tmp_.path("l.out"));
  const auto bad_line = table.find(bad->id());
  ASSERT_NE(bad_line, std::string::npos) << table;
  EXPECT_NE(table.substr(bad_line, table.find('\n', bad_line) - bad_line).find("succeeded*"), std::string::npos) << table;
  EXPECT_NE(table.find("* succeeded with warnings"), std::string::npos) << table;
  EXPECT_EQ(python_client(server + " watch " + bad->id(), tmp_.path("pw")).first, 4);
  EXPECT_EQ(python_client(server + " watch " + good->id(), tmp_.path("pg")).first, 0);
  // The dashboard: the job list marks it, and its page lists the caveat.
  const std::string base = "http://127.0.0.1:" + std::to_string(d->dashboard_port()) + "/";
  const std::string list = render(base + "#token=any", tmp_);
  const auto row = list.find("data-job-id=\"" + bad->id() + "\"");
  ASSERT_NE(row, std::string::npos) << list.substr(0, 3000);
  const std::string bad_row = list.substr(row, list.find("</tr>", row) - row);
  EXPECT_NE(bad_row.find("state-warning"), std::string::npos) << bad_row;
  EXPECT_NE(bad_row.find("none registered"), std::string::npos) << bad_row;
  EXPECT_NE(bad_row.find("(" + std::to_string(rb->fragments()) + " failed)"), std::string::npos) << bad_row;
  const std::string page = render(base + "#job=" + bad->id() + "&token=any", tmp_);
  const auto warn = page.find("id=\"job-warning\"");
  ASSERT_NE(warn, std::string::npos) << page.substr(0, 3000);
  EXPECT_NE(page.find("no fragment of the drive was registered", warn), std::string::npos);
  // A fragment whose quality is bad says why in its row (its report edited to make one so).
  const std::string report_path = tmp_.path("data") + "/blobs/jobs/" + good->id() + "/out/report.json";
  auto edited = nlohmann::json::parse(test::read_file(report_path));
  edited["fragments"][0]["quality"]["verdict"] = "bad";
  edited["fragments"][0]["quality"]["why"] = "axis Y (facades across the street): mean |M3C2| 0.012 m above 0.010 m";
  std::ofstream(report_path) << edited.dump();
  const std::string good_page = render(base + "#job=" + good->id() + "&token=any", tmp_);
  EXPECT_NE(good_page.find("quality: axis Y (facades across the street): mean |M3C2| 0.012 m above 0.010 m"), std::string::npos)
      << good_page.substr(0, 4000);
}

}  // namespace
}  // namespace sscreg
