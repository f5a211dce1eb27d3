#pragma once
/// \file The one place a core Status becomes a grpc::Status (messages capped at 1 KiB).

#include <grpcpp/support/status.h>

#include "core/base/status.hpp"

namespace sscreg::server {

grpc::Status to_grpc(const Status& s);

}  // namespace sscreg::server
