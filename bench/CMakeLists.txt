# Google Benchmark programs; run them from the build folder, e.g. bench/import_bench.
add_executable(import_bench import_bench.cc)
target_link_libraries(import_bench PRIVATE motionsearch_common benchmark::benchmark)
# Where the real CMU data sits when $MS_CMU_DATA is not set.
target_compile_definitions(import_bench PRIVATE MS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# Adaptive K-means on synthetic clustered data (40k points, 32 dims, K near 1000).
add_executable(kmeans_bench kmeans_bench.cc)
target_link_libraries(kmeans_bench PRIVATE motionsearch_common benchmark::benchmark)

# Query latency of the embedded engine: MS_BENCH_INDEX=DIR bench/search_bench
add_executable(search_bench search_bench.cc)
target_link_libraries(search_bench PRIVATE motionsearch_common benchmark::benchmark)
