// The accuracy experiment (docs/evaluation.md): category queries (every
// query take of an EvalSet against all others: true positives in the top
// N, average precision, the same with the query's own performer left out)
// and excerpt queries (pieces of long takes, asked for by id and range, as
// a file, and as a file at another tempo: is the source found, and where),
// run by any EvalMethod, and the figures that summarize them.
// Thread-safety: the functions may run concurrently on distinct outputs.
#ifndef MOTIONSEARCH_COMMON_EVAL_EXPERIMENT_H_
#define MOTIONSEARCH_COMMON_EVAL_EXPERIMENT_H_

#include <array>
#include <functional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/eval/eval_set.h"
#include "common/eval/excerpts.h"
#include "common/eval/methods.h"

namespace motionsearch {

// The ways an excerpt is asked for.
enum class ExcerptWay {
  kByRange,  // the stored take's id and the excerpt's frames (QueryFromEncoded)
  kByFile,   // the excerpt's frames cut from the file and encoded afresh
  kSlower,   // the same file at 0.75x tempo
  kFaster,   // at 1.33x tempo
};
inline constexpr int kNumExcerptWays = 4;
inline constexpr std::array<ExcerptWay, kNumExcerptWays> kExcerptWays = {
    ExcerptWay::kByRange, ExcerptWay::kByFile, ExcerptWay::kSlower, ExcerptWay::kFaster};
// "id+range", "file", "file@0.75x", "file@1.33x".
std::string ExcerptWayName(ExcerptWay way);
// 1 for the first two ways.
double ExcerptWayTempo(ExcerptWay way);
// The changed-tempo ways are judged on the top 3 rather than on rank 1.
bool IsTempoWay(ExcerptWay way);

// An excerpt made ready for every method in every way.
struct ExcerptQueries {
  Excerpt excerpt;
  std::array<MethodQuery, kNumExcerptWays> ways;  // by ExcerptWay
  // What encoding the cut file against the library took (QueryFromMotion):
  // the part of an uploaded file's latency that no search call includes.
  double file_encode_seconds = 0;
};

// Builds the queries of `excerpts`: each source file is loaded once with
// `rig_maps` and encoded against the index's library; with `baselines`
// (may be null, when no baseline runs), their frames too.
absl::StatusOr<std::vector<ExcerptQueries>> PrepareExcerptQueries(const EvalSet& set,
                                                                  const std::vector<Excerpt>& excerpts,
                                                                  const EmbeddedIndex& index,
                                                                  const std::vector<RigMap>& rig_maps,
                                                                  const BaselineSpace* baselines, int threads);

// One category query's figures.
struct CategoryOutcome {
  int take = 0;
  int n = 0;  // N of the TP ratio: min(top, other takes of the category)
  double tp = 0, ap = 0;
  // Cross-subject: the query's own subject's takes removed from the
  // ranking, N' = min(top, same-category takes of other subjects); NaN and
  // cross_n = 0 when there are none.
  int cross_n = 0;
  double cross_tp = 0;
  double seconds = 0;
  std::vector<int> top;  // the first N results
};
// Scores take `query`'s ranking `order` (take indices, the query left out).
CategoryOutcome ScoreCategoryQuery(const EvalSet& set, int query, const std::vector<int>& order, int top);

// One excerpt query's figures.
struct ExcerptOutcome {
  int rank = 0;      // of the source take, from 1; 0 when it is not among the hits asked for
  double iou = 0;    // of the source's hit range with the excerpt's true frames; 0 when not found
  double seconds = 0;
  FrameRange found;  // the source's hit range
};
// Where the source of `excerpt` is in `ranking`.
ExcerptOutcome ScoreExcerptQuery(const Excerpt& excerpt, const Ranking& ranking);

// Everything one method gave.
struct MethodRun {
  std::string name;
  std::string settings;
  std::string timed;
  double precompute_seconds = 0;
  std::vector<CategoryOutcome> categories;                            // per category query
  std::array<std::vector<ExcerptOutcome>, kNumExcerptWays> excerpts;  // per excerpt, by ExcerptWay
};

// How many hits an excerpt query asks for: enough for the top-3 figures
// and a rank to report beyond them.
inline constexpr int kExcerptHits = 10;

using ProgressFn = std::function<void(absl::string_view stage, int64_t done, int64_t total)>;

// Runs `method` on the category queries `queries` (take indices; N capped
// at `top`) and every excerpt query, `threads` at a time. Each query's
// figures depend only on the query, not on the thread count.
absl::StatusOr<MethodRun> RunMethod(const EvalMethod& method, const EvalSet& set, const std::vector<int>& queries,
                                    int top, const std::vector<ExcerptQueries>& excerpts, int threads,
                                    const ProgressFn& progress = nullptr);

// Means of a group of category queries (or, for a mean of categories, of
// the groups' means; `queries` then counts the categories).
struct CategoryFigures {
  std::string category;
  int queries = 0;
  int takes = 0;  // indexed takes of the category
  int n = 0;      // N of the category's queries
  double tp = 0, map = 0;
  int cross_queries = 0;  // queries with N' > 0
  double cross_tp = 0;
};
struct CategoryReport {
  std::vector<CategoryFigures> categories;  // the paper's five first, then the rest with queries
  CategoryFigures mean_of_categories;       // the headline
  CategoryFigures mean_of_queries;
  double median_ms = 0, p99_ms = 0;
};
CategoryReport SummarizeCategories(const EvalSet& set, const MethodRun& run, int top);

struct ExcerptFigures {
  int queries = 0;
  double rank1 = 0;      // share with the source at rank 1
  double localized = 0;  // ... and IoU >= 0.5
  double top3 = 0;       // share with the source in the top 3
  double top3_localized = 0;
  double mean_iou = 0;   // over the queries that found the source
  double median_ms = 0, p99_ms = 0;
};
// The IoU a hit needs to count as localized.
inline constexpr double kLocalizedIou = 0.5;
ExcerptFigures SummarizeExcerpts(const std::vector<ExcerptOutcome>& outcomes);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_EVAL_EXPERIMENT_H_
