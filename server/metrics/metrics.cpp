#include "server/metrics/metrics.hpp"

#include <prometheus/counter.h>
#include <prometheus/exposer.h>
#include <prometheus/gauge.h>
#include <prometheus/histogram.h>
#include <prometheus/registry.h>

namespace sscreg::server {

namespace {
const prometheus::Histogram::BucketBoundaries kStageBuckets = {0.1, 0.5, 1, 2, 5, 10, 30, 60, 120, 300, 600, 1800, 3600};
const prometheus::Histogram::BucketBoundaries kRpcBuckets = {0.0001, 0.0005, 0.001, 0.002, 0.005, 0.01, 0.05, 0.1, 0.5, 1, 5, 30};
}  // namespace

Metrics::Metrics() : registry_(std::make_shared<prometheus::Registry>()) {
  jobs_ = &prometheus::BuildGauge().Name("sscreg_jobs").Help("Jobs in the store by state").Register(*registry_);
  queue_depth_ = &prometheus::BuildGauge().Name("sscreg_queue_depth").Help("Queued jobs").Register(*registry_).Add({});
  finished_ = &prometheus::BuildCounter().Name("sscreg_jobs_finished_total").Help("Jobs finished by this daemon, by end state").Register(*registry_);
  stages_ = &prometheus::BuildHistogram().Name("sscreg_stage_seconds").Help("Pipeline stage durations").Register(*registry_);
  upload_bytes_ = &prometheus::BuildCounter().Name("sscreg_upload_bytes_total").Help("Bytes of accepted uploads").Register(*registry_).Add({});
  uploads_ = &prometheus::BuildCounter().Name("sscreg_uploads_total").Help("Uploads by result (accepted, rejected)").Register(*registry_);
  reference_points_ =
      &prometheus::BuildGauge().Name("sscreg_reference_points").Help("Working points of the loaded reference").Register(*registry_).Add({});
  rpc_ = &prometheus::BuildHistogram().Name("sscreg_rpc_seconds").Help("RPC handling time by method").Register(*registry_);
  fragments_ = &prometheus::BuildCounter()
                    .Name("sscreg_fragments_total")
                    .Help("Fragments of the jobs this daemon finished successfully, by status (ok, failed)")
                    .Register(*registry_);
  fragments_->Add({{"status", "ok"}});
  fragments_->Add({{"status", "failed"}});
  nothing_registered_ = &prometheus::BuildCounter()
                             .Name("sscreg_jobs_nothing_registered_total")
                             .Help("Succeeded jobs none of whose fragments registered (the drive written as delivered)")
                             .Register(*registry_)
                             .Add({});
}

Metrics::~Metrics() = default;

Status Metrics::serve(const std::string& listen) {
  try {
    exposer_ = std::make_unique<prometheus::Exposer>(listen);
  } catch (const std::exception& e) {
    return make_status(Code::kUnavailable, "metrics: cannot listen on {}: {}", listen, e.what());
  }
  exposer_->RegisterCollectable(registry_);
  return {};
}

int Metrics::port() const {
  if (!exposer_) return 0;
  const auto ports = exposer_->GetListeningPorts();
  return ports.empty() ? 0 : ports.front();
}

void Metrics::set_jobs(const std::map<std::string, std::size_t>& by_state) {
  for (const auto& [state, n] : by_state) {
    jobs_->Add({{"state", state}}).Set(static_cast<double>(n));
    if (state == "queued") queue_depth_->Set(static_cast<double>(n));
  }
}
void Metrics::job_finished(const std::string& state) { finished_->Add({{"state", state}}).Increment(); }
void Metrics::stage_seconds(const std::string& stage, double s) { stages_->Add({{"stage", stage}}, kStageBuckets).Observe(s); }
void Metrics::upload(bool accepted, std::uint64_t bytes) {
  uploads_->Add({{"result", accepted ? "accepted" : "rejected"}}).Increment();
  if (accepted) upload_bytes_->Increment(static_cast<double>(bytes));
}
void Metrics::reference_points(std::size_t n) { reference_points_->Set(static_cast<double>(n)); }
void Metrics::rpc(const std::string& method, double seconds) { rpc_->Add({{"method", method}}, kRpcBuckets).Observe(seconds); }
void Metrics::fragments(std::size_t ok, std::size_t failed) {
  fragments_->Add({{"status", "ok"}}).Increment(static_cast<double>(ok));
  fragments_->Add({{"status", "failed"}}).Increment(static_cast<double>(failed));
  if (ok == 0 && failed > 0) nothing_registered_->Increment();
}

}  // namespace sscreg::server
