#include "server/log/logging.hpp"

#include <chrono>
#include <ctime>

#include <spdlog/formatter.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

namespace sscreg::server {

namespace {

thread_local std::string t_job;

void append_escaped(spdlog::memory_buf_t& out, spdlog::string_view_t s) {
  for (char c : s) {
    switch (c) {
      case '"': out.append(std::string_view("\\\"")); break;
      case '\\': out.append(std::string_view("\\\\")); break;
      case '\n': out.append(std::string_view("\\n")); break;
      case '\r': out.append(std::string_view("\\r")); break;
      case '\t': out.append(std::string_view("\\t")); break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          const std::string u = fmt::format("\\u{:04x}", static_cast<int>(c));
          out.append(std::string_view(u));
        } else {
          out.push_back(c);
        }
    }
  }
}

class JsonFormatter final : public spdlog::formatter {
 public:
  void format(const spdlog::details::log_msg& msg, spdlog::memory_buf_t& dest) override {
    const auto t = std::chrono::system_clock::to_time_t(msg.time);
    const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(msg.time.time_since_epoch()).count() % 1000;
    std::tm tm{};
    gmtime_r(&t, &tm);
    char ts[32];
    std::strftime(ts, sizeof ts, "%Y-%m-%dT%H:%M:%S", &tm);
    const std::string head = fmt::format(R"({{"time":"{}.{:03d}Z","level":"{}","thread":{},"job":")", ts, static_cast<int>(ms),
                                         spdlog::level::to_string_view(msg.level), msg.thread_id);
    dest.append(std::string_view(head));
    append_escaped(dest, t_job);
    dest.append(std::string_view(R"(","msg":")"));
    append_escaped(dest, msg.payload);
    dest.append(std::string_view("\"}\n"));
  }
  std::unique_ptr<spdlog::formatter> clone() const override { return std::make_unique<JsonFormatter>(); }
};

}  // namespace

Status configure_logging(const std::string& format) {
  if (format != "text" && format != "json") return invalid_argument("log format must be 'text' or 'json', got '{}'", format);
  auto logger = spdlog::stderr_color_mt("sscregd");
  if (format == "json") logger->set_formatter(std::make_unique<JsonFormatter>());
  spdlog::set_default_logger(logger);
  return {};
}

LogJobScope::LogJobScope(const std::string& job_id) : previous_(t_job) { t_job = job_id; }
LogJobScope::~LogJobScope() { t_job = previous_; }
const std::string& log_job_id() { return t_job; }

}  // namespace sscreg::server
