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

# The pattern stage's pruned top N against the full ranking on a real index:
#   bench/prune_check DIR [QUERIES=20]
add_executable(prune_check prune_check.cc)
target_link_libraries(prune_check PRIVATE motionsearch_common)

# What the cluster benchmarks share: a coordinator client and percentiles.
add_library(ms_bench_client STATIC bench_client.cc)
target_link_libraries(ms_bench_client PUBLIC motionsearch_proto)

# The gRPC cluster on loopback: latency and throughput of Search calls.
#   bench/cluster_bench [--index DIR]
add_executable(cluster_bench cluster_bench.cc)
target_link_libraries(cluster_bench PRIVATE ms_bench_client motionsearch_flags ms_local_cluster ms_synth)
target_compile_definitions(cluster_bench PRIVATE
  MS_SHARD_BINARY="$<TARGET_FILE:motionsearch-shard>"
  MS_COORDINATOR_BINARY="$<TARGET_FILE:motionsearch-coordinator>")
add_dependencies(cluster_bench motionsearch-shard motionsearch-coordinator)

# The excerpt experiment of docs/refinement.md: re-encoded excerpts (and tempo
# versions) of an index's takes, searched for their source, refined or not.
#   bench/excerpt_eval --index DIR [--rig-map MAP]...
add_executable(excerpt_eval excerpt_eval.cc)
target_link_libraries(excerpt_eval PRIVATE motionsearch_common)

# FBX/glTF import + encoding against BVH's on the first N CMU takes (docs/import.md):
#   bench/assimp_bench [N=20] [ROUNDS=3]
add_executable(assimp_bench assimp_bench.cc)
target_link_libraries(assimp_bench PRIVATE motionsearch_common)
target_compile_definitions(assimp_bench PRIVATE MS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# Ingestion through a writer coordinator (docs/repository.md): hours of mocap per minute,
# query latency while ingesting against without, acknowledgement to searchable.
#   bench/ingest_bench [--per-class N] [--take-seconds S] [--batch N] [--seconds S] [--probes N]
add_executable(ingest_bench ingest_bench.cc)
target_link_libraries(ingest_bench PRIVATE motionsearch_proto motionsearch_flags ms_local_cluster ms_synth)
target_compile_definitions(ingest_bench PRIVATE
  MS_SHARD_BINARY="$<TARGET_FILE:motionsearch-shard>"
  MS_COORDINATOR_BINARY="$<TARGET_FILE:motionsearch-coordinator>")
add_dependencies(ingest_bench motionsearch-shard motionsearch-coordinator)

# Horizontal scaling (docs/cluster.md): one repository split into N shards,
# each shard timed alone, the coordinator's merge and fan-out, the projected
# latency on N machines beside the real N-shard cluster here.
#   bench/scaling_bench [--index DIR | --files DIR...] [--shards 1,2,4,8,16,32] [--queries N]
add_executable(scaling_bench scaling_bench.cc)
target_link_libraries(scaling_bench PRIVATE ms_bench_client motionsearch_common motionsearch_flags ms_local_cluster ms_synth)
target_compile_definitions(scaling_bench PRIVATE
  MS_SHARD_BINARY="$<TARGET_FILE:motionsearch-shard>"
  MS_COORDINATOR_BINARY="$<TARGET_FILE:motionsearch-coordinator>")
add_dependencies(scaling_bench motionsearch-shard motionsearch-coordinator)
# Its answer checks on a small set: every split's merged answer equals the
# 1-shard one, in process and from a real cluster (exit 1 otherwise).
if(MS_BUILD_TESTS)
  add_test(NAME scaling_bench_answers
           COMMAND scaling_bench --per-class 2 --shards 3,5 --queries 4 --rounds 1 --seconds 1 --probes 10)
endif()

# The cost curve of docs/scale.md: a grown set generated in memory (no BVH
# written), streamed into the builder; build time, peak memory, index size
# and one-core query latency.
#   bench/scale_bench --frames 17700000 --data ../shared/data/cmu --out DIR
add_executable(scale_bench scale_bench.cc)
target_link_libraries(scale_bench PRIVATE motionsearch_common motionsearch_flags ms_grow)

# One refinement candidate's frame alignment, generic and fast
# (docs/refinement.md, "What it costs"): bench/align_bench
add_executable(align_bench align_bench.cc)
target_link_libraries(align_bench PRIVATE motionsearch_common benchmark::benchmark)
