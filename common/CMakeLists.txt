# The engine as one library. Folders are pipeline stages; data flows
# motion -> import -> body (features) -> later stages.
add_library(motionsearch_common STATIC
  motion/motion.cc
  motion/rotation.cc
  motion/resample.cc
  import/text_scanner.cc
  import/bvh_reader.cc
  import/bvh_writer.cc
  import/asf_amc_reader.cc
  import/import.cc
  body/hierarchy.cc
  body/rig_map.cc
  body/features.cc
)
target_include_directories(motionsearch_common PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(motionsearch_common PUBLIC
  Eigen3::Eigen absl::status absl::statusor absl::strings absl::str_format absl::flat_hash_map absl::span)

ms_add_test(motion_test motion/motion_test.cc motion/resample_test.cc motion/rotation_test.cc)
ms_add_test(import_test import/text_scanner_test.cc import/bvh_reader_test.cc
  import/bvh_writer_test.cc import/asf_amc_reader_test.cc import/import_test.cc)
ms_add_test(body_test body/hierarchy_test.cc body/rig_map_test.cc body/features_test.cc)
