# sscreg_proto: the generated messages and gRPC stubs of proto/sscreg/v1, plus the standard
# grpc.health.v1 proto (Debian's grpc-proto) for clients and tests that check health.
set(SSCREG_GRPC_PROTO_DIR "/usr/share/grpc-proto" CACHE PATH "grpc-proto's .proto files (health)")
set(SSCREG_PROTO_OUT "${CMAKE_CURRENT_BINARY_DIR}/gen")
file(MAKE_DIRECTORY "${SSCREG_PROTO_OUT}")
# health.proto lives outside the source tree, where protobuf_generate cannot place its
# outputs: protoc directly.
set(_health "${SSCREG_PROTO_OUT}/grpc/health/v1/health")
add_custom_command(
  OUTPUT "${_health}.pb.cc" "${_health}.pb.h" "${_health}.grpc.pb.cc" "${_health}.grpc.pb.h"
  COMMAND protobuf::protoc -I "${SSCREG_GRPC_PROTO_DIR}" --cpp_out "${SSCREG_PROTO_OUT}" --grpc_out "${SSCREG_PROTO_OUT}"
          --plugin=protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin> grpc/health/v1/health.proto
  DEPENDS "${SSCREG_GRPC_PROTO_DIR}/grpc/health/v1/health.proto"
  COMMENT "C++ stubs of grpc.health.v1")
add_library(sscreg_proto STATIC sscreg/v1/registration.proto "${_health}.pb.cc" "${_health}.grpc.pb.cc")
target_link_libraries(sscreg_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
target_include_directories(sscreg_proto PUBLIC "${SSCREG_PROTO_OUT}")
protobuf_generate(TARGET sscreg_proto LANGUAGE cpp IMPORT_DIRS "${CMAKE_CURRENT_SOURCE_DIR}" PROTOC_OUT_DIR "${SSCREG_PROTO_OUT}")
protobuf_generate(TARGET sscreg_proto LANGUAGE grpc IMPORT_DIRS "${CMAKE_CURRENT_SOURCE_DIR}"
                  PROTOC_OUT_DIR "${SSCREG_PROTO_OUT}"
                  GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
                  PLUGIN "protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>")
# Generated code is not ours to warn about.
target_compile_options(sscreg_proto PRIVATE -w)

# Python stubs for client/python (generated at build time, never committed).
set(SSCREG_PYTHON_GEN "${CMAKE_CURRENT_BINARY_DIR}/python" CACHE INTERNAL "")
find_program(GRPC_PYTHON_PLUGIN grpc_python_plugin)
if(GRPC_PYTHON_PLUGIN)
  add_custom_command(
    OUTPUT "${SSCREG_PYTHON_GEN}/sscreg/v1/registration_pb2.py"
    COMMAND ${CMAKE_COMMAND} -E make_directory "${SSCREG_PYTHON_GEN}"
    COMMAND protobuf::protoc -I "${CMAKE_CURRENT_SOURCE_DIR}"
            --python_out "${SSCREG_PYTHON_GEN}" --grpc_out "${SSCREG_PYTHON_GEN}"
            --plugin=protoc-gen-grpc=${GRPC_PYTHON_PLUGIN}
            sscreg/v1/registration.proto
    DEPENDS sscreg/v1/registration.proto
    COMMENT "Python stubs for client/python")
  add_custom_target(sscreg_python_stubs ALL DEPENDS "${SSCREG_PYTHON_GEN}/sscreg/v1/registration_pb2.py")
endif()
