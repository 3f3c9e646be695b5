# libFuzzer targets, one per reader, and wire_fuzz for the wire decoders. Built with -DMS_FUZZ=ON and clang;
# tools/run-fuzz.sh runs each for a fixed number of iterations.
foreach(target bvh_fuzz asf_amc_fuzz)
  add_executable(${target} ${target}.cc)
  target_compile_options(${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(${target} PRIVATE motionsearch_common)
endforeach()

# The FBX/glTF reader: the import library (and assimp) only.
add_executable(assimp_fuzz assimp_fuzz.cc)
target_compile_options(assimp_fuzz PRIVATE -fsanitize=fuzzer)
target_link_options(assimp_fuzz PRIVATE -fsanitize=fuzzer)
target_link_libraries(assimp_fuzz PRIVATE motionsearch_import)

# The coordinator's request cost estimate is fuzzed with the decoders: it
# reads the query files' headers of every Search.
add_executable(wire_fuzz wire_fuzz.cc ${PROJECT_SOURCE_DIR}/coordinator/request_cost.cc)
target_compile_options(wire_fuzz PRIVATE -fsanitize=fuzzer)
target_link_options(wire_fuzz PRIVATE -fsanitize=fuzzer)
target_link_libraries(wire_fuzz PRIVATE motionsearch_proto motionsearch_import)
