#include "tests/support/postgres.hpp"

#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>

namespace sscreg::test {

namespace {
int free_port() {
  const int s = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  socklen_t len = sizeof a;
  int port = 0;
  if (::bind(s, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 && ::getsockname(s, reinterpret_cast<sockaddr*>(&a), &len) == 0)
    port = ntohs(a.sin_port);
  ::close(s);
  return port;
}

std::string fmt_attempt(int attempt, int port) {
  return "\n(attempt " + std::to_string(attempt + 1) + ", port " + std::to_string(port) + "; the server's log:)\n";
}

std::string find_bin() {
  for (const char* v : {"17", "16", "15", "14", "13"}) {
    const std::string dir = std::string("/usr/lib/postgresql/") + v + "/bin";
    if (std::filesystem::exists(dir + "/initdb")) return dir;
  }
  return "";
}
}  // namespace

TestPostgres::TestPostgres() {
  bin_ = find_bin();
  if (bin_.empty()) {
    error_ = "PostgreSQL server binaries not found under /usr/lib/postgresql (scripts/setup.sh installs postgresql)";
    return;
  }
  data_ = tmp_.path("pgdata");
  log_ = tmp_.path("postgres.log");
  if (::geteuid() == 0) {
    as_user_ = "runuser -u postgres -- ";
    // The postgres user must own the data directory and reach it.
    std::filesystem::permissions(tmp_.dir(), std::filesystem::perms::all, std::filesystem::perm_options::add);
    std::filesystem::permissions(std::filesystem::temp_directory_path(), std::filesystem::perms::others_exec,
                                 std::filesystem::perm_options::add);
    std::ofstream(log_).close();
    std::system(("chown postgres " + log_ + " " + tmp_.dir().string()).c_str());
  }
  if (const std::string e = run(bin_ + "/initdb -D " + data_ + " -A trust -U postgres --no-sync -E UTF8"); !e.empty()) {
    error_ = "initdb failed: " + e;
    return;
  }
  // The free port is only free until someone binds it: tests start servers side by side (ctest
  // -j), so a start that fails is tried again on another port, and the error keeps the log.
  for (int attempt = 0; attempt < 3 && !ok_; ++attempt) {
    port_ = free_port();
    ok_ = start();
    if (!ok_) {
      std::ifstream f(log_);
      const std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
      error_ += fmt_attempt(attempt, port_) + text.substr(text.size() > 2000 ? text.size() - 2000 : 0);
    }
  }
  if (ok_) error_.clear();
}

TestPostgres::~TestPostgres() {
  if (running_) stop();
  if (!as_user_.empty()) std::system(("chown -R root " + tmp_.dir().string() + " 2>/dev/null").c_str());
}

std::string TestPostgres::url() const { return "postgresql://postgres@127.0.0.1:" + std::to_string(port_) + "/postgres"; }

std::string TestPostgres::run(const std::string& cmd) const {
  const std::string out = tmp_.path("cmd.out");
  const std::string full = as_user_ + cmd + " >" + out + " 2>&1";
  const int rc = std::system(full.c_str());
  if (rc == 0) return "";
  std::ifstream f(out);
  std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  return text.empty() ? "exit " + std::to_string(rc) : text;
}

bool TestPostgres::start() {
  const std::string opts = "-p " + std::to_string(port_) + " -k " + tmp_.dir().string() +
                           " -c listen_addresses=127.0.0.1 -c fsync=off -c max_connections=50";
  if (const std::string e = run(bin_ + "/pg_ctl -D " + data_ + " -l " + log_ + " -w -t 60 -o '" + opts + "' start"); !e.empty()) {
    error_ = "pg_ctl start failed: " + e;
    return false;
  }
  running_ = true;
  return true;
}

bool TestPostgres::stop() {
  running_ = false;
  return run(bin_ + "/pg_ctl -D " + data_ + " -w -t 60 -m fast stop").empty();
}

}  // namespace sscreg::test
