#include "common/stats/pca.h"

#include <cmath>

#include <Eigen/QR>

#include "gtest/gtest.h"

namespace motionsearch {
namespace {

// An orthonormal basis (columns) of R^4 that is not axis-aligned.
Eigen::Matrix4d Axes() {
  Eigen::Matrix4d m;
  m << 1, 2, 0, 1,  //
      -1, 1, 3, 0,  //
      2, 0, 1, -2,  //
      0, 1, -1, 3;
  return Eigen::HouseholderQR<Eigen::Matrix4d>(m).householderQ();
}

constexpr double kSpread[4] = {4, 3, 2, 1};

// The rows mean ± kSpread[i] * axis i, `copies` times over: their mean is
// `mean` and their population covariance has eigenvectors the axes and
// eigenvalues kSpread[i]^2 / 4 (4, 2.25, 1, 0.25: total 7.5).
Eigen::MatrixXf KnownCovarianceRows(const Eigen::Vector4d& mean, int copies) {
  const Eigen::Matrix4d axes = Axes();
  Eigen::MatrixXf rows(8 * copies, 4);
  for (int c = 0; c < copies; ++c) {
    for (int i = 0; i < 4; ++i) {
      rows.row(8 * c + 2 * i) = (mean + kSpread[i] * axes.col(i)).cast<float>().transpose();
      rows.row(8 * c + 2 * i + 1) = (mean - kSpread[i] * axes.col(i)).cast<float>().transpose();
    }
  }
  return rows;
}

void ExpectLargestCoefficientPositive(const Eigen::VectorXf& v) {
  Eigen::Index largest = 0;
  v.cwiseAbs().maxCoeff(&largest);
  EXPECT_GT(v(largest), 0) << v.transpose();
}

TEST(PcaTest, RecoversKnownAxesAndVariances) {
  const Eigen::Vector4d mean(1, -2, 3, 0.5);
  const Pca pca = FitPca(KnownCovarianceRows(mean, 1), 1.0, 4);
  ASSERT_EQ(pca.input_dims(), 4);
  ASSERT_EQ(pca.output_dims(), 4);
  EXPECT_TRUE(pca.mean.isApprox(mean.cast<float>(), 1e-6f)) << pca.mean.transpose();
  EXPECT_NEAR(pca.total_variance, 7.5, 1e-5);
  const Eigen::Matrix4d axes = Axes();
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(pca.variances(i), kSpread[i] * kSpread[i] / 4, 1e-5) << i;
    EXPECT_NEAR(std::abs(pca.components.col(i).cast<double>().dot(axes.col(i))), 1.0, 1e-5) << i;
    ExpectLargestCoefficientPositive(pca.components.col(i));
  }
  EXPECT_TRUE((pca.components.transpose() * pca.components).isApprox(Eigen::Matrix4f::Identity(), 1e-5f));
}

// 80,000 rows far from the origin: spans several accumulation blocks, and a
// float accumulation would lose the small spread against the large mean.
TEST(PcaTest, ManyRowsWithLargeMeanAccumulatedExactly) {
  const Eigen::Vector4d mean(100, -200, 50, 300);
  const Pca pca = FitPca(KnownCovarianceRows(mean, 10000), 1.0, 4);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(pca.variances(i), kSpread[i] * kSpread[i] / 4, 1e-4) << i;
  EXPECT_TRUE(pca.mean.isApprox(mean.cast<float>(), 1e-6f));
}

TEST(PcaTest, KeepsFewestComponentsReachingVarianceKept) {
  // Cumulative shares of 7.5: 0.533, 0.833, 0.967, 1.
  const Eigen::MatrixXf rows = KnownCovarianceRows(Eigen::Vector4d::Zero(), 1);
  EXPECT_EQ(FitPca(rows, 0.0, 4).output_dims(), 1);
  EXPECT_EQ(FitPca(rows, 0.5, 4).output_dims(), 1);
  EXPECT_EQ(FitPca(rows, 0.6, 4).output_dims(), 2);
  EXPECT_EQ(FitPca(rows, 0.9, 4).output_dims(), 3);
  EXPECT_EQ(FitPca(rows, 0.98, 4).output_dims(), 4);
  EXPECT_EQ(FitPca(rows, 1.0, 4).output_dims(), 4);
  EXPECT_EQ(FitPca(rows, 0.98, 2).output_dims(), 2);   // max_components caps
  EXPECT_EQ(FitPca(rows, 0.98, 10).output_dims(), 4);  // never more than d
  EXPECT_EQ(FitPca(rows, 0.98, 0).output_dims(), 1);   // never fewer than 1
  const Pca capped = FitPca(rows, 1.0, 2);
  EXPECT_NEAR(capped.total_variance, 7.5, 1e-5);  // still the total of all d
  EXPECT_EQ(capped.variances.size(), 2);
}

TEST(PcaTest, SignMakesLargestCoefficientPositive) {
  // Spread along (-0.8, 0.6): the component must come out as (0.8, -0.6).
  Eigen::MatrixXf rows(3, 2);
  rows << -0.8f, 0.6f, 0, 0, 0.8f, -0.6f;
  const Pca pca = FitPca(rows, 0.5, 1);
  ASSERT_EQ(pca.output_dims(), 1);
  EXPECT_NEAR(pca.components(0, 0), 0.8f, 1e-6f);
  EXPECT_NEAR(pca.components(1, 0), -0.6f, 1e-6f);
  // Negating the data leaves the covariance, hence the components, unchanged.
  const Pca negated = FitPca(-rows, 0.5, 1);
  EXPECT_TRUE(negated.components.isApprox(pca.components, 1e-6f));
}

TEST(PcaTest, ProjectionCentresAndDecorrelates) {
  const Eigen::MatrixXf rows = KnownCovarianceRows(Eigen::Vector4d(5, 6, 7, 8), 1);
  const Pca pca = FitPca(rows, 0.9, 4);
  ASSERT_EQ(pca.output_dims(), 3);
  const Eigen::MatrixXf projected_mean = pca.Project(pca.mean.transpose());
  ASSERT_EQ(projected_mean.rows(), 1);
  ASSERT_EQ(projected_mean.cols(), 3);
  EXPECT_LT(projected_mean.cwiseAbs().maxCoeff(), 1e-6f);

  const Eigen::MatrixXf projected = pca.Project(rows);
  ASSERT_EQ(projected.rows(), rows.rows());
  EXPECT_LT(projected.colwise().mean().cwiseAbs().maxCoeff(), 1e-5f);
  const Eigen::MatrixXf covariance = projected.transpose() * projected / static_cast<float>(rows.rows());
  EXPECT_TRUE(covariance.isApprox(Eigen::MatrixXf(pca.variances.asDiagonal()), 1e-5f)) << covariance;
}

TEST(PcaTest, SingleRow) {
  Eigen::MatrixXf rows(1, 3);
  rows << 1, 2, 3;
  const Pca pca = FitPca(rows, 0.95, 3);
  EXPECT_EQ(pca.output_dims(), 1);
  EXPECT_EQ(pca.total_variance, 0);
  EXPECT_EQ(pca.variances(0), 0);
  EXPECT_EQ(pca.Project(rows).cwiseAbs().maxCoeff(), 0);
  ExpectLargestCoefficientPositive(pca.components.col(0));
}

}  // namespace
}  // namespace motionsearch
