// Query latency of the embedded engine on one core: a 10-second query (the
// first 10 s of a stored take) against every motion of an index folder, with
// frame-level refinement (argument 1, the default) and without (0), and the
// memory the refinement's per-frame features take; and what preparing the
// query costs, which every shard pays once per call.
//   MS_BENCH_INDEX=DIR build/bench/search_bench
// DIR is an index built by `motionsearch index` (of data/cmu, say, or of the
// 1.77M-frame set that motionsearch-grow makes).
#include <cstdlib>
#include <memory>

#include "benchmark/benchmark.h"
#include "common/search/match_defaults.h"
#include "common/search/searcher.h"

namespace motionsearch {
namespace {

struct Fixture {
  std::unique_ptr<EmbeddedIndex> index;
  EncodedQuery query;
  std::string query_id;
  std::string error;
};

// A stored take of at least 10 s; its first 10 s are the query.
void PickQuery(Fixture* f) {
  for (const auto& shard : f->index->shards()) {
    for (const EncodedMotion& m : shard->shard().motions) {
      if (m.info.num_frames < 10 * m.info.fps) continue;
      absl::StatusOr<EncodedQuery> q =
          QueryFromEncoded(m, FrameRange{0, static_cast<int>(10 * m.info.fps)});
      if (!q.ok()) continue;
      f->query = *q;
      f->query_id = m.info.id;
      return;
    }
  }
  f->error = "no take of 10 s or more in the index";
}

const Fixture& Load() {
  static const Fixture* fixture = [] {
    auto* f = new Fixture;
    const char* dir = std::getenv("MS_BENCH_INDEX");
    if (dir == nullptr) {
      f->error = "set MS_BENCH_INDEX to an index folder";
      return f;
    }
    absl::StatusOr<std::unique_ptr<EmbeddedIndex>> index = EmbeddedIndex::Load(dir);
    if (!index.ok()) {
      f->error = std::string(index.status().message());
      return f;
    }
    f->index = *std::move(index);
    PickQuery(f);
    return f;
  }();
  return *fixture;
}

// Args: mode (0 the default subsequence mode, 1 the paper's whole-take mode),
// refine (1 on, 0 off; whole mode is never refined).
// What the per-frame features of every stored motion hold: canonical
// frames, source frames and the bytes of their codes.
struct FeatureMemory {
  double canonical_frames = 0, source_frames = 0, code_bytes = 0;
};
FeatureMemory MeasureFeatures(const EmbeddedIndex& index) {
  FeatureMemory m;
  for (const auto& shard : index.shards()) {
    for (const EncodedMotion& motion : shard->shard().motions) {
      m.canonical_frames += motion.features.num_frames();
      m.source_frames += motion.info.num_frames;
      m.code_bytes += static_cast<double>(motion.features.codes.size());
    }
  }
  return m;
}

// The loaded fixture, or null once the benchmark is skipped with its error.
const Fixture* LoadOrSkip(benchmark::State& state) {
  const Fixture& f = Load();
  if (f.error.empty()) return &f;
  state.SkipWithError(f.error.c_str());
  return nullptr;
}

void BM_Search10sQuery(benchmark::State& state) {
  const Fixture* loaded = LoadOrSkip(state);
  if (loaded == nullptr) return;
  const Fixture& f = *loaded;
  SearchOptions options;
  options.top_n = 20;
  options.match.mode = state.range(0) == 0 ? MatchMode::kSubsequence : MatchMode::kWhole;
  options.match.salience = state.range(0) == 0 && BuiltInMatchDefaults().salience;  // as an index's default search
  options.refine = state.range(1) != 0;
  for (auto _ : state) benchmark::DoNotOptimize(f.index->Search(f.query, options));
  const FeatureMemory memory = MeasureFeatures(*f.index);
  state.counters["motions"] = f.index->num_motions();
  state.counters["feature_MB"] = memory.code_bytes / 1e6;
  state.counters["B/canonical_frame"] = memory.code_bytes / memory.canonical_frames;
  state.counters["B/source_frame"] = memory.code_bytes / memory.source_frames;
  state.SetLabel(std::string(state.range(0) == 0 ? "subsequence" : "whole") + ", query " + f.query_id +
                 " frames 0:10s" + (options.refine && state.range(0) == 0 ? ", refined" : ", pattern stage only"));
}
BENCHMARK(BM_Search10sQuery)
    ->ArgNames({"whole", "refine"})
    ->Args({0, 1})
    ->Args({0, 0})
    ->Args({1, 0})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// What every shard does once per call before it scores anything: the query
// made ready against the library (PrepareQuery), whatever the shard's size.
void BM_PrepareQuery(benchmark::State& state) {
  const Fixture* loaded = LoadOrSkip(state);
  if (loaded == nullptr) return;
  const Fixture& f = *loaded;
  SearchOptions options;
  options.top_n = 20;
  options.match.salience = BuiltInMatchDefaults().salience;
  for (auto _ : state) benchmark::DoNotOptimize(PrepareQuery(f.index->library(), f.query, options));
  state.SetLabel("subsequence, query " + f.query_id + " frames 0:10s");
}
BENCHMARK(BM_PrepareQuery)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace motionsearch

BENCHMARK_MAIN();
