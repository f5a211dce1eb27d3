#pragma once
/// \file Everything sscregd can be told, with defaults; from a YAML config file and flags
/// (flags win). docs: deploy/README.md lists every key.

#include <cstdint>
#include <string>
#include <vector>

#include "core/base/status.hpp"

namespace sscreg::server {

struct LimitOptions {
  std::uint64_t max_upload_bytes = 16ull << 30;    ///< per upload
  std::uint64_t max_points = 2'000'000'000;         ///< per upload (declared by the file header)
  std::size_t max_concurrent_uploads = 4;           ///< per tenant
  std::size_t max_active_jobs = 100;                ///< queued + running, per tenant
};

struct ServerOptions {
  std::string listen = "127.0.0.1:50051";  ///< host:port; port 0 picks a free one
  std::string data_dir = "sscreg-data";     ///< jobs.db, uploads/, jobs/
  /// The job queue: "" (SQLite at data_dir/jobs.db) or a PostgreSQL URL
  /// ("postgresql://user@host:port/db") shared by several daemons, which then share data_dir
  /// (its blobs) too.
  std::string store;
  double store_lease_s = 30.0;              ///< PostgreSQL: a claimed job's lease, renewed every third of it
  std::string instance_id;                  ///< PostgreSQL: this daemon's name in the queue ("" = host name + port)
  std::vector<std::string> references;      ///< reference cloud files, loaded at start
  /// A registration settings file (`sscreg config`; docs/CONFIG.md) every job starts from: its
  /// flags are the jobs' defaults (a job's own options win), its parameters apply to all jobs,
  /// and the reference is indexed with its reference settings. "" = the defaults.
  std::string registration_config;
  std::string reference_cache;              ///< index cache file ("" = data_dir/reference.cache, "off" = none)
  /// Tiled reference (references larger than memory): tiles of this many metres held in
  /// at most reference_memory_budget bytes; each job gets the tiles around its drive.
  /// 0 (default): the whole reference in one index.
  std::uint64_t reference_memory_budget = 0;
  double reference_tile_size_m = 200.0;
  double reference_tile_margin_m = 60.0;   ///< reference taken around a drive's bounds
  int workers = 1;                          ///< jobs run at once
  int threads = 0;                          ///< compute threads shared by the jobs (0: all cores)
  std::string tokens_file;                  ///< empty: no auth, loopback only
  std::string tls_cert, tls_key;            ///< both set: TLS
  std::string metrics_listen;               ///< host:port of the Prometheus /metrics endpoint ("" = off)
  std::string dashboard_listen;             ///< host:port of the web dashboard and its JSON API ("" = off)
  bool insecure = false;                    ///< allow a non-loopback address without tokens
  LimitOptions limits;
  int max_message_bytes = 8 << 20;          ///< gRPC max receive/send message
  double drain_timeout_s = 30.0;            ///< SIGTERM: running jobs get this long, then re-queue
};

/// Reads a YAML config (keys as the fields above; limits nested). Unknown keys are errors
/// naming the key, so a typo does not silently fall back to a default.
Result<ServerOptions> load_config(const std::string& path, ServerOptions base = {});

/// Refuses unsafe or inconsistent settings (non-loopback without tokens, half a TLS pair).
Status validate(const ServerOptions& o);

/// True for 127.0.0.0/8, ::1 and localhost addresses.
bool is_loopback(const std::string& listen);

}  // namespace sscreg::server
