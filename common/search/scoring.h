// The paper's runtime scoring (section 4.1): Algorithm 2, the KMP-based
// quasi-match of a query's pattern index list against a motion's, and the
// hierarchical propagation of node scores up to whole_body.
//
// Algorithm 2 as printed leaves cases open; they are closed here so:
//  - an empty motion list or an empty query list scores 0 (no evidence);
//  - when the query pointer runs past the end (the whole query quasi-matched),
//    matching goes on from the KMP border of the whole query, as KMP does to
//    find the next occurrence, and the run of consecutive matches continues;
//  - the run needed before matches earn `weight` is min(MinConNum, query
//    length), so a query shorter than MinConNum segments (a one-segment query
//    included) can still score its matches;
//  - a query longer than the motion is scored by the same loop: it can only
//    match part of itself, which the run threshold above still rewards.
// The failure function is KMP's, computed with quasi-equality (dissimilarity
// <= MaxTolerance) in place of equality.
// Pure functions; thread-safe.
#ifndef MOTIONSEARCH_COMMON_SEARCH_SCORING_H_
#define MOTIONSEARCH_COMMON_SEARCH_SCORING_H_

#include <array>
#include <cstdint>
#include <vector>

#include "absl/types/span.h"
#include "common/body/hierarchy.h"

namespace motionsearch {

// How a motion's list is scored against the query's (docs/scoring.md).
enum class MatchMode {
  // The best-matching region: the contiguous stretch of the motion's list
  // whose Algorithm 2 gains sum highest, as a similarity in [0, 1] (1: the
  // region matches the whole query as the query matches itself).
  kSubsequence,
  // The paper's Algorithm 2 as printed: its score summed over the whole
  // list and divided by the list's length.
  kWhole,
};

struct MatchParams {
  float max_tolerance = 0.02f;  // the paper's MaxTolerance
  int min_con_num = 5;          // the paper's MinConNum
  float alpha = 0.5f;           // parent's own share in propagation
  MatchMode mode = MatchMode::kSubsequence;
  // kSubsequence only: a rewarded quasi-match gains its query pattern's
  // salience (PatternLibrary::Salience: rare patterns more, common ones
  // less) instead of 1. kWhole, the paper's reproduction, never uses it
  // (ValidateMatchParams refuses it there). Off here, so that MatchParams{}
  // is plain Algorithm 2; BuiltInMatchDefaults() (match_defaults.h), what a
  // query that names nothing gets, turns it on.
  bool salience = false;
  // Mirror search (docs/mirror.md): also score every take against the
  // query's left/right mirror image. Scoring never reads it: the caller that
  // encodes the query builds the mirror when it is set
  // (SearchOptions::mirrored_query). Off in MatchParams{}; the built-in
  // default is BuiltInMatchDefaults()'s.
  bool mirror = false;
};

// Row-major K x K dissimilarities in [0, 1], symmetric (d(a, b) = d(b, a)
// bit for bit, as the library's maps are built).
struct DissimilarityMap {
  const float* values = nullptr;
  int size = 0;
  float at(int a, int b) const { return values[static_cast<size_t>(a) * size + b]; }
};

// KMP failure links over quasi-equality: fail[j] for j in [0, |q|], with
// fail[0] = -1 (Algorithm 2's nextval, extended by one entry for the border
// of the whole query). fail[j] (j >= 1) is the length of the longest proper
// prefix of q[0, j) that quasi-equals, element by element, the suffix of
// q[0, j) of that length.
std::vector<int> QuasiFailure(absl::Span<const int32_t> query, const DissimilarityMap& map, float max_tolerance);

struct ListScore {
  // kWhole: Algorithm 2's score. kSubsequence: the best region's similarity
  // in [0, 1].
  float score = 0;
  // The longest run of consecutive quasi-matches, as motion list positions
  // [begin, end): where kWhole reports a hit.
  int run_begin = 0;
  int run_end = 0;
  // kSubsequence: the best region, as motion list positions [begin, end),
  // and the query positions its quasi-matches met, [begin, end). Empty
  // (begin == end) when no region gains anything.
  int region_begin = 0;
  int region_end = 0;
  int query_begin = 0;
  int query_end = 0;
};

// What a rewarded quasi-match at each query position gains in kSubsequence:
// the salience of the query's pattern there (`salience`: one value per
// pattern of the node, PatternLibrary::Salience) when params.salience is
// set, else 1. Built once per query and node, beside its QueryTable.
std::vector<double> QueryRewards(absl::Span<const int32_t> query, absl::Span<const double> salience,
                                 const MatchParams& params);

// Algorithm 2 for one node: the motion's list `motion`, the query's list
// `query` with its failure links `fail` (QuasiFailure), and the node weight.
//
// kWhole scores it as printed. kSubsequence runs the same loop with a gain
// of rewards[j] (QueryRewards: 1, or the salience of q[j]) per rewarded
// quasi-match at query position j (the node weight acts in propagation
// instead, PropagateSimilarity), collects each motion entry's gain (the
// reward of its match, less the dissimilarities of its failed comparisons),
// and takes the contiguous stretch of entries whose gains sum highest
// (Kadane's maximum subarray). Its sum over the query's self-gain, the sum
// a list gets against itself (SelfGain), clamped to [0, 1], is the node's
// similarity: 1 for the query itself and for any region that quasi-matches
// all of it, whatever the motion's length.
// `salience` is needed only with params.salience (see QueryRewards).
// Nothing outside the tests calls this: it is the plain form of the loop, the
// tests' reference for ScoreListWithTable, which search uses.
ListScore ScoreList(absl::Span<const int32_t> motion, absl::Span<const int32_t> query, absl::Span<const int> fail,
                    const DissimilarityMap& map, float weight, const MatchParams& params,
                    absl::Span<const double> salience = {});

// The dissimilarities of every library pattern to every query position, as
// |q| rows of K (row j is the map's row q[j], by symmetry): what ScoreList
// looks up. Most lookups are at query position 0 (after a mismatch), whose
// row stays in the nearest cache. Built once per query and node. The rows
// are the map's own, not copies (a copy was a fifth of preparing a query
// against a large library): valid while the map is.
struct QueryTable {
  std::vector<const float*> rows;
  int query_length = 0;
  int num_patterns = 0;
  float at(int pattern, int j) const { return rows[j][pattern]; }
  const float* row(int j) const { return rows[j]; }
};
QueryTable MakeQueryTable(absl::Span<const int32_t> query, const DissimilarityMap& map);

// ScoreList through a QueryTable of `query` and its QueryRewards: the same
// result, faster.
ListScore ScoreListWithTable(absl::Span<const int32_t> motion, const QueryTable& table,
                             absl::Span<const double> rewards, absl::Span<const int> fail, float weight,
                             const MatchParams& params);

// Similarity propagation: leaves keep their score; every other node becomes
// alpha * own + (1 - alpha) * mean(children), children first.
std::array<float, kNumBodyNodes> Propagate(const std::array<float, kNumBodyNodes>& own, float alpha);

// kSubsequence's propagation, which keeps scores in [0, 1] with 1 for the
// query itself under any weights: node n scores
// Propagate(weights * similarity)[n] / Propagate(weights)[n], the weighted
// share of a perfect match that reaches n (0 where no weight reaches it).
// With every weight 1 it is Propagate(similarity). Monotone in every
// similarity for alpha in [0, 1], as the score bound needs.
std::array<float, kNumBodyNodes> PropagateSimilarity(const std::array<float, kNumBodyNodes>& similarity,
                                                     const std::array<float, kNumBodyNodes>& weights, float alpha);

// What a quasi-match run over a whole query gains in kSubsequence, the
// divisor of its similarity: the rewards (QueryRewards) of the positions a
// run from the query's start rewards, j >= min(MinConNum, |q|) - 1, summed
// in that order (as the scan sums a self-match, so the query scores exactly
// 1). Without salience |q| - min(MinConNum, |q|) + 1; 1 for an empty query.
double SelfGain(absl::Span<const double> rewards, const MatchParams& params);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_SEARCH_SCORING_H_
