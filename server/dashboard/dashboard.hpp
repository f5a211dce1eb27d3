#pragma once
/// \file The dashboard: a read-only web page served by sscregd, and the JSON endpoints it
/// polls (documented in server/README.md for other dashboards):
///   GET /                      the page (self-contained HTML + JS, no external resources)
///   GET /api/jobs[?state=S&limit=N]   jobs, newest first: state, tenant, stage, progress, age, duration
///   GET /api/jobs/ID           one job
///   GET /api/jobs/ID/report    its report.json (once it succeeded)
/// Every /api call needs `Authorization: Bearer TOKEN` when the daemon has a tokens file
/// (any role; a submitter sees only its tenant's jobs, another tenant's job is 404); the
/// page takes the token from its URL (`/#token=TOKEN`) and sends it as that header.

#include <memory>
#include <string>
#include <thread>

#include "core/base/status.hpp"

namespace httplib {
class Server;
}

namespace sscreg::server {

struct ServiceCore;

/// Threading: serves on its own threads; stop() (or the destructor) ends them.
class Dashboard {
 public:
  /// Listens on `listen` (host:port; port 0 picks one).
  static Result<std::unique_ptr<Dashboard>> start(ServiceCore& core, const std::string& listen);
  ~Dashboard();
  int port() const { return port_; }
  void stop();

 private:
  Dashboard() = default;
  std::unique_ptr<httplib::Server> http_;
  std::thread thread_;
  int port_ = 0;
};

}  // namespace sscreg::server
