#pragma once
/// \file The one place a core Status becomes a grpc::Status (messages capped at 1 KiB), and how
/// a core message names a client's files.

#include <string>

#include <grpcpp/support/status.h>

#include "core/base/status.hpp"

namespace sscreg::server {

grpc::Status to_grpc(const Status& s);

/// `message` with every occurrence of our stored `path` (a blob) replaced by `as`, the file as
/// the client knows it (e.g. "upload 'NAME'"); an empty path replaces nothing.
std::string name_for_client(std::string message, const std::string& path, const std::string& as);

}  // namespace sscreg::server
