#pragma once
/// \file The daemon's logs: text (spdlog's default pattern) or JSON lines
/// ({"time", "level", "thread", "job", "msg"}), on stderr. The job id comes from a
/// thread-local set by the scheduler while a worker runs a job, so every line that worker
/// writes carries it.

#include <string>

#include "core/base/status.hpp"

namespace sscreg::server {

/// "text" or "json"; anything else is INVALID_ARGUMENT.
Status configure_logging(const std::string& format);

/// Sets the job id of the calling thread's log lines for its lifetime.
class LogJobScope {
 public:
  explicit LogJobScope(const std::string& job_id);
  ~LogJobScope();
  LogJobScope(const LogJobScope&) = delete;
  LogJobScope& operator=(const LogJobScope&) = delete;

 private:
  std::string previous_;
};

/// The calling thread's job id ("" outside a job).
const std::string& log_job_id();

}  // namespace sscreg::server
