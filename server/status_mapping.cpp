#include "server/status_mapping.hpp"

namespace sscreg::server {

grpc::Status to_grpc(const Status& s) {
  if (s.ok()) return grpc::Status::OK;
  constexpr std::size_t kMaxMessage = 1024;
  std::string m = s.message();
  if (m.size() > kMaxMessage) m = m.substr(0, kMaxMessage - 3) + "...";
  // Code follows gRPC's numbering (core/base/status.hpp).
  return grpc::Status(static_cast<grpc::StatusCode>(static_cast<int>(s.code())), m);
}

}  // namespace sscreg::server
