#include "server/jobs/job_scheduler.hpp"

#include <algorithm>
#include <chrono>
#include <exception>
#include <filesystem>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "core/pipeline/register.hpp"
#include "server/log/logging.hpp"
#include "server/status_mapping.hpp"

namespace sscreg::server {

namespace {

// Rough share of a job's time per stage (street preset timings), for the percent shown.
double percent_of(const std::string& stage, std::size_t done, std::size_t total) {
  const double f = total > 0 ? static_cast<double>(done) / static_cast<double>(total) : 0.0;
  if (stage == "read") return 2.0;
  if (stage == "reference") return 5.0;
  if (stage == "fragment") return 8.0 + 7.0 * f;
  if (stage == "coarse") return 15.0;
  if (stage == "fine") return 20.0 + 70.0 * f;
  if (stage == "quality") return 90.0 + 2.0 * f;
  if (stage == "write") return 92.0;
  if (stage == "done") return 99.0;
  return 0.0;
}

}  // namespace

JobScheduler::JobScheduler(JobStore& store, DirBlobStore& blobs, ReferenceHolder& reference, JobHub& hub, Metrics& metrics,
                           int workers, int threads, pipeline::RegisterOptions defaults, pipeline::RegisterConfig default_flags)
    : store_(store),
      blobs_(blobs),
      reference_(reference),
      hub_(hub),
      metrics_(metrics),
      workers_(workers),
      defaults_(std::move(defaults)),
      default_flags_(std::move(default_flags)),
      arena_(threads > 0 ? threads : tbb::task_arena::automatic) {}

JobScheduler::~JobScheduler() { stop(0.0); }

void JobScheduler::start() {
  for (int i = 0; i < workers_; ++i) threads_.emplace_back([this](std::stop_token st) { worker_loop(st); });
}

void JobScheduler::notify() {
  {
    std::lock_guard lock(mu_);
    ++wakeups_;
  }
  cv_.notify_all();
}

bool JobScheduler::cancel_running(const std::string& id) {
  std::lock_guard lock(mu_);
  const auto it = running_.find(id);
  if (it == running_.end()) return false;
  it->second.request_stop();
  return true;
}

void JobScheduler::stop(double grace_s) {
  if (threads_.empty()) return;
  draining_ = true;
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(grace_s);
  // Let running jobs finish within the grace period.
  while (std::chrono::steady_clock::now() < until) {
    {
      std::lock_guard lock(mu_);
      if (running_.empty()) break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  for (auto& t : threads_) t.request_stop();
  cv_.notify_all();
  threads_.clear();  // joins; stopped jobs were re-queued by their workers
}

void JobScheduler::worker_loop(std::stop_token st) {
  while (!st.stop_requested()) {
    std::uint64_t seen;
    {
      std::lock_guard lock(mu_);
      seen = wakeups_;
    }
    if (!draining_) {
      auto claimed = store_.claim_next();
      if (!claimed.ok()) {
        spdlog::error("claiming a job: {}", claimed.status().to_string());
      } else if (claimed->has_value()) {
        run(std::move(**claimed), st);
        continue;
      }
    }
    std::unique_lock lock(mu_);
    cv_.wait_for(lock, st, std::chrono::milliseconds(500), [&] { return wakeups_ != seen; });
  }
}

void JobScheduler::run(JobRecord job, std::stop_token worker_stop) {
  std::stop_source ss;
  {
    std::lock_guard lock(mu_);
    running_[job.id] = ss;
  }
  std::stop_callback on_shutdown(worker_stop, [&] { ss.request_stop(); });
  const LogJobScope log_scope(job.id);  // every line this worker logs names the job
  if (job.cancel_requested) ss.request_stop();
  spdlog::info("job {} ({}, tenant {}): attempt {} started", job.id, job.name, job.tenant, job.attempts);
  hub_.publish(job);

  Result<nlohmann::json> result = Status(Code::kCancelled, "the job was cancelled");
  pipeline::RegisterOptions opts = defaults_;
  Status options_ok;
  {
    const auto o = nlohmann::json::parse(job.options_json, nullptr, false);
    // The job's own flags, else its settings' flags, else the daemon's, else the defaults; its
    // settings' parameters over the daemon's.
    pipeline::RegisterConfig job_cfg = default_flags_;
    const std::string settings = o.is_object() ? o.value("settings", std::string()) : std::string();
    if (!settings.empty()) options_ok = pipeline::parse_register_config(settings, "JobOptions.settings", opts, job_cfg);
    if (options_ok.ok()) options_ok = pipeline::check_reference_settings(defaults_, opts, "JobOptions.settings");
    const pipeline::JobFlags& base = job_cfg.flags;
    auto flag = [&](const char* key, const std::string& fallback) {
      const std::string v = o.is_object() ? o.value(key, std::string()) : std::string();
      return v.empty() ? fallback : v;
    };
    if (options_ok.ok())
      options_ok = pipeline::apply_job_flags({flag("fragmentation", base.fragmentation), flag("coarse", base.coarse),
                                            (o.is_object() && o.value("plain_gicp", false)) || base.plain_gicp,
                                            flag("motion", base.motion), flag("stops", base.stops)},
                                           opts);
    if (const auto m = drift::apply_mode_from(job_cfg.apply)) opts.apply = *m;
    opts.compress_cloud = o.is_object() && o.value("compress_output", false);
  }
  if (!options_ok.ok()) result = options_ok;
  auto ref = options_ok.ok() ? reference_.wait(ss.get_token()) : nullptr;
  if (ref) {
    // A previous attempt (killed daemon) may have left partial outputs and temporaries:
    // they were never accepted as results.
    std::error_code ec;
    std::filesystem::remove_all(blobs_.output_dir(job.id), ec);
    pipeline::RegisterInput in{job.source_path, ref->files(), job.trajectory_path, blobs_.output_dir(job.id), ref};
    in.more_sources = job.more_sources;
    std::mutex pm;
    std::string last_stage;
    std::size_t best_done = 0;
    double best_pct = 0.0;
    auto progress = [&](const std::string& stage, std::size_t done, std::size_t total, std::size_t /*points*/) {
      std::lock_guard lock(pm);
      if (stage == last_stage && done <= best_done) return;  // fragments report out of order
      if (stage != last_stage) best_done = 0;
      last_stage = stage;
      best_done = std::max(best_done, done);
      // What users see only moves forward, whatever a stage's share is estimated at.
      const double pct = best_pct = std::max(best_pct, percent_of(stage, best_done, total));
      (void)store_.update_progress(job.id, stage, static_cast<std::uint32_t>(best_done), static_cast<std::uint32_t>(total), pct);
      JobRecord snap = job;
      snap.state = JobState::kRunning;
      snap.stage = stage;
      snap.fragments_done = static_cast<std::uint32_t>(stage == "fine" ? best_done : 0);
      snap.fragments_total = static_cast<std::uint32_t>(stage == "fine" ? total : 0);
      snap.percent = pct;
      hub_.publish(snap);
    };
    arena_.execute([&] {
      try {
        result = pipeline::register_drive(in, opts, progress, ss.get_token());
      } catch (const std::exception& e) {
        result = internal_error("the pipeline failed: {}", e.what());
      }
    });
  }
  {
    std::lock_guard lock(mu_);
    running_.erase(job.id);
  }
  // A client's cancel wins over a shutdown that happened meanwhile.
  bool client_cancel = false;
  if (auto now = store_.get(job.id); now.ok()) client_cancel = now->cancel_requested;
  Status fin;
  if (result.ok()) {
    std::string warning;
    for (const std::string& w : pipeline::outcome_warnings(*result)) warning += (warning.empty() ? "" : "\n") + w;
    if (!warning.empty()) spdlog::warn("job {}: {}", job.id, warning);
    const auto& sum = (*result)["summary"];
    metrics_.fragments(sum.value("ok", std::size_t{0}), sum.value("failed", std::size_t{0}));
    fin = store_.finish(job.id, JobOutcome::succeeded((*result)["timing"].dump(), warning, sum.value("fragments", 0u),
                                                      sum.value("failed", 0u)));
    for (const auto& [k, v] : (*result)["timing"].items())
      if (v.is_number() && k.size() > 2) metrics_.stage_seconds(k.substr(0, k.size() - 2), v.get<double>());
  } else if (result.status().code() == Code::kCancelled && worker_stop.stop_requested() && !client_cancel) {
    fin = store_.requeue(job.id);  // shutdown, not a client: it runs again
    spdlog::info("job {}: stopped by shutdown, re-queued", job.id);
  } else if (result.status().code() == Code::kCancelled) {
    fin = store_.finish(job.id, JobOutcome::ended(JobState::kCancelled, "cancelled by a client"));
  } else {
    // Named as the client knows its files, not by our blob paths.
    std::string m = name_for_client(result.status().message(), job.trajectory_path, "the trajectory of upload '" + job.name + "'");
    const std::vector<std::string> names = client_file_names(job);
    if (names.empty()) {
      m = name_for_client(m, job.source_path, "upload '" + job.name + "'");
    } else {
      // Longest path first: a.las must not replace the start of a.las.laz.
      std::vector<std::size_t> order(names.size());
      for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
      auto path_of = [&](std::size_t k) -> const std::string& { return k == 0 ? job.source_path : job.more_sources[k - 1]; };
      std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return path_of(a).size() > path_of(b).size(); });
      for (const std::size_t k : order) m = name_for_client(m, path_of(k), fmt::format("file '{}' of upload '{}'", names[k], job.name));
    }
    fin = store_.finish(job.id, JobOutcome::ended(JobState::kFailed, m));
  }
  if (!fin.ok()) spdlog::error("job {}: recording the outcome: {}", job.id, fin.to_string());
  if (auto j = store_.get(job.id); j.ok()) {
    spdlog::info("job {}: {}{}", job.id, job_state_name(j->state), j->error.empty() ? "" : " (" + j->error + ")");
    if (is_terminal(j->state)) metrics_.job_finished(job_state_name(j->state));
    hub_.publish(*j);
  }
}

}  // namespace sscreg::server
