#include "server/dashboard/dashboard.hpp"

#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "server/dashboard/page.hpp"
#include "server/jobs/job_store.hpp"
#include "server/registration_service.hpp"

// Last: httplib pulls in <resolv.h>, whose `_res` macro breaks Eigen's headers.
#include <httplib.h>

namespace sscreg::server {

namespace {

nlohmann::json job_json(const JobRecord& j, double now) {
  const double end = j.finished_at > 0 ? j.finished_at : now;
  return {{"id", j.id},
          {"name", j.name},
          {"tenant", j.tenant},
          {"state", job_state_name(j.state)},
          {"stage", j.stage},
          {"percent", j.percent},
          {"fragments_done", j.fragments_done},
          {"fragments_total", j.fragments_total},
          {"priority", j.priority},
          {"attempts", j.attempts},
          {"error", j.error},
          {"warning", j.warning},                    // a succeeded job's caveats, one per line
          {"fragments_failed", j.fragments_failed},  // of fragments_total, once it succeeded
          {"created_at", j.created_at},
          {"started_at", j.started_at},
          {"finished_at", j.finished_at},
          {"age_s", now - j.created_at},
          {"duration_s", j.started_at > 0 ? end - j.started_at : 0.0},
          {"upload_bytes", j.upload_bytes},
          {"files", client_file_names(j)},  // a drive of several files: their names; else empty
          {"stage_seconds", nlohmann::json::parse(j.stage_seconds_json, nullptr, false)}};
}

void send_json(httplib::Response& res, int status, const nlohmann::json& body) {
  res.status = status;
  res.set_header("Cache-Control", "no-store");
  res.set_content(body.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace), "application/json");
}

void send_error(httplib::Response& res, const Status& s) {
  int status = 500;
  switch (s.code()) {
    case Code::kUnauthenticated: status = 401; break;
    case Code::kPermissionDenied: status = 403; break;
    case Code::kNotFound: status = 404; break;
    case Code::kInvalidArgument: status = 400; break;
    case Code::kFailedPrecondition: status = 409; break;
    default: break;
  }
  send_json(res, status, {{"error", s.message()}, {"code", code_name(s.code())}});
}

std::optional<std::string> authorization(const httplib::Request& req) {
  if (!req.has_header("Authorization")) return std::nullopt;
  return req.get_header_value("Authorization");
}

}  // namespace

Result<std::unique_ptr<Dashboard>> Dashboard::start(ServiceCore& core, const std::string& listen) {
  const auto colon = listen.rfind(':');
  if (colon == std::string::npos) return invalid_argument("dashboard_listen '{}': expected host:port", listen);
  const std::string host = listen.substr(0, colon);
  int port = 0;
  try {
    port = std::stoi(listen.substr(colon + 1));
  } catch (...) {
    return invalid_argument("dashboard_listen '{}': the port is not a number", listen);
  }
  auto d = std::unique_ptr<Dashboard>(new Dashboard());
  d->http_ = std::make_unique<httplib::Server>();
  httplib::Server& http = *d->http_;
  ServiceCore* c = &core;

  http.Get("/", [](const httplib::Request&, httplib::Response& res) {
    res.set_header("Cache-Control", "no-store");
    res.set_header("Content-Security-Policy", "default-src 'self'; script-src 'unsafe-inline'; style-src 'unsafe-inline'");
    res.set_content(kDashboardPage, "text/html; charset=utf-8");
  });
  http.Get("/api/jobs", [c](const httplib::Request& req, httplib::Response& res) {
    auto caller = c->auth.authenticate(authorization(req));
    if (!caller.ok()) return send_error(res, caller.status());
    JobFilter f;
    if (!caller->sees_all()) f.tenant = caller->tenant;
    f.limit = 100;
    if (req.has_param("limit")) {
      try {
        f.limit = std::clamp<std::size_t>(std::stoul(req.get_param_value("limit")), 1, 500);
      } catch (...) {
        return send_error(res, invalid_argument("limit: expected a number"));
      }
    }
    if (req.has_param("state")) {
      const std::string s = req.get_param_value("state");
      bool known = false;
      for (JobState st : {JobState::kQueued, JobState::kRunning, JobState::kSucceeded, JobState::kFailed, JobState::kCancelled})
        if (s == job_state_name(st)) {
          f.state = st;
          known = true;
        }
      if (!known) return send_error(res, invalid_argument("state '{}': expected queued, running, succeeded, failed or cancelled", s));
    }
    auto page = c->store.list(f);
    if (!page.ok()) return send_error(res, page.status());
    const double now = unix_now();
    nlohmann::json jobs = nlohmann::json::array();
    for (const auto& j : page->jobs) jobs.push_back(job_json(j, now));
    send_json(res, 200, {{"jobs", jobs}, {"now", now}, {"tenant", caller->tenant}});
  });
  http.Get(R"(/api/jobs/([0-9a-zA-Z_-]+))", [c](const httplib::Request& req, httplib::Response& res) {
    auto caller = c->auth.authenticate(authorization(req));
    if (!caller.ok()) return send_error(res, caller.status());
    auto j = c->visible_job(*caller, req.matches[1]);
    if (!j.ok()) return send_error(res, j.status());
    send_json(res, 200, job_json(*j, unix_now()));
  });
  http.Get(R"(/api/jobs/([0-9a-zA-Z_-]+)/report)", [c](const httplib::Request& req, httplib::Response& res) {
    auto caller = c->auth.authenticate(authorization(req));
    if (!caller.ok()) return send_error(res, caller.status());
    auto j = c->visible_job(*caller, req.matches[1]);
    if (!j.ok()) return send_error(res, j.status());
    if (j->state != JobState::kSucceeded)
      return send_error(res, make_status(Code::kFailedPrecondition, "job {} is {}: the report exists once it succeeded", j->id,
                                         job_state_name(j->state)));
    std::ifstream f(c->blobs.output_dir(j->id) + "/report.json");
    if (!f) return send_error(res, make_status(Code::kNotFound, "job {}: report.json is missing", j->id));
    std::stringstream ss;
    ss << f.rdbuf();
    res.set_header("Cache-Control", "no-store");
    res.set_content(ss.str(), "application/json");
  });
  http.set_error_handler([](const httplib::Request&, httplib::Response& res) {
    if (res.body.empty()) send_json(res, res.status, {{"error", "no such page"}, {"code", "not_found"}});
  });

  if (port == 0) {
    port = http.bind_to_any_port(host);
    if (port <= 0) return make_status(Code::kUnavailable, "dashboard: cannot listen on {}", listen);
  } else if (!http.bind_to_port(host, port)) {
    return make_status(Code::kUnavailable, "dashboard: cannot listen on {} (in use?)", listen);
  }
  d->port_ = port;
  d->thread_ = std::thread([&http] { http.listen_after_bind(); });
  spdlog::info("dashboard on http://{}:{}/", host, port);
  return d;
}

void Dashboard::stop() {
  if (http_) http_->stop();
  if (thread_.joinable()) thread_.join();
}

Dashboard::~Dashboard() { stop(); }

}  // namespace sscreg::server
