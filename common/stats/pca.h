// Principal component analysis of a set of row vectors: the projection used
// to make feature and segment vectors compact before segmentation, clustering
// and the kd-tree. Deterministic (sign of each component fixed so that its
// largest-magnitude coefficient is positive). Thread-safe.
#ifndef MOTIONSEARCH_COMMON_STATS_PCA_H_
#define MOTIONSEARCH_COMMON_STATS_PCA_H_

#include <Eigen/Core>

namespace motionsearch {

struct Pca {
  Eigen::VectorXf mean;         // d
  Eigen::MatrixXf components;   // d x k, orthonormal columns, by decreasing variance
  Eigen::VectorXf variances;    // k eigenvalues of the population covariance (divided by n)
  double total_variance = 0;    // sum of all d eigenvalues

  int input_dims() const { return static_cast<int>(mean.size()); }
  int output_dims() const { return static_cast<int>(components.cols()); }
  // rows x d -> rows x k
  Eigen::MatrixXf Project(const Eigen::Ref<const Eigen::MatrixXf>& rows) const;
};

// Fits on `rows` (n x d, n >= 1), keeping the fewest components whose
// variance reaches `variance_kept` of the total, at least 1 and at most
// `max_components`. Accumulates in double precision.
Pca FitPca(const Eigen::Ref<const Eigen::MatrixXf>& rows, double variance_kept, int max_components);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_STATS_PCA_H_
