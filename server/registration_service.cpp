#include "server/registration_service.hpp"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/pipeline/register.hpp"
#include "server/proto_convert.hpp"
#include "server/status_mapping.hpp"

namespace sscreg::server {

Result<Caller> ServiceCore::caller(const grpc::CallbackServerContext* ctx) const {
  std::optional<std::string> authz;
  const auto& md = ctx->client_metadata();
  if (const auto it = md.find("authorization"); it != md.end()) authz = std::string(it->second.data(), it->second.size());
  return auth.authenticate(authz);
}

Result<JobRecord> ServiceCore::visible_job(const Caller& c, const std::string& id) {
  if (id.empty()) return invalid_argument("id: a job id is required");
  auto j = store.get(id);
  if (!j.ok()) return j.status();
  if (!c.sees_all() && j->tenant != c.tenant) return not_found("no job '{}'", id);
  return j;
}

Status ServiceCore::acquire_upload(const std::string& tenant) {
  std::lock_guard lock(mu);
  auto& n = uploads[tenant];
  if (n >= limits.max_concurrent_uploads)
    return make_status(Code::kResourceExhausted, "tenant '{}' already has {} uploads in progress (limit {})", tenant, n,
                       limits.max_concurrent_uploads);
  ++n;
  return {};
}

void ServiceCore::release_upload(const std::string& tenant) {
  std::lock_guard lock(mu);
  if (auto it = uploads.find(tenant); it != uploads.end() && it->second > 0) --it->second;
}

namespace {
// Records a unary RPC's handling time when it goes out of scope.
class RpcTimer {
 public:
  RpcTimer(Metrics& m, const char* method) : m_(m), method_(method), t0_(std::chrono::steady_clock::now()) {}
  ~RpcTimer() { m_.rpc(method_, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count()); }

 private:
  Metrics& m_;
  const char* method_;
  std::chrono::steady_clock::time_point t0_;
};

grpc::ServerUnaryReactor* reply(grpc::CallbackServerContext* ctx, const grpc::Status& s) {
  auto* r = ctx->DefaultReactor();
  r->Finish(s);
  return r;
}
grpc::ServerUnaryReactor* reply(grpc::CallbackServerContext* ctx, const Status& s) { return reply(ctx, to_grpc(s)); }
}  // namespace

grpc::ServerReadReactor<v1::SubmitRequest>* RegistrationService::Submit(grpc::CallbackServerContext* ctx, v1::Job* response) {
  auto c = core_.caller(ctx);
  if (!c.ok()) return finished_reactor<grpc::ServerReadReactor<v1::SubmitRequest>>(to_grpc(c.status()));
  if (!c->may_submit())
    return finished_reactor<grpc::ServerReadReactor<v1::SubmitRequest>>(
        grpc::Status(grpc::StatusCode::PERMISSION_DENIED, fmt::format("role '{}' may not submit jobs", role_name(c->role))));
  return make_upload_reactor(core_, ctx, *c, response);
}

grpc::ServerUnaryReactor* RegistrationService::GetJob(grpc::CallbackServerContext* ctx, const v1::GetJobRequest* req, v1::Job* resp) {
  RpcTimer timer(core_.metrics, "GetJob");
  auto c = core_.caller(ctx);
  if (!c.ok()) return reply(ctx, c.status());
  auto j = core_.visible_job(*c, req->id());
  if (!j.ok()) return reply(ctx, j.status());
  to_proto(*j, *resp);
  return reply(ctx, grpc::Status::OK);
}

grpc::ServerUnaryReactor* RegistrationService::ListJobs(grpc::CallbackServerContext* ctx, const v1::ListJobsRequest* req,
                                                        v1::ListJobsResponse* resp) {
  RpcTimer timer(core_.metrics, "ListJobs");
  auto c = core_.caller(ctx);
  if (!c.ok()) return reply(ctx, c.status());
  JobFilter f;
  if (!c->sees_all()) f.tenant = c->tenant;
  if (req->state() != v1::JOB_STATE_UNSPECIFIED) {
    if (!v1::JobState_IsValid(req->state())) return reply(ctx, invalid_argument("state: unknown value {}", static_cast<int>(req->state())));
    f.state = static_cast<JobState>(static_cast<int>(req->state()));
  }
  f.limit = req->page_size() == 0 ? 50 : std::min<std::size_t>(req->page_size(), 500);
  f.page_token = req->page_token();
  auto page = core_.store.list(f);
  if (!page.ok()) return reply(ctx, page.status());
  for (const auto& j : page->jobs) to_proto(j, *resp->add_jobs());
  resp->set_next_page_token(page->next_page_token);
  return reply(ctx, grpc::Status::OK);
}

grpc::ServerWriteReactor<v1::JobEvent>* RegistrationService::WatchJob(grpc::CallbackServerContext* ctx, const v1::WatchJobRequest* req) {
  auto c = core_.caller(ctx);
  if (!c.ok()) return finished_reactor<grpc::ServerWriteReactor<v1::JobEvent>>(to_grpc(c.status()));
  auto j = core_.visible_job(*c, req->id());
  if (!j.ok()) return finished_reactor<grpc::ServerWriteReactor<v1::JobEvent>>(to_grpc(j.status()));
  return make_watch_reactor(core_, *j);
}

grpc::ServerUnaryReactor* RegistrationService::GetReport(grpc::CallbackServerContext* ctx, const v1::GetReportRequest* req,
                                                         v1::Report* resp) {
  RpcTimer timer(core_.metrics, "GetReport");
  auto c = core_.caller(ctx);
  if (!c.ok()) return reply(ctx, c.status());
  auto j = core_.visible_job(*c, req->id());
  if (!j.ok()) return reply(ctx, j.status());
  if (j->state != JobState::kSucceeded)
    return reply(ctx, make_status(Code::kFailedPrecondition, "job {} is {}: a report exists once it succeeded", j->id,
                                  job_state_name(j->state)));
  const std::string path = core_.blobs.output_dir(j->id) + "/report.json";
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  const auto rep = nlohmann::json::parse(ss.str(), nullptr, false);
  if (!in || rep.is_discarded()) return reply(ctx, make_status(Code::kDataLoss, "job {}: {} is missing or unreadable", j->id, path));
  try {
    to_proto(j->id, rep, ss.str(), *resp);
  } catch (const nlohmann::json::exception& e) {  // a report of another version: an error, not a crash
    return reply(ctx, make_status(Code::kDataLoss, "job {}: report.json lacks the fields of sscreg.report/1 ({})", j->id, e.what()));
  }
  return reply(ctx, grpc::Status::OK);
}

grpc::ServerWriteReactor<v1::DownloadChunk>* RegistrationService::Download(grpc::CallbackServerContext* ctx,
                                                                           const v1::DownloadRequest* req) {
  using R = grpc::ServerWriteReactor<v1::DownloadChunk>;
  auto c = core_.caller(ctx);
  if (!c.ok()) return finished_reactor<R>(to_grpc(c.status()));
  auto j = core_.visible_job(*c, req->id());
  if (!j.ok()) return finished_reactor<R>(to_grpc(j.status()));
  const std::string& a = req->artifact();
  // The corrected clouds' names without the extension, as the pipeline names them: registered,
  // or registered-STEM per file of a drive of several.
  pipeline::RegisterInput drive;
  drive.source = j->source_path;
  drive.more_sources = j->more_sources;
  std::vector<std::string> clouds;
  for (const auto& c : pipeline::cloud_names(drive, {})) clouds.push_back(std::filesystem::path(c).stem().string());
  std::string names;
  for (const auto& c : clouds) names += fmt::format("{}'{}.las'", names.empty() ? "" : ", ", c);
  const std::filesystem::path ap(a);
  const bool cloud = (ap.extension() == ".las" || ap.extension() == ".laz") &&
                     std::find(clouds.begin(), clouds.end(), ap.stem().string()) != clouds.end() && ap.filename() == a;
  if (!cloud && a != "report.json" && a != "report.html")
    return finished_reactor<R>(to_grpc(invalid_argument("artifact must be {} (or .laz), 'report.json' or 'report.html'{}, got '{}'", names,
                                                        clouds.size() > 1 ? fmt::format(" (a drive of {} files)", clouds.size()) : "", a)));
  if (j->state != JobState::kSucceeded)
    return finished_reactor<R>(to_grpc(make_status(Code::kFailedPrecondition, "job {} is {}: artefacts exist once it succeeded",
                                                   j->id, job_state_name(j->state))));
  const std::string dir = core_.blobs.output_dir(j->id);
  if (cloud && !std::filesystem::exists(dir + "/" + a)) {
    const std::string other = ap.stem().string() + (ap.extension() == ".las" ? ".laz" : ".las");
    if (std::filesystem::exists(dir + "/" + other))
      return finished_reactor<R>(to_grpc(not_found("job {} wrote its corrected drive as {}, not {}", j->id, other, a)));
  }
  return make_download_reactor(dir + "/" + a);
}

grpc::ServerUnaryReactor* RegistrationService::CancelJob(grpc::CallbackServerContext* ctx, const v1::CancelJobRequest* req,
                                                         v1::Job* resp) {
  RpcTimer timer(core_.metrics, "CancelJob");
  auto c = core_.caller(ctx);
  if (!c.ok()) return reply(ctx, c.status());
  if (!c->may_submit()) return reply(ctx, make_status(Code::kPermissionDenied, "role 'viewer' may not cancel jobs"));
  auto j = core_.visible_job(*c, req->id());
  if (!j.ok()) return reply(ctx, j.status());
  auto after = core_.store.request_cancel(j->id);
  if (!after.ok()) return reply(ctx, after.status());
  if (after->state == JobState::kRunning) core_.scheduler.cancel_running(j->id);
  if (after->state == JobState::kCancelled) core_.hub.publish(*after);
  to_proto(*after, *resp);
  return reply(ctx, grpc::Status::OK);
}

grpc::ServerUnaryReactor* RegistrationService::GetReference(grpc::CallbackServerContext* ctx, const v1::GetReferenceRequest*,
                                                            v1::ReferenceInfo* resp) {
  RpcTimer timer(core_.metrics, "GetReference");
  auto c = core_.caller(ctx);
  if (!c.ok()) return reply(ctx, c.status());
  const auto ref = core_.reference.get();
  if (!ref) {
    const std::string e = core_.reference.error();
    return reply(ctx, make_status(Code::kUnavailable, "the reference is {}", e.empty() ? "still loading" : "not loaded: " + e));
  }
  fill_reference(*resp);
  return reply(ctx, grpc::Status::OK);
}

void RegistrationService::fill_reference(v1::ReferenceInfo& out) const {
  const auto ref = core_.reference.get();
  if (!ref) return;
  auto* resp = &out;
  for (const auto& f : ref->files()) resp->add_files(f);
  resp->set_input_points(ref->input_points());
  resp->set_working_points(ref->working_points());
  const auto b = ref->bounds();
  for (int k = 0; k < 3; ++k) resp->add_bounds(b.min[k]);
  for (int k = 0; k < 3; ++k) resp->add_bounds(b.max[k]);
  resp->set_memory_bytes(ref->memory_bytes());
  resp->set_build_seconds(ref->build_seconds());
  for (int k = 0; k < 3; ++k) resp->add_origin(ref->origin()[k]);
  resp->set_from_cache(ref->from_cache());
  if (ref->tiled()) {
    const auto t = ref->tile_stats();
    resp->set_tiles(static_cast<std::uint32_t>(t.tiles));
    resp->set_tiles_loaded(static_cast<std::uint32_t>(t.loaded));
    resp->set_memory_budget_bytes(t.budget_bytes);
    resp->set_tile_size_m(t.tile_size_m);
    resp->set_tile_loads(t.loads);
    resp->set_tile_hits(t.hits);
    resp->set_tile_evictions(t.evictions);
  }
}

grpc::ServerUnaryReactor* RegistrationService::LoadReference(grpc::CallbackServerContext* ctx, const v1::LoadReferenceRequest* req,
                                                             v1::ReferenceInfo* resp) {
  auto c = core_.caller(ctx);
  if (!c.ok()) return reply(ctx, c.status());
  if (c->role != Role::kAdmin)
    return reply(ctx, make_status(Code::kPermissionDenied, "role '{}' may not load references (admin only)", role_name(c->role)));
  if (req->files().empty()) return reply(ctx, invalid_argument("files: at least one reference file is required"));
  if (loading_.exchange(true)) return reply(ctx, make_status(Code::kFailedPrecondition, "another reference load is in progress"));
  auto* reactor = ctx->DefaultReactor();
  std::vector<std::string> files(req->files().begin(), req->files().end());
  // Building takes seconds to minutes: off the gRPC threads; the reply comes when it serves.
  std::lock_guard lock(loaders_mu_);
  loaders_.emplace_back([this, reactor, resp, files = std::move(files)] {
    const Status s = core_.load_reference(files);
    if (s.ok()) fill_reference(*resp);
    loading_ = false;
    reactor->Finish(to_grpc(s));
  });
  return reactor;
}

RegistrationService::~RegistrationService() {
  std::lock_guard lock(loaders_mu_);
  loaders_.clear();  // joins
}

}  // namespace sscreg::server
