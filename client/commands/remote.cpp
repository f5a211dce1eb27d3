// The remote verbs: talk to sscregd. --server and --token default to $SSCREG_SERVER and
// $SSCREG_TOKEN (tokens on the command line show up in process lists).
#include <cstdio>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include <google/protobuf/util/json_util.h>

#include "client/commands/commands.hpp"
#include "client/grpc_client.hpp"

namespace sscreg::cli {

namespace {

struct Remote {
  client::Connection conn;
  bool json = false;
};

void add_connection(CLI::App* sub, Remote& r) {
  if (const char* s = std::getenv("SSCREG_SERVER")) r.conn.address = s;
  if (const char* t = std::getenv("SSCREG_TOKEN")) r.conn.token = t;
  sub->add_option("--server", r.conn.address, "sscregd address host:port (default $SSCREG_SERVER or 127.0.0.1:50051)");
  sub->add_option("--token", r.conn.token, "Bearer token (default $SSCREG_TOKEN)");
  sub->add_option("--tls-ca", r.conn.tls_ca, "CA certificate (PEM): connect with TLS");
}

int fail(const Status& s) {
  print_error(s.message().empty() ? code_name(s.code()) : std::string(code_name(s.code())) + ": " + s.message());
  switch (s.code()) {
    case Code::kInvalidArgument: return kBadInput;
    case Code::kNotFound: return kBadInput;
    default: return kFailure;
  }
}

std::string to_json(const google::protobuf::Message& m) {
  std::string out;
  google::protobuf::util::JsonPrintOptions o;
  o.add_whitespace = true;
  o.always_print_primitive_fields = true;
  (void)google::protobuf::util::MessageToJsonString(m, &out, o);
  return out;
}

const char* state_name(v1::JobState s) {
  switch (s) {
    case v1::JOB_STATE_QUEUED: return "queued";
    case v1::JOB_STATE_RUNNING: return "running";
    case v1::JOB_STATE_SUCCEEDED: return "succeeded";
    case v1::JOB_STATE_FAILED: return "failed";
    case v1::JOB_STATE_CANCELLED: return "cancelled";
    default: return "unknown";
  }
}

void print_progress(const v1::Job& j) {
  if (j.stage() == "fine" && j.fragments_total() > 0)
    std::fprintf(stderr, "\r%-10s %-8s fragment %u/%u  %5.1f%%   ", state_name(j.state()), j.stage().c_str(), j.fragments_done(),
                 j.fragments_total(), j.percent());
  else
    std::fprintf(stderr, "\r%-10s %-24s %5.1f%%   ", state_name(j.state()), j.stage().c_str(), j.percent());
}

// Follows a job to its end: a progress line on a terminal, else one line per stage.
Result<v1::Job> follow(client::RemoteClient& c, const std::string& id) {
  const bool tty = stderr_is_tty();
  std::string last_stage;
  auto last = c.watch(id, [tty, &last_stage](const v1::Job& j) {
    if (tty) print_progress(j);
    else if (j.stage() != last_stage) std::fprintf(stderr, "%s %s\n", state_name(j.state()), j.stage().c_str());
    last_stage = j.stage();
  });
  if (tty) std::fprintf(stderr, "\n");
  return last;
}

// Exit 0 for a succeeded job, 4 (as `register`) when it succeeded without registering any
// fragment; its caveats on stderr.
int end_code(const v1::Job& j) {
  if (j.state() == v1::JOB_STATE_SUCCEEDED) {
    std::istringstream lines(j.warning());
    for (std::string w; std::getline(lines, w);) print_error("job " + j.id() + ": " + w);
    return j.fragments_total() > 0 && j.fragments_failed() == j.fragments_total() ? kNothingRegistered : kOk;
  }
  if (!j.error().empty()) print_error("job " + j.id() + " " + state_name(j.state()) + ": " + j.error());
  return kFailure;
}

}  // namespace

Command add_submit(CLI::App& app) {
  auto* sub = app.add_subcommand("submit", "Upload a drive to sscregd and queue its registration (the job id is the last line of stdout)");
  struct Args {
    Remote r;
    client::SubmitArgs s;
    std::vector<std::string> files;
    // Flags not given are sent empty: the daemon's registration settings decide.
    std::string fragmentation, coarse, motion, stops, config;
    bool plain_gicp = false, wait = false;
    int priority = 0;
    std::string output_format;
  };
  auto a = std::make_shared<Args>();
  add_connection(sub, a->r);
  sub->add_option("files", a->files,
                  "The drive (LAS with GPS time, or PLY/PCD/text with a gps_time column); several files (tiles, or a drive "
                  "split by size or time) are registered as one drive, each written corrected as registered-NAME.las")
      ->required()
      ->check(CLI::ExistingFile);
  sub->add_option("--name", a->s.name, "A name for the job (default: the first file's name)");
  sub->add_option("--trajectory", a->s.trajectory, "Trajectory CSV sent with the drive");
  sub->add_option("--fragmentation", a->fragmentation, "ssc | fixed:SECONDS (default: the daemon's, ssc)");
  sub->add_option("--coarse", a->coarse, "auto | always | off (default: the daemon's, auto)");
  sub->add_flag("--plain-gicp", a->plain_gicp, "GICP on all points instead of planar voxels");
  sub->add_option("--motion", a->motion,
                  "linear: each fragment's pose may drift linearly in time while it is fitted; rigid: one pose (the paper) "
                  "(default: the daemon's, linear)")
      ->check(CLI::IsMember({"linear", "rigid"}));
  sub->add_option("--stops", a->stops,
                  "join: a stop that would open a fragment joins the one before it; off: the paper's frames (default: the "
                  "daemon's, join)")
      ->check(CLI::IsMember({"join", "off"}));
  sub->add_option("--config", a->config,
                  "Registration settings for this job (YAML or JSON, docs/CONFIG.md), over the daemon's; the flags above win")
      ->check(CLI::ExistingFile);
  sub->add_option("--priority", a->priority, "Higher runs first");
  sub->add_flag("--wait", a->wait, "Follow the job until it ends; exit 0 only if it succeeded (4: it registered no fragment)");
  sub->add_option("--output-format", a->output_format,
                  "The corrected drive as registered.las or registered.laz (default: LAZ when the file is .laz)")
      ->check(CLI::IsMember({"las", "laz"}));
  return {sub, [a]() -> int {
            auto c = client::RemoteClient::connect(a->r.conn);
            if (!c.ok()) return fail(c.status());
            a->s.file = a->files.front();
            a->s.more_files.assign(a->files.begin() + 1, a->files.end());
            const std::string ext = std::filesystem::path(a->s.file).extension().string();
            a->s.options.set_compress_output(a->output_format == "laz" ||
                                             (a->output_format.empty() && (ext == ".laz" || ext == ".LAZ")));
            a->s.options.set_fragmentation(a->fragmentation);
            a->s.options.set_coarse(a->coarse);
            a->s.options.set_plain_gicp(a->plain_gicp);
            a->s.options.set_motion(a->motion);
            a->s.options.set_stops(a->stops);
            a->s.options.set_priority(a->priority);
            if (!a->config.empty()) {
              std::ifstream in(a->config);
              std::stringstream text;
              text << in.rdbuf();
              a->s.options.set_settings(text.str());
            }
            const bool tty = stderr_is_tty();
            const auto t0 = std::chrono::steady_clock::now();
            if (tty)
              a->s.progress = [t0](std::uint64_t sent, std::uint64_t total) {
                const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
                const double mbs = s > 0 ? static_cast<double>(sent) / 1e6 / s : 0.0;
                const double eta = mbs > 0 ? static_cast<double>(total - sent) / 1e6 / mbs : 0.0;
                std::fprintf(stderr, "\rupload %5.1f%%  %8.1f / %.1f MB  %7.1f MB/s  ETA %4.0f s   ",
                             total ? 100.0 * static_cast<double>(sent) / static_cast<double>(total) : 100.0,
                             static_cast<double>(sent) / 1e6, static_cast<double>(total) / 1e6, mbs, eta);
              };
            auto job = (*c)->submit(a->s);
            if (tty) std::fprintf(stderr, "\n");
            if (!job.ok()) return fail(job.status());
            if (!a->wait) {
              std::printf("%s\n", job->id().c_str());  // the id alone, last line: for scripts
              return kOk;
            }
            std::fprintf(stderr, "sscreg: job %s queued; following it\n", job->id().c_str());
            auto last = follow(**c, job->id());
            if (!last.ok()) return fail(last.status());
            std::printf("state %s, %.1f s\n%s\n", state_name(last->state()), last->finished_at() - last->started_at(),
                        last->id().c_str());
            return end_code(*last);
          }};
}

Command add_list(CLI::App& app) {
  auto* sub = app.add_subcommand("list", "List jobs on sscregd (newest first), as a table");
  struct Args {
    Remote r;
    std::string state;
    std::uint32_t limit = 50;
  };
  auto a = std::make_shared<Args>();
  add_connection(sub, a->r);
  sub->add_option("--state", a->state, "queued | running | succeeded | failed | cancelled");
  sub->add_option("--limit", a->limit, "At most this many")->capture_default_str();
  sub->add_flag("--json", a->r.json, "JSON instead of a table");
  return {sub, [a]() -> int {
            v1::JobState st = v1::JOB_STATE_UNSPECIFIED;
            if (!a->state.empty()) {
              std::string up = "JOB_STATE_";
              for (char ch : a->state) up += static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
              if (!v1::JobState_Parse(up, &st)) {
                print_error("--state must be queued, running, succeeded, failed or cancelled, got '" + a->state + "'");
                return kUsage;
              }
            }
            auto c = client::RemoteClient::connect(a->r.conn);
            if (!c.ok()) return fail(c.status());
            auto page = (*c)->list(st, a->limit, "");
            if (!page.ok()) return fail(page.status());
            if (a->r.json) {
              std::printf("%s\n", to_json(*page).c_str());
              return kOk;
            }
            std::printf("%-18s %-10s %-11s %-12s %6s  %s\n", "ID", "TENANT", "STATE", "STAGE", "%", "NAME");
            bool warned = false;
            for (const auto& j : page->jobs()) {
              // A succeeded job with warnings (fragments not registered, a CRS not declared) is marked.
              const std::string state = std::string(state_name(j.state())) + (j.warning().empty() ? "" : "*");
              warned = warned || !j.warning().empty();
              std::printf("%-18s %-10s %-11s %-12s %6.1f  %s\n", j.id().c_str(), j.tenant().c_str(), state.c_str(), j.stage().c_str(),
                          j.percent(), j.name().c_str());
            }
            if (warned) std::printf("* succeeded with warnings: sscreg status ID shows them\n");
            return kOk;
          }};
}

Command add_status(CLI::App& app) {
  auto* sub = app.add_subcommand("status", "Show one job on sscregd (JSON); --report prints its report.json");
  struct Args {
    Remote r;
    std::string id;
    bool report = false;
  };
  auto a = std::make_shared<Args>();
  add_connection(sub, a->r);
  sub->add_option("id", a->id, "Job id")->required();
  sub->add_flag("--report", a->report, "Print the job's report.json instead");
  return {sub, [a]() -> int {
            auto c = client::RemoteClient::connect(a->r.conn);
            if (!c.ok()) return fail(c.status());
            if (a->report) {
              auto r = (*c)->report(a->id);
              if (!r.ok()) return fail(r.status());
              std::printf("%s", r->json().c_str());
              return kOk;
            }
            auto j = (*c)->get(a->id);
            if (!j.ok()) return fail(j.status());
            std::printf("%s\n", to_json(*j).c_str());
            return kOk;
          }};
}

Command add_watch(CLI::App& app) {
  auto* sub = app.add_subcommand("watch", "Follow a job's progress on sscregd until it ends; exit 0 only if it succeeded (4: it registered no fragment)");
  struct Args {
    Remote r;
    std::string id;
  };
  auto a = std::make_shared<Args>();
  add_connection(sub, a->r);
  sub->add_option("id", a->id, "Job id")->required();
  return {sub, [a]() -> int {
            auto c = client::RemoteClient::connect(a->r.conn);
            if (!c.ok()) return fail(c.status());
            auto last = follow(**c, a->id);
            if (!last.ok()) return fail(last.status());
            std::printf("%s\n", to_json(*last).c_str());
            return end_code(*last);
          }};
}

Command add_fetch(CLI::App& app) {
  auto* sub = app.add_subcommand("fetch", "Download a finished job's report.json, report.html and registered.las (or .laz; "
                                           "registered-NAME.las per file of a drive of several) into a directory");
  struct Args {
    Remote r;
    std::string id, out;
  };
  auto a = std::make_shared<Args>();
  add_connection(sub, a->r);
  sub->add_option("id", a->id, "Job id")->required();
  sub->add_option("--out", a->out, "Output directory")->required();
  return {sub, [a]() -> int {
            auto c = client::RemoteClient::connect(a->r.conn);
            if (!c.ok()) return fail(c.status());
            std::error_code ec;
            std::filesystem::create_directories(a->out, ec);
            for (const char* art : {"report.json", "report.html"}) {
              const Status s = (*c)->download(a->id, art, a->out + "/" + art);
              if (!s.ok()) return fail(s);
            }
            // The report names the corrected drive (registered.las or registered.laz), or each of
            // its files' (outputs.clouds).
            std::vector<std::string> clouds = {"registered.las"};
            if (std::ifstream f(a->out + "/report.json"); f) {
              const auto rep = nlohmann::json::parse(f, nullptr, false);
              const auto out = rep.is_object() ? rep.value("outputs", nlohmann::json::object()) : nlohmann::json::object();
              if (out.value("cloud", nlohmann::json()).is_string()) clouds = {out["cloud"].get<std::string>()};
              if (out.value("clouds", nlohmann::json()).is_array()) {
                clouds.clear();
                for (const auto& n : out["clouds"])  // plain file names only: nothing written outside --out
                  if (n.is_string() && std::filesystem::path(n.get<std::string>()).filename() == n.get<std::string>())
                    clouds.push_back(n.get<std::string>());
              }
            }
            std::string listed;
            for (const auto& cloud : clouds) {
              if (const Status s = (*c)->download(a->id, cloud, a->out + "/" + cloud); !s.ok()) return fail(s);
              listed += (listed.empty() ? "" : ", ") + cloud;
            }
            std::fprintf(stderr, "sscreg: %s/report.json, report.html and %s\n", a->out.c_str(), listed.c_str());
            return kOk;
          }};
}

Command add_health(CLI::App& app) {
  auto* sub = app.add_subcommand("health", "Ask sscregd's grpc.health.v1 service; exit 0 only when SERVING (probes, scripts)");
  auto a = std::make_shared<Remote>();
  add_connection(sub, *a);
  return {sub, [a]() -> int {
            auto c = client::RemoteClient::connect(a->conn);
            if (!c.ok()) return fail(c.status());
            auto h = (*c)->health();
            if (!h.ok()) return fail(h.status());
            std::printf("%s\n", h->c_str());
            return *h == "SERVING" ? kOk : kFailure;
          }};
}

Command add_cancel(CLI::App& app) {
  auto* sub = app.add_subcommand("cancel", "Cancel a job on sscregd");
  struct Args {
    Remote r;
    std::string id;
  };
  auto a = std::make_shared<Args>();
  add_connection(sub, a->r);
  sub->add_option("id", a->id, "Job id")->required();
  return {sub, [a]() -> int {
            auto c = client::RemoteClient::connect(a->r.conn);
            if (!c.ok()) return fail(c.status());
            auto j = (*c)->cancel(a->id);
            if (!j.ok()) return fail(j.status());
            std::printf("%s\n", to_json(*j).c_str());
            return kOk;
          }};
}

Command add_reference(CLI::App& app) {
  auto* sub = app.add_subcommand("reference", "Show the reference sscregd has loaded; --load swaps in another (admin)");
  struct Args {
    Remote r;
    std::vector<std::string> load;
  };
  auto a = std::make_shared<Args>();
  add_connection(sub, a->r);
  sub->add_option("--load", a->load, "Reference files (paths on the daemon's machine) to load and swap in");
  return {sub, [a]() -> int {
            auto c = client::RemoteClient::connect(a->r.conn);
            if (!c.ok()) return fail(c.status());
            auto r = a->load.empty() ? (*c)->reference() : (*c)->load_reference(a->load);
            if (!r.ok()) return fail(r.status());
            std::printf("%s\n", to_json(*r).c_str());
            return kOk;
          }};
}

}  // namespace sscreg::cli
