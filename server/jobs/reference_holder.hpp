#pragma once
/// \file The reference the daemon serves: built once off to the side and swapped in; a job
/// takes a handle (shared_ptr) and keeps it to its end, so a swap never disturbs it.

#include <condition_variable>
#include <memory>
#include <mutex>
#include <stop_token>
#include <string>

#include "core/reference/reference_index.hpp"

namespace sscreg::server {

/// Threading: all methods from any thread.
class ReferenceHolder {
 public:
  using Handle = std::shared_ptr<const reference::ReferenceIndex>;
  void set(Handle h) {
    {
      std::lock_guard lock(mu_);
      current_ = std::move(h);
      error_.clear();
    }
    cv_.notify_all();
  }
  void set_error(std::string e) {
    std::lock_guard lock(mu_);
    error_ = std::move(e);
  }
  Handle get() const {
    std::lock_guard lock(mu_);
    return current_;
  }
  std::string error() const {
    std::lock_guard lock(mu_);
    return error_;
  }
  /// Waits until a reference is loaded or `stop` is requested (then null).
  Handle wait(std::stop_token stop) {
    std::unique_lock lock(mu_);
    std::condition_variable_any& cv = cv_;
    cv.wait(lock, stop, [&] { return current_ != nullptr; });
    return current_;
  }

 private:
  mutable std::mutex mu_;
  std::condition_variable_any cv_;
  Handle current_;
  std::string error_;
};

}  // namespace sscreg::server
