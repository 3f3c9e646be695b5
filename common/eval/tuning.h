// `motionsearch tune` (docs/scoring.md): searches the query constants on
// labelled takes of an index, with cross-validation by subject so that the
// choice cannot fit one performer, and says which constants rank best.
//
// Every labelled take queries the index by id (its own take left out; the
// pattern stage alone, which these constants steer: refining every query at
// every grid point would cost a hundred times more); a
// hit is relevant when it is labelled with the query's category. A grid
// point's score is the mean over categories of TP@N, N = min(top, labelled
// takes of the category - 1) — the experiment's headline (docs/evaluation.md).
// Folds: the subjects dealt into K folds of about even query counts; for each fold
// the point that scores best on the other folds' queries is scored on its
// own. The constants kept are the best on all queries; the held-out scores
// say how well that choice carries to performers it never saw.
// Pure functions over an index; thread-safe.
#ifndef MOTIONSEARCH_COMMON_EVAL_TUNING_H_
#define MOTIONSEARCH_COMMON_EVAL_TUNING_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/search/scoring.h"
#include "common/search/searcher.h"

namespace motionsearch {

struct LabelledTake {
  std::string id;
  std::string category;
  std::string subject;  // the labels' `subject` column, else the id up to its first '_'
};

// A tab-separated file with a header naming `motion_id` and `category`
// (and optionally `subject`). Every id must be in `index`; blank categories
// are refused. Errors name the file and line.
absl::StatusOr<std::vector<LabelledTake>> ReadLabels(const std::string& path, const MotionSearcher& index);

struct TuneGrid {
  MatchMode mode = MatchMode::kSubsequence;
  std::vector<float> max_tolerance;
  std::vector<int> min_con_num;
  std::vector<float> alpha;
  bool salience = false;  // subsequence mode only; the same at every point
  // Every combination, max_tolerance slowest.
  std::vector<MatchParams> Points() const;
};
// The grid `tune` searches unless told otherwise.
TuneGrid DefaultTuneGrid(MatchMode mode);

struct TuneOptions {
  int top = 20;
  int folds = 3;
  int threads = 1;
};

struct FoldResult {
  std::vector<std::string> subjects;  // held out
  int queries = 0;                    // of the held-out subjects
  int chosen = -1;                    // the point best on the other folds
  double train_score = 0;
  double held_out_score = 0;  // the chosen point on this fold's queries
};

struct TuneResult {
  std::vector<MatchParams> points;
  std::vector<double> scores;  // per point, on all queries
  int best = 0;                // the highest score (the first on a tie)
  std::vector<FoldResult> folds;
  double held_out_mean = 0;  // over folds
  int queries = 0;
  int categories = 0;
};

// InvalidArgument when fewer than 2 subjects or no category has 2 takes.
absl::StatusOr<TuneResult> Tune(const EmbeddedIndex& index, const std::vector<LabelledTake>& labels,
                                const TuneGrid& grid, const TuneOptions& options);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_EVAL_TUNING_H_
