find_package(GTest REQUIRED)
include(GoogleTest)

# Real scans live beside the repository (../shared/data/real); override with -DSSCREG_REAL_DATA_DIR.
set(SSCREG_REAL_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data/real" CACHE PATH "Real test scans")

add_library(sscreg_test_support STATIC support/test_support.cpp support/sim_fragment.cpp support/postgres.cpp)
target_include_directories(sscreg_test_support PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sscreg_test_support PUBLIC sscreg_core GTest::gtest GTest::gmock)
target_compile_definitions(sscreg_test_support PUBLIC
  SSCREG_REAL_DATA_DIR="${SSCREG_REAL_DATA_DIR}"
  SSCREG_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
  SSCREG_FUZZ_CORPUS_DIR="${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus")

# One gtest binary per core room: sscreg_add_test(room file...)
function(sscreg_add_test room)
  add_executable(test_${room} ${ARGN})
  target_link_libraries(test_${room} PRIVATE sscreg_test_support GTest::gtest_main TBB::tbb)
  gtest_discover_tests(test_${room} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

sscreg_add_test(base unit/base/status_test.cpp unit/base/utf8_test.cpp)
sscreg_add_test(cloud unit/cloud/cloud_test.cpp)
sscreg_add_test(io
  unit/io/las_test.cpp
  unit/io/real_data_test.cpp
  unit/io/crs_test.cpp
  unit/io/formats_test.cpp
  unit/io/bad_input_test.cpp
  unit/io/trajectory_test.cpp
  fuzz/las_fuzz_target.cpp
  unit/io/fuzz_replay_test.cpp
  unit/io/laz_test.cpp
  fuzz/laz_fuzz_target.cpp)
sscreg_add_test(preprocess unit/preprocess/voxel_grid_test.cpp unit/preprocess/static_filter_test.cpp unit/preprocess/outliers_test.cpp)
sscreg_add_test(coarse unit/coarse/coarse_test.cpp)
sscreg_add_test(drift unit/drift/correction_test.cpp)
sscreg_add_test(fine unit/fine/gicp_test.cpp unit/fine/kdtree_test.cpp unit/fine/planar_voxels_test.cpp unit/fine/poles_test.cpp unit/fine/pv_gicp_test.cpp)
sscreg_add_test(fragment unit/fragment/ssc_test.cpp unit/fragment/fragmenter_test.cpp)
sscreg_add_test(quality unit/quality/m3c2_test.cpp)
sscreg_add_test(sim unit/sim/sim_test.cpp)
sscreg_add_test(reference unit/reference/tiles_test.cpp)
sscreg_add_test(pipeline unit/pipeline/config_test.cpp unit/pipeline/initial_pose_test.cpp unit/pipeline/stop_refit_test.cpp
  unit/pipeline/input_checks_test.cpp unit/pipeline/stand_in_test.cpp unit/pipeline/outcome_test.cpp)

# End to end: the binaries as users run them.
sscreg_add_test(e2e e2e/cli_test.cpp e2e/register_test.cpp e2e/align_test.cpp e2e/daemon_test.cpp)
target_link_libraries(test_e2e PRIVATE sscreg_client)
target_compile_definitions(test_e2e PRIVATE SSCREG_CLI="$<TARGET_FILE:sscreg>" SSCREGD="$<TARGET_FILE:sscregd>")
add_dependencies(test_e2e sscreg sscregd)

# The daemon in-process on loopback, through the real client code.
sscreg_add_test(integration integration/server_test.cpp)
sscreg_add_test(postgres integration/pg_test.cpp)
target_link_libraries(test_postgres PRIVATE sscreg_server sscreg_client PkgConfig::PQXX)
target_compile_definitions(test_postgres PRIVATE SSCREGD="$<TARGET_FILE:sscregd>")
add_dependencies(test_postgres sscregd)
sscreg_add_test(deploy deploy/deploy_test.cpp)
target_link_libraries(test_deploy PRIVATE sscreg_server yaml-cpp)
target_compile_definitions(test_deploy PRIVATE SSCREG_SOURCE_DIR="${PROJECT_SOURCE_DIR}" SSCREGD="$<TARGET_FILE:sscregd>")
add_dependencies(test_deploy sscregd)
target_link_libraries(test_integration PRIVATE sscreg_server sscreg_client SQLite::SQLite3)
target_compile_definitions(test_integration PRIVATE SSCREG_CLI="$<TARGET_FILE:sscreg>"
  SSCREG_PY_CLIENT="${PROJECT_SOURCE_DIR}/client/python/sscreg_client.py" SSCREG_PY_STUBS="${SSCREG_PYTHON_GEN}")
add_dependencies(test_integration sscreg)
if(TARGET sscreg_python_stubs)
  add_dependencies(test_integration sscreg_python_stubs)
endif()

# libFuzzer targets (clang): cmake -DSSCREG_BUILD_FUZZ=ON -DCMAKE_CXX_COMPILER=clang++; see tests/fuzz/README.md.
if(SSCREG_BUILD_FUZZ)
  add_executable(fuzz_las fuzz/las_fuzz_target.cpp fuzz/fuzz_main.cpp)
  target_compile_options(fuzz_las PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(fuzz_las PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(fuzz_las PRIVATE sscreg_core)
  add_executable(fuzz_laz fuzz/laz_fuzz_target.cpp fuzz/fuzz_main.cpp)
  target_compile_definitions(fuzz_laz PRIVATE SSCREG_FUZZ_LAZ_CODEC)
  target_compile_options(fuzz_laz PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(fuzz_laz PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(fuzz_laz PRIVATE sscreg_core)
endif()

# Benchmarks (not tests): tests/bench/*.sh run them.
add_executable(bench_service bench/service_bench.cpp)
target_link_libraries(bench_service PRIVATE sscreg_client CLI11::CLI11)
add_executable(bench_reference bench/reference_bench.cpp)
target_link_libraries(bench_reference PRIVATE sscreg_core)
add_executable(bench_laz bench/laz_bench.cpp)
target_link_libraries(bench_laz PRIVATE sscreg_core TBB::tbb)
add_executable(bench_identity_quality bench/identity_quality.cpp)
target_link_libraries(bench_identity_quality PRIVATE sscreg_core)
add_executable(bench_outliers bench/outliers_bench.cpp)
target_link_libraries(bench_outliers PRIVATE sscreg_core)
add_executable(bench_static_filter bench/static_filter_bench.cpp)
target_link_libraries(bench_static_filter PRIVATE sscreg_core)
add_executable(bench_kdtree bench/kdtree_bench.cpp)
target_link_libraries(bench_kdtree PRIVATE sscreg_core TBB::tbb)
add_executable(bench_excess_diagnosis bench/excess_diagnosis.cpp)
target_link_libraries(bench_excess_diagnosis PRIVATE sscreg_core)

# The GICP peer benchmark needs PCL (libpcl-dev), which the build does not otherwise use:
# built only when PCL is installed (tests/bench/gicp_peers.sh installs it).
# Open3D's GICP beside it, when libopen3d-dev is installed (tests/bench/gicp_peers.sh).
find_package(Open3D QUIET)
if(Open3D_FOUND)
  add_executable(bench_gicp_open3d bench/gicp_open3d.cpp)
  target_link_libraries(bench_gicp_open3d PRIVATE sscreg_test_support Open3D::Open3D)
endif()
find_package(PCL 1.13 QUIET COMPONENTS common registration kdtree search features)
if(PCL_FOUND)
  add_executable(bench_gicp_peers bench/gicp_peers.cpp)
  target_include_directories(bench_gicp_peers SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
  # GCC 12 warns (-Warray-bounds, a false positive on Eigen's SSE load of a Vector3f) in PCL
  # 1.13's transformation_estimation_svd.hpp once inlined here; not our code to fix.
  target_compile_options(bench_gicp_peers PRIVATE -Wno-array-bounds)
  target_link_libraries(bench_gicp_peers PRIVATE sscreg_test_support ${PCL_LIBRARIES} TBB::tbb)
endif()
