# The engine as one library. Folders are pipeline stages; data flows
# motion -> import -> body (features) -> later stages.
add_library(motionsearch_common STATIC
  motion/motion.cc
  motion/rotation.cc
  motion/resample.cc
  util/files.cc
  util/quote.cc
  import/import_cost.cc
  import/text_scanner.cc
  import/bvh_reader.cc
  import/bvh_writer.cc
  import/asf_amc_reader.cc
  import/import.cc
  body/hierarchy.cc
  body/rig_map.cc
  body/features.cc
  segment/ppca_segmenter.cc
  segment/spline.cc
  cluster/pca.cc
  cluster/kmeans.cc
  storage/record_file.cc
  library/params.cc
  library/segment_vectors.cc
  library/salience.cc
  library/pattern_library.cc
  library/library_builder.cc
  index/frame_features.cc
  index/encoded_motion.cc
  index/shard_index.cc
  index/index_builder.cc
  index/manifest.cc
  search/scoring.cc
  search/query.cc
  search/searcher.cc
  search/refine.cc
  search/weights.cc
  search/query_check.cc
  search/match_defaults.cc
  eval/metrics.cc
  eval/baselines.cc
  eval/eval_set.cc
  eval/excerpts.cc
  eval/methods.cc
  eval/experiment.cc
  eval/tuning.cc
)
target_include_directories(motionsearch_common PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(motionsearch_common PUBLIC
  Eigen3::Eigen absl::status absl::statusor absl::strings absl::str_format absl::flat_hash_map absl::span xxhash lz4 Threads::Threads
  PRIVATE nlohmann_json::nlohmann_json)
# FLANN's kd-tree is header-only; its headers need liblz4 at link time.
target_include_directories(motionsearch_common PRIVATE $<TARGET_PROPERTY:flann::flann_cpp,INTERFACE_INCLUDE_DIRECTORIES>)

# The flag parser of the command, the servers and the tools.
add_library(motionsearch_flags STATIC util/flags.cc)
target_include_directories(motionsearch_flags PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(motionsearch_flags PUBLIC absl::status absl::statusor absl::strings)

ms_add_test(motion_test motion/motion_test.cc motion/resample_test.cc motion/rotation_test.cc)
ms_add_test(import_test import/text_scanner_test.cc import/bvh_reader_test.cc
  import/bvh_writer_test.cc import/asf_amc_reader_test.cc import/import_test.cc import/import_cost_test.cc)
ms_add_test(body_test body/hierarchy_test.cc body/rig_map_test.cc body/features_test.cc)
ms_add_test(segment_test segment/ppca_segmenter_test.cc segment/spline_test.cc)
ms_add_test(cluster_test cluster/pca_test.cc cluster/kmeans_test.cc)
ms_add_test(storage_test storage/record_file_test.cc)
ms_add_test(library_test library/salience_test.cc library/pattern_library_test.cc)
ms_add_test(util_test util/files_test.cc util/quote_test.cc)
ms_add_test(search_test search/scoring_test.cc search/query_test.cc search/match_defaults_test.cc
  search/refine_test.cc)
ms_add_test(weights_test search/weights_test.cc)
ms_add_test(query_check_test search/query_check_test.cc)
ms_add_test(eval_test eval/eval_test.cc eval/eval_set_test.cc eval/excerpts_test.cc eval/experiment_test.cc
  eval/tuning_test.cc)
if(TARGET eval_test)
  # The experiment end to end on synthetic takes.
  target_link_libraries(eval_test PRIVATE ms_synth)
endif()
ms_add_test(flags_test util/flags_test.cc)
if(TARGET flags_test)
  target_link_libraries(flags_test PRIVATE motionsearch_flags)
endif()
