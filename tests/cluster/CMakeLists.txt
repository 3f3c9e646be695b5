# The cluster end to end: real motionsearch-shard and motionsearch-coordinator
# processes on loopback, compared with the embedded engine on the same index.

# The standard health service's messages, for a client that checks it.
find_path(MS_GRPC_PROTO_DIR grpc/health/v1/health.proto PATHS /usr/share/grpc-proto REQUIRED)
add_library(ms_health_proto STATIC ${MS_GRPC_PROTO_DIR}/grpc/health/v1/health.proto)
set(_ms_health_out ${CMAKE_CURRENT_BINARY_DIR}/grpc/health/v1)
file(MAKE_DIRECTORY ${_ms_health_out})
protobuf_generate(TARGET ms_health_proto LANGUAGE cpp APPEND_PATH PROTOC_OUT_DIR ${_ms_health_out})
protobuf_generate(TARGET ms_health_proto LANGUAGE grpc APPEND_PATH PROTOC_OUT_DIR ${_ms_health_out}
  GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
  PLUGIN "protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>")
target_include_directories(ms_health_proto PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(ms_health_proto PUBLIC gRPC::grpc++ protobuf::libprotobuf)

ms_add_test(rpc_cluster_test rpc_cluster_test.cc)
if(TARGET rpc_cluster_test)
  target_link_libraries(rpc_cluster_test PRIVATE motionsearch_proto motionsearch_rpc ms_local_cluster ms_synth ms_health_proto)
  target_compile_definitions(rpc_cluster_test PRIVATE
    MS_SHARD_BINARY="$<TARGET_FILE:motionsearch-shard>"
    MS_COORDINATOR_BINARY="$<TARGET_FILE:motionsearch-coordinator>"
    MS_CLI_BINARY="$<TARGET_FILE:motionsearch>")
  add_dependencies(rpc_cluster_test motionsearch-shard motionsearch-coordinator motionsearch)
endif()

# A 1- and a 4-shard cluster of the same takes answer as one embedded shard does, refined (docs/refinement.md).
ms_add_test(shard_count_cluster_test shard_count_cluster_test.cc)
if(TARGET shard_count_cluster_test)
  target_link_libraries(shard_count_cluster_test PRIVATE motionsearch_proto motionsearch_rpc ms_local_cluster ms_synth)
  target_compile_definitions(shard_count_cluster_test PRIVATE
    MS_SHARD_BINARY="$<TARGET_FILE:motionsearch-shard>"
    MS_COORDINATOR_BINARY="$<TARGET_FILE:motionsearch-coordinator>")
  add_dependencies(shard_count_cluster_test motionsearch-shard motionsearch-coordinator)
endif()

# /metrics of both servers (--metrics-listen), scraped over HTTP.
ms_add_test(metrics_cluster_test metrics_test.cc)
if(TARGET metrics_cluster_test)
  target_link_libraries(metrics_cluster_test PRIVATE motionsearch_proto motionsearch_rpc ms_local_cluster ms_synth
    ms_metrics_testing)
  target_compile_definitions(metrics_cluster_test PRIVATE
    MS_SHARD_BINARY="$<TARGET_FILE:motionsearch-shard>"
    MS_COORDINATOR_BINARY="$<TARGET_FILE:motionsearch-coordinator>")
  add_dependencies(metrics_cluster_test motionsearch-shard motionsearch-coordinator)
endif()

# The soak test: clients mixing every query form and bad inputs against a
# cluster whose shards are killed, stopped and restarted at random.
ms_add_test(soak_test soak_test.cc)
if(TARGET soak_test)
  target_link_libraries(soak_test PRIVATE motionsearch_proto motionsearch_rpc ms_local_cluster ms_synth)
  target_compile_definitions(soak_test PRIVATE
    MS_SHARD_BINARY="$<TARGET_FILE:motionsearch-shard>"
    MS_COORDINATOR_BINARY="$<TARGET_FILE:motionsearch-coordinator>")
  add_dependencies(soak_test motionsearch-shard motionsearch-coordinator)
endif()

# TLS, mutual TLS, tokens and the rest of docs/security.md, against real processes.
ms_add_test(tls_test tls_test.cc)
if(TARGET tls_test)
  target_link_libraries(tls_test PRIVATE motionsearch_proto motionsearch_rpc ms_local_cluster ms_synth ms_health_proto)
  target_compile_definitions(tls_test PRIVATE
    MS_SHARD_BINARY="$<TARGET_FILE:motionsearch-shard>"
    MS_COORDINATOR_BINARY="$<TARGET_FILE:motionsearch-coordinator>"
    MS_CLI_BINARY="$<TARGET_FILE:motionsearch>"
    MS_GEN_CERTS_SCRIPT="${PROJECT_SOURCE_DIR}/deploy/gen-certs.sh")
  add_dependencies(tls_test motionsearch-shard motionsearch-coordinator motionsearch)
endif()

# Budgets, hedging, membership, undecodable requests, cancellation (docs/cluster.md).
ms_add_test(resilience_test resilience_test.cc)
if(TARGET resilience_test)
  target_link_libraries(resilience_test PRIVATE motionsearch_proto motionsearch_rpc ms_local_cluster ms_synth)
  target_compile_definitions(resilience_test PRIVATE
    MS_SHARD_BINARY="$<TARGET_FILE:motionsearch-shard>"
    MS_COORDINATOR_BINARY="$<TARGET_FILE:motionsearch-coordinator>")
  add_dependencies(resilience_test motionsearch-shard motionsearch-coordinator)
endif()

# Cost before work, admission, cancellation, transport limits (docs/limits.md).
ms_add_test(limits_cluster_test limits_cluster_test.cc)
if(TARGET limits_cluster_test)
  target_link_libraries(limits_cluster_test PRIVATE motionsearch_proto motionsearch_rpc ms_local_cluster ms_synth)
  target_compile_definitions(limits_cluster_test PRIVATE
    MS_SHARD_BINARY="$<TARGET_FILE:motionsearch-shard>"
    MS_COORDINATOR_BINARY="$<TARGET_FILE:motionsearch-coordinator>"
    MS_UNFINISHED_STREAMS_SCRIPT="${PROJECT_SOURCE_DIR}/tests/limits/unfinished_streams.py")
  add_dependencies(limits_cluster_test motionsearch-shard motionsearch-coordinator)
endif()

# ExportMotion against real processes, compared with `motionsearch export --index` (docs/export.md).
ms_add_test(export_cluster_test export_cluster_test.cc)
if(TARGET export_cluster_test)
  target_link_libraries(export_cluster_test PRIVATE motionsearch_proto motionsearch_rpc ms_local_cluster ms_synth)
  target_compile_definitions(export_cluster_test PRIVATE
    MS_SHARD_BINARY="$<TARGET_FILE:motionsearch-shard>"
    MS_COORDINATOR_BINARY="$<TARGET_FILE:motionsearch-coordinator>"
    MS_CLI_BINARY="$<TARGET_FILE:motionsearch>")
  add_dependencies(export_cluster_test motionsearch-shard motionsearch-coordinator motionsearch)
endif()

# Metadata and filters through the cluster: query --where, list and info answer as embedded.
ms_add_test(metadata_cluster_test metadata_cluster_test.cc)
if(TARGET metadata_cluster_test)
  target_link_libraries(metadata_cluster_test PRIVATE motionsearch_proto motionsearch_rpc ms_local_cluster ms_synth)
  target_compile_definitions(metadata_cluster_test PRIVATE
    MS_SHARD_BINARY="$<TARGET_FILE:motionsearch-shard>"
    MS_COORDINATOR_BINARY="$<TARGET_FILE:motionsearch-coordinator>"
    MS_CLI_BINARY="$<TARGET_FILE:motionsearch>")
  add_dependencies(metadata_cluster_test motionsearch-shard motionsearch-coordinator motionsearch)
endif()

# AddMotions and RemoveMotions through a writer coordinator, shards refreshing
# to new generations, 2 replicas per shard under a stream of adds (docs/repository.md).
ms_add_test(ingest_cluster_test ingest_cluster_test.cc)
if(TARGET ingest_cluster_test)
  target_link_libraries(ingest_cluster_test PRIVATE motionsearch_proto motionsearch_rpc ms_local_cluster ms_synth)
  target_compile_definitions(ingest_cluster_test PRIVATE
    MS_SHARD_BINARY="$<TARGET_FILE:motionsearch-shard>"
    MS_COORDINATOR_BINARY="$<TARGET_FILE:motionsearch-coordinator>"
    MS_CLI_BINARY="$<TARGET_FILE:motionsearch>")
  add_dependencies(ingest_cluster_test motionsearch-shard motionsearch-coordinator motionsearch)
endif()
