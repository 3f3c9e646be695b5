// The figures of the accuracy experiment (docs/evaluation.md, the paper's
// section 5.2): the true-positive ratio of a ranking's top N, its average
// precision, and percentiles of query latencies. A ranking is given as its
// relevance flags in rank order (true = the result belongs to the query's
// category), with the query itself already left out.
// Pure functions; thread-safe.
#ifndef MOTIONSEARCH_COMMON_EVAL_METRICS_H_
#define MOTIONSEARCH_COMMON_EVAL_METRICS_H_

#include <vector>

namespace motionsearch {

// The share of the first `n` results that are relevant. A ranking shorter
// than `n` counts its missing places as misses. NaN when n < 1.
double TruePositiveRatio(const std::vector<bool>& relevance, int n);

// Average precision over the whole ranking: the mean, over the
// `total_relevant` relevant items, of the precision at the rank where each
// was found (an item missing from the ranking contributes 0). NaN when
// total_relevant < 1.
double AveragePrecision(const std::vector<bool>& relevance, int total_relevant);

// The p-th percentile (p in [0, 100]) by linear interpolation between the
// closest ranks of the sorted values (rank p / 100 * (n - 1)). NaN when empty.
double Percentile(std::vector<double> values, double p);

// The arithmetic mean; NaN when empty.
double Mean(const std::vector<double>& values);

// The indices of `distances` by increasing distance (ties: lower index
// first), leaving out `exclude` (pass -1 to keep all).
std::vector<int> RankByDistance(const std::vector<double>& distances, int exclude);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_EVAL_METRICS_H_
