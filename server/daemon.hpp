#pragma once
/// \file sscregd assembled: stores, auth, reference, scheduler and the gRPC server with health
/// and reflection. main.cpp and the integration tests both run it through this class.

#include <memory>
#include <thread>

#include <grpcpp/grpcpp.h>

#include "core/base/status.hpp"
#include "server/options.hpp"

namespace sscreg::server {

class Daemon {
 public:
  /// Opens the stores (re-queuing jobs a killed daemon left running, removing partial
  /// uploads), starts serving (health NOT_SERVING) and loads the reference in the background
  /// (then SERVING).
  static Result<std::unique_ptr<Daemon>> start(const ServerOptions& opts);
  ~Daemon();

  /// The port actually bound (useful with port 0).
  int port() const;
  /// The metrics endpoint's port (0 when off).
  int metrics_port() const;
  /// The dashboard's port (0 when off).
  int dashboard_port() const;
  /// Blocks until the reference is loaded or failed to load; returns its status.
  Status wait_reference();
  /// Graceful stop: no new calls, running jobs get `grace_s`, then are re-queued.
  void shutdown(double grace_s);

  struct Impl;

 private:
  explicit Daemon(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace sscreg::server
