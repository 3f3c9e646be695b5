# What both servers share: building and running a grpc::Server (health,
# reflection, port file, graceful SIGTERM), TLS and call checks (tls.h,
# auth.h) and the client channel settings.
add_library(motionsearch_rpc STATIC serve.cc tls.cc auth.cc)
target_include_directories(motionsearch_rpc PUBLIC ${PROJECT_SOURCE_DIR})
find_package(OpenSSL REQUIRED)  # to check certificate and key files at start (tls.cc)
target_link_libraries(motionsearch_rpc PUBLIC motionsearch_common motionsearch_args gRPC::grpc++ gRPC::grpc++_reflection
  PRIVATE OpenSSL::Crypto)

ms_add_test(serve_test serve_test.cc)
if(TARGET serve_test)
  target_link_libraries(serve_test PRIVATE motionsearch_rpc motionsearch_proto)
endif()
ms_add_test(auth_test auth_test.cc)
if(TARGET auth_test)
  target_link_libraries(auth_test PRIVATE motionsearch_rpc)
  target_compile_definitions(auth_test PRIVATE MS_GEN_CERTS_SCRIPT="${PROJECT_SOURCE_DIR}/deploy/gen-certs.sh")
endif()
