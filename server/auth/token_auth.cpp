#include "server/auth/token_auth.hpp"

#include <fstream>
#include <sstream>

#include "server/blob/dir_blob_store.hpp"

namespace sscreg::server {

const char* role_name(Role r) {
  switch (r) {
    case Role::kSubmitter: return "submitter";
    case Role::kViewer: return "viewer";
    case Role::kAdmin: return "admin";
  }
  return "unknown";
}

Result<std::shared_ptr<const TokenAuth>> TokenAuth::load(const std::string& path) {
  std::ifstream in(path);
  if (!in) return not_found("{}: cannot read the tokens file", path);
  auto ap = std::make_shared<TokenAuth>();
  TokenAuth& a = *ap;
  a.enabled_ = true;
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (const auto h = line.find('#'); h != std::string::npos) line.resize(h);
    std::istringstream ls(line);
    std::string tenant, role, hash, extra;
    if (!(ls >> tenant)) continue;
    if (!(ls >> role >> hash) || (ls >> extra))
      return invalid_argument("{}:{}: expected '<tenant> <role> <sha256-hex>'", path, n);
    Caller c{tenant};
    if (role == "submitter") c.role = Role::kSubmitter;
    else if (role == "viewer") c.role = Role::kViewer;
    else if (role == "admin") c.role = Role::kAdmin;
    else return invalid_argument("{}:{}: role '{}' is not one of submitter, viewer, admin", path, n, role);
    if (hash.size() != 64 || hash.find_first_not_of("0123456789abcdef") != std::string::npos)
      return invalid_argument("{}:{}: the third field must be the token's SHA-256 as 64 lower-case hex digits "
                              "(sscregd --hash-token TOKEN prints it)", path, n);
    a.by_hash_[hash] = c;
  }
  if (a.by_hash_.empty()) return invalid_argument("{}: no tokens", path);
  return std::shared_ptr<const TokenAuth>(std::move(ap));
}

Result<Caller> TokenAuth::authenticate(const std::optional<std::string>& authorization) const {
  if (!enabled_) return Caller{"local", Role::kAdmin};
  if (!authorization) return make_status(Code::kUnauthenticated, "missing 'authorization: Bearer <token>' metadata");
  const std::string& v = *authorization;
  if (v.rfind("Bearer ", 0) != 0) return make_status(Code::kUnauthenticated, "authorization metadata must be 'Bearer <token>'");
  const auto it = by_hash_.find(Sha256::of(v.substr(7)));
  if (it == by_hash_.end()) return make_status(Code::kUnauthenticated, "unknown token");
  return it->second;
}

}  // namespace sscreg::server
