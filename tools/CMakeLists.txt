# Developer tools.

# Labeled synthetic takes on the CMU31 skeleton, for tests and experiments.
add_library(ms_synth STATIC synth/synthetic_takes.cc)
target_include_directories(ms_synth PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(ms_synth PUBLIC motionsearch_common absl::flat_hash_set)

add_executable(motionsearch-synth synth/synth_main.cc)
target_link_libraries(motionsearch-synth PRIVATE ms_synth motionsearch_flags)

ms_add_test(synth_test synth/synthetic_takes_test.cc)
if(TARGET synth_test)
  target_link_libraries(synth_test PRIVATE ms_synth)
endif()

# Benchmark sets grown from real takes by time warp, mirror and small noise.
add_library(ms_grow STATIC grow/variation.cc grow/grow_set.cc grow/grown_take_source.cc)
target_include_directories(ms_grow PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(ms_grow PUBLIC motionsearch_common)

add_executable(motionsearch-grow grow/grow_main.cc)
target_link_libraries(motionsearch-grow PRIVATE ms_grow motionsearch_flags)

ms_add_test(grow_test grow/variation_test.cc)
if(TARGET grow_test)
  target_link_libraries(grow_test PRIVATE ms_grow)
endif()

# Shard and coordinator processes on loopback, for the cluster tests and benchmarks.
add_library(ms_local_cluster STATIC cluster/local_cluster.cc)
target_include_directories(ms_local_cluster PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(ms_local_cluster PUBLIC motionsearch_common absl::time absl::strings)

# Takes written onto other skeletons (names, rest pose, bone lengths, twist joints), for cross-rig tests.
# The library is common/body/rerig.* (in motionsearch_eval), since eval's cross-rig figures use it too.
add_executable(motionsearch-rerig rerig/rerig_main.cc)
target_link_libraries(motionsearch-rerig PRIVATE motionsearch_common motionsearch_flags)

ms_add_test(rerig_test rerig/rerig_test.cc)

# A take's left/right mirror image as BVH (docs/mirror.md), for mirrored query files.
add_executable(motionsearch-mirror mirror/mirror_main.cc)
target_link_libraries(motionsearch-mirror PRIVATE motionsearch_import motionsearch_flags)
