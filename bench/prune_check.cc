// Checks on a real index that the pattern stage's pruned top N is the full
// ranking's first N, hit for hit (ids, scores, node scores, ranges): the
// candidate stage (docs/scoring.md) may only skip takes, never change the
// answer. The full ranking scores every take (a top N as large as the index
// has no bound to prune by), so a query costs a few hundred milliseconds at
// 17.7M frames.
//   bench/prune_check DIR [QUERIES=20]
// Queries: the first 10 s of every k-th stored take of 10 s or more, each in
// subsequence mode (with the built-in salience) and in whole mode, top 10 and 20.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "absl/strings/str_format.h"
#include "common/search/match_defaults.h"
#include "common/search/searcher.h"

namespace motionsearch {
namespace {

bool SameHit(const SearchHit& a, const SearchHit& b) {
  return a.motion_id == b.motion_id && a.score == b.score && a.node_scores == b.node_scores &&
         a.frames.begin == b.frames.begin && a.frames.end == b.frames.end && a.query_frames == b.query_frames;
}

int Run(const std::string& dir, int num_queries) {
  absl::StatusOr<std::unique_ptr<EmbeddedIndex>> index = EmbeddedIndex::Load(dir);
  if (!index.ok()) {
    std::fprintf(stderr, "prune_check: %s\n", std::string(index.status().message()).c_str());
    return 2;
  }
  // What the searcher's constructor costs (the lists and posting lists it
  // builds), timed on a copy of each shard; and how many list entries it holds.
  double construct_seconds = 0;
  size_t entries = 0;
  for (const auto& shard : (*index)->shards()) {
    ShardIndex copy = shard->shard();
    const auto start = std::chrono::steady_clock::now();
    const ShardSearcher again(&(*index)->library(), std::move(copy));
    construct_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    for (const EncodedMotion& m : again.shard().motions) {
      for (const auto& list : m.lists) entries += list.size();
    }
  }
  std::printf("%d takes, %zu list entries over the nodes; searcher constructors %.3f s\n", (*index)->num_motions(),
              entries, construct_seconds);
  std::vector<const EncodedMotion*> long_takes;
  for (const auto& shard : (*index)->shards()) {
    for (const EncodedMotion& m : shard->shard().motions) {
      if (m.info.num_frames >= 10 * m.info.fps) long_takes.push_back(&m);
    }
  }
  if (long_takes.empty()) {
    std::fprintf(stderr, "prune_check: no take of 10 s or more in %s\n", dir.c_str());
    return 2;
  }
  const size_t step = std::max<size_t>(1, long_takes.size() / static_cast<size_t>(num_queries));
  int passed = 0, failed = 0;
  for (size_t q = 0; q < long_takes.size() && q / step < static_cast<size_t>(num_queries); q += step) {
    const EncodedMotion& m = *long_takes[q];
    absl::StatusOr<EncodedQuery> query = QueryFromEncoded(m, FrameRange{0, static_cast<int>(10 * m.info.fps)});
    if (!query.ok()) continue;
    for (const bool whole : {false, true}) {
      SearchOptions options;
      options.refine = false;
      options.match.mode = whole ? MatchMode::kWhole : MatchMode::kSubsequence;
      options.match.salience = !whole && BuiltInMatchDefaults().salience;
      options.top_n = (*index)->num_motions();
      const std::vector<SearchHit> full = (*index)->Search(*query, options);
      for (const int n : {10, 20}) {
        options.top_n = n;
        const std::vector<SearchHit> pruned = (*index)->Search(*query, options);
        bool same = pruned.size() == std::min<size_t>(n, full.size());
        for (size_t r = 0; same && r < pruned.size(); ++r) same = SameHit(pruned[r], full[r]);
        (same ? passed : failed)++;
        std::printf("%s %s %s top %d: %s\n", same ? "ok  " : "FAIL", m.info.id.c_str(),
                    whole ? "whole" : "subsequence", n,
                    pruned.empty() ? "no hits" : absl::StrFormat("best %s %.9g", pruned[0].motion_id, pruned[0].score).c_str());
        std::fflush(stdout);
      }
    }
  }
  std::printf("%d passed, %d failed\n", passed, failed);
  return failed == 0 ? 0 : 1;
}

}  // namespace
}  // namespace motionsearch

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: prune_check DIR [QUERIES=20]\n");
    return 2;
  }
  return motionsearch::Run(argv[1], argc > 2 ? std::atoi(argv[2]) : 20);
}
