// Excerpt queries of the accuracy experiment (docs/evaluation.md): pieces
// of long takes, drawn at random but reproducibly, that a search must trace
// back to their source take and place; and the edits that make a query of
// one (cutting frames, changing the tempo).
// Pure functions; thread-safe.
#ifndef MOTIONSEARCH_COMMON_EVAL_EXCERPTS_H_
#define MOTIONSEARCH_COMMON_EVAL_EXCERPTS_H_

#include <cstdint>
#include <vector>

#include "common/eval/eval_set.h"
#include "common/motion/motion.h"
#include "common/search/query.h"

namespace motionsearch {

struct ExcerptPlan {
  double min_take_seconds = 10;  // takes shorter than this give no excerpt
  double min_seconds = 2;        // excerpt length, drawn uniformly in [min, max]
  double max_seconds = 5;
  int per_take = 2;
  uint64_t seed = 1;
};

struct Excerpt {
  int take = 0;       // index into EvalSet::takes
  FrameRange frames;  // in the take's own frames
};

// per_take excerpts of every CMU31 take of `takes` at least
// min_take_seconds long, in take order. Each take's excerpts depend only on
// the seed, its id and its length (not on the other takes), so adding a
// take to the data leaves the others' excerpts as they were.
std::vector<Excerpt> DrawExcerpts(const std::vector<EvalTake>& takes, const ExcerptPlan& plan);

// Intersection over union of two frame ranges; 0 when either is empty.
double FrameIou(const FrameRange& a, const FrameRange& b);

// `motion` played at `tempo` times its speed, at its own frame rate (0.75:
// slower, a third more frames; 2: twice as fast, half the frames), by the
// rotation-aware resampling of common/motion/resample.h. tempo > 0.
Motion ChangeTempo(const Motion& motion, double tempo);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_EVAL_EXCERPTS_H_
