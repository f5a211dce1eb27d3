#pragma once
/// \file Prometheus metrics of sscregd (prometheus-cpp), served over HTTP at /metrics when
/// --metrics-listen is set. Names: sscreg_jobs{state}, sscreg_queue_depth,
/// sscreg_jobs_finished_total{state}, sscreg_stage_seconds{stage} (histogram),
/// sscreg_upload_bytes_total, sscreg_uploads_total{result}, sscreg_reference_points,
/// sscreg_rpc_seconds{method} (histogram), sscreg_fragments_total{status} (ok, failed: the
/// fragments of the jobs that succeeded), sscreg_jobs_nothing_registered_total (succeeded jobs
/// none of whose fragments registered).

#include <map>
#include <memory>
#include <mutex>
#include <string>

#include "core/base/status.hpp"

namespace prometheus {
class Registry;
class Exposer;
class Counter;
class Gauge;
class Histogram;
template <typename T>
class Family;
}  // namespace prometheus

namespace sscreg::server {

/// Threading: every method from any thread.
class Metrics {
 public:
  Metrics();
  ~Metrics();
  /// Starts the HTTP endpoint ("host:port"; port 0 picks one).
  Status serve(const std::string& listen);
  int port() const;

  void set_jobs(const std::map<std::string, std::size_t>& by_state);
  void job_finished(const std::string& state);
  void stage_seconds(const std::string& stage, double s);
  void upload(bool accepted, std::uint64_t bytes);
  void reference_points(std::size_t n);
  void rpc(const std::string& method, double seconds);
  /// A succeeded job's fragments: registered and not.
  void fragments(std::size_t ok, std::size_t failed);

 private:
  std::shared_ptr<prometheus::Registry> registry_;
  std::unique_ptr<prometheus::Exposer> exposer_;
  prometheus::Family<prometheus::Gauge>* jobs_;
  prometheus::Gauge* queue_depth_;
  prometheus::Family<prometheus::Counter>* finished_;
  prometheus::Family<prometheus::Histogram>* stages_;
  prometheus::Counter* upload_bytes_;
  prometheus::Family<prometheus::Counter>* uploads_;
  prometheus::Gauge* reference_points_;
  prometheus::Family<prometheus::Histogram>* rpc_;
  prometheus::Family<prometheus::Counter>* fragments_;
  prometheus::Counter* nothing_registered_;
};

}  // namespace sscreg::server
