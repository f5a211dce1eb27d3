#include "server/daemon.hpp"

#include <unistd.h>

#include <map>
#include <tuple>

#include "server/dashboard/dashboard.hpp"

#include <filesystem>
#include <fstream>
#include <condition_variable>
#include <future>
#include <mutex>
#include <sstream>

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>
#include <spdlog/spdlog.h>

#include "server/registration_service.hpp"

namespace sscreg::server {

struct Daemon::Impl {
  ServerOptions opts;
  std::unique_ptr<JobStore> store;
  std::unique_ptr<DirBlobStore> blobs;
  std::shared_ptr<const TokenAuth> auth = std::make_shared<TokenAuth>();
  JobHub hub;
  Metrics metrics;
  std::jthread refresher;  ///< job gauges from the store, every second
  ReferenceHolder reference;
  std::unique_ptr<JobScheduler> scheduler;
  std::unique_ptr<ServiceCore> core;
  std::unique_ptr<RegistrationService> service;
  std::unique_ptr<grpc::Server> server;
  int port = 0;
  std::promise<Status> loaded;
  std::shared_future<Status> loaded_future = loaded.get_future().share();
  std::jthread loader;
  std::unique_ptr<Dashboard> dashboard;
  bool stopped = false;
};

namespace {
Result<std::string> slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return not_found("{}: cannot read", path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
}  // namespace

Daemon::Daemon(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Daemon::~Daemon() { shutdown(0.0); }
int Daemon::port() const { return impl_->port; }
int Daemon::metrics_port() const { return impl_->metrics.port(); }
int Daemon::dashboard_port() const { return impl_->dashboard ? impl_->dashboard->port() : 0; }
Status Daemon::wait_reference() { return impl_->loaded_future.get(); }

Result<std::unique_ptr<Daemon>> Daemon::start(const ServerOptions& opts) {
  SSCREG_TRY(validate(opts));
  if (opts.references.empty()) return invalid_argument("no reference: give --reference FILE (or 'references' in the config)");
  auto d = std::make_unique<Impl>();
  d->opts = opts;
  std::error_code ec;
  std::filesystem::create_directories(opts.data_dir, ec);
  if (ec) return make_status(Code::kPermissionDenied, "{}: cannot create the data directory: {}", opts.data_dir, ec.message());
  if (opts.store.empty()) {
    SSCREG_ASSIGN_OR_RETURN(d->store, open_sqlite_job_store(opts.data_dir + "/jobs.db"));
  } else {
    std::string owner = opts.instance_id;
    if (owner.empty()) {
      char host[256] = {};
      gethostname(host, sizeof host - 1);
      owner = std::string(host) + ":" + opts.listen;
    }
    SSCREG_ASSIGN_OR_RETURN(d->store, open_pg_job_store(opts.store, owner, opts.store_lease_s));
    spdlog::info("job queue on PostgreSQL as '{}' (lease {:.0f} s)", owner, opts.store_lease_s);
  }
  SSCREG_ASSIGN_OR_RETURN(d->blobs, DirBlobStore::open(opts.data_dir + "/blobs"));
  if (!opts.tokens_file.empty()) {
    SSCREG_ASSIGN_OR_RETURN(d->auth, TokenAuth::load(opts.tokens_file));
  }
  SSCREG_ASSIGN_OR_RETURN(std::size_t requeued, d->store->requeue_interrupted());
  if (requeued > 0) spdlog::warn("{} job(s) interrupted by the previous daemon re-queued", requeued);
  if (d->blobs->removed_partials() > 0) spdlog::warn("{} partial upload(s) of the previous daemon removed", d->blobs->removed_partials());
  // Blobs of uploads that never became jobs (killed between the first bytes and the job
  // record): nothing refers to them.
  std::size_t orphans = 0;
  for (const auto& id : d->blobs->job_ids())
    if (d->store->get(id).status().code() == Code::kNotFound) {
      d->blobs->remove(id);
      ++orphans;
    }
  if (orphans > 0) spdlog::warn("{} orphaned upload folder(s) without a job removed", orphans);
  pipeline::RegisterOptions job_defaults;
  pipeline::RegisterConfig job_flags;
  if (!opts.registration_config.empty()) {
    SSCREG_TRY(pipeline::load_register_config(opts.registration_config, job_defaults, job_flags));
    spdlog::info("jobs start from the registration settings in {}", opts.registration_config);
  }
  // The reference indexed as the jobs' settings say.
  const reference::ReferenceOptions ref_opts = pipeline::reference_options(job_defaults);
  d->scheduler = std::make_unique<JobScheduler>(*d->store, *d->blobs, d->reference, d->hub, d->metrics, opts.workers,
                                                opts.threads, job_defaults, job_flags);
  d->core = std::unique_ptr<ServiceCore>(new ServiceCore{*d->store, *d->blobs, *d->auth, *d->scheduler, d->hub, d->reference, d->metrics,
                                                               opts.limits, {}, {}, {}});
  d->service = std::make_unique<RegistrationService>(*d->core);

  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder b;
  std::shared_ptr<grpc::ServerCredentials> creds = grpc::InsecureServerCredentials();
  if (!opts.tls_cert.empty()) {
    SSCREG_ASSIGN_OR_RETURN(std::string cert, slurp(opts.tls_cert));
    SSCREG_ASSIGN_OR_RETURN(std::string key, slurp(opts.tls_key));
    grpc::SslServerCredentialsOptions so;
    so.pem_key_cert_pairs.push_back({key, cert});
    creds = grpc::SslServerCredentials(so);
  }
  b.AddListeningPort(opts.listen, creds, &d->port);
  b.RegisterService(d->service.get());
  b.SetMaxReceiveMessageSize(opts.max_message_bytes);
  b.SetMaxSendMessageSize(opts.max_message_bytes);
  // Uploads are large streams: a deeper receive window keeps the sender from stalling.
  b.AddChannelArgument(GRPC_ARG_HTTP2_STREAM_LOOKAHEAD_BYTES, 8 << 20);
  b.AddChannelArgument(GRPC_ARG_HTTP2_MAX_FRAME_SIZE, (1 << 24) - 1);
  b.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS, 60'000);
  b.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, 20'000);
  b.AddChannelArgument(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  b.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS, 10'000);
  d->server = b.BuildAndStart();
  if (!d->server || d->port == 0) return make_status(Code::kUnavailable, "cannot listen on {}", opts.listen);
  d->server->GetHealthCheckService()->SetServingStatus(false);
  if (opts.tokens_file.empty())
    spdlog::warn("no tokens file: every caller is tenant 'local' with the admin role; listening on loopback only");
  spdlog::info("listening on {} (port {}){}", opts.listen, d->port, opts.tls_cert.empty() ? "" : " with TLS");
  d->scheduler->start();
  if (!opts.dashboard_listen.empty()) {
    SSCREG_ASSIGN_OR_RETURN(d->dashboard, Dashboard::start(*d->core, opts.dashboard_listen));
  }
  if (!opts.metrics_listen.empty()) {
    SSCREG_TRY(d->metrics.serve(opts.metrics_listen));
    spdlog::info("metrics on http://{}/metrics (port {})", opts.metrics_listen, d->metrics.port());
  }
  {
    Impl* r = d.get();
    const bool shared_store = !opts.store.empty();
    d->refresher = std::jthread([r, shared_store](std::stop_token st) {
      std::mutex m;
      std::condition_variable_any cv;
      std::map<std::string, std::tuple<int, std::string, double>> last;  // what watchers last got from the store
      while (!st.stop_requested()) {
        if (auto counts = r->store->count_by_state(); counts.ok()) r->metrics.set_jobs(*counts);
        // A shared queue: jobs watched here may run on another daemon, whose progress only
        // the store shows. Watched jobs are re-read each second and changes passed on.
        if (shared_store) {
          std::map<std::string, std::tuple<int, std::string, double>> now;
          for (const auto& id : r->hub.watched()) {
            auto j = r->store->get(id);
            if (!j.ok()) continue;
            const auto key = std::make_tuple(static_cast<int>(j->state), j->stage, j->percent);
            now[id] = key;
            if (auto it = last.find(id); it == last.end() || it->second != key) r->hub.publish(*j);
          }
          last = std::move(now);
        }
        std::unique_lock lock(m);
        cv.wait_for(lock, st, std::chrono::seconds(1), [] { return false; });
      }
    });
  }

  Impl* raw = d.get();
  const std::string cache = opts.reference_cache == "off" ? ""
                            : opts.reference_cache.empty() ? opts.data_dir + "/reference.cache"
                                                           : opts.reference_cache;
  // Load (from the cache when it matches the files, else build and refresh the cache) and
  // swap in; jobs running keep the index they hold.
  d->core->load_reference = [raw, cache, ref_opts](const std::vector<std::string>& refs) -> Status {
    spdlog::info("loading the reference: {} file(s)", refs.size());
    Result<std::shared_ptr<const reference::ReferenceIndex>> idx = make_status(Code::kNotFound, "no cache");
    const ServerOptions& o = raw->opts;
    if (o.reference_memory_budget > 0) {
      // Tiled: the tile cache (built when missing or stale); jobs take the tiles they need.
      reference::TileOptions t;
      t.tile_size_m = o.reference_tile_size_m;
      t.margin_m = o.reference_tile_margin_m;
      t.memory_budget_bytes = o.reference_memory_budget;
      idx = reference::ReferenceIndex::open_tiled(cache + ".tiles", refs, ref_opts, t);
      if (!idx.ok()) return idx.status();
    } else if (!cache.empty()) {
      idx = reference::ReferenceIndex::load_or_build(cache, refs, ref_opts, [](const std::string& why) { spdlog::warn("{}", why); });
      if (!idx.ok()) return idx.status();
    } else {
      SSCREG_ASSIGN_OR_RETURN(const Eigen::Vector3d origin, reference::ReferenceIndex::origin_for_files(refs));
      idx = reference::ReferenceIndex::build(refs, origin, ref_opts);
      if (!idx.ok()) return idx.status();
    }
    spdlog::info("reference loaded{}{}: {} points read, {} kept, {:.1f} s", (*idx)->tiled() ? " (tiled)" : "",
                 (*idx)->from_cache() ? " from the cache" : "", (*idx)->input_points(), (*idx)->working_points(),
                 (*idx)->build_seconds());
    raw->reference.set(*idx);
    raw->metrics.reference_points((*idx)->working_points());
    raw->server->GetHealthCheckService()->SetServingStatus(true);
    return {};
  };
  d->loader = std::jthread([raw] {
    const Status s = raw->core->load_reference(raw->opts.references);
    if (!s.ok()) {
      spdlog::error("the reference did not load: {}", s.message());
      raw->reference.set_error(s.message());
    }
    raw->loaded.set_value(s);
  });
  return std::unique_ptr<Daemon>(new Daemon(std::move(d)));
}

void Daemon::shutdown(double grace_s) {
  if (!impl_ || impl_->stopped) return;
  impl_->stopped = true;
  impl_->server->GetHealthCheckService()->SetServingStatus(false);
  if (impl_->dashboard) impl_->dashboard->stop();
  // New calls are refused at once; streams in flight get the grace period.
  impl_->server->Shutdown(std::chrono::system_clock::now() + std::chrono::milliseconds(static_cast<int>(1000 * std::min(grace_s, 5.0))));
  impl_->scheduler->stop(grace_s);
  impl_->loader = {};  // joins (a reference still loading finishes first)
  impl_->refresher = {};
}

}  // namespace sscreg::server
