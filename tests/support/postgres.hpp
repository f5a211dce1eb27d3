#pragma once
/// \file A private PostgreSQL for tests: initdb in a temporary directory, listening on
/// 127.0.0.1 on a free port, trust authentication, stopped (and removed) at the end.
/// As root (CI) the server runs as the `postgres` user (initdb refuses root).

#include <string>

#include "tests/support/test_support.hpp"

namespace sscreg::test {

class TestPostgres {
 public:
  /// Starts the server; ok() says whether it came up (error() says why not).
  TestPostgres();
  ~TestPostgres();
  TestPostgres(const TestPostgres&) = delete;
  TestPostgres& operator=(const TestPostgres&) = delete;

  bool ok() const { return ok_; }
  const std::string& error() const { return error_; }
  /// libpq URL of the `postgres` database.
  std::string url() const;
  int port() const { return port_; }
  /// Stops (fast) and starts it again on the same port and data (a database restart).
  bool stop();
  bool start();

 private:
  std::string run(const std::string& cmd) const;  ///< "" on success, else the output
  TempDir tmp_;
  std::string bin_, data_, log_, as_user_;
  int port_ = 0;
  bool ok_ = false, running_ = false;
  std::string error_;
};

}  // namespace sscreg::test
