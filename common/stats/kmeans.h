// Adaptive K-means (the paper's section 3.3): K starts at `initial_k` and
// grows until the largest per-cluster error is at most `max_error` (or K
// reaches `max_k`, or K equals the number of distinct points). A cluster's
// error is the root-mean-square Euclidean distance of its members to its
// center, which is their mean once Lloyd has converged (if `max_iterations`
// stops it first, the center the members were last assigned to; that error is
// never below the one to the mean, so the bound still holds for the mean).
// Every point is assigned to its nearest center (lowest index on ties).
// Growth keeps the current centers and adds new ones at the worst-fitting
// points of the clusters over the bound, then runs Lloyd iterations again, so
// each step refines the last instead of starting over.
//
// Deterministic: the result depends only on the points, the parameters and
// the seed — never on `threads` (work is split into fixed chunks, reductions
// are done in a fixed order). Thread-safe (no shared state).
#ifndef MOTIONSEARCH_COMMON_STATS_KMEANS_H_
#define MOTIONSEARCH_COMMON_STATS_KMEANS_H_

#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace motionsearch {

using RowMatrixXf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct AdaptiveKMeansParams {
  int initial_k = 10;
  double max_error = 1.0;  // bound on every cluster's RMS member-to-mean distance
  double growth = 1.25;    // K grows by at least this factor per step (and by at least 1)
  int max_k = 4096;
  int max_iterations = 50;  // Lloyd iterations per K
  uint64_t seed = 1;
  int threads = 1;
};

struct Clustering {
  RowMatrixXf centers;              // k x d
  std::vector<int> assignment;      // per point, its center
  std::vector<double> errors;       // per center, RMS distance of its members (0 for an empty one)
  double max_error = 0;
  int steps = 0;                    // K values tried
};

// points: n x d, n >= 1, d >= 1, finite. Empty clusters never survive (they
// are re-seeded or dropped).
Clustering AdaptiveKMeans(const Eigen::Ref<const RowMatrixXf>& points, const AdaptiveKMeansParams& params);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_STATS_KMEANS_H_
