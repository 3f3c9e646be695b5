// The mirror section of the accuracy experiment (docs/mirror.md,
// docs/evaluation.md): do left/right-mirrored queries find what their
// originals find, and what does mirror search cost queries that are not
// mirrored? Every category query is read from its file and mirrored as a
// motion (MirrorMotion, not only its features), then searched with mirror
// search off and on; and one named take (the golf swing 64_01 by default)
// mirrored, whose top 10 should be of its own category.
// Thread-safety: RunMirrorEval may run alone; it runs its queries in parallel.
#ifndef MOTIONSEARCH_COMMON_EVAL_MIRROR_EVAL_H_
#define MOTIONSEARCH_COMMON_EVAL_MIRROR_EVAL_H_

#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/body/rig_map.h"
#include "common/eval/eval_set.h"
#include "common/search/searcher.h"

namespace motionsearch {

// TP@N (N = min(top, category size - 1), the query's own take left out, the
// whole ranking asked for as the experiment's category queries do) of four
// ways to ask, means over categories and per category.
struct MirrorFigures {
  double plain_off = 0;     // the take as recorded, mirror search off
  double plain_on = 0;      // the take as recorded, mirror search on
  double mirrored_off = 0;  // the take mirrored, mirror search off
  double mirrored_on = 0;   // the take mirrored, mirror search on
};
struct MirrorEvalResult {
  MirrorFigures mean;  // over categories, each weighing once
  std::map<std::string, MirrorFigures> per_category;
  int queries = 0;
  // Of the mirrored `probe` take: the share of its top 10 (itself left out)
  // in its own category, mirror search on and off; how many of the top 10
  // on came from the mirror. NaN when the probe is not in the set.
  std::string probe;
  std::string probe_category;
  double probe_on = 0;
  double probe_off = 0;
  double probe_plain = 0;  // the probe as recorded, mirror search off: what the mirror should reach
  int probe_mirrored_hits = 0;
  // Median wall time of one recorded query's search (the whole ranking),
  // mirror search off and on; the mirror's encoding is not timed.
  double median_ms_off = 0;
  double median_ms_on = 0;
  double seconds = 0;
};

// `queries` index set.takes (the category queries, or a subset); `match` is
// the ours method's (its mirror field is set per way).
absl::StatusOr<MirrorEvalResult> RunMirrorEval(const EmbeddedIndex& index, const EvalSet& set,
                                               const std::vector<int>& queries, const std::vector<RigMap>& rig_maps,
                                               const MatchParams& match, int top, int threads,
                                               const std::string& probe = "64_01");

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_EVAL_MIRROR_EVAL_H_
