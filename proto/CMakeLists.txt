# sscreg_proto: the generated messages and gRPC stubs of proto/sscreg/v1.
add_library(sscreg_proto STATIC sscreg/v1/registration.proto)
target_link_libraries(sscreg_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
set(SSCREG_PROTO_OUT "${CMAKE_CURRENT_BINARY_DIR}/gen")
file(MAKE_DIRECTORY "${SSCREG_PROTO_OUT}")
target_include_directories(sscreg_proto PUBLIC "${SSCREG_PROTO_OUT}")
protobuf_generate(TARGET sscreg_proto LANGUAGE cpp IMPORT_DIRS "${CMAKE_CURRENT_SOURCE_DIR}"
                  PROTOC_OUT_DIR "${SSCREG_PROTO_OUT}")
protobuf_generate(TARGET sscreg_proto LANGUAGE grpc IMPORT_DIRS "${CMAKE_CURRENT_SOURCE_DIR}"
                  PROTOC_OUT_DIR "${SSCREG_PROTO_OUT}"
                  GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
                  PLUGIN "protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>")
# Generated code is not ours to warn about.
target_compile_options(sscreg_proto PRIVATE -w)
