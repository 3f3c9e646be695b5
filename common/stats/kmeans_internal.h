// Entry points into AdaptiveKMeans's machinery for its tests: starting Lloyd
// from chosen centers is the only way to reach paths such as re-seeding an
// empty cluster deterministically (k-means++ seeds never leave one empty).
#ifndef MOTIONSEARCH_COMMON_STATS_KMEANS_INTERNAL_H_
#define MOTIONSEARCH_COMMON_STATS_KMEANS_INTERNAL_H_

#include "common/stats/kmeans.h"

namespace motionsearch::kmeans_internal {

// Lloyd iterations from `centers` (k x d, k >= 1), exactly as AdaptiveKMeans
// runs them after seeding or growth: no seeding, no growth; uses
// params.max_iterations and params.threads only. Empty clusters are re-seeded
// or dropped as there.
Clustering LloydFrom(const Eigen::Ref<const RowMatrixXf>& points, const RowMatrixXf& centers,
                     const AdaptiveKMeansParams& params);

}  // namespace motionsearch::kmeans_internal

#endif  // MOTIONSEARCH_COMMON_STATS_KMEANS_INTERNAL_H_
