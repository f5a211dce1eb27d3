#pragma once
/// \file Bearer tokens per tenant. The tokens file holds one line per token:
///   <tenant> <role> <sha256-hex of the token>
/// (`#` starts a comment; roles: submitter, viewer, admin). Only hashes are stored; a
/// request's token is hashed and looked up. Without a tokens file every caller is the
/// tenant "local" with the admin role, and the daemon listens on loopback only.

#include <memory>
#include <optional>
#include <string>
#include <unordered_map>

#include "core/base/status.hpp"

namespace sscreg::server {

enum class Role { kSubmitter, kViewer, kAdmin };
const char* role_name(Role r);

struct Caller {
  std::string tenant;
  Role role = Role::kSubmitter;
  /// Sees every tenant's jobs (viewer, admin).
  bool sees_all() const { return role != Role::kSubmitter; }
  bool may_submit() const { return role != Role::kViewer; }
};

/// Threading: immutable after load; lookups from any thread.
class TokenAuth {
 public:
  /// No tokens: everyone is local/admin.
  TokenAuth() = default;
  /// Parses a tokens file; errors name the line.
  static Result<std::shared_ptr<const TokenAuth>> load(const std::string& path);

  bool enabled() const { return enabled_; }
  /// From the `authorization` metadata value ("Bearer <token>"), or empty when absent.
  Result<Caller> authenticate(const std::optional<std::string>& authorization) const;

 private:
  bool enabled_ = false;
  std::unordered_map<std::string, Caller> by_hash_;
};

}  // namespace sscreg::server
