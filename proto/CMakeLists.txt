# The wire protocol (motionsearch/v1/motionsearch.proto): generated protobuf
# and gRPC code, plus the engine <-> wire conversions (wire.h). Generated
# headers land in <build>/proto/motionsearch/v1/, included as
# "motionsearch/v1/motionsearch.pb.h".
add_library(motionsearch_proto STATIC motionsearch/v1/motionsearch.proto wire.cc)
set(_ms_proto_out ${CMAKE_CURRENT_BINARY_DIR}/motionsearch/v1)
file(MAKE_DIRECTORY ${_ms_proto_out})
protobuf_generate(TARGET motionsearch_proto LANGUAGE cpp APPEND_PATH PROTOC_OUT_DIR ${_ms_proto_out})
protobuf_generate(TARGET motionsearch_proto LANGUAGE grpc APPEND_PATH PROTOC_OUT_DIR ${_ms_proto_out}
  GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
  PLUGIN "protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>")
target_include_directories(motionsearch_proto PUBLIC ${CMAKE_CURRENT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
target_link_libraries(motionsearch_proto PUBLIC motionsearch_search gRPC::grpc++ protobuf::libprotobuf)

ms_add_test(wire_test wire_test.cc)
if(TARGET wire_test)
  target_link_libraries(wire_test PRIVATE motionsearch_proto)
endif()
