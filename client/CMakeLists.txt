# sscreg_client: the gRPC client (CLI remote verbs, integration tests).
add_library(sscreg_client STATIC grpc_client.cpp)
target_include_directories(sscreg_client PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sscreg_client PUBLIC sscreg_core sscreg_proto gRPC::grpc++ PRIVATE OpenSSL::Crypto)

add_executable(sscreg main.cpp commands/info.cpp commands/convert.cpp commands/simulate.cpp commands/register.cpp
               commands/align.cpp commands/remote.cpp)
target_link_libraries(sscreg PRIVATE sscreg_core sscreg_client CLI11::CLI11 spdlog::spdlog TBB::tbb)
