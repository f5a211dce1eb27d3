cmake_minimum_required(VERSION 3.25)
# C is needed as well: PCL's VTK dependency fails generation with CXX only (BUILD_NOTES.md).
project(sscreg VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_C_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

option(SSCREG_BUILD_TESTS "Build the unit tests" ON)
option(SSCREG_BUILD_FUZZ "Build libFuzzer targets (needs clang)" OFF)
option(SSCREG_SANITIZE "Build with address and undefined-behaviour sanitizers" OFF)

add_compile_options(-Wall -Wextra -Wpedantic)
if(SSCREG_BUILD_FUZZ)
  # Coverage feedback for libFuzzer in every library the target calls.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
if(SSCREG_SANITIZE)
  # Undefined behaviour stops the program (and the fuzzer keeps the input).
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(fmt REQUIRED)
find_package(spdlog REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(OpenSSL REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(prometheus-cpp CONFIG REQUIRED)
find_package(PROJ CONFIG REQUIRED)  # the units of the CRS a LAS file declares (core/io/crs)
# cpp-httplib (the dashboard): Debian ships it compiled, with OpenSSL/zlib/brotli support
# switched on by its pkg-config flags, which every includer must share.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
pkg_check_modules(PQXX REQUIRED IMPORTED_TARGET libpqxx)

add_subdirectory(core)
add_subdirectory(proto)
add_subdirectory(server)
add_subdirectory(client)

if(SSCREG_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
