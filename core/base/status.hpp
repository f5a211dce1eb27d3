#pragma once
/// \file Status and Result: how core reports failures as values (DESIGN.md "Errors").

#include <cstdint>
#include <string>
#include <utility>
#include <variant>

#include <fmt/format.h>

namespace sscreg {

/// Failure categories. The numbering follows gRPC's codes so the server maps 1:1.
enum class Code : std::uint8_t {
  kOk = 0,
  kCancelled = 1,
  kUnknown = 2,
  kInvalidArgument = 3,
  kDeadlineExceeded = 4,
  kNotFound = 5,
  kAlreadyExists = 6,
  kPermissionDenied = 7,
  kResourceExhausted = 8,
  kFailedPrecondition = 9,
  kAborted = 10,
  kOutOfRange = 11,
  kUnimplemented = 12,
  kInternal = 13,
  kUnavailable = 14,
  kDataLoss = 15,
  kUnauthenticated = 16,
};

/// Short lower-case name of a code ("invalid_argument").
const char* code_name(Code code);

/// A code plus a message that names the file/field/offset and what was expected.
class [[nodiscard]] Status {
 public:
  Status() = default;
  /// The message is made valid UTF-8 (it may quote bytes of a file: a VLR's name, a CRS string)
  /// so that it passes through JSON, protobuf and gRPC as text.
  Status(Code code, std::string message);

  static Status ok_status() { return {}; }

  bool ok() const { return code_ == Code::kOk; }
  Code code() const { return code_; }
  const std::string& message() const { return message_; }

  /// "invalid_argument: <message>"
  std::string to_string() const;

  /// Returns a copy whose message is prefixed by `context: `.
  Status with_context(const std::string& context) const;

 private:
  Code code_ = Code::kOk;
  std::string message_;
};

template <typename... Args>
Status make_status(Code code, fmt::format_string<Args...> format, Args&&... args) {
  return Status(code, fmt::format(format, std::forward<Args>(args)...));
}
template <typename... Args>
Status invalid_argument(fmt::format_string<Args...> format, Args&&... args) {
  return Status(Code::kInvalidArgument, fmt::format(format, std::forward<Args>(args)...));
}
template <typename... Args>
Status not_found(fmt::format_string<Args...> format, Args&&... args) {
  return Status(Code::kNotFound, fmt::format(format, std::forward<Args>(args)...));
}
template <typename... Args>
Status unimplemented(fmt::format_string<Args...> format, Args&&... args) {
  return Status(Code::kUnimplemented, fmt::format(format, std::forward<Args>(args)...));
}
template <typename... Args>
Status internal_error(fmt::format_string<Args...> format, Args&&... args) {
  return Status(Code::kInternal, fmt::format(format, std::forward<Args>(args)...));
}
template <typename... Args>
Status data_loss(fmt::format_string<Args...> format, Args&&... args) {
  return Status(Code::kDataLoss, fmt::format(format, std::forward<Args>(args)...));
}

/// A value or a failed Status.
template <typename T>
class [[nodiscard]] Result {
 public:
  Result(T value) : v_(std::move(value)) {}  // NOLINT: implicit by design
  Result(Status status) : v_(std::move(status)) {}  // NOLINT: implicit by design

  bool ok() const { return std::holds_alternative<T>(v_); }
  explicit operator bool() const { return ok(); }

  /// The failure; an ok Status when the result holds a value.
  Status status() const { return ok() ? Status() : std::get<Status>(v_); }

  T& value() & { return std::get<T>(v_); }
  const T& value() const& { return std::get<T>(v_); }
  T&& value() && { return std::get<T>(std::move(v_)); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }

 private:
  std::variant<T, Status> v_;
};

}  // namespace sscreg

#define SSCREG_CONCAT_INNER(a, b) a##b
#define SSCREG_CONCAT(a, b) SSCREG_CONCAT_INNER(a, b)

/// Returns the Status of `expr` from the enclosing function when it failed.
#define SSCREG_TRY(expr)                                  \
  do {                                                    \
    ::sscreg::Status sscreg_try_status_ = (expr);         \
    if (!sscreg_try_status_.ok()) return sscreg_try_status_; \
  } while (false)

#define SSCREG_ASSIGN_OR_RETURN_IMPL(tmp, lhs, expr) \
  auto tmp = (expr);                                 \
  if (!tmp.ok()) return tmp.status();                \
  lhs = std::move(tmp).value()

/// `SSCREG_ASSIGN_OR_RETURN(auto x, f());` declares x from f()'s value or returns its Status.
#define SSCREG_ASSIGN_OR_RETURN(lhs, expr) \
  SSCREG_ASSIGN_OR_RETURN_IMPL(SSCREG_CONCAT(sscreg_result_, __LINE__), lhs, expr)
