// sscregd: parse -> ServerOptions -> Daemon::start -> wait for SIGTERM/SIGINT -> drain.
#include <csignal>
#include <cstdio>
#include <fstream>

#include <CLI/CLI.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "server/blob/dir_blob_store.hpp"
#include "server/daemon.hpp"
#include "server/log/logging.hpp"

int main(int argc, char** argv) {
  using namespace sscreg::server;
  // Block the stop signals before any thread starts, so only sigwait sees them.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGTERM);
  sigaddset(&stop_signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  CLI::App app{"sscregd: the sscreg registration daemon (gRPC sscreg.v1.Registration)"};
  std::string config, hash_token, port_file, log_format = "text";
  ServerOptions o;
  ServerOptions flags;
  app.add_option("--config", config, "YAML config file (keys: deploy/README.md); flags override it");
  auto* f_listen = app.add_option("--listen", flags.listen, "host:port (default 127.0.0.1:50051; port 0 picks one)");
  auto* f_data = app.add_option("--data-dir", flags.data_dir, "Jobs database and blobs (default ./sscreg-data)");
  auto* f_store = app.add_option("--store", flags.store,
                                 "Job queue: empty for SQLite in DATA_DIR, or postgresql://user@host:port/db (several daemons)");
  auto* f_instance = app.add_option("--instance-id", flags.instance_id, "PostgreSQL queue: this daemon's name (default host:port)");
  auto* f_lease = app.add_option("--store-lease", flags.store_lease_s, "PostgreSQL queue: lease of a claimed job, s (default 30)");
  auto* f_ref = app.add_option("--reference", flags.references, "Reference cloud file(s), loaded at start");
  auto* f_reg = app.add_option("--registration-config", flags.registration_config,
                               "Registration settings every job starts from (sscreg config; docs/CONFIG.md); a job's own options win");
  auto* f_cache = app.add_option("--reference-cache", flags.reference_cache,
                                 "Reference index cache file (default DATA_DIR/reference.cache; 'off' for none)");
  auto* f_budget = app.add_option("--reference-memory-budget", flags.reference_memory_budget,
                                  "Tiled reference: bytes of tiles held in memory (default 0: one index, no tiles)");
  auto* f_tile = app.add_option("--reference-tile-size", flags.reference_tile_size_m, "Tiled reference: tile size, m (default 200)");
  auto* f_workers = app.add_option("--workers", flags.workers, "Jobs run at once (default 1)");
  auto* f_threads = app.add_option("--threads", flags.threads, "Compute threads shared by the jobs (default: all cores)");
  auto* f_tokens = app.add_option("--tokens", flags.tokens_file, "Tokens file: '<tenant> <role> <sha256-hex>' per line");
  auto* f_cert = app.add_option("--tls-cert", flags.tls_cert, "PEM certificate (with --tls-key: TLS on)");
  auto* f_key = app.add_option("--tls-key", flags.tls_key, "PEM private key");
  auto* f_metrics = app.add_option("--metrics-listen", flags.metrics_listen, "host:port for Prometheus /metrics (default: off)");
  auto* f_dash = app.add_option("--dashboard-listen", flags.dashboard_listen,
                                "host:port for the web dashboard and its JSON API (default: off)");
  auto* f_insecure = app.add_flag("--insecure", flags.insecure, "Allow a non-loopback address without a tokens file");
  app.add_option("--log-format", log_format, "text or json (one JSON object per line, with the job id)")->capture_default_str();
  app.add_option("--port-file", port_file, "Write the bound port to this file once listening (supervisors, tests)");
  app.add_option("--hash-token", hash_token, "Print the SHA-256 of a token for the tokens file, then exit");
  CLI11_PARSE(app, argc, argv);
  if (const sscreg::Status s = configure_logging(log_format); !s.ok()) {
    std::fprintf(stderr, "sscregd: --%s\n", s.message().c_str());
    return 2;
  }
  if (!hash_token.empty()) {
    std::printf("%s\n", Sha256::of(hash_token).c_str());
    return 0;
  }
  if (!config.empty()) {
    auto c = load_config(config);
    if (!c.ok()) {
      std::fprintf(stderr, "sscregd: %s\n", c.status().message().c_str());
      return 2;
    }
    o = *c;
  }
  if (*f_listen) o.listen = flags.listen;
  if (*f_data) o.data_dir = flags.data_dir;
  if (*f_store) o.store = flags.store;
  if (*f_instance) o.instance_id = flags.instance_id;
  if (*f_lease) o.store_lease_s = flags.store_lease_s;
  if (*f_ref) o.references = flags.references;
  if (*f_reg) o.registration_config = flags.registration_config;
  if (*f_workers) o.workers = flags.workers;
  if (*f_cache) o.reference_cache = flags.reference_cache;
  if (*f_budget) o.reference_memory_budget = flags.reference_memory_budget;
  if (*f_tile) o.reference_tile_size_m = flags.reference_tile_size_m;
  if (*f_threads) o.threads = flags.threads;
  if (*f_tokens) o.tokens_file = flags.tokens_file;
  if (*f_cert) o.tls_cert = flags.tls_cert;
  if (*f_key) o.tls_key = flags.tls_key;
  if (*f_insecure) o.insecure = flags.insecure;
  if (*f_metrics) o.metrics_listen = flags.metrics_listen;
  if (*f_dash) o.dashboard_listen = flags.dashboard_listen;

  auto d = Daemon::start(o);
  if (!d.ok()) {
    std::fprintf(stderr, "sscregd: %s\n", d.status().message().c_str());
    return d.status().code() == sscreg::Code::kInvalidArgument ? 2 : 1;
  }
  if (!port_file.empty()) {
    const std::string tmp = port_file + ".tmp";
    std::ofstream(tmp) << (*d)->port() << "\n";
    std::rename(tmp.c_str(), port_file.c_str());
  }
  int sig = 0;
  sigwait(&stop_signals, &sig);
  spdlog::info("{}: draining (up to {:.0f} s for running jobs)", sig == SIGTERM ? "SIGTERM" : "SIGINT", o.drain_timeout_s);
  (*d)->shutdown(o.drain_timeout_s);
  spdlog::info("stopped");
  return 0;
}
