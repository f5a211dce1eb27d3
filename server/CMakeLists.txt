# sscreg_server: the daemon as a library (the integration tests run it in-process); sscregd.
add_library(sscreg_server STATIC
  auth/token_auth.cpp
  blob/dir_blob_store.cpp
  daemon.cpp
  dashboard/dashboard.cpp
  jobs/job_scheduler.cpp
  jobs/pg_job_store.cpp
  jobs/sqlite_job_store.cpp
  log/logging.cpp
  metrics/metrics.cpp
  options.cpp
  proto_convert.cpp
  registration_service.cpp
  status_mapping.cpp
  stream_reactors.cpp
  upload_reactor.cpp)
target_include_directories(sscreg_server PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sscreg_server
  PUBLIC sscreg_core sscreg_proto gRPC::grpc++ OpenSSL::Crypto
  PRIVATE gRPC::grpc++_reflection prometheus-cpp::pull SQLite::SQLite3 yaml-cpp TBB::tbb spdlog::spdlog Threads::Threads
          PkgConfig::HTTPLIB PkgConfig::PQXX)

add_executable(sscregd main.cpp)
target_link_libraries(sscregd PRIVATE sscreg_server CLI11::CLI11 spdlog::spdlog)
