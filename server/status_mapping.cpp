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

std::string name_for_client(std::string message, const std::string& path, const std::string& as) {
  if (path.empty()) return message;
  for (std::size_t p = message.find(path); p != std::string::npos; p = message.find(path, p + as.size()))
    message.replace(p, path.size(), as);
  return message;
}

}  // namespace sscreg::server
