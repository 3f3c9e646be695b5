// Query latency of the embedded engine on one core: a 10-second query (the
// first 10 s of a stored take) against every motion of an index folder.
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

// Arg 0: the default subsequence mode; 1: the paper's whole-take mode.
void BM_Search10sQuery(benchmark::State& state) {
  const Fixture& f = Load();
  if (!f.error.empty()) {
    state.SkipWithError(f.error.c_str());
    return;
  }
  SearchOptions options;
  options.top_n = 20;
  options.match.mode = state.range(0) == 0 ? MatchMode::kSubsequence : MatchMode::kWhole;
  options.match.salience = state.range(0) == 0 && BuiltInMatchDefaults().salience;  // as an index's default search
  for (auto _ : state) benchmark::DoNotOptimize(f.index->Search(f.query, options));
  state.counters["motions"] = f.index->num_motions();
  state.SetLabel(std::string(state.range(0) == 0 ? "subsequence" : "whole") + ", query " + f.query_id +
                 " frames 0:10s");
}
BENCHMARK(BM_Search10sQuery)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace motionsearch

BENCHMARK_MAIN();
