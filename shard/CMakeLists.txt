# motionsearch-shard: one shard of an index behind motionsearch.v1.ShardService.
add_library(motionsearch_shard_service STATIC shard_service.cc)
target_include_directories(motionsearch_shard_service PUBLIC ${PROJECT_SOURCE_DIR})
# Serving only: the search runtime, never the builder or the experiment.
target_link_libraries(motionsearch_shard_service PUBLIC motionsearch_proto motionsearch_search motionsearch_rpc)

add_executable(motionsearch-shard main.cc)
target_link_libraries(motionsearch-shard PRIVATE motionsearch_shard_service motionsearch_rpc)

ms_add_test(shard_service_test shard_service_test.cc)
if(TARGET shard_service_test)
  # The writer and the synthetic takes make a living index to serve.
  target_link_libraries(shard_service_test PRIVATE motionsearch_shard_service motionsearch_ingest ms_synth)
endif()
