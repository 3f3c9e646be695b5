# Cross-stage tests and tests on the real data (which skip when it is absent).
ms_add_test(data_test cmu_data_test.cc cross_format_test.cc rig_infer_data_test.cc)
if(TARGET data_test)
  # rig_infer_data_test reads rigs/iclone_cc.rigmap from the source tree.
  target_compile_definitions(data_test PRIVATE MS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()

# The inspect command against the manifest of the real data (skips when absent).
add_test(NAME inspect_manifest
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/inspect_manifest_test.py
                 $<TARGET_FILE:motionsearch> ${PROJECT_SOURCE_DIR})
set_tests_properties(inspect_manifest PROPERTIES SKIP_REGULAR_EXPRESSION "SKIPPED:")

# The quality gate: `motionsearch eval --fast` on the real data against the
# floors in eval_quality_floors.json (docs/evaluation.md); the bad-input checks
# run without the data too.
add_test(NAME eval_quality
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/eval_quality_test.py
                 $<TARGET_FILE:motionsearch> ${PROJECT_SOURCE_DIR})
set_tests_properties(eval_quality PROPERTIES SKIP_REGULAR_EXPRESSION "SKIPPED:" TIMEOUT 900)

ms_add_test(index_build_test index_build_test.cc)
ms_add_test(metadata_filter_test metadata_filter_test.cc)
if(TARGET metadata_filter_test)
  target_link_libraries(metadata_filter_test PRIVATE ms_synth)
endif()
if(TARGET index_build_test)
  target_link_libraries(index_build_test PRIVATE ms_synth)
endif()
ms_add_test(library_sample_test library_sample_test.cc)
if(TARGET library_sample_test)
  target_link_libraries(library_sample_test PRIVATE ms_synth)
endif()
ms_add_test(grown_take_source_test grown_take_source_test.cc)
if(TARGET grown_take_source_test)
  target_link_libraries(grown_take_source_test PRIVATE ms_grow ms_synth)
endif()

# The gRPC cluster with real server processes on loopback.
add_subdirectory(cluster)
add_subdirectory(deploy)
add_subdirectory(containers)

# Frame-level refinement end to end: re-encoded excerpts and their tempo versions find their source.
ms_add_test(excerpt_refine_test excerpt_refine_test.cc)
if(TARGET excerpt_refine_test)
  target_link_libraries(excerpt_refine_test PRIVATE ms_synth)
endif()

# The answer does not depend on the shard count: 1, 2, 3 and 7 shards of the same takes, refined (docs/refinement.md).
ms_add_test(shard_count_test shard_count_test.cc)
if(TARGET shard_count_test)
  target_link_libraries(shard_count_test PRIVATE ms_synth)
endif()

# No folder includes from a layer above it (the order: tools/check-layers.py, docs/layout.md).
add_test(NAME check_layers
         COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/check-layers.py ${PROJECT_SOURCE_DIR})
add_test(NAME check_layers_self_test
         COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/check-layers.py --self-test)

# Cross-rig retrieval: re-rigged CMU31 takes find their originals at rank 1 (docs/rerig.md; skips without the data).
ms_add_test(cross_rig_test cross_rig_test.cc)

# `motionsearch export` end to end on real takes (docs/export.md; skips without the data).
ms_add_test(export_test export_test.cc)
if(TARGET export_test)
  target_compile_definitions(export_test PRIVATE MS_MOTIONSEARCH_BINARY="$<TARGET_FILE:motionsearch>")
  add_dependencies(export_test motionsearch)
endif()

# The living index: adds, deletes, merging, the writer's lock, refreshing readers (docs/repository.md).
ms_add_test(repository_test repository_test.cc)
if(TARGET repository_test)
  target_link_libraries(repository_test PRIVATE ms_synth)
endif()

# Crash safety: a writer killed 200 times mid-stream loses nothing acknowledged (docs/repository.md).
if(MS_BUILD_TESTS AND NOT MS_FUZZ)
  add_executable(ms_ingest_driver crash/ingest_driver.cc)
  target_link_libraries(ms_ingest_driver PRIVATE motionsearch_ingest)
endif()
ms_add_test(ingest_crash_test crash/ingest_crash_test.cc)
if(TARGET ingest_crash_test)
  target_link_libraries(ingest_crash_test PRIVATE ms_synth)
  target_compile_definitions(ingest_crash_test PRIVATE MS_INGEST_DRIVER="$<TARGET_FILE:ms_ingest_driver>")
  add_dependencies(ingest_crash_test ms_ingest_driver)
endif()
