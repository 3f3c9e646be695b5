# What both servers share: building and running a grpc::Server (health,
# reflection, port file, graceful SIGTERM) and the client channel settings.
add_library(motionsearch_rpc STATIC serve.cc admission.cc)
target_include_directories(motionsearch_rpc PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(motionsearch_rpc PUBLIC motionsearch_common motionsearch_args gRPC::grpc++ gRPC::grpc++_reflection)

ms_add_test(serve_test serve_test.cc)
if(TARGET serve_test)
  target_link_libraries(serve_test PRIVATE motionsearch_rpc)
endif()

ms_add_test(admission_test admission_test.cc)
if(TARGET admission_test)
  target_link_libraries(admission_test PRIVATE motionsearch_rpc)
endif()
