// The cross-rig figures of the accuracy experiment (docs/rerig.md,
// docs/evaluation.md): every CMU31 take written onto another skeleton
// (common/body/rerig.h), in several variants, is a query against the index
// of the originals; the figure is the share whose original comes first.
// Thread-safety: the functions may run concurrently on distinct outputs.
#ifndef MOTIONSEARCH_COMMON_EVAL_RERIG_EVAL_H_
#define MOTIONSEARCH_COMMON_EVAL_RERIG_EVAL_H_

#include <functional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/body/rerig.h"
#include "common/body/rig_map.h"
#include "common/eval/eval_set.h"
#include "common/search/match_defaults.h"
#include "common/search/searcher.h"

namespace motionsearch {

struct RerigVariant {
  std::string name;
  std::string description;
  rerig::RerigSpec spec;
};

// The variants the experiment reports, one change each and then all of them:
// "names" (Mixamo's), "bone_lengths" (scale, per-limb factors and jitter),
// "twist" (twist joints in the limb chains and beside them, and fingers),
// "a_pose", "bones_along_y", and "all" (Unreal names and root, A-pose, the
// bone lengths, the twist and finger joints).
std::vector<RerigVariant> RerigEvalVariants();

// Every CMU31 take of the set, in set order.
std::vector<int> Cmu31Takes(const EvalSet& set);

// How many hits each query asks for: enough to say where a missed original ranks.
inline constexpr int kRerigHits = 10;

struct RerigOutcome {
  int take = 0;
  int rank = 0;  // of the original, from 1; 0 when it is not among the first kRerigHits
  std::string first;  // the id ranked first
};

struct RerigVariantRun {
  std::string name;
  std::string description;
  std::vector<RerigOutcome> outcomes;  // per take asked
  int queries() const { return static_cast<int>(outcomes.size()); }
  double rank1() const;  // share with the original at rank 1; NaN without queries
};

// Called after each take, from one thread at a time.
using RerigProgressFn = std::function<void(int64_t done, int64_t total)>;

// Re-rigs every take of `takes` (indices into set.takes, each loaded from its
// path with `rig_maps`) in every variant, encodes it as a whole-take query on
// its new skeleton through the rig map Rerig gives, and searches `index`
// with `match`. A take that cannot be loaded, re-rigged or encoded is an
// error naming it.
absl::StatusOr<std::vector<RerigVariantRun>> RunRerigEval(const EvalSet& set, const std::vector<int>& takes,
                                                          const EmbeddedIndex& index,
                                                          const std::vector<RigMap>& rig_maps,
                                                          const std::vector<RerigVariant>& variants,
                                                          const MatchParams& match, int threads,
                                                          const RerigProgressFn& progress = nullptr);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_EVAL_RERIG_EVAL_H_
