#include "common/stats/pca.h"

#include <algorithm>

#include <Eigen/Eigenvalues>

#include "common/util/check.h"

namespace motionsearch {
namespace {

// Rows are converted to double a block at a time, so the double copy stays
// small however many rows there are.
constexpr Eigen::Index kBlockRows = 4096;

Eigen::VectorXd MeanOf(const Eigen::Ref<const Eigen::MatrixXf>& rows) {
  Eigen::VectorXd sum = Eigen::VectorXd::Zero(rows.cols());
  for (Eigen::Index r = 0; r < rows.rows(); ++r) sum += rows.row(r).transpose().cast<double>();
  return sum / static_cast<double>(rows.rows());
}

// Population covariance (divided by n), from the rows centred on `mean`.
// Centring first (two passes) avoids the cancellation of E[xx'] - mm'.
Eigen::MatrixXd CovarianceOf(const Eigen::Ref<const Eigen::MatrixXf>& rows, const Eigen::VectorXd& mean) {
  const Eigen::Index n = rows.rows();
  const Eigen::Index d = rows.cols();
  Eigen::MatrixXd scatter = Eigen::MatrixXd::Zero(d, d);
  for (Eigen::Index first = 0; first < n; first += kBlockRows) {
    const Eigen::Index count = std::min(kBlockRows, n - first);
    const Eigen::MatrixXd block =
        rows.middleRows(first, count).cast<double>().rowwise() - mean.transpose();
    scatter.selfadjointView<Eigen::Lower>().rankUpdate(block.transpose());
  }
  scatter.triangularView<Eigen::StrictlyUpper>() = scatter.transpose();
  return scatter / static_cast<double>(n);
}

// An eigenvector's sign is arbitrary; fix it so that its largest-magnitude
// coefficient (the first one on exact ties) is positive.
void FixSign(Eigen::Ref<Eigen::VectorXd> v) {
  Eigen::Index largest = 0;
  v.cwiseAbs().maxCoeff(&largest);
  if (v(largest) < 0) v = -v;
}

// The fewest leading components whose variance reaches `variance_kept` of the
// total; `descending` holds all eigenvalues, largest first.
int ComponentsToKeep(const Eigen::VectorXd& descending, double variance_kept, int max_components) {
  const int d = static_cast<int>(descending.size());
  const int limit = std::clamp(max_components, 1, d);
  const double target = variance_kept * descending.sum();
  double kept = 0;
  for (int k = 1; k < limit; ++k) {
    kept += descending(k - 1);
    if (kept >= target) return k;
  }
  return limit;
}

}  // namespace

Eigen::MatrixXf Pca::Project(const Eigen::Ref<const Eigen::MatrixXf>& rows) const {
  MS_CHECK(rows.cols() == input_dims()) << "rows of " << rows.cols() << " values, the PCA takes " << input_dims();
  return (rows.rowwise() - mean.transpose()) * components;
}

Pca FitPca(const Eigen::Ref<const Eigen::MatrixXf>& rows, double variance_kept, int max_components) {
  MS_CHECK(rows.rows() >= 1 && rows.cols() >= 1) << "fitting a PCA to " << rows.rows() << " x " << rows.cols();
  const Eigen::VectorXd mean = MeanOf(rows);
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(CovarianceOf(rows, mean));

  // The solver sorts eigenvalues in increasing order; reverse them, and clamp
  // the tiny negative values rounding can produce for a singular covariance.
  const Eigen::VectorXd descending = solver.eigenvalues().reverse().cwiseMax(0.0);
  const int k = ComponentsToKeep(descending, variance_kept, max_components);

  Pca pca;
  pca.mean = mean.cast<float>();
  pca.total_variance = descending.sum();
  pca.variances = descending.head(k).cast<float>();
  Eigen::MatrixXd components = solver.eigenvectors().rowwise().reverse().leftCols(k);
  for (int c = 0; c < k; ++c) FixSign(components.col(c));
  pca.components = components.cast<float>();
  return pca;
}

}  // namespace motionsearch
