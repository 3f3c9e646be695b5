#include "common/segment/spline.h"

#include <algorithm>
#include <cmath>

#include "common/util/check.h"

namespace motionsearch {
namespace {

// Second derivatives M (n x d) of the natural cubic spline through the rows of
// `y` at unit spacing: M_0 = M_{n-1} = 0 and, for 0 < i < n-1,
//   M_{i-1} + 4 M_i + M_{i+1} = 6 (y_{i+1} - 2 y_i + y_{i-1}).
// Solved by the Thomas algorithm; the elimination factors depend on n only,
// so every column is solved at once, row by row.
Eigen::MatrixXd NaturalSecondDerivatives(const Eigen::MatrixXd& y) {
  const Eigen::Index n = y.rows();
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(n, y.cols());
  const Eigen::Index interior = n - 2;
  if (interior <= 0) return m;

  // Forward sweep over the unknowns M_1..M_{n-2} (index i holds M_{i+1}):
  // afterwards M_{i+1} + upper(i) M_{i+2} = rhs(i).
  Eigen::VectorXd upper(interior);
  Eigen::MatrixXd rhs(interior, y.cols());
  for (Eigen::Index i = 0; i < interior; ++i) {
    rhs.row(i) = 6.0 * (y.row(i + 2) - 2.0 * y.row(i + 1) + y.row(i));
    double pivot = 4.0;
    if (i > 0) {
      pivot -= upper(i - 1);
      rhs.row(i) -= rhs.row(i - 1);
    }
    upper(i) = 1.0 / pivot;
    rhs.row(i) *= upper(i);
  }
  // Back substitution; the last interior unknown has no upper neighbour (M_{n-1} = 0).
  m.row(interior) = rhs.row(interior - 1);
  for (Eigen::Index i = interior - 2; i >= 0; --i) m.row(i + 1) = rhs.row(i) - upper(i) * m.row(i + 2);
  return m;
}

}  // namespace

Eigen::MatrixXf ResampleCubic(const Eigen::Ref<const Eigen::MatrixXf>& frames, int length) {
  MS_CHECK(frames.rows() >= 1 && length >= 1) << "resampling " << frames.rows() << " rows to length " << length;
  const Eigen::Index n = frames.rows();
  Eigen::MatrixXf out(length, frames.cols());
  if (n == 1) {
    out.rowwise() = frames.row(0);
    return out;
  }
  const Eigen::MatrixXd y = frames.cast<double>();
  const Eigen::MatrixXd m = NaturalSecondDerivatives(y);  // all zero for n == 2: linear
  const double last = static_cast<double>(n - 1);
  for (int j = 0; j < length; ++j) {
    const double t = length == 1 ? 0.5 * last : last * j / (length - 1);
    // Interval [i, i + 1] holding t; t == n - 1 uses the last interval.
    const Eigen::Index i = std::min<Eigen::Index>(static_cast<Eigen::Index>(std::floor(t)), n - 2);
    const double u = t - static_cast<double>(i);
    const double v = 1.0 - u;
    out.row(j) = (v * y.row(i) + u * y.row(i + 1) + ((v * v * v - v) / 6.0) * m.row(i) +
                  ((u * u * u - u) / 6.0) * m.row(i + 1))
                     .cast<float>();
  }
  return out;
}

}  // namespace motionsearch
