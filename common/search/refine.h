// Frame-level refinement (docs/refinement.md): the pattern stage ranks takes
// by their pattern index lists, whose segment boundaries a re-encoded excerpt
// does not share with its source take, so its best candidates and their
// frame ranges are only roughly right. Refinement aligns the query's
// per-frame features (frame_features.h) with each candidate take's, around
// the candidate's region, by subsequence dynamic time warping, and re-ranks
// the candidates by a score that combines both stages.
//
// The alignment: the whole query against a stretch of the take chosen by the
// alignment (open begin and end in the take). The take's rows in the window
// are taken at twice the canonical rate (the midpoint of every two
// neighbours inserted), so that a query sampled half a frame off the take's
// grid, as a re-encoded excerpt usually is, still meets its own frames; each
// query frame then moves the path 1 to 4 half-frames on, the take running at
// half to twice the query's tempo. Every query frame is charged exactly once,
// so a path's cost divided by the query's length is its mean cost per query
// frame, and the dynamic program that minimizes the sum minimizes that mean.
// O(window x query) time, O(window) memory.
//
// Pure functions; thread-safe; deterministic (no threads, fixed order of
// every float operation), so a shard and the embedded engine agree bit for bit.
#ifndef MOTIONSEARCH_COMMON_SEARCH_REFINE_H_
#define MOTIONSEARCH_COMMON_SEARCH_REFINE_H_

#include <array>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "absl/types/span.h"
#include "common/body/hierarchy.h"
#include "common/index/encoded_motion.h"
#include "common/library/pattern_library.h"
#include "common/search/query.h"

namespace motionsearch {

struct SearchHit;      // searcher.h, which includes this file
struct SearchOptions;
struct ShardAnswer;

// The pattern stage hands refinement its best max(top_n, this) takes; with
// subsequence regions 16 finds what 64 did on the CMU excerpts.
inline constexpr int kRefineCandidates = 16;
// The alignment window is the candidate's region widened by this many query
// lengths on each side (clipped to the take).
inline constexpr int kWindowPadQueries = 2;
// Alignment compares every this-many-th canonical frame of query and take.
// 3 measured ten times faster on the CMU index with the same figures, but
// placed 6 of 21 synthetic excerpts of near-periodic takes a cycle away
// (docs/refinement.md); 1 until the alignment meets repeats at that grain.
inline constexpr int kAlignStride = 1;
// Queries longer than this many canonical frames (60 s at 30 fps) are not
// refined: the alignment's cost grows with the square of the query's length.
inline constexpr int kMaxRefineQueryFrames = 1800;
// A mean aligned cost of this share of what two unrelated frames differ by
// (twice the features' variance) gives a frame similarity of 1/e.
inline constexpr double kSimilarityCostShare = 0.01;

// How the final score combines the pattern stage's score p (clamped to
// [0, 1]) and the frame similarity s: both are 1 for the query itself.
enum class ScoreBlend {
  kProduct,       // p * s
  kMean,          // (p + s) / 2
  kFrameWeighted, // s * (1 + p) / 2: the frames decide, the patterns temper
};
inline constexpr ScoreBlend kDefaultScoreBlend = ScoreBlend::kFrameWeighted;

// The query's features made ready to align: the codes of the feature groups
// that take part, dequantized and scaled so that a squared Euclidean
// distance between two frames is the weighted mean of the groups' squared
// distances in frame-PCA units. Inactive (no frames) when the query has no
// features, is longer than kMaxRefineQueryFrames, or no group takes part.
struct RefineQuery {
  int frames = 0;
  std::vector<int> columns;   // the FrameFeatures columns that take part
  std::vector<float> scale;   // per such column: code -> scaled value
  std::vector<float> values;  // frames x columns.size()
  double unrelated_cost = 0;  // the expected cost of two unrelated frames
  // The mean cost that gives a similarity of 1/e: kSimilarityCostShare x unrelated_cost.
  double similarity_scale = 0;
  FrameRange query_frames;    // the query's own frames the rows cover
  bool active() const { return frames > 0; }
  int dims() const { return static_cast<int>(columns.size()); }
};

// A feature group takes part when its level-3 node has a weight above 0 and
// the query has a pattern list for it (a hybrid's uncovered groups have none).
RefineQuery PrepareRefineQuery(const PatternLibrary& library, const EncodedQuery& query,
                               const std::array<float, kNumBodyNodes>& weights);

// The best alignment of the whole query (n x dims values) with a stretch of
// the take (m x dims), both row-major: query frame 0 on any take row, each
// next query frame 1 to `max_step` rows further, the cost the sum of the
// squared distances of the query frames to their rows.
struct FrameAlignment {
  bool found = false;  // false when m is too short for n query frames, or on giving up
  bool gave_up = false;
  int first = 0;       // the take's rows of the first and the last query frame
  int last = 0;
  double cost = 0;
};
// The search gives up (not found) as soon as every path so far costs more
// than `give_up_above`: costs only grow along a path, so none could end below it.
FrameAlignment AlignSubsequence(absl::Span<const float> query, absl::Span<const float> take, int dims, int max_step,
                                double give_up_above = std::numeric_limits<double>::infinity());
// AlignSubsequence(query, HalfFrameRows(rows, dims), dims, 4, give_up_above)
// up to float rounding, several times faster: what RefineCandidate runs
// (half_frame_align.cc; docs/refinement.md, "What it costs"). The
// half-frames' costs come from their neighbours' distances and the program
// runs in floats, so a cost can differ from AlignSubsequence's by rounding
// (within 1e-5 of it, half_frame_align_test), and where two paths cost that
// close, either may be chosen. The same bits on every x86-64 machine, with
// or without AVX2.
FrameAlignment AlignOnHalfFrames(absl::Span<const float> query, absl::Span<const float> rows, int dims,
                                 double give_up_above = std::numeric_limits<double>::infinity());
// The take's rows at twice their rate (`rows` x dims in, 2 rows - 1 out),
// each inserted row the mean of its neighbours: what RefineCandidate aligns
// with (AlignOnHalfFrames inserts them implicitly; AlignSubsequence over
// them is its reference).
std::vector<float> HalfFrameRows(absl::Span<const float> rows, int dims);

// The stretch of the take to align in: `region` (in the take's frames)
// widened by `pad` frames on each side, clipped to the take, and kept clear of
// `excluded` ranges: of the excluded-free parts, the one that overlaps the
// widened region most (the earliest on a tie). Empty when none is left.
FrameRange AlignmentWindow(FrameRange region, int pad, int take_frames, absl::Span<const FrameRange> excluded);

struct Refinement {
  bool aligned = false;
  bool gave_up = false;    // stopped early: its mean cost is above max_mean_cost
  FrameRange frames;       // where the query aligned, in the take's frames
  double mean_cost = 0;    // per query frame
  float similarity = 0;    // exp(-mean_cost / query.similarity_scale), in [0, 1]
};
// Aligns `query` with `take` around `region` (the pattern stage's range, in
// the take's frames), padded by kWindowPadQueries query lengths, avoiding `excluded`.
// Not aligned when the mean cost would exceed `max_mean_cost` (the search
// stops early: the candidate cannot matter).
Refinement RefineCandidate(const RefineQuery& query, const EncodedMotion& take, FrameRange region,
                           absl::Span<const FrameRange> excluded,
                           double max_mean_cost = std::numeric_limits<double>::infinity());

// In [0, 1].
float BlendScores(float pattern_score, float frame_similarity, ScoreBlend blend);
// The least frame similarity with which a candidate of `pattern_score` could
// blend to `target` or more (above 1: none could; 0 or less: any does).
double LeastSimilarityFor(float target, float pattern_score, ScoreBlend blend);

// Whether a search with `options` refines: in MatchMode::kSubsequence with
// options.refine, for a query that has features to align.
bool ShouldRefine(const RefineQuery& query, const SearchOptions& options);
// How many pattern-stage candidates a search for `top_n` refines.
int RefineCandidateCount(int top_n);

// Refines the candidates (a pattern-stage ranking of one shard, best first)
// in their order, each with its pattern stage's score kept in pattern_score.
// Once top_n are refined, a candidate's alignment stops as soon as it cannot
// blend above the top_n-th best of those refined before it, and it is cut:
// it could not rank in this shard's top top_n, nor (as every candidate before
// it in this shard ranks before it in any merge) in the merged one. The
// refined hits are returned unranked, the cut ones as CutCandidates, for
// MergeShardAnswers (docs/refinement.md, "Across shards").
ShardAnswer RefineCandidates(const RefineQuery& query, std::vector<SearchHit> candidates, const SearchOptions& options,
                             const std::function<const EncodedMotion*(const std::string&)>& find,
                             ScoreBlend blend = kDefaultScoreBlend);

// Refines every candidate (a pattern-stage ranking of one shard), re-ranks
// them by the blended score (then id, as HitBefore) and keeps the top
// options.top_n. Once top_n are refined, a candidate's alignment stops as
// soon as it cannot blend above the top_n-th best so far, and it is left out:
// the answer is the same as refining all of them, faster. A hit's score becomes the blend, its frames the aligned
// range and its query_frames the query's; node_scores stay the pattern
// stage's. `find` gives the stored take of a hit's id (never nullptr for a
// candidate). Excluded regions of a take keep its window clear of them.
std::vector<SearchHit> RefineAndRank(const RefineQuery& query, std::vector<SearchHit> candidates,
                                     const SearchOptions& options,
                                     const std::function<const EncodedMotion*(const std::string&)>& find,
                                     ScoreBlend blend = kDefaultScoreBlend);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_SEARCH_REFINE_H_
