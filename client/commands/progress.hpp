#pragma once
/// \file A one-line progress display on stderr for long commands; silent unless stderr is
/// a terminal, and redrawn at most five times a second.

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <string>

namespace sscreg::cli {

/// A line of `sscreg register`'s progress: the stage, i/n and, where the stage counts points,
/// how many it has finished and how fast (`seconds` since the stage began).
inline std::string stage_line(const std::string& stage, std::size_t done, std::size_t total, std::size_t points, double seconds) {
  char buf[160];
  if (points > 0 && seconds > 0)
    std::snprintf(buf, sizeof buf, "%-8s %zu/%zu fragments, %.2f M points, %.2f M points/s", stage.c_str(), done, total,
                  static_cast<double>(points) / 1e6, static_cast<double>(points) / seconds / 1e6);
  else if (total > 1)
    std::snprintf(buf, sizeof buf, "%-8s %zu/%zu", stage.c_str(), done, total);
  else
    std::snprintf(buf, sizeof buf, "%-8s", stage.c_str());
  return buf;
}

class ProgressLine {
 public:
  ProgressLine(std::string label, bool enabled) : label_(std::move(label)), enabled_(enabled) {}
  ~ProgressLine() { finish(); }
  ProgressLine(const ProgressLine&) = delete;
  ProgressLine& operator=(const ProgressLine&) = delete;

  /// Points done so far, of `total` (0: unknown).
  void update(std::uint64_t done, std::uint64_t total) {
    if (!enabled_) return;
    const auto now = std::chrono::steady_clock::now();
    if (now - last_ < std::chrono::milliseconds(200) && done != total) return;
    last_ = now;
    const double s = std::chrono::duration<double>(now - start_).count();
    const double rate = s > 0 ? static_cast<double>(done) / s : 0.0;
    if (total > 0)
      std::fprintf(stderr, "\r%s %llu / %llu points (%.0f%%), %.2f M points/s   ", label_.c_str(),
                   static_cast<unsigned long long>(done), static_cast<unsigned long long>(total),
                   100.0 * static_cast<double>(done) / static_cast<double>(total), rate / 1e6);
    else
      std::fprintf(stderr, "\r%s %llu points, %.2f M points/s   ", label_.c_str(), static_cast<unsigned long long>(done), rate / 1e6);
    drawn_ = true;
  }
  void finish() {
    if (drawn_) std::fprintf(stderr, "\n");
    drawn_ = false;
  }

 private:
  std::string label_;
  bool enabled_;
  bool drawn_ = false;
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
  std::chrono::steady_clock::time_point last_{};
};

}  // namespace sscreg::cli
