# motionsearch-coordinator: the public MotionSearch service over the shards.
add_library(motionsearch_coordinator_service STATIC topology.cc topology_watcher.cc replica_stats.cc timer_thread.cc
  shard_calls.cc server_paths.cc request_cost.cc metrics_observer.cc coordinator_service.cc background_merge.cc
  index_library.cc)
target_include_directories(motionsearch_coordinator_service PUBLIC ${PROJECT_SOURCE_DIR})
# Serving only: the search runtime (through the wire protocol), the readers for uploaded query takes and
# the take export (ExportMotion); with --writer, the index writer (AddMotions, RemoveMotions).
target_link_libraries(motionsearch_coordinator_service PUBLIC motionsearch_proto motionsearch_rpc motionsearch_import
  motionsearch_export motionsearch_ingest
  absl::synchronization absl::time)

add_executable(motionsearch-coordinator main.cc)
target_link_libraries(motionsearch-coordinator PRIVATE motionsearch_coordinator_service)

ms_add_test(coordinator_test topology_test.cc topology_watcher_test.cc shard_calls_test.cc replica_stats_test.cc)
if(TARGET coordinator_test)
  target_link_libraries(coordinator_test PRIVATE motionsearch_coordinator_service)
endif()
