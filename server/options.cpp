#include "server/options.hpp"

#include <cmath>

#include <set>

#include <yaml-cpp/yaml.h>

namespace sscreg::server {

namespace {
template <typename T>
Status read(const YAML::Node& n, const std::string& key, const std::string& path, T& out) {
  try {
    out = n.as<T>();
  } catch (const YAML::Exception&) {
    return invalid_argument("{}: '{}' has the wrong type (line {})", path, key, n.Mark().line + 1);
  }
  return {};
}
}  // namespace

Result<ServerOptions> load_config(const std::string& path, ServerOptions o) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    return not_found("{}: cannot read the config file", path);
  } catch (const YAML::Exception& e) {
    return invalid_argument("{}: not valid YAML: {}", path, e.what());
  }
  if (root.IsNull()) return o;
  if (!root.IsMap()) return invalid_argument("{}: expected a mapping of option keys", path);
  for (const auto& kv : root) {
    const std::string key = kv.first.as<std::string>();
    const YAML::Node& v = kv.second;
    if (key == "listen") SSCREG_TRY(read(v, key, path, o.listen));
    else if (key == "data_dir") SSCREG_TRY(read(v, key, path, o.data_dir));
    else if (key == "store") SSCREG_TRY(read(v, key, path, o.store));
    else if (key == "store_lease_s") SSCREG_TRY(read(v, key, path, o.store_lease_s));
    else if (key == "instance_id") SSCREG_TRY(read(v, key, path, o.instance_id));
    else if (key == "references") SSCREG_TRY(read(v, key, path, o.references));
    else if (key == "registration_config") SSCREG_TRY(read(v, key, path, o.registration_config));
    else if (key == "reference_cache") SSCREG_TRY(read(v, key, path, o.reference_cache));
    else if (key == "reference_memory_budget") SSCREG_TRY(read(v, key, path, o.reference_memory_budget));
    else if (key == "reference_tile_size_m") SSCREG_TRY(read(v, key, path, o.reference_tile_size_m));
    else if (key == "reference_tile_margin_m") SSCREG_TRY(read(v, key, path, o.reference_tile_margin_m));
    else if (key == "workers") SSCREG_TRY(read(v, key, path, o.workers));
    else if (key == "threads") SSCREG_TRY(read(v, key, path, o.threads));
    else if (key == "tokens_file") SSCREG_TRY(read(v, key, path, o.tokens_file));
    else if (key == "tls_cert") SSCREG_TRY(read(v, key, path, o.tls_cert));
    else if (key == "tls_key") SSCREG_TRY(read(v, key, path, o.tls_key));
    else if (key == "metrics_listen") SSCREG_TRY(read(v, key, path, o.metrics_listen));
    else if (key == "dashboard_listen") SSCREG_TRY(read(v, key, path, o.dashboard_listen));
    else if (key == "insecure") SSCREG_TRY(read(v, key, path, o.insecure));
    else if (key == "max_message_bytes") SSCREG_TRY(read(v, key, path, o.max_message_bytes));
    else if (key == "drain_timeout_s") SSCREG_TRY(read(v, key, path, o.drain_timeout_s));
    else if (key == "limits") {
      if (!v.IsMap()) return invalid_argument("{}: 'limits' must be a mapping", path);
      for (const auto& lv : v) {
        const std::string lk = lv.first.as<std::string>();
        if (lk == "max_upload_bytes") SSCREG_TRY(read(lv.second, "limits." + lk, path, o.limits.max_upload_bytes));
        else if (lk == "max_points") SSCREG_TRY(read(lv.second, "limits." + lk, path, o.limits.max_points));
        else if (lk == "max_concurrent_uploads") SSCREG_TRY(read(lv.second, "limits." + lk, path, o.limits.max_concurrent_uploads));
        else if (lk == "max_active_jobs") SSCREG_TRY(read(lv.second, "limits." + lk, path, o.limits.max_active_jobs));
        else return invalid_argument("{}: unknown key 'limits.{}'", path, lk);
      }
    } else {
      return invalid_argument("{}: unknown key '{}' (line {})", path, key, kv.first.Mark().line + 1);
    }
  }
  return o;
}

bool is_loopback(const std::string& listen) {
  const auto colon = listen.rfind(':');
  std::string host = colon == std::string::npos ? listen : listen.substr(0, colon);
  if (host.size() >= 2 && host.front() == '[') host = host.substr(1, host.size() - 2);
  return host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
}

Status validate(const ServerOptions& o) {
  if (o.tokens_file.empty() && !is_loopback(o.listen) && !o.insecure)
    return invalid_argument("listen address {} is not loopback and no tokens file is set: anyone could submit and read "
                            "jobs. Set --tokens FILE, or --insecure to accept that.", o.listen);
  if (o.tls_cert.empty() != o.tls_key.empty()) return invalid_argument("TLS needs both --tls-cert and --tls-key");
  if (!o.dashboard_listen.empty() && o.tokens_file.empty() && !is_loopback(o.dashboard_listen) && !o.insecure)
    return invalid_argument("dashboard address {} is not loopback and no tokens file is set: anyone could read the jobs. "
                            "Set --tokens FILE, or --insecure to accept that.", o.dashboard_listen);
  if (o.workers < 1) return invalid_argument("workers must be at least 1, got {}", o.workers);
  if (!o.store.empty() && o.store.rfind("postgres://", 0) != 0 && o.store.rfind("postgresql://", 0) != 0)
    return invalid_argument("store '{}': expected empty (SQLite) or a postgresql:// URL", o.store);
  if (!(o.store_lease_s >= 1.0)) return invalid_argument("store_lease_s must be at least 1 s, got {}", o.store_lease_s);
  if (o.threads < 0) return invalid_argument("threads must be 0 (all cores) or more, got {}", o.threads);
  if (o.reference_memory_budget > 0 && (o.reference_tile_size_m < 2 || std::fmod(o.reference_tile_size_m, 2.0) != 0.0))
    return invalid_argument("reference_tile_size_m must be an even number of metres (at least 2), got {}",
                            o.reference_tile_size_m);
  if (o.reference_memory_budget > 0 && o.reference_cache == "off")
    return invalid_argument("a tiled reference (reference_memory_budget > 0) needs its tile cache: reference_cache cannot be 'off'");
  return {};
}

}  // namespace sscreg::server
