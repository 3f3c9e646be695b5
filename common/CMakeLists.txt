# The engine, split along the runtime/offline line. Folders are pipeline
# stages (data flows motion -> import -> body -> later stages); targets are
# what a program needs, chosen by file rather than by folder:
#   motionsearch_core     motion, body, util: what every other target uses.
#   motionsearch_import   reading BVH and ASF/AMC takes (also the coordinator's
#                         uploaded queries).
#   motionsearch_storage  the checksummed record-file container of libraries
#                         and shards.
#   motionsearch_search   serving: loading a library and its shards, encoding a
#                         query (segmentation and PCA projection run on every
#                         query, so segment/ and stats/pca.cc are here),
#                         scoring, searching, refining.
#   motionsearch_export   a stored take's range read back from its source and
#                         written as BVH (export, the coordinator's ExportMotion).
#   motionsearch_build    offline: K-means, the library and index builders.
#   motionsearch_eval     the experiment and its baselines, and the re-rigging
#                         (body/rerig.cc) its cross-rig figures and the tools use.
# The servers link motionsearch_search (the coordinator motionsearch_import
# too), never the builder or the experiment.
find_package(PkgConfig REQUIRED)
pkg_check_modules(xxhash REQUIRED IMPORTED_TARGET libxxhash)
pkg_check_modules(lz4 REQUIRED IMPORTED_TARGET liblz4)

add_library(motionsearch_core STATIC
  motion/motion.cc
  motion/rotation.cc
  motion/resample.cc
  util/files.cc
  util/parallel.cc
  util/background_thread.cc
  util/scratch_dir.cc
  util/quote.cc
  body/hierarchy.cc
  body/rig_map.cc
  body/rig_infer.cc
  body/features.cc
  body/mirror.cc
)
target_include_directories(motionsearch_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(motionsearch_core PUBLIC
  Eigen3::Eigen absl::status absl::statusor absl::strings absl::str_format absl::flat_hash_map absl::flat_hash_set absl::span Threads::Threads)

add_library(motionsearch_import STATIC
  import/import_cost.cc
  import/text_scanner.cc
  import/bvh_reader.cc
  import/bvh_writer.cc
  import/acclaim_lines.cc
  import/asf_skeleton.cc
  import/asf_amc_reader.cc
  import/import.cc
  import/assimp_reader.cc
  import/assimp_writer.cc
)
# FBX and glTF through Debian's libassimp-dev (docs/import.md).
pkg_check_modules(assimp REQUIRED IMPORTED_TARGET assimp)
target_link_libraries(motionsearch_import PUBLIC motionsearch_core PRIVATE PkgConfig::assimp)

# zlib compresses shard motions (common/storage/deflate.h, docs/index-format.md).
find_package(ZLIB REQUIRED)
add_library(motionsearch_storage STATIC storage/record_file.cc storage/deflate.cc)
target_link_libraries(motionsearch_storage PUBLIC motionsearch_core PRIVATE PkgConfig::xxhash ZLIB::ZLIB)

add_library(motionsearch_search STATIC
  segment/ppca_segmenter.cc
  segment/spline.cc
  stats/pca.cc
  library/params.cc
  library/segment_vectors.cc
  library/salience.cc
  library/pattern_library.cc
  index/frame_features.cc
  index/encoded_motion.cc
  index/motion_metadata.cc
  index/shard_index.cc
  index/manifest.cc
  index/generations.cc
  search/scoring.cc
  search/query.cc
  search/filter.cc
  search/searcher.cc
  search/refine.cc
  search/half_frame_align.cc
  search/weights.cc
  search/query_check.cc
  search/match_defaults.cc
  search/live_index.cc
)
# The alignment's kernels (docs/refinement.md, "What it costs"): -O3 for the
# vectorizer, and no fused multiply-adds, so that their AVX2 and baseline
# clones compute the same bits (no -march: the binaries run on any x86-64).
set_source_files_properties(search/half_frame_align.cc PROPERTIES COMPILE_OPTIONS "-O3;-ffp-contract=off")
target_link_libraries(motionsearch_search PUBLIC motionsearch_core motionsearch_storage
  PRIVATE nlohmann_json::nlohmann_json PkgConfig::xxhash PkgConfig::lz4)
# FLANN's kd-tree is header-only; its headers need liblz4 at link time.
target_include_directories(motionsearch_search PRIVATE $<TARGET_PROPERTY:flann::flann_cpp,INTERFACE_INCLUDE_DIRECTORIES>)

# A stored take read back from its source file and written as BVH: the
# command's export and the coordinator's ExportMotion (never the builder).
add_library(motionsearch_export STATIC search/take_export.cc)
target_link_libraries(motionsearch_export PUBLIC motionsearch_search motionsearch_import)

# The one writer of a living index: takes added and removed online
# (docs/repository.md). Readers (shards) never link it.
add_library(motionsearch_ingest STATIC index/index_writer.cc)
target_link_libraries(motionsearch_ingest PUBLIC motionsearch_search motionsearch_import motionsearch_build)

add_library(motionsearch_build STATIC
  stats/kmeans.cc
  library/library_builder.cc
  index/index_builder.cc
  index/take_source.cc
  index/library_sample.cc
)
target_link_libraries(motionsearch_build PUBLIC motionsearch_search motionsearch_import
  PRIVATE nlohmann_json::nlohmann_json)

add_library(motionsearch_eval STATIC
  eval/metrics.cc
  eval/baselines.cc
  eval/eval_set.cc
  eval/excerpts.cc
  eval/methods.cc
  eval/experiment.cc
  eval/tuning.cc
  eval/cross_rig.cc
  eval/rerig_eval.cc
  body/rerig.cc
  eval/mirror_eval.cc
)
target_link_libraries(motionsearch_eval PUBLIC motionsearch_search motionsearch_import)

# Everything, for the tests, tools and benchmarks (never the servers).
add_library(motionsearch_common INTERFACE)
target_link_libraries(motionsearch_common INTERFACE motionsearch_eval motionsearch_build motionsearch_export
  motionsearch_ingest)

# The flag parser of the command, the servers and the tools.
add_library(motionsearch_flags STATIC util/flags.cc)
target_include_directories(motionsearch_flags PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(motionsearch_flags PUBLIC absl::status absl::statusor absl::strings)

ms_add_test(motion_test motion/motion_test.cc motion/resample_test.cc motion/rotation_test.cc)
ms_add_test(import_test import/text_scanner_test.cc import/bvh_reader_test.cc
  import/bvh_writer_test.cc import/asf_amc_reader_test.cc import/import_test.cc import/import_cost_test.cc
  import/assimp_reader_test.cc)
ms_add_test(body_test body/hierarchy_test.cc body/rig_map_test.cc body/rig_infer_test.cc body/features_test.cc
  body/mirror_test.cc)
ms_add_test(segment_test segment/ppca_segmenter_test.cc segment/spline_test.cc)
ms_add_test(stats_test stats/pca_test.cc stats/kmeans_test.cc)
ms_add_test(storage_test storage/record_file_test.cc storage/deflate_test.cc)
ms_add_test(library_test library/salience_test.cc library/pattern_library_test.cc)
ms_add_test(util_test util/files_test.cc util/quote_test.cc)
ms_add_test(search_test search/scoring_test.cc search/query_test.cc search/match_defaults_test.cc
  search/refine_test.cc search/half_frame_align_test.cc search/mirror_search_test.cc search/merge_test.cc)
ms_add_test(weights_test search/weights_test.cc)
ms_add_test(take_export_test search/take_export_test.cc)
if(TARGET take_export_test)
  target_link_libraries(take_export_test PRIVATE ms_synth)
endif()
ms_add_test(query_check_test search/query_check_test.cc)
ms_add_test(filter_test search/filter_test.cc)
ms_add_test(metadata_test index/motion_metadata_test.cc)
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
