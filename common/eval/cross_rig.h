// The cross-rig figures of the accuracy experiment (docs/evaluation.md,
// "Cross-rig"): do takes on another rig than CMU31 (the iClone takes of the
// data folder) find, and get found by, the same motion on the CMU skeleton?
// Thread-safety: the function may run concurrently on distinct outputs.
#ifndef MOTIONSEARCH_COMMON_EVAL_CROSS_RIG_H_
#define MOTIONSEARCH_COMMON_EVAL_CROSS_RIG_H_

#include <string>

#include "absl/status/statusor.h"
#include "common/eval/eval_set.h"
#include "common/eval/methods.h"

namespace motionsearch {

// The walk on the iClone rig and a CMU walk of the same data folder.
inline constexpr char kCrossRigWalk[] = "iclone_cc/06_01.bvh";  // its path under the data folder
inline constexpr char kCmuWalk[] = "16_15";                      // its id

struct CrossRigReport {
  // The iClone walk as a query: the share of its top 10 that are CMU31
  // walks (NaN when the walk is not indexed).
  double walk_top10_cmu_walks = 0;
  // Where the CMU walk ranks the iClone walk (from 1; 0 when either is not
  // indexed), of `ranked` takes.
  int cmu_walk_ranks_iclone_walk = 0;
  int ranked = 0;
  // The categories of the category queries, scored with both rigs mixed
  // (the CMU31 queries plus every other-rig take of those categories as a
  // query; rankings and category sizes over all takes) and on CMU31 alone
  // (the CMU31 queries; rankings and sizes over the CMU31 takes only):
  // the mean over categories of TP@N (over the `categories` both can score:
  // one with a single CMU31 take has no CMU31-alone query), and how many
  // queries each had.
  double mixed_tp = 0, cmu31_tp = 0;
  int categories = 0;
  int mixed_queries = 0, cmu31_queries = 0, other_rig_queries = 0;
};

absl::StatusOr<CrossRigReport> RunCrossRig(const EvalMethod& method, const EvalSet& set, int top, int threads);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_EVAL_CROSS_RIG_H_
