# libFuzzer targets, one per reader. Built with -DMS_FUZZ=ON and clang;
# tools/run-fuzz.sh runs each for a fixed number of iterations.
foreach(target bvh_fuzz asf_amc_fuzz)
  add_executable(${target} ${target}.cc)
  target_compile_options(${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(${target} PRIVATE motionsearch_common)
endforeach()
