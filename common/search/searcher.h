// Searching encoded motions (the paper's Algorithm 1). One interface,
// MotionSearcher, with two implementations here: ShardSearcher scores the
// motions of one shard; EmbeddedIndex holds a whole index folder in one
// process and merges its shards' parts of the answer (ShardAnswer; the
// coordinator of the cluster merges the same way, with MergeShardAnswers),
// so the answer does not depend on how many shards hold the takes. Ranking:
// score descending, then motion id ascending, so equal scores rank the same
// everywhere.
//
// Thread-safety: immutable after construction; Search may run concurrently.
#ifndef MOTIONSEARCH_COMMON_SEARCH_SEARCHER_H_
#define MOTIONSEARCH_COMMON_SEARCH_SEARCHER_H_

#include <array>
#include <atomic>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "common/index/generations.h"
#include "common/index/shard_index.h"
#include "common/library/pattern_library.h"
#include "common/search/filter.h"
#include "common/search/query.h"
#include "common/search/refine.h"
#include "common/search/scoring.h"
#include "common/util/stop.h"

namespace motionsearch {

struct SearchOptions {
  int top_n = 10;
  // Per node; 0 switches a node off (it scores 0). Default 1 everywhere.
  std::array<float, kNumBodyNodes> weights;
  MatchParams match;
  // Motions left out of the ranking.
  std::vector<std::string> exclude_ids;
  // Only takes it matches are ranked (filter.h, docs/metadata.md): the
  // others are skipped before bounds and scoring, as excluded ids are, so
  // the top N is exact among the matching takes.
  MotionFilter filter;
  // Regions left out: a hit of `motion_id` may not overlap `frames` (the
  // query's own range in its own take), but the take's other parts can be
  // found. In whole-take mode, where a hit is the whole take, the take is
  // left out.
  struct ExcludedRegion {
    std::string motion_id;
    FrameRange frames;
  };
  std::vector<ExcludedRegion> exclude_regions;
  // Frame-level refinement of the best candidates (refine.h,
  // docs/refinement.md); only in MatchMode::kSubsequence.
  bool refine = true;
  // Mirror search (docs/mirror.md): the query's mirror image
  // (MirroredQueryFromMotion, MirrorParts). When set, every take is scored
  // against the query and against its mirror and keeps the better of its two
  // hits (the unmirrored one on a tie); a hit from the mirror says so in
  // SearchHit::mirrored. Null: the query alone.
  std::shared_ptr<const EncodedQuery> mirrored_query;
  // Polled while motions are scored and candidates refined; never on the
  // wire (each server builds its own from its call's deadline and
  // cancellation). Once it fires, Search stops early and returns what it has,
  // which is not the answer: a caller with an armed token checks
  // stop.CheckNow() after Search and answers stop.StopStatus(...) instead.
  StopToken stop;

  SearchOptions() { weights.fill(1.0f); }
};

struct SearchHit {
  std::string motion_id;
  std::string source_path;
  float score = 0;                         // the propagated whole_body score
  FrameRange frames;                       // where the query matched best, in the take's frames
  FrameRange query_frames;                 // the part of the query that matched there, in its frames
  std::array<float, kNumBodyNodes> node_scores{};  // after propagation
  int shard = 0;
  // Set when the hit was refined: how closely the query's frames align with
  // the take's there, in [0, 1] (`score` then blends it with the pattern stage's).
  std::optional<float> frame_similarity;
  // The query's mirror image matched here (SearchOptions::mirrored_query):
  // `frames`, `query_frames` and the scores are the mirror's.
  bool mirrored = false;
  // Set when the hit was refined: the pattern stage's score, which `score`
  // blends with frame_similarity (unrefined, `score` is the pattern stage's).
  std::optional<float> pattern_score;
};

// A refinement candidate whose alignment a shard gave up on (RefineCandidates):
// it cannot rank in the answer, but it held one of the RefineCandidateCount
// places of the pattern stage's ranking, which the merge must count.
struct CutCandidate {
  std::string motion_id;
  float pattern_score = 0;
  bool mirrored = false;  // a candidate of the query's mirror image
};

// One shard's part of an answer (ShardSearcher::SearchPart), which
// MergeShardAnswers merges with the other shards' parts into the answer one
// shard holding every take would give (docs/refinement.md, "Across shards").
struct ShardAnswer {
  // Unrefined: the shard's top N, ranked. Refined: every candidate of the
  // shard's top RefineCandidateCount(N) by pattern score that it refined (its
  // score the blend, pattern_score set), for the query and, marked mirrored,
  // for its mirror, in no particular order.
  std::vector<SearchHit> hits;
  // Refined: the rest of those candidates, whose alignment was given up.
  std::vector<CutCandidate> cut;
};

// Ranks `a` before `b`.
bool HitBefore(const SearchHit& a, const SearchHit& b);

// What a query of stored take `id` (its frames `range`, or all of it) leaves
// out of its own results: hits overlapping those frames of that take.
SearchOptions::ExcludedRegion OwnRegion(const std::string& id, const std::optional<FrameRange>& range);
// Keeps the best `n` hits seen so far in `heap`, whose front is the worst
// of them (push each candidate, then SortTopN at the end).
void PushTopN(SearchHit hit, size_t n, std::vector<SearchHit>* heap);
// The heap's hits in rank order.
void SortTopN(std::vector<SearchHit>* heap);
// The top n of several ranked lists.
std::vector<SearchHit> MergeHits(std::vector<std::vector<SearchHit>> lists, int n);
// The top n of one shard's hits for a query and for its mirror (`mirrored`,
// whose hits it marks mirrored), each take once, with its better hit.
std::vector<SearchHit> MergeMirrorHits(std::vector<SearchHit> plain, std::vector<SearchHit> mirrored, int n);
// The answer from the parts of every shard (or of some, for a partial
// answer): for the query and for its mirror apart, the best max(top_n,
// candidates) (by default RefineCandidateCount(top_n)) of all parts' hits and cut candidates
// by pattern score (then id, as HitBefore ranks), the cut ones dropped, the
// rest ranked by score; then the two merged per take (MergeMirrorHits) and
// the top `top_n` kept. The one definition of an answer: EmbeddedIndex, the
// coordinator and ShardSearcher::Search (a one-part merge) all merge with it.
std::vector<SearchHit> MergeShardAnswers(std::vector<ShardAnswer> parts, int top_n,
                                         int candidates = kRefineCandidates);

// A query made ready to score against one library: per node its KMP failure
// links, its dissimilarity table, the gain of a rewarded match at each of
// its positions (QueryRewards) and what one motion entry of each pattern can
// add at most (for the score bound). Built once per query and shared by
// every shard that scores it.
struct PreparedQuery {
  std::array<std::vector<int>, kNumBodyNodes> fail;
  std::array<QueryTable, kNumBodyNodes> tables;  // empty for switched-off nodes
  std::array<std::vector<double>, kNumBodyNodes> rewards;  // likewise
  std::array<std::vector<double>, kNumBodyNodes> entry_gains;
  // The weights as they act: the options' weights, 0 on nodes whose query
  // list is empty (they have nothing to match, so in kSubsequence they
  // cannot count against a perfect match).
  std::array<float, kNumBodyNodes> active_weights{};
  std::array<std::vector<FrameRange>, kNumBodyNodes> query_frames;  // EncodedQuery::frames
  // All of the query's frames that an active node's list covers: what a
  // hit reports when no region names a part of the query.
  FrameRange whole_query_frames;
  RefineQuery refine;  // inactive when the query has no features to align
  // The mirror image prepared alike, when the options carry one.
  std::shared_ptr<const PreparedQuery> mirrored;
};
PreparedQuery PrepareQuery(const PatternLibrary& library, const EncodedQuery& query, const SearchOptions& options);

class MotionSearcher {
 public:
  virtual ~MotionSearcher() = default;
  virtual std::vector<SearchHit> Search(const EncodedQuery& query, const SearchOptions& options) const = 0;
  // The stored take, or nullptr.
  virtual const EncodedMotion* FindMotion(const std::string& id) const = 0;
  virtual int num_motions() const = 0;
};

class ShardSearcher : public MotionSearcher {
 public:
  // `library` must outlive the searcher and be the one the shard was encoded with.
  ShardSearcher(const PatternLibrary* library, ShardIndex shard);
  std::vector<SearchHit> Search(const EncodedQuery& query, const SearchOptions& options) const override;
  // The same for a query prepared against this shard's library with the same options.
  std::vector<SearchHit> Search(const PreparedQuery& query, const SearchOptions& options) const;
  // This shard's part of the answer (ShardAnswer), what a shard server sends:
  // Search is MergeShardAnswers of it alone.
  ShardAnswer SearchPart(const EncodedQuery& query, const SearchOptions& options) const;
  ShardAnswer SearchPart(const PreparedQuery& query, const SearchOptions& options) const;
  const EncodedMotion* FindMotion(const std::string& id) const override;
  int num_motions() const override { return static_cast<int>(shard_.motions.size()); }
  // How many of the shard's takes `filter` matches: what a search with it
  // searches (all of them for an empty filter).
  int num_matching(const MotionFilter& filter) const;
  const ShardIndex& shard() const { return shard_; }

 private:
  const PatternLibrary* library_;
  ShardIndex shard_;
  // Per node, every motion's pattern ids back to back: motion m's list is
  // [offsets[m], offsets[m + 1]). Contiguous, so scoring streams through memory.
  // Beside it, the posting lists: per pattern p, the motions whose list holds
  // it and how often, in [posting_offsets[p], posting_offsets[p + 1]), by
  // motion: what the score bound sums over, one pattern at a time, so that a
  // query touches only the patterns it can match (docs/scoring.md, "The
  // candidate stage"). And the positional posting lists: per pattern p,
  // where its entries lie in `patterns`, ascending, in [entry_offsets[p],
  // entry_offsets[p + 1]) of `entries`: what the tight bound reads, so that
  // it visits only the entries that can match.
  struct NodeLists {
    std::vector<int32_t> patterns;
    std::vector<uint32_t> offsets;
    std::vector<uint32_t> posting_offsets;
    std::vector<uint32_t> posting_motions;
    std::vector<uint32_t> posting_counts;
    std::vector<uint32_t> entry_offsets;
    std::vector<uint32_t> entries;
  };
  // Per node, what a motion's bound on it is, for one query (searcher.cc).
  struct NodeBoundTerms;
  // The pattern stage for one query, without its mirror (refinement is
  // SearchPart's): the exact top N of the motions the options let through,
  // scoring only those whose score bound can still enter it.
  std::vector<SearchHit> PatternStage(const PreparedQuery& query, const SearchOptions& options) const;
  // What every node's bound needs of one query.
  std::array<NodeBoundTerms, kNumBodyNodes> BoundTerms(const PreparedQuery& query, const SearchOptions& options) const;
  // Every motion's node bounds, loose or (kSubsequence) tight: what the
  // tests check against exact node scores (ShardSearcherPeer).
  std::vector<std::array<float, kNumBodyNodes>> NodeBoundsForTests(const PreparedQuery& query,
                                                                   const SearchOptions& options, bool tight) const;
  // Every motion's tight sum on each node that tightens, by NodeTightSums
  // (`batch`) or by the reference scan of each list (NodeBoundTerms::TightSum):
  // the tests check that the two agree bit for bit.
  std::vector<std::array<double, kNumBodyNodes>> TightSumsForTests(const PreparedQuery& query,
                                                                   const SearchOptions& options, bool batch) const;
  // Upper bounds of every motion's node scores for one query, from the
  // posting lists of the patterns that gain or lose (with
  // `skip_tightening`, only on the nodes that do not tighten; the others
  // are left 0); `touched` says, per motion, whether any bound is not 0 (a
  // motion none touched scores at most 0 on every node).
  std::vector<std::array<float, kNumBodyNodes>> ScoreBounds(const std::array<NodeBoundTerms, kNumBodyNodes>& terms,
                                                            std::vector<uint8_t>* touched, bool skip_tightening) const;
  // kSubsequence: every motion's tight bound on each node that tightens,
  // into `bounds`, and `touched` set where one is not 0.
  void TightenAll(const std::array<NodeBoundTerms, kNumBodyNodes>& terms,
                  std::vector<std::array<float, kNumBodyNodes>>* bounds, std::vector<uint8_t>* touched) const;
  // Working memory of NodeTightSums (searcher.cc).
  struct TightScratch;
  // What the lists of node n sum to at most by the runs that can earn
  // (NodeBoundTerms::TightSum's sums, bit for bit), as (motion, sum) for
  // every motion that holds an entry the query can match (the others sum to
  // 0), ascending: one pass over the entries the positional lists of the
  // query's matching patterns mark, which costs those entries and a word per
  // 64 entries, not a visit to every entry.
  void NodeTightSums(int n, const NodeBoundTerms& t, TightScratch* scratch,
                     std::vector<std::pair<uint32_t, double>>* sums) const;
  // Motion m's exact hit; with `excluded` (kSubsequence), its best region
  // outside those frames.
  SearchHit Score(size_t m, const PreparedQuery& query, const SearchOptions& options,
                  const FrameRange* excluded) const;
  std::array<NodeLists, kNumBodyNodes> lists_;
  // How many motions Score has scored, over every search: what the tests
  // (ShardSearcherPeer, scoring_test.cc) read to see that pruning pruned.
  mutable std::atomic<uint64_t> num_scored_{0};
  friend class ShardSearcherPeer;
};

class EmbeddedIndex : public MotionSearcher {
 public:
  // Loads an index folder written by BuildIndex or grown by IndexWriter:
  // its newest generation that loads whole (generations.h), with its library
  // and every shard, or only `only_shard` (a shard server's part). Checks
  // that the generation, library and segment files agree (hashes, library
  // id, shard number and count) and that every stored pattern id exists in
  // the library.
  static absl::StatusOr<std::unique_ptr<EmbeddedIndex>> Load(const std::string& dir,
                                                             std::optional<int> only_shard = std::nullopt);
  // The same from a generation already loaded (LiveIndex's refresh).
  static absl::StatusOr<std::unique_ptr<EmbeddedIndex>> FromGeneration(const std::string& dir, LoadedGeneration loaded);
  std::vector<SearchHit> Search(const EncodedQuery& query, const SearchOptions& options) const override;
  const EncodedMotion* FindMotion(const std::string& id) const override;
  int num_motions() const override;
  const PatternLibrary& library() const { return *library_; }
  const std::shared_ptr<const PatternLibrary>& shared_library() const { return library_; }
  // The folder's query defaults (match_defaults.h), for queries that name no constants.
  const MatchParams& match_defaults() const { return match_defaults_; }
  const std::vector<std::unique_ptr<ShardSearcher>>& shards() const { return shards_; }
  // The generation loaded, and what it says of the whole index.
  int64_t generation() const { return manifest_.number; }
  const Generation& manifest() const { return manifest_; }

 private:
  std::shared_ptr<const PatternLibrary> library_;
  std::vector<std::unique_ptr<ShardSearcher>> shards_;
  MatchParams match_defaults_;
  Generation manifest_;
};

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_SEARCH_SEARCHER_H_
