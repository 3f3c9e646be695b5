# What both servers share: building and running a grpc::Server (health,
# reflection, port file, graceful SIGTERM); raw calls and a worker pool
# (raw_calls.h); an in-flight memory budget (admission.h); TLS and call checks (tls.h, auth.h); the client channel
# settings; Prometheus metrics (metrics.h, with Debian's prometheus-cpp
# behind it) and JSON log lines (log.h).
find_package(prometheus-cpp CONFIG REQUIRED)
find_package(OpenSSL REQUIRED)  # to check certificate and key files at start (tls.cc)
add_library(motionsearch_rpc STATIC serve.cc server_main.cc client.cc raw_calls.cc admission.cc tls.cc auth.cc metrics.cc log.cc)
target_include_directories(motionsearch_rpc PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(motionsearch_rpc PUBLIC motionsearch_core motionsearch_flags gRPC::grpc++ gRPC::grpc++_reflection
  absl::synchronization absl::time)
# PRIVATE: no header of ours includes prometheus-cpp's (protobuf: the services' method names, from
# their descriptors).
target_link_libraries(motionsearch_rpc PRIVATE motionsearch_proto prometheus-cpp::core prometheus-cpp::pull protobuf::libprotobuf
  OpenSSL::Crypto)

ms_add_test(serve_test serve_test.cc)
if(TARGET serve_test)
  target_link_libraries(serve_test PRIVATE motionsearch_rpc motionsearch_proto)
endif()
ms_add_test(auth_test auth_test.cc)
if(TARGET auth_test)
  target_link_libraries(auth_test PRIVATE motionsearch_rpc)
  target_compile_definitions(auth_test PRIVATE MS_GEN_CERTS_SCRIPT="${PROJECT_SOURCE_DIR}/deploy/gen-certs.sh")
endif()

ms_add_test(log_test log_test.cc)
if(TARGET log_test)
  target_link_libraries(log_test PRIVATE motionsearch_rpc nlohmann_json::nlohmann_json)
endif()

# Scraping /metrics in tests: an HTTP GET on loopback and the text format's samples.
add_library(ms_metrics_testing STATIC metrics_testing.cc)
target_include_directories(ms_metrics_testing PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(ms_metrics_testing PUBLIC absl::status absl::statusor absl::strings)

# A real server with metrics on loopback, scraped over HTTP; services from the
# wire protocol stand in for the real ones (sync and callback API).
ms_add_test(metrics_test metrics_test.cc)
if(TARGET metrics_test)
  target_link_libraries(metrics_test PRIVATE motionsearch_rpc motionsearch_proto ms_metrics_testing)
endif()

ms_add_test(raw_calls_test raw_calls_test.cc)
if(TARGET raw_calls_test)
  target_link_libraries(raw_calls_test PRIVATE motionsearch_rpc motionsearch_proto)
endif()

ms_add_test(admission_test admission_test.cc)
if(TARGET admission_test)
  target_link_libraries(admission_test PRIVATE motionsearch_rpc)
endif()
