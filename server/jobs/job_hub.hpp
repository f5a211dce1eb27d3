#pragma once
/// \file Fan-out of job updates to watchers (WatchJob streams): the scheduler publishes a
/// record after each persisted change; subscribers get it on the publishing thread and must
/// not block.

#include <algorithm>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "server/jobs/job_store.hpp"

namespace sscreg::server {

/// Threading: all methods from any thread. unsubscribe() waits for a callback in progress.
class JobHub {
 public:
  using Callback = std::function<void(const JobRecord&)>;
  std::uint64_t subscribe(const std::string& job_id, Callback cb) {
    std::lock_guard lock(mu_);
    const std::uint64_t token = ++next_;
    subs_[token] = {job_id, std::move(cb)};
    return token;
  }
  void unsubscribe(std::uint64_t token) {
    std::lock_guard lock(mu_);
    subs_.erase(token);
  }
  void publish(const JobRecord& j) {
    std::lock_guard lock(mu_);
    for (auto& [t, s] : subs_)
      if (s.first == j.id) s.second(j);
  }
  /// The ids watched now (each once).
  std::vector<std::string> watched() {
    std::lock_guard lock(mu_);
    std::vector<std::string> ids;
    for (const auto& [t, s] : subs_)
      if (ids.empty() || ids.back() != s.first) ids.push_back(s.first);
    std::sort(ids.begin(), ids.end());
    ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
    return ids;
  }

 private:
  std::mutex mu_;
  std::uint64_t next_ = 0;
  std::map<std::uint64_t, std::pair<std::string, Callback>> subs_;
};

}  // namespace sscreg::server
